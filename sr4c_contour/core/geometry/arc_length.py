"""
Arc length s(u) of a parametric curve and its inverse u(s).

s(u) is tabulated by Gauss-Legendre quadrature of the parametric speed |r'(u)| on a fine grid
(aligned with the curve's breakpoints when it has any, so that every quadrature interval sees a
smooth integrand) and interpolated by the cubic Hermite spline whose node slopes are the exact
speeds. The inverse u(s) solves that same piecewise cubic, found by binary search in the table
and a safeguarded Newton iteration (one compiled kernel for a scalar and for arrays), so
``s_of_u(u_of_s(s))`` reproduces ``s`` to rounding and no curve evaluation is needed: the cost
per value is O(log n_grid), independent of how many control points the curve has. The
safeguard (bisection inside the table interval) keeps the inverse well defined where the
parametric speed vanishes, e.g. at the via points of a rest-to-rest quintic.
"""

import math

import numpy as np
from scipy.interpolate import CubicHermiteSpline

from sr4c_contour.core.errors import GeometryError
from sr4c_contour.core.geometry import kernels
from sr4c_contour.core.geometry.curve import ParametricCurve

# Residual at which the inverse stops iterating; far below the 1e-9 m the callers need.
_INVERSE_TOL_M = 1e-13
_MAX_INVERSE_ITERATIONS = 100
_MAX_SAMPLES_PER_SPAN = 8


class ArcLengthError(GeometryError):
    """Bad input to an arc-length map (sampling parameters, degenerate curve)."""


def curve_breakpoints(curve: ParametricCurve) -> np.ndarray | None:
    """
    Return the parameter values where the curve's pieces join, if it tells us.

    Paths of this package expose ``breakpoints``; a B-spline's ``knots`` serve the same purpose.

    :param curve: any ParametricCurve.
    :return: sorted unique values in [u_start, u_end], or None when the curve has neither.
    """
    for name in ('breakpoints', 'knots'):
        values = getattr(curve, name, None)
        if values is not None:
            values = np.unique(np.asarray(values, dtype=float))
            inside = values[(values >= curve.u_start) & (values <= curve.u_end)]
            return np.unique(np.concatenate(([curve.u_start], inside, [curve.u_end])))
    return None


class ArcLengthMap:
    """Arc length s(u) from u_start and its inverse for one ParametricCurve."""

    def __init__(self, curve: ParametricCurve, samples_per_span: 'int | None' = None,
                 n_samples: int = 4096, breakpoints: 'np.ndarray | None' = None,
                 gauss_order: int = 8) -> None:
        """
        Tabulate the arc length of ``curve``.

        :param curve: the curve; it must be at least C1 inside each span.
        :param samples_per_span: table intervals per span between breakpoints (used when the
            curve has breakpoints or ``breakpoints`` is given); default: 8, fewer when there
            are many spans, so that the table has about n_samples intervals but at least one
            per span (a short span is well resolved by ``gauss_order`` points).
        :param n_samples: number of equal table intervals on [u_start, u_end] when there are no
            breakpoints.
        :param breakpoints: parameter values to align the table with; default: the curve's own
            ``breakpoints`` or ``knots`` attribute, if any.
        :param gauss_order: Gauss-Legendre points per table interval.
        :raises ArcLengthError: for non-positive sampling parameters, an empty parameter range
            or a curve of zero length.
        """
        checked = [('n_samples', n_samples), ('gauss_order', gauss_order)]
        if samples_per_span is not None:
            checked.append(('samples_per_span', samples_per_span))
        for name, value in checked:
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ArcLengthError(f'{name} must be a positive integer, got {value!r}')
        u_start, u_end = float(curve.u_start), float(curve.u_end)
        if not (math.isfinite(u_start) and math.isfinite(u_end) and u_end > u_start):
            raise ArcLengthError(
                f'curve parameter range must satisfy u_start < u_end, got [{u_start}, {u_end}]')
        self._curve = curve
        if breakpoints is None:
            spans = curve_breakpoints(curve)
        else:
            spans = np.asarray(breakpoints, dtype=float)
            spans = np.unique(np.concatenate(
                ([u_start], spans[(spans > u_start) & (spans < u_end)], [u_end])))
        if spans is None:
            grid = np.linspace(u_start, u_end, n_samples + 1)
        else:
            if samples_per_span is None:
                samples_per_span = max(1, min(_MAX_SAMPLES_PER_SPAN,
                                              n_samples // (spans.size - 1)))
            fractions = np.arange(samples_per_span) / samples_per_span
            grid = (spans[:-1, None] + np.diff(spans)[:, None] * fractions).ravel()
            grid = np.append(grid, u_end)
        nodes, weights = np.polynomial.legendre.leggauss(gauss_order)
        half = 0.5 * np.diff(grid)
        u_gauss = (0.5 * (grid[:-1] + grid[1:]))[:, None] + half[:, None] * nodes
        speed_gauss = self.speed(u_gauss)
        s_grid = np.concatenate(([0.0], np.cumsum(half * (speed_gauss @ weights))))
        speed_grid = self.speed(grid)
        self._length_m = float(s_grid[-1])
        if not (math.isfinite(self._length_m) and self._length_m > 0.0):
            raise ArcLengthError(f'curve length must be positive and finite, got '
                                 f'{self._length_m!r} m')
        self._u_grid = grid
        self._s_grid = s_grid
        self._min_speed = float(min(speed_gauss.min(), speed_grid.min()))
        self._spline = CubicHermiteSpline(grid, s_grid, speed_grid)
        # Power basis of each interval, highest power first, for the inverse's kernel.
        self._coefficients = np.ascontiguousarray(self._spline.c.T)

    @property
    def curve(self) -> ParametricCurve:
        """Return the curve this map was built for."""
        return self._curve

    @property
    def length_m(self) -> float:
        """Total arc length from u_start to u_end in metres."""
        return self._length_m

    @property
    def u_grid(self) -> np.ndarray:
        """Parameter values of the table nodes (read-only copy)."""
        return self._u_grid.copy()

    @property
    def s_grid_m(self) -> np.ndarray:
        """Arc length at the table nodes in metres (read-only copy)."""
        return self._s_grid.copy()

    @property
    def min_speed(self) -> float:
        """Smallest parametric speed |r'(u)| seen while tabulating, in metres per unit u."""
        return self._min_speed

    @property
    def mean_speed(self) -> float:
        """Length divided by the parameter range, in metres per unit u."""
        return self._length_m / (self._u_grid[-1] - self._u_grid[0])

    def speed(self, u: 'float | np.ndarray') -> np.ndarray:
        """
        Return the exact parametric speed |r'(u)| of the curve.

        :param u: parameter value(s).
        :return: speed(s) in metres per unit u, shape np.shape(u).
        """
        return np.linalg.norm(self._curve.derivatives(u, 1)[1], axis=-1)

    def s_of_u(self, u: 'float | np.ndarray') -> np.ndarray:
        """
        Return the arc length from u_start to u.

        :param u: parameter value(s), clipped to [u_start, u_end].
        :return: arc length(s) in metres, shape np.shape(u).
        """
        u = np.clip(np.asarray(u, dtype=float), self._u_grid[0], self._u_grid[-1])
        return self._spline(u)

    def u_of_s(self, s: 'float | np.ndarray') -> 'float | np.ndarray':
        """
        Return the parameter at arc length s, the inverse of :meth:`s_of_u`.

        :param s: arc length(s) in metres, clipped to [0, length_m].
        :return: parameter value(s): a float for a scalar s, else an array of shape np.shape(s).
        """
        if np.ndim(s) == 0:
            out = np.empty(1)
            self.u_of_s_into(np.array((s,), dtype=float), out)
            return float(out[0])
        s = np.asarray(s, dtype=float)
        out = np.empty(s.size)
        self.u_of_s_into(np.ascontiguousarray(s.ravel()), out)
        return out.reshape(s.shape)

    @property
    def inverse_table(self) -> tuple:
        """
        Return what :func:`~sr4c_contour.core.geometry.kernels.u_of_s` takes after ``s``.

        :return: (length_m, u_grid, s_grid, coefficients, tolerance_m, max_iterations).
        """
        return (self._length_m, self._u_grid, self._s_grid, self._coefficients, _INVERSE_TOL_M,
                _MAX_INVERSE_ITERATIONS)

    def u_of_s_into(self, s: np.ndarray, out: np.ndarray) -> None:
        """
        Write u_of_s of a flat float array into ``out`` (for callers that own the buffers).

        :param s: (m,) arc lengths in metres, clipped to [0, length_m].
        :param out: (m,) float array, written.
        """
        kernels.u_of_s(s, *self.inverse_table, out)

    def du_ds(self, u: 'float | np.ndarray') -> np.ndarray:
        """
        Return du/ds = 1 / |r'(u)| from the exact speed.

        :param u: parameter value(s).
        :return: derivative(s) in unit u per metre; inf where the speed vanishes.
        """
        with np.errstate(divide='ignore'):
            return 1.0 / self.speed(u)
