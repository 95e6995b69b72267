"""
General NURBS curves in 3-D, evaluated with their derivatives up to order 3.

The curve is C(u) = sum_i N_{i,p}(u) w_i P_i / sum_i N_{i,p}(u) w_i on [knots[p], knots[n]]
(n control points, degree p). It is stored in homogeneous coordinates (w P, w): a plain B-spline
whose derivatives A^(k), w^(k) give the rational derivatives by the quotient rule
(Piegl & Tiller, The NURBS Book, Eq. 4.8 / A4.2):

    C^(k) = (A^(k) - sum_{i=1..k} binom(k, i) w^(i) C^(k-i)) / w.

Evaluation, for one u or an array, is one compiled kernel
(:func:`sr4c_contour.core.geometry.kernels.nurbs_derivatives`): binary search of the knot
span, then the Taylor polynomial of the homogeneous curve about the span midpoint (coefficients
from scipy's derivative splines, computed once at construction) by Horner's rule, then the
quotient rule. Its cost does not grow with the number of control points (scipy's
``BSpline.__call__`` searches the span linearly from the first, scipy 1.17; bench/README.md
has the scaling), and a scalar u gives the same bits as the same u in an array.
"""

import math

import numpy as np
from scipy.interpolate import BSpline

from sr4c_contour.core.errors import GeometryError
from sr4c_contour.core.geometry import kernels

MAX_DERIVATIVE_ORDER = 3
CLOSED_TOLERANCE_M = 1e-12


class NurbsDefinitionError(GeometryError):
    """A NURBS definition (degree, knots, control points, weights) is invalid."""


class NurbsEvaluationError(GeometryError):
    """A NURBS curve was evaluated with an invalid parameter or derivative order."""


def _as_finite_array(name: str, value, ndim: int) -> np.ndarray:
    """
    Convert a user array to float64 and check its dimension and finiteness.

    :param name: name of the argument, for the message.
    :param value: array-like input.
    :param ndim: required number of dimensions.
    :return: a new C-contiguous float64 array.
    :raises NurbsDefinitionError: on a non-numeric, wrongly shaped or non-finite array.
    """
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise NurbsDefinitionError(f'{name} must be numeric, got {value!r:.80}') from exc
    if array.ndim != ndim:
        raise NurbsDefinitionError(
            f'{name} must be a {ndim}-D array, got shape {array.shape}')
    bad = np.argwhere(~np.isfinite(array))
    if bad.size:
        index = tuple(int(i) for i in bad[0])
        where = index[0] if ndim == 1 else index
        raise NurbsDefinitionError(
            f'{name} must be finite, got {float(array[tuple(bad[0])])} (NaN/inf) at index {where}')
    return np.ascontiguousarray(array)


class NurbsCurve:
    """
    A NURBS curve of any degree >= 1 in 3-D, positions in metres (implements ParametricCurve).

    The knot vector may be clamped or not; the parameter domain is [knots[p], knots[n]] with
    p the degree and n the number of control points. Parameters outside are clipped.
    Instances are immutable: the arrays returned by the properties are read-only.
    """

    def __init__(self, degree: int, knots, control_points_m, weights=None) -> None:
        """
        Validate a NURBS definition and precompute its evaluators.

        :param degree: polynomial degree p >= 1.
        :param knots: non-decreasing knot vector of length n + p + 1, unitless.
        :param control_points_m: (n, 3) control points in metres, n >= p + 1.
        :param weights: n positive weights; default all ones (a non-rational B-spline).
        :raises NurbsDefinitionError: naming the defect (degree, shapes, knot count, decreasing
            knot, knot multiplicity, empty domain, non-positive weight, NaN/inf).
        """
        if isinstance(degree, (bool, np.bool_)) or not isinstance(degree, (int, np.integer)):
            raise NurbsDefinitionError(f'degree must be an integer >= 1, got {degree!r}')
        p = int(degree)
        if p < 1:
            raise NurbsDefinitionError(f'degree must be an integer >= 1, got {p}')
        points = _as_finite_array('control_points_m', control_points_m, 2)
        if points.shape[1] != 3:
            raise NurbsDefinitionError(
                f'control_points_m must have shape (n, 3), got {points.shape}')
        n = points.shape[0]
        if n < p + 1:
            raise NurbsDefinitionError(
                f'too few control points for degree {p}: need at least {p + 1}, got {n}')
        knot_array = _as_finite_array('knots', knots, 1)
        if knot_array.size != n + p + 1:
            raise NurbsDefinitionError(
                f'wrong knot count: expected n + p + 1 = {n} + {p} + 1 = {n + p + 1} knots, '
                f'got {knot_array.size}')
        steps = np.diff(knot_array)
        if np.any(steps < 0):
            i = int(np.argmax(steps < 0))
            raise NurbsDefinitionError(
                f'knots must be non-decreasing: knot {i + 1} = {float(knot_array[i + 1])!r} < '
                f'knot {i} = {float(knot_array[i])!r}')
        if not knot_array[p] < knot_array[n]:
            raise NurbsDefinitionError(
                f'empty parameter domain: knot {p} = {float(knot_array[p])!r} must be < '
                f'knot {n} = {float(knot_array[n])!r}')
        values, first, counts = np.unique(knot_array, return_index=True, return_counts=True)
        for value, i, count in zip(values.tolist(), first.tolist(), counts.tolist()):
            if count > p + 1:
                raise NurbsDefinitionError(
                    f'knot {value!r} (from index {i}) has multiplicity {count} > degree + 1 = '
                    f'{p + 1}')
            if count == p + 1 and knot_array[p] < value < knot_array[n]:
                raise NurbsDefinitionError(
                    f'interior knot {value!r} (from index {i}) has multiplicity {count} = '
                    f'degree + 1: the curve would be discontinuous there')
        if weights is None:
            w = np.ones(n)
        else:
            w = _as_finite_array('weights', weights, 1)
            if w.size != n:
                raise NurbsDefinitionError(
                    f'weights must have one entry per control point: expected {n}, got '
                    f'{w.size}')
            if np.any(w <= 0.0):
                i = int(np.argmax(w <= 0.0))
                raise NurbsDefinitionError(
                    f'weights must be positive: weight {i} = {float(w[i])!r}')

        self._degree = p
        self._knots = knot_array
        self._points = points
        self._weights = w
        for array in (self._knots, self._points, self._weights):
            array.setflags(write=False)
        self._u_start = float(knot_array[p])
        self._u_end = float(knot_array[n])

        homogeneous = np.empty((n, 4))
        homogeneous[:, :3] = points * w[:, None]
        homogeneous[:, 3] = w
        # Derivative splines, only to build the Taylor coefficients below.
        derivatives = [BSpline(knot_array, homogeneous, p, extrapolate=False)]
        for _ in range(p):
            derivatives.append(_derivative_spline(derivatives[-1]))
        # The last non-empty span (for u = u_end), and per span the Taylor coefficients
        # taylor[span, j] = A^(j)(mid) / j! about the span midpoint (|u - mid| <= h / 2 keeps
        # the power basis well conditioned).
        last = n - 1
        while not knot_array[last] < knot_array[last + 1]:
            last -= 1
        self._last_span = last
        spans = np.arange(p, last + 1)
        spans = spans[knot_array[spans] < knot_array[spans + 1]]
        mid = np.zeros(n)
        mid[spans] = 0.5 * (knot_array[spans] + knot_array[spans + 1])
        self._mid = mid
        self._taylor = np.zeros((n, p + 1, 4))
        for j in range(p + 1):
            self._taylor[spans, j] = derivatives[j](mid[spans]) / math.factorial(j)
        self._falling = np.array([[float(math.perm(j, k)) for j in range(p + 1)]
                                  for k in range(MAX_DERIVATIVE_ORDER + 1)])

        clamped = (np.all(knot_array[:p + 1] == knot_array[0])
                   and np.all(knot_array[n:] == knot_array[-1]))
        if clamped:
            gap_m = float(np.linalg.norm(points[0] - points[-1]))
        else:
            ends = self.derivatives(np.array([self._u_start, self._u_end]), 0)[0]
            gap_m = float(np.linalg.norm(ends[0] - ends[1]))
        self._is_closed = gap_m <= CLOSED_TOLERANCE_M

    @classmethod
    def circle(cls, center_m, radius_m: float, normal) -> 'NurbsCurve':
        """
        Build the exact rational quadratic circle: 9 control points, 4 quarter arcs.

        Weights are 1, sqrt(2)/2, 1, ... on the corners of the circumscribed square; knots
        0, 0, 0, 1/4, 1/4, 1/2, 1/2, 3/4, 3/4, 1, 1, 1. The circle starts at center + R e1 and
        runs counter-clockwise about ``normal`` (e2 = n x e1), where e1 is the world axis least
        aligned with the normal, made orthogonal to it. Every point lies at radius R up to
        rounding; the parametrisation is not arc length.

        :param center_m: centre, 3 coordinates in metres.
        :param radius_m: radius in metres, > 0.
        :param normal: plane normal (any non-zero length).
        :return: a closed NurbsCurve on [0, 1].
        :raises NurbsDefinitionError: on a non-positive radius or zero/non-finite normal.
        """
        center = _as_finite_array('center_m', center_m, 1)
        n_vec = _as_finite_array('normal', normal, 1)
        if center.shape != (3,) or n_vec.shape != (3,):
            raise NurbsDefinitionError(
                f'center_m and normal must have 3 entries, got {center.shape} and '
                f'{n_vec.shape}')
        if not (math.isfinite(radius_m) and radius_m > 0.0):
            raise NurbsDefinitionError(f'radius_m must be finite and > 0, got {radius_m!r}')
        length = float(np.linalg.norm(n_vec))
        if length == 0.0:
            raise NurbsDefinitionError('normal must be non-zero, got (0, 0, 0)')
        n_vec = n_vec / length
        axis = np.zeros(3)
        axis[int(np.argmin(np.abs(n_vec)))] = 1.0
        e1 = axis - np.dot(axis, n_vec) * n_vec
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(n_vec, e1)
        corners = [(1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1), (1, 0)]
        points = np.array([center + radius_m * (a * e1 + b * e2) for a, b in corners])
        half_sqrt2 = math.sqrt(2.0) / 2.0
        weights = [1.0, half_sqrt2] * 4 + [1.0]
        knots = [0.0, 0.0, 0.0, 0.25, 0.25, 0.5, 0.5, 0.75, 0.75, 1.0, 1.0, 1.0]
        return cls(2, knots, points, weights)

    @property
    def degree(self) -> int:
        """Polynomial degree p."""
        return self._degree

    @property
    def knots(self) -> np.ndarray:
        """Knot vector (read-only, length n + p + 1)."""
        return self._knots

    @property
    def control_points(self) -> np.ndarray:
        """Control points in metres (read-only, shape (n, 3))."""
        return self._points

    @property
    def weights(self) -> np.ndarray:
        """Weights (read-only, length n)."""
        return self._weights

    @property
    def u_start(self) -> float:
        """First parameter value, knots[p]."""
        return self._u_start

    @property
    def u_end(self) -> float:
        """Last parameter value, knots[n]."""
        return self._u_end

    @property
    def is_closed(self) -> bool:
        """
        Tell whether r(u_start) == r(u_end) within 1e-12 m.

        For clamped ends this is: first and last control points equal within 1e-12 m.
        """
        return self._is_closed

    #: The compiled evaluation of one parameter that compiled algorithms on the curve call
    #: (:mod:`~sr4c_contour.core.geometry.projection_newton`), with its data.
    point_kernel = staticmethod(kernels.nurbs_point)

    @property
    def point_kernel_data(self) -> tuple:
        """Return the arguments of :attr:`point_kernel` that describe this curve."""
        return (self._knots, self._last_span, self._mid, self._taylor, self._falling)

    def __repr__(self) -> str:
        """Summarise the curve without dumping its arrays."""
        return (f'NurbsCurve(degree={self._degree}, n_control_points={self._points.shape[0]}, '
                f'u=[{self._u_start!r}, {self._u_end!r}], closed={self._is_closed})')

    def point(self, u: 'float | np.ndarray') -> np.ndarray:
        """
        Evaluate the curve points r(u), for one or many parameters.

        :param u: parameter value(s), clipped to [u_start, u_end].
        :return: array of shape (*np.shape(u), 3) in metres.
        """
        return self.derivatives(u, 0)[0]

    def derivatives(self, u: 'float | np.ndarray', max_order: int = 2) -> np.ndarray:
        """
        Evaluate r and its derivatives with respect to u.

        :param u: parameter value(s), clipped to [u_start, u_end]. At a knot the derivatives
            are those of the span to the right (the left one at u_end).
        :param max_order: highest derivative wanted (0..3).
        :return: array of shape (max_order + 1, *np.shape(u), 3); index k is d^k r / du^k.
        :raises NurbsEvaluationError: on a NaN/inf parameter or an order outside 0..3.
        """
        if max_order not in (0, 1, 2, 3) or isinstance(max_order, bool):
            raise NurbsEvaluationError(
                f'max_order must be 0, 1, 2 or 3, got {max_order!r}')
        if isinstance(u, float) or np.ndim(u) == 0:
            flat, shape = np.array((u,), dtype=float), ()
        else:
            u = np.asarray(u, dtype=float)
            flat, shape = np.ascontiguousarray(u.ravel()), u.shape
        out = np.empty((max_order + 1, flat.size, 3))
        bad = kernels.nurbs_derivatives(flat, self._knots, self._last_span, self._mid,
                                        self._taylor, self._falling, max_order, out)
        if bad >= 0:
            if not shape:
                raise NurbsEvaluationError(f'u must be finite, got {float(flat[0])!r}')
            raise NurbsEvaluationError(
                f'u must be finite, got {float(flat[bad])!r} at flat index {bad} of the array')
        return out.reshape((max_order + 1,) + shape + (3,))


def _derivative_spline(spline: BSpline) -> BSpline:
    """
    Differentiate a B-spline once, also across knots of full multiplicity.

    ``BSpline.derivative`` refuses splines whose interior knot multiplicity makes a derivative
    discontinuous (the exact circle has double knots at degree 2). The textbook formula
    c'_i = p (c_{i+1} - c_i) / (t_{i+p+1} - t_{i+1}) on knots t[1:-1] still holds piecewise; a
    zero denominator belongs to a basis function that vanishes identically, so its coefficient
    is set to zero. At such knots the result is the right-hand derivative, like the span search.

    :param spline: spline of degree p >= 1.
    :return: its derivative, of degree p - 1.
    """
    t, c, p = spline.t, spline.c, spline.k
    dt = (t[p + 1:-1] - t[1:-p - 1]).reshape((-1,) + (1,) * (c.ndim - 1))
    diff = c[1:] - c[:-1]
    safe = np.where(dt > 0.0, dt, 1.0)
    coefficients = np.where(dt > 0.0, p * diff / safe, 0.0)
    return BSpline(t[1:-1], coefficients, p - 1, extrapolate=False)
