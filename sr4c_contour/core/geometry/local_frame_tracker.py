"""The local task frame along a path, sample by sample, continuous with the previous one."""

from typing import Optional

import numpy as np

from sr4c_contour.core.checks import finite_array
from sr4c_contour.core.geometry.curve import ParametricCurve
from sr4c_contour.core.geometry.local_frame import (LocalFrame, LocalFrameError,
                                                    PlaneNormalError, readonly_vector)
from sr4c_contour.core.geometry.local_frame_rules import (
    check_options, DEFAULT_CURVATURE_FLOOR_PER_M, DEFAULT_PARAMETER_SCALE_U,
    DEFAULT_PLANE_TOLERANCE_RAD, DEFAULT_ZERO_DERIVATIVE_TOL, DERIVATIVE_NAMES,
    frame_from_rows, kernel_rules, NO_FRAME, NO_VECTOR, SOURCES, unit_plane_normal, xyz_floats)


def _vector3(value, name: str) -> np.ndarray:
    """
    Return ``value`` as a finite float 3-vector.

    :param value: array-like of shape (3,).
    :param name: name used in the error message.
    :return: a new float64 array of shape (3,).
    :raises LocalFrameError: if the shape is not (3,) or an entry is not finite.
    """
    return np.array(finite_array(value, (3,), name, LocalFrameError))


class LocalFrameTracker:
    """
    Stateful local frame along a path: remembers the previous frame for continuity.

    The options are those of :func:`~sr4c_contour.core.geometry.local_frame_rules.local_frame`.

    :param plane_normal: plane normal for planar paths (see
        :func:`~sr4c_contour.core.geometry.plane_normal.plane_normal_of`), or None.
    :param curvature_floor_per_m: see ``local_frame``.
    :param zero_derivative_tol: see ``local_frame``.
    :param parameter_scale_u: see ``local_frame``.
    :param plane_tolerance_rad: see ``local_frame``.
    """

    def __init__(self, plane_normal=None, *,
                 curvature_floor_per_m: float = DEFAULT_CURVATURE_FLOOR_PER_M,
                 zero_derivative_tol: float = DEFAULT_ZERO_DERIVATIVE_TOL,
                 parameter_scale_u: float = DEFAULT_PARAMETER_SCALE_U,
                 plane_tolerance_rad: float = DEFAULT_PLANE_TOLERANCE_RAD):
        """Store the options; the first update starts without a previous frame."""
        if plane_normal is not None:
            pn = _vector3(plane_normal, 'plane_normal')
            norm = float(np.linalg.norm(pn))
            if not norm > 0.0:
                raise PlaneNormalError(f'plane_normal must be non-zero, got {plane_normal}')
            plane_normal = readonly_vector(pn / norm)
        self._plane_normal = plane_normal
        # What local_frame would make of the stored normal on every call, computed once.
        self._plane_rows = (None if plane_normal is None
                            else readonly_vector(unit_plane_normal(plane_normal)))
        self._options = (curvature_floor_per_m, zero_derivative_tol, parameter_scale_u,
                         plane_tolerance_rad)
        # The options as frame_kernel reads them, once they are checked: at the first update
        # (as local_frame would), then known to be valid.
        self._rules: Optional[np.ndarray] = None
        self._frame: Optional[LocalFrame] = None

    @property
    def plane_normal(self) -> Optional[np.ndarray]:
        """Return the unit plane normal in use, or None for the Frenet rules."""
        return self._plane_normal

    @property
    def frame(self) -> Optional[LocalFrame]:
        """Return the most recent frame, or None before the first update."""
        return self._frame

    def reset(self) -> None:
        """Forget the previous frame (e.g. when a new path starts)."""
        self._frame = None

    def update(self, d1, d2, d3=None) -> LocalFrame:
        """
        Compute the frame at the next sample, continuous with the previous one.

        :param d1: r'(u) (3,).
        :param d2: r''(u) (3,).
        :param d3: r'''(u) (3,) or None.
        :return: the new frame (also kept as :attr:`frame`).
        :raises LocalFrameError: see ``local_frame``.
        """
        rows = (d1, d2) if d3 is None else (d1, d2, d3)
        try:
            d = np.array(rows, dtype=float)
        except (TypeError, ValueError):
            d = None
        if d is None or d.shape != (len(rows), 3):
            for row, name in zip(rows, DERIVATIVE_NAMES):
                xyz_floats(row, name)  # raises, naming the derivative
        return self._update_checked(d)

    def update_rows(self, d: np.ndarray) -> LocalFrame:
        """
        Do :meth:`update` with the derivatives as the rows of one float array.

        :param d: (2, 3) or (3, 3) float array: the first, second and (if given) third
            derivative (e.g. a TaskReference's ``path_derivatives``).
        :return: the new frame (also kept as :attr:`frame`).
        :raises LocalFrameError: see ``local_frame``.
        """
        if not (isinstance(d, np.ndarray) and d.dtype == np.float64 and d.ndim == 2
                and d.shape[1] == 3 and 2 <= d.shape[0] <= 3):
            rows = list(d) if np.ndim(d) >= 1 else [d]
            if not 2 <= len(rows) <= 3:
                raise LocalFrameError(f'd must have 2 or 3 rows (the derivatives of orders 1, 2 '
                                      f'and optionally 3), got shape {np.shape(d)}')
            return self.update(*rows)  # checks each derivative, naming it
        return self._update_checked(d)

    def _update_checked(self, d: np.ndarray) -> LocalFrame:
        """Compute the next frame from (2, 3) or (3, 3) float rows (finiteness: the kernel)."""
        self._checked_rules()
        self._frame = frame_from_rows(d, self._plane_rows, self._frame, *self._options)
        return self._frame

    def kernel_arguments(self) -> tuple[np.ndarray, bool, np.ndarray, bool, np.ndarray]:
        """
        Return what :func:`frame_kernel` reads of this tracker, for a caller that runs it.

        A compiled step that computes the frame itself (the task-space laws' step) calls
        ``frame_kernel(d, has_d3, normal, has_normal, previous, has_previous, *rules, out)``
        with these and hands the result back through :meth:`accept`: the same rules, the same
        continuity with the previous frame, as :meth:`update_rows`.

        :return: (unit plane normal or a placeholder, whether there is one, the previous
            frame's matrix or a placeholder, whether there is one, the rules (4,): curvature
            floor, zero-derivative tolerance, parameter scale, sine of the plane tolerance).
        :raises LocalFrameError: when an option is invalid.
        """
        rules = self._checked_rules()
        plane = self._plane_rows
        previous = self._frame
        return (NO_VECTOR if plane is None else plane, plane is not None,
                NO_FRAME if previous is None else previous.matrix, previous is not None,
                rules)

    def _checked_rules(self) -> np.ndarray:
        """Check the options at the first call; return them as frame_kernel reads them."""
        if self._rules is None:
            check_options(*self._options)
            self._rules = kernel_rules(*self._options)
        return self._rules

    def accept(self, matrix: np.ndarray, curvature_per_m: float, source_code: int,
               tangent_order: int) -> LocalFrame:
        """
        Take a frame that ``frame_kernel`` computed on :meth:`kernel_arguments` as the next one.

        :param matrix: the kernel's output (3, 3), rows b, n, t (kept, made read-only).
        :param curvature_per_m: the signed curvature it returned.
        :param source_code: the binormal source code it returned (index into ``SOURCES``).
        :param tangent_order: the tangent order it returned.
        :return: the new frame (also kept as :attr:`frame`).
        """
        self._frame = LocalFrame.from_matrix(matrix, curvature_per_m, SOURCES[source_code],
                                             tangent_order)
        return self._frame

    def update_from_curve(self, curve: ParametricCurve, u: float) -> LocalFrame:
        """
        Evaluate r', r'', r''' of ``curve`` at ``u`` and update.

        :param curve: any :class:`ParametricCurve`.
        :param u: parameter of the desired point.
        :return: the new frame.
        :raises LocalFrameError: see ``local_frame``.
        """
        derivs = np.asarray(curve.derivatives(float(u), 3))
        return self.update(derivs[1], derivs[2], derivs[3])
