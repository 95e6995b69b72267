"""
The five-order polynomial paths through via points.

"Five-order polynomial" is not defined in the paper. Two variants through via points at
``u_i = i / (N - 1)`` are offered: :class:`RestToRestQuinticPath` (textbook point-to-point
quintics, zero velocity and acceleration at every via point) and :class:`QuinticSplinePath`
(a C4 quintic spline). :func:`~sr4c_contour.core.geometry.via_points.via_points` says which
points they pass through.
"""

from typing import Any

import numpy as np
from scipy.interpolate import BSpline, make_interp_spline, PPoly

from sr4c_contour.core.geometry.curve import UnitParameterDomain
from sr4c_contour.core.geometry.path_errors import check_order, MAX_ORDER, PathError

#: Two end points closer than this make a path closed (1 nm, far below any error we measure).
CLOSED_TOL_M = 1e-9


def _check_via_points(via_points: Any, minimum: int, what: str) -> np.ndarray:
    points = np.array(via_points, dtype=float)
    if points.ndim != 2 or points.shape[1] != 3:
        raise PathError(f'{what} needs via points of shape (N, 3), got {points.shape}')
    if points.shape[0] < minimum:
        raise PathError(f'{what} needs at least {minimum} via points, got {points.shape[0]}')
    if not np.all(np.isfinite(points)):
        raise PathError(f'{what} via points must be finite')
    return points


def _ppoly_list(ppoly: PPoly) -> list[PPoly]:
    return [ppoly] + [ppoly.derivative(k) for k in range(1, MAX_ORDER + 1)]


class _PiecewisePolynomialPath(UnitParameterDomain):
    """Common evaluation of the quintic paths: a vector PPoly on u in [0, 1]."""

    def __init__(self, points: np.ndarray, ppoly: PPoly) -> None:
        self._points = points
        self._pieces = _ppoly_list(ppoly)
        self._breakpoints = np.linspace(0.0, 1.0, points.shape[0])
        self._closed = bool(np.linalg.norm(points[0] - points[-1]) <= CLOSED_TOL_M)

    @property
    def is_closed(self) -> bool:
        """Return whether the first and last via points coincide (within CLOSED_TOL_M)."""
        return self._closed

    @property
    def via_points(self) -> np.ndarray:
        """Return the via points, shape (N, 3), in metres (copy)."""
        return self._points.copy()

    @property
    def breakpoints(self) -> np.ndarray:
        """Parameter values of the via points, u_i = i / (N - 1) (copy)."""
        return self._breakpoints.copy()

    def derivatives(self, u: 'float | np.ndarray', max_order: int = 2) -> np.ndarray:
        """
        Evaluate r and its derivatives with respect to u.

        PPoly finds the piece by binary search: O(log N) per value.

        :param u: parameter value(s), clipped to [0, 1].
        :param max_order: highest derivative wanted (0..3).
        :return: array of shape (max_order + 1, *np.shape(u), 3).
        :raises PathError: for a bad max_order.
        """
        check_order(max_order)
        u = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
        return np.stack([self._pieces[k](u) for k in range(max_order + 1)])


class RestToRestQuinticPath(_PiecewisePolynomialPath):
    """
    Textbook point-to-point quintics between successive via points.

    On [u_i, u_{i+1}], ``r = p_i + (p_{i+1} - p_i) (10 tau^3 - 15 tau^4 + 6 tau^5)`` with
    ``tau = (u - u_i) (N - 1)``: straight segments, zero velocity and acceleration at every via
    point (the parametric speed vanishes there, and the path has corners in arc length).
    """

    def __init__(self, via_points: Any) -> None:
        """
        Build the path.

        :param via_points: (N, 3) points in metres, N >= 2.
        :raises PathError: for a bad shape, fewer than 2 or non-finite points.
        """
        points = _check_via_points(via_points, 2, 'RestToRestQuinticPath')
        h = 1.0 / (points.shape[0] - 1)
        dp = np.diff(points, axis=0)
        zeros = np.zeros_like(dp)
        # Power basis in (u - u_i), highest power first: 6 dp/h^5, -15 dp/h^4, 10 dp/h^3, 0, 0.
        coefficients = np.stack((6.0 * dp / h ** 5, -15.0 * dp / h ** 4, 10.0 * dp / h ** 3,
                                 zeros, zeros, points[:-1]))
        breakpoints = np.linspace(0.0, 1.0, points.shape[0])
        super().__init__(points, PPoly(coefficients, breakpoints))


class QuinticSplinePath(_PiecewisePolynomialPath):
    """
    Quintic interpolating spline through the via points, C4 everywhere.

    Periodic (C4 across u = 0/1 as well) for a closed via set, not-a-knot otherwise.
    """

    def __init__(self, via_points: Any, periodic: bool = True) -> None:
        """
        Build the spline.

        :param via_points: (N, 3) points in metres; for periodic=True first == last.
        :param periodic: periodic boundary conditions; False gives not-a-knot.
        :raises PathError: for a bad shape, too few points, or periodic=True with an open via
            set.
        """
        points = _check_via_points(via_points, 3 if periodic else 6,
                                   f'QuinticSplinePath(periodic={periodic})')
        u = np.linspace(0.0, 1.0, points.shape[0])
        if periodic:
            gap = float(np.linalg.norm(points[0] - points[-1]))
            if gap > CLOSED_TOL_M:
                raise PathError(f'QuinticSplinePath(periodic=True) needs first == last via '
                                f'point, they are {gap:.3e} m apart; use periodic=False')
            points[-1] = points[0]
            spline = make_interp_spline(u, points, k=5, bc_type='periodic')
        else:
            spline = make_interp_spline(u, points, k=5)
        # BSpline evaluation walks the knots linearly; PPoly bisects, so convert per axis.
        axes = [PPoly.from_spline(BSpline(spline.t, spline.c[:, i], 5)) for i in range(3)]
        super().__init__(points, PPoly(np.stack([a.c for a in axes], axis=-1), axes[0].x))
        self._periodic = bool(periodic)

    @property
    def periodic(self) -> bool:
        """Return whether the spline has periodic boundary conditions."""
        return self._periodic
