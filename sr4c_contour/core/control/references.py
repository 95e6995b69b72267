"""
What goes into a control law and what comes out: the setpoint, the command and its terms.

- :class:`TaskReference`: the setpoint of one control period (desired TCP motion, tool
  orientation, path geometry), validated and read-only.
- :class:`TorqueTerms`: the requested torque split by origin (feedback, feed-forward of the
  desired motion, friction feed-forward, disturbance compensation, learned feed-forward), so a
  logger can plot what each part of the controller does; the terms add up to the request.
- :class:`ControlOutput`: the torque command with its terms and what a logger wants.
- :class:`Controller`: the protocol every control law implements (``reset``, ``compute``).
"""

from dataclasses import dataclass, field
import math
from typing import Optional, Protocol, runtime_checkable

import numpy as np

from sr4c_contour.core.control.task_space_kernels import (
    OUT_CONTOUR_COMPONENTS, OUT_FEEDBACK, OUT_FEEDFORWARD, OUT_INTEGRAL, OUT_LEARNED,
    OUT_MIN_SINGULAR_VALUE, OUT_ORIENTATION_ERROR, OUT_TASK_COMMAND, OUT_TAU,
    OUT_TAU_REQUESTED, OUT_TRACKING_ERROR, REF_ACCELERATION, REF_ANGULAR_ACCELERATION,
    REF_ANGULAR_VELOCITY, REF_DERIVATIVES, REF_POSITION, REF_ROTATION, REF_SIZE, REF_T, REF_U,
    REF_VELOCITY, reference_defects)
from sr4c_contour.core.control.validation import (
    as_array, as_scalar, ControllerInputError, frozen_array)
from sr4c_contour.core.geometry.local_frame import LocalFrame
from sr4c_contour.core.records import frozen_record

_ROTATION_TOLERANCE = 1e-6
ZERO3 = np.zeros(3)
ZERO3.setflags(write=False)
ZERO6 = np.zeros(6)
ZERO6.setflags(write=False)
# The array fields of a TaskReference: name, shape and place in its packed row.
_PACKED_FIELDS = (
    ('position_m', (3,), REF_POSITION), ('velocity_m_s', (3,), REF_VELOCITY),
    ('acceleration_m_s2', (3,), REF_ACCELERATION), ('rotation', (3, 3), REF_ROTATION),
    ('path_derivatives', (3, 3), REF_DERIVATIVES),
    ('angular_velocity_rad_s', (3,), REF_ANGULAR_VELOCITY),
    ('angular_acceleration_rad_s2', (3,), REF_ANGULAR_ACCELERATION))
#: Every field of a TaskReference that its packed row holds: name -> (start, stop, shape);
#: the two scalars have the shape ().
_ROW_FIELDS = {'t_s': (REF_T, REF_T + 1, ()), 'path_u': (REF_U, REF_U + 1, ()),
               **{name: (start, stop, shape) for name, shape, (start, stop) in _PACKED_FIELDS}}


@dataclass(frozen=True, eq=False, kw_only=True)
class TaskReference:
    """
    The setpoint of one control period: desired TCP motion, tool orientation and path geometry.

    Every array is validated (shape, finite) and stored read-only; construct it with keywords.
    The fields are views of one read-only row, :attr:`packed` (the layout ``REF_*`` of
    :mod:`~sr4c_contour.core.control.task_space_kernels`), which the compiled laws read.

    :param t_s: time of the setpoint, s.
    :param path_u: path parameter u of the desired point.
    :param position_m: desired TCP position X_d (3,), world, m.
    :param velocity_m_s: X_d' (3,), m/s.
    :param acceleration_m_s2: X_d'' (3,), m/s^2.
    :param rotation: desired tool orientation world_R_tcp (3, 3).
    :param path_derivatives: rows r'(u), r''(u), r'''(u) (3, 3) at ``path_u``, for the local
        frame and its rates (the units are those of u; only their ratios with the velocity
        matter).
    :param angular_velocity_rad_s: desired tool angular velocity (3,), world, rad/s.
    :param angular_acceleration_rad_s2: its derivative (3,), rad/s^2.
    :param plane_normal: unit normal of the path plane for planar paths, used as the fixed
        binormal of the local frame, or None for the (sign-continuous) Frenet frame.
    :raises ControllerInputError: on a wrong shape, a non-finite entry or a rotation that is
        not orthonormal with det +1 (within 1e-6).
    """

    t_s: float
    path_u: float
    position_m: np.ndarray
    velocity_m_s: np.ndarray
    acceleration_m_s2: np.ndarray
    rotation: np.ndarray
    path_derivatives: np.ndarray
    angular_velocity_rad_s: np.ndarray = field(default_factory=lambda: np.zeros(3))
    angular_acceleration_rad_s2: np.ndarray = field(default_factory=lambda: np.zeros(3))
    plane_normal: Optional[np.ndarray] = None
    packed: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        """Validate every field and store it read-only, as a view of :attr:`packed`."""
        packed = np.empty(REF_SIZE)
        packed[REF_T] = as_scalar(self.t_s, 'reference.t_s')
        packed[REF_U] = as_scalar(self.path_u, 'reference.path_u')
        for name, shape, (start, stop) in _PACKED_FIELDS:
            value = getattr(self, name)
            if not (type(value) is np.ndarray and value.shape == shape
                    and value.dtype.kind == 'f'):
                # The checks with the message; finiteness is checked for all fields below.
                value = as_array(value, shape, f'reference.{name}')
            packed[start:stop] = value.ravel()
        finite, deviation, determinant = reference_defects(packed)
        if not finite:
            for name, shape, _ in _PACKED_FIELDS:
                as_array(getattr(self, name), shape, f'reference.{name}')
        packed.setflags(write=False)
        self._store(packed)
        if deviation > _ROTATION_TOLERANCE or determinant <= 0.0:
            raise ControllerInputError(
                f'reference.rotation must be a rotation matrix (R^T R = I within '
                f'{_ROTATION_TOLERANCE:g}, det +1), got deviation {deviation:.3g}, '
                f'det {determinant:.6g}')
        if self.plane_normal is not None:
            normal = frozen_array(self.plane_normal, (3,), 'reference.plane_normal')
            x, y, z = normal.tolist()
            if not math.sqrt(x * x + y * y + z * z) > 0.0:
                raise ControllerInputError('reference.plane_normal must be non-zero, got '
                                           f'{normal.tolist()}')
            object.__setattr__(self, 'plane_normal', normal)

    def _store(self, packed: np.ndarray) -> None:
        """Keep the packed row; every field it holds is read from it at first use."""
        fields = self.__dict__
        fields['packed'] = packed
        for name in _ROW_FIELDS:
            del fields[name]

    def __getattr__(self, name: str):
        """
        Return a field of the packed row: a read-only view (a float for t_s and path_u).

        Made at the first use and kept, so a step that reads only :attr:`packed` (the compiled
        laws) makes none of them.

        :param name: the field.
        :return: its value.
        :raises AttributeError: for a name that is not such a field.
        """
        packed = self.__dict__.get('packed')
        spec = _ROW_FIELDS.get(name)
        if packed is None or spec is None:
            raise AttributeError(f"'{type(self).__name__}' object has no attribute '{name}'")
        start, stop, shape = spec
        if not shape:
            value = float(packed[start])
        elif len(shape) == 1:
            value = packed[start:stop]
        else:
            value = packed[start:stop].reshape(shape)
        self.__dict__[name] = value
        return value

    @classmethod
    def from_packed(cls, packed: np.ndarray,
                    plane_normal: Optional[np.ndarray] = None) -> 'TaskReference':
        """
        Wrap one row of :func:`packed_rows` that this process packed as a reference, unchecked.

        For the in-process closed loop (through
        :meth:`~sr4c_contour.core.experiment.controller_stack.ControllerStack.step`): its
        setpoints come from the package's own curve and time law, packed for many steps at
        once, and it gives a row here only when every entry is finite (any other step goes
        through the constructor, which raises its usual error); the rotation and the plane
        normal are the run's, checked by the constructor at the first step. The fields are
        read-only views of the row, as with the constructor. Anything received from outside
        (a message) goes through the constructor.

        :param packed: a read-only row (:data:`REF_SIZE`,) of :func:`packed_rows`.
        :param plane_normal: a read-only (3,) normal already accepted once, or None.
        :return: the reference.
        """
        reference = object.__new__(cls)
        reference.__dict__.update(packed=packed, plane_normal=plane_normal)
        return reference


def packed_rows(t_s: np.ndarray, path_u: np.ndarray, position_m: np.ndarray,
                velocity_m_s: np.ndarray, acceleration_m_s2: np.ndarray, rotation: np.ndarray,
                path_derivatives: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """
    Pack the setpoints of many steps as :attr:`TaskReference.packed` rows, read-only.

    The same values in the same places as the public constructor writes them for each step
    (zero angular velocity and acceleration); nothing is checked but finiteness, row by row.

    :param t_s: times (n,), s.
    :param path_u: path parameters (n,).
    :param position_m: X_d (n, 3), m.
    :param velocity_m_s: X_d' (n, 3), m/s.
    :param acceleration_m_s2: X_d'' (n, 3), m/s^2.
    :param rotation: the desired tool orientation of every step (3, 3).
    :param path_derivatives: r', r'', r''' of each step (n, 3, 3).
    :return: (rows (n, :data:`REF_SIZE`), whether each row is finite (n,)).
    """
    n = len(t_s)
    rows = np.zeros((n, REF_SIZE))
    rows[:, REF_T], rows[:, REF_U] = t_s, path_u
    rows[:, REF_POSITION[0]:REF_POSITION[1]] = position_m
    rows[:, REF_VELOCITY[0]:REF_VELOCITY[1]] = velocity_m_s
    rows[:, REF_ACCELERATION[0]:REF_ACCELERATION[1]] = acceleration_m_s2
    rows[:, REF_ROTATION[0]:REF_ROTATION[1]] = np.asarray(rotation, dtype=float).ravel()
    rows[:, REF_DERIVATIVES[0]:REF_DERIVATIVES[1]] = np.reshape(path_derivatives, (n, 9))
    rows.setflags(write=False)
    return rows, np.isfinite(rows).all(axis=1)


@dataclass(frozen=True, eq=False)
class TorqueTerms:
    """
    The requested joint torque split by origin (each (6,), N m); the terms sum to the request.

    :param feedback_nm: what the error feedback asks for (for a task-space law
        ``M J^-1 a_feedback``: the PD, integral and frame-rate terms).
    :param feedforward_nm: what the desired motion and the model ask for (inverse dynamics of
        the desired acceleration: gravity, Coriolis, inertia).
    :param friction_nm: the friction feed-forward of the controller's nominal friction model.
    :param disturbance_nm: the disturbance observer's compensation (minus its estimate).
    :param learned_nm: the learned feed-forward (iterative learning over laps).
    """

    feedback_nm: np.ndarray
    feedforward_nm: np.ndarray
    friction_nm: np.ndarray = field(default_factory=lambda: ZERO6)
    disturbance_nm: np.ndarray = field(default_factory=lambda: ZERO6)
    learned_nm: np.ndarray = field(default_factory=lambda: ZERO6)

    NAMES = ('feedback', 'feedforward', 'friction', 'disturbance', 'learned')

    def total(self) -> np.ndarray:
        """
        Return the sum of the terms, the requested torque (6,), N m.

        :return: feedback + feedforward + friction + disturbance + learned.
        """
        return (self.feedback_nm + self.feedforward_nm + self.friction_nm
                + self.disturbance_nm + self.learned_nm)

    def as_dict(self) -> dict[str, np.ndarray]:
        """
        Return the terms by name (:attr:`NAMES`).

        :return: ``{'feedback': ..., ...}``.
        """
        return {name: getattr(self, f'{name}_nm') for name in self.NAMES}


@dataclass(frozen=True, eq=False)
class Compensation:
    """
    Joint torques added to a law's own request before the limits (each (6,), N m).

    :param friction_nm: friction feed-forward.
    :param disturbance_nm: disturbance compensation.
    """

    friction_nm: np.ndarray = field(default_factory=lambda: ZERO6)
    disturbance_nm: np.ndarray = field(default_factory=lambda: ZERO6)


# The array fields of a ControlOutput that are spans of a task-space step's output row.
_OUTPUT_SPANS = {
    'tau_nm': OUT_TAU, 'tau_requested_nm': OUT_TAU_REQUESTED,
    'tracking_error_m': OUT_TRACKING_ERROR, 'contour_components_m': OUT_CONTOUR_COMPONENTS,
    'orientation_error_rad': OUT_ORIENTATION_ERROR, 'task_acceleration_cmd': OUT_TASK_COMMAND,
    'contour_integral_m_s': OUT_INTEGRAL}


@dataclass(frozen=True, eq=False)
class ControlOutput:
    """
    Result of one :meth:`Controller.compute` call: the torque command and what a logger wants.

    :param tau_nm: joint torques to apply (6,), N m, clipped to the effort limits.
    :param tau_requested_nm: the torques before clipping (6,), N m.
    :param saturated: True when any joint was clipped.
    :param tracking_error_m: e = X - X_d (3,), world, m.
    :param contour_components_m: eps = T e = (eps_b, eps_n, eps_t) (3,), m.
    :param frame: the local frame T was built from.
    :param orientation_error_rad: e_R = log3(R_d R^T) (3,), world, rad.
    :param task_acceleration_cmd: commanded [X''; w'] (6,) for the task-space controllers
        (zeros for the joint PD), m/s^2 and rad/s^2.
    :param contour_integral_m_s: the world-frame contour-error integral fed back (3,), m s
        (zeros without integral action).
    :param min_singular_value: smallest singular value of the TCP Jacobian at q.
    :param q_desired_rad: joint setpoint of the joint PD (6,), None for task-space control.
    :param terms: ``tau_requested_nm`` split by origin (:class:`TorqueTerms`).
    """

    tau_nm: np.ndarray
    tau_requested_nm: np.ndarray
    saturated: bool
    tracking_error_m: np.ndarray
    contour_components_m: np.ndarray
    frame: LocalFrame
    orientation_error_rad: np.ndarray
    task_acceleration_cmd: np.ndarray
    contour_integral_m_s: np.ndarray
    min_singular_value: float
    q_desired_rad: Optional[np.ndarray] = None
    terms: Optional[TorqueTerms] = None

    @classmethod
    def from_row(cls, row: np.ndarray, frame: LocalFrame, saturated: bool,
                 friction_nm: np.ndarray, disturbance_nm: np.ndarray,
                 has_learned: bool) -> 'ControlOutput':
        """
        Wrap the output row of a task-space step (``OUT_*`` of ``task_space_kernels``).

        The array fields are views of the row, each made at its first use (a control loop
        that reads the torque and the contour components makes those two); the terms are
        views of it too.

        :param row: the step's output row (:data:`OUT_SIZE`,), not written afterwards.
        :param frame: the local frame of the step.
        :param saturated: whether the torque was clipped.
        :param friction_nm: the friction term (6,).
        :param disturbance_nm: the disturbance term (6,).
        :param has_learned: whether the row holds a learned term (else it is zero).
        :return: the output.
        """
        terms = frozen_record(
            TorqueTerms, feedback_nm=row[OUT_FEEDBACK[0]:OUT_FEEDBACK[1]],
            feedforward_nm=row[OUT_FEEDFORWARD[0]:OUT_FEEDFORWARD[1]],
            friction_nm=friction_nm, disturbance_nm=disturbance_nm,
            learned_nm=row[OUT_LEARNED[0]:OUT_LEARNED[1]] if has_learned else ZERO6)
        output = object.__new__(cls)
        output.__dict__.update(
            saturated=saturated, frame=frame, q_desired_rad=None, terms=terms,
            min_singular_value=float(row[OUT_MIN_SINGULAR_VALUE]), _row=row)
        return output

    def __getattr__(self, name: str) -> np.ndarray:
        """Return an array field that :meth:`from_row` left to its first use (then kept)."""
        row = self.__dict__.get('_row')
        span = _OUTPUT_SPANS.get(name)
        if row is None or span is None:
            raise AttributeError(f"'{type(self).__name__}' object has no attribute '{name}'")
        value = self.__dict__[name] = row[span[0]:span[1]]
        return value

    @property
    def contour_error_m(self) -> float:
        """
        Return |(eps_b, eps_n)|, the tangent-line contour error estimate (Eq. 7).

        :return: contour error in m.
        """
        return float(math.hypot(self.contour_components_m[0], self.contour_components_m[1]))


@runtime_checkable
class Controller(Protocol):
    """State and setpoint in, joint torques out."""

    name: str

    def reset(self, q0: np.ndarray, t0: float = 0.0) -> None:
        """
        Forget the internal state (integrals, frame history, IK warm start) before a run.

        :param q0: joint positions at the start (6,), rad.
        :param t0: start time, s.
        """

    def compute(self, q: np.ndarray, v: np.ndarray, reference: TaskReference, dt_s: float, *,
                tau_applied_nm: Optional[np.ndarray] = None,
                compensation: Optional[Compensation] = None,
                learned_acceleration_m_s2: Optional[np.ndarray] = None) -> ControlOutput:
        """
        Compute the torque command for one control period.

        :param q: measured joint positions (6,), rad.
        :param v: joint velocities (6,), rad/s (estimated from the measurements).
        :param reference: setpoint of this period.
        :param dt_s: control period, s (used by integral action).
        :param tau_applied_nm: the torque the controller believes was applied over the last
            period (its own earlier command, delayed and limited), N m; None when unknown.
        :param compensation: joint torques to add before the limits (friction feed-forward,
            disturbance compensation), reported in the output's terms.
        :param learned_acceleration_m_s2: a learned task-space feed-forward (3,), world, m/s^2,
            added to the linear acceleration command (task-space laws).
        :return: the command and diagnostics.
        """
