"""
Setpoints of a run: time -> :class:`SetpointSample` (what the ``trajectory`` node publishes).

:func:`task_reference` turns a sample into the controller's
:class:`~sr4c_contour.core.control.references.TaskReference` with the local frame of the path
at the sample's u.
"""

from dataclasses import dataclass, field

import numpy as np
from sr4c_contour.core.control.references import packed_rows, TaskReference
from sr4c_contour.core.geometry.curve import ParametricCurve
from sr4c_contour.core.geometry.time_law import TimeLaw


@dataclass(frozen=True)
class SetpointSample:
    """
    The setpoint of one control step, as the trajectory node publishes it (SI units).

    ``path_derivatives``: r', r'', r''' (3, 3) at u where the generator evaluated them (not
    published, not part of equality); the in-process controller reuses them instead of
    evaluating the curve at u once more (the same bits).
    """

    t_s: float
    u: float
    du_dt: float
    d2u_dt2: float
    position_m: np.ndarray
    velocity_m_s: np.ndarray
    acceleration_m_s2: np.ndarray
    path_derivatives: 'np.ndarray | None' = field(default=None, compare=False, repr=False)


class SetpointGenerator:
    """Time -> setpoint on the commanded path (the trajectory node's core)."""

    def __init__(self, curve: ParametricCurve, time_law: TimeLaw) -> None:
        """
        Create the generator.

        :param curve: the commanded path.
        :param time_law: its time law.
        """
        self.curve = curve
        self.time_law = time_law

    def sample(self, t_s: float) -> SetpointSample:
        """
        Return the setpoint at time t (held at the end after the time law finishes).

        :param t_s: time in s.
        :return: the setpoint.
        """
        law = self.time_law.evaluate(float(t_s))
        u, u1, u2 = float(law.u), float(law.du_dt), float(law.d2u_dt2)
        # The law's own evaluation at u if it made one (each order's bits do not depend on
        # the highest order asked for).
        d = law.path_derivatives
        if d is None:
            d = self.curve.derivatives(u, 3)
        return SetpointSample(float(t_s), u, u1, u2, d[0], d[1] * u1, d[2] * u1 * u1 + d[1] * u2,
                              d[1:4])

    def packed_references(self, t_s: np.ndarray, rotation: np.ndarray
                          ) -> tuple[np.ndarray, np.ndarray]:
        """
        Return the setpoints at many times as packed reference rows (the in-process loop's).

        The values of :meth:`sample` and :func:`task_reference` at each time, bit for bit
        (the time law and the curve evaluate an array of times with the kernels of one time;
        as in :meth:`sample`, the law's own evaluation of the curve is reused where it made
        one), packed by :func:`~sr4c_contour.core.control.references.packed_rows`.

        :param t_s: times (n,), s, not NaN.
        :param rotation: the desired tool orientation (3, 3).
        :return: (rows (n, REF_SIZE), whether each row is finite (n,)).
        :raises TimeLawError: for a NaN time, or where the law's u derivatives are not finite.
        """
        t_s = np.asarray(t_s, dtype=float)
        law = self.time_law.evaluate(t_s)
        d = law.path_derivatives
        if d is None:
            d = self.curve.derivatives(law.u, 3)
        u1, u2 = law.du_dt[:, None], law.d2u_dt2[:, None]
        return packed_rows(t_s, law.u, d[0], d[1] * u1, d[2] * u1 * u1 + d[1] * u2, rotation,
                           d[1:4].transpose(1, 0, 2))


def task_reference(sample: SetpointSample, curve: ParametricCurve, rotation: np.ndarray,
                   plane_normal: np.ndarray | None) -> TaskReference:
    """
    Turn a setpoint into the controller's reference, with the path geometry at its u.

    :param sample: the setpoint (possibly received in a message).
    :param curve: the commanded path.
    :param rotation: desired tool orientation.
    :param plane_normal: path plane normal, or None.
    :return: the reference.
    """
    d = curve.derivatives(sample.u, 3)
    return TaskReference(t_s=sample.t_s, path_u=sample.u, position_m=sample.position_m,
                         velocity_m_s=sample.velocity_m_s,
                         acceleration_m_s2=sample.acceleration_m_s2, rotation=rotation,
                         path_derivatives=d[1:4], plane_normal=plane_normal)
