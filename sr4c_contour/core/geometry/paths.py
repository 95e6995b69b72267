"""
The paper's paths: the lemniscate of Eq. 36 as NURBS, and the five-order polynomial paths.

Everything is in metres in the world frame of the robot base; the path lies in the plane
x = ``x_m``, y horizontal, z vertical.

Eq. 36 as printed is ill-defined (``sqrt(cos 2 theta)`` is imaginary for a third of its points,
see PAPER-NOTES.md). Three readings are offered by :class:`LemniscateSpec`:

- ``'rational'`` (default): the standard rational parametrisation of Bernoulli's lemniscate,
  ``y = a cos t / (1 + sin^2 t)``, ``z = z0 + a sin t cos t / (1 + sin^2 t)``,
  ``t_i = 2 pi i / (n - 1)``: a closed figure-eight, first point == last point.
- ``'paper_literal'``: Eq. 36 with ``theta_i = 0.01 i`` and ``cos 2 theta`` clipped at zero.
  Broken on purpose (an open curve with many duplicate points at the centre); it only exists to
  demonstrate the problem.
- ``'paper_lobes'``: the two lobes where Eq. 36 is real, ``theta = -pi/4 + 0.01 i`` and
  ``theta = 3 pi/4 + 0.01 i``, half of the points each: open, both lobes the same sense, two
  right-angle corners at the centre. Not a figure-eight either.

All three sample the same geometric curve, whose exact form is :class:`ExactLemniscate`. A cubic
B-spline does not interpolate its control points, so the commanded NURBS
(:func:`lemniscate_nurbs`) lies slightly inside the exact lemniscate: name which one is meant.

"Five-order polynomial" is not defined in the paper. Two variants through via points at
``u_i = i / (N - 1)`` are offered: :class:`RestToRestQuinticPath` (textbook point-to-point
quintics, zero velocity and acceleration at every via point) and :class:`QuinticSplinePath`
(a C4 quintic spline). :func:`via_points` says which points they pass through.
"""

from dataclasses import dataclass, fields, replace
import math
from typing import Any

import numpy as np
from scipy.interpolate import BSpline, make_interp_spline, PPoly

from sr4c_contour.core.errors import GeometryError
from sr4c_contour.core.geometry import kernels
from sr4c_contour.core.geometry.arc_length import ArcLengthMap
from sr4c_contour.core.geometry.curve import ParametricCurve
from sr4c_contour.core.geometry.nurbs import NurbsCurve
from sr4c_contour.core.geometry.path_file import clamped_uniform_knots

PARAMETRISATIONS: tuple[str, ...] = ('rational', 'paper_literal', 'paper_lobes')
PATH_NAMES: tuple[str, ...] = ('nurbs', 'quintic_rest_to_rest', 'quintic_spline')
VIA_SOURCES: tuple[str, ...] = ('control_points', 'nurbs_samples')
VIA_SAMPLINGS: tuple[str, ...] = ('equal_u', 'equal_arc_length')

#: Two end points closer than this make a path closed (1 nm, far below any error we measure).
CLOSED_TOL_M = 1e-9

_MAX_ORDER = 3


class PathError(GeometryError):
    """Bad input to a path: parameters, via points, evaluation order."""


class PathSpecError(PathError):
    """A path specification (lemniscate parameters, path name, options) is invalid."""


def _check_order(max_order: int) -> None:
    if isinstance(max_order, bool) or not isinstance(max_order, int) or not (
            0 <= max_order <= _MAX_ORDER):
        raise PathError(f'max_order must be an integer in 0..{_MAX_ORDER}, got {max_order!r}')


def _check_choice(name: str, value: Any, allowed: tuple[str, ...]) -> None:
    if value not in allowed:
        raise PathSpecError(f'{name} must be one of {", ".join(allowed)}; got {value!r}')


@dataclass(frozen=True)
class LemniscateSpec:
    """
    Parameters of the paper's lemniscate path (Eq. 36 and the NURBS parameters above it).

    :param x_m: x of the path plane in metres (420 mm).
    :param center_z_m: z of the crossing in metres (715 mm).
    :param a_m: half-width of the lemniscate in metres (100 mm).
    :param n_points: number of control points, n + 1 = 316.
    :param degree: NURBS degree k = 3.
    :param parametrisation: one of ``PARAMETRISATIONS``, see the module docstring.
    :param paper_step_rad: theta step of the two ``paper_*`` readings (0.01 rad).
    """

    x_m: float = 0.420
    center_z_m: float = 0.715
    a_m: float = 0.100
    n_points: int = 316
    degree: int = 3
    parametrisation: str = 'rational'
    paper_step_rad: float = 0.01

    def __post_init__(self) -> None:
        """
        Validate the parameters.

        :raises PathSpecError: naming the offending field and what was expected.
        """
        for name in ('x_m', 'center_z_m', 'a_m', 'paper_step_rad'):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
                    math.isfinite(value)):
                raise PathSpecError(f'LemniscateSpec.{name} must be a finite number, '
                                    f'got {value!r}')
        for name in ('a_m', 'paper_step_rad'):
            if getattr(self, name) <= 0.0:
                raise PathSpecError(f'LemniscateSpec.{name} must be positive, '
                                    f'got {getattr(self, name)!r}')
        for name in ('n_points', 'degree'):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise PathSpecError(f'LemniscateSpec.{name} must be a positive integer, '
                                    f'got {value!r}')
        if self.n_points < self.degree + 1:
            raise PathSpecError(f'LemniscateSpec.n_points must be at least degree + 1 = '
                                f'{self.degree + 1}, got {self.n_points}')
        _check_choice('LemniscateSpec.parametrisation', self.parametrisation, PARAMETRISATIONS)
        if self.parametrisation == 'paper_lobes':
            if self.n_points % 2:
                raise PathSpecError(f"LemniscateSpec.n_points must be even for 'paper_lobes' "
                                    f'(half per lobe), got {self.n_points}')
            sweep = (self.n_points // 2 - 1) * self.paper_step_rad
            if sweep > 0.5 * math.pi:
                raise PathSpecError(
                    f"'paper_lobes' sweeps (n_points / 2 - 1) * paper_step_rad = {sweep:.4f} rad "
                    f'per lobe, more than the pi/2 where Eq. 36 is real; reduce n_points '
                    f'({self.n_points}) or paper_step_rad ({self.paper_step_rad})')
        if self.parametrisation == 'rational' and self.n_points < 4:
            raise PathSpecError(f"LemniscateSpec.n_points must be at least 4 for 'rational', "
                                f'got {self.n_points}')


def _default_spec(spec: 'LemniscateSpec | None') -> LemniscateSpec:
    if spec is None:
        return LemniscateSpec()
    if not isinstance(spec, LemniscateSpec):
        raise PathSpecError(f'spec must be a LemniscateSpec, got {type(spec).__name__}')
    return spec


class ExactLemniscate:
    """
    Bernoulli's lemniscate r(u) in its rational parametrisation, with analytic derivatives.

    ``t = 2 pi u``, u in [0, 1], closed; r(0) = (x, a, z0) is the right-hand tip, the crossing
    is at u = 1/4 and u = 3/4.
    """

    def __init__(self, x_m: float, center_z_m: float, a_m: float) -> None:
        """
        Build the exact lemniscate.

        :param x_m: x of the path plane in metres.
        :param center_z_m: z of the crossing in metres.
        :param a_m: half-width in metres.
        """
        self._x_m = float(x_m)
        self._z0_m = float(center_z_m)
        self._a_m = float(a_m)

    @property
    def u_start(self) -> float:
        """First parameter value."""
        return 0.0

    @property
    def u_end(self) -> float:
        """Last parameter value."""
        return 1.0

    @property
    def is_closed(self) -> bool:
        """Return True: the lemniscate is a closed curve."""
        return True

    @property
    def a_m(self) -> float:
        """Half-width in metres."""
        return self._a_m

    def derivatives(self, u: 'float | np.ndarray', max_order: int = 2) -> np.ndarray:
        """
        Evaluate r and its derivatives with respect to u analytically.

        One compiled kernel (:func:`sr4c_contour.core.geometry.kernels.lemniscate_derivatives`)
        for a scalar u and for arrays: the same u gives the same bits either way.

        :param u: parameter value(s), clipped to [0, 1] (NaN gives NaN).
        :param max_order: highest derivative wanted (0..3).
        :return: array of shape (max_order + 1, *np.shape(u), 3).
        :raises PathError: for a bad max_order.
        """
        _check_order(max_order)
        if isinstance(u, float):
            out = np.empty((max_order + 1, 1, 3))
            kernels.lemniscate_derivatives(np.array((u,)), self._x_m, self._z0_m, self._a_m,
                                           max_order, out)
            return out[:, 0]
        u = np.asarray(u, dtype=float)
        flat = np.ascontiguousarray(u.ravel())
        out = np.empty((max_order + 1, flat.size, 3))
        kernels.lemniscate_derivatives(flat, self._x_m, self._z0_m, self._a_m, max_order, out)
        return out.reshape((max_order + 1,) + u.shape + (3,))


def exact_lemniscate(spec: 'LemniscateSpec | None' = None) -> ExactLemniscate:
    """
    Return the exact lemniscate the spec's points are sampled from.

    :param spec: lemniscate parameters; default LemniscateSpec().
    :return: the analytic curve (same for every parametrisation of the spec).
    """
    spec = _default_spec(spec)
    return ExactLemniscate(spec.x_m, spec.center_z_m, spec.a_m)


def lemniscate_control_points(spec: 'LemniscateSpec | None' = None) -> np.ndarray:
    """
    Return the control points of the paper's NURBS (Eq. 36 in the chosen reading).

    :param spec: lemniscate parameters; default LemniscateSpec().
    :return: array (n_points, 3) in metres; for 'rational' the last row equals the first.
    """
    spec = _default_spec(spec)
    n = spec.n_points
    if spec.parametrisation == 'rational':
        points = exact_lemniscate(spec).derivatives(np.arange(n) / (n - 1), 0)[0]
        points[-1] = points[0]
        return points
    if spec.parametrisation == 'paper_literal':
        theta = spec.paper_step_rad * np.arange(n)
    else:
        lobe = spec.paper_step_rad * np.arange(n // 2)
        theta = np.concatenate((lobe - 0.25 * math.pi, lobe + 0.75 * math.pi))
    radius = spec.a_m * np.sqrt(np.clip(np.cos(2.0 * theta), 0.0, None))
    return np.column_stack((np.full(n, spec.x_m), radius * np.cos(theta),
                            spec.center_z_m + radius * np.sin(theta)))


def lemniscate_nurbs(spec: 'LemniscateSpec | None' = None) -> NurbsCurve:
    """
    Return the paper's commanded NURBS: clamped uniform knots, unit weights.

    :param spec: lemniscate parameters; default LemniscateSpec().
    :return: a NurbsCurve on u in [0, 1].
    """
    spec = _default_spec(spec)
    return NurbsCurve(spec.degree, clamped_uniform_knots(spec.n_points, spec.degree),
                      lemniscate_control_points(spec))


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
    return [ppoly] + [ppoly.derivative(k) for k in range(1, _MAX_ORDER + 1)]


class _PiecewisePolynomialPath:
    """Common evaluation of the quintic paths: a vector PPoly on u in [0, 1]."""

    def __init__(self, points: np.ndarray, ppoly: PPoly) -> None:
        self._points = points
        self._pieces = _ppoly_list(ppoly)
        self._breakpoints = np.linspace(0.0, 1.0, points.shape[0])
        self._closed = bool(np.linalg.norm(points[0] - points[-1]) <= CLOSED_TOL_M)

    @property
    def u_start(self) -> float:
        """First parameter value."""
        return 0.0

    @property
    def u_end(self) -> float:
        """Last parameter value."""
        return 1.0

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
        _check_order(max_order)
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


def via_points(source: str, spec: 'LemniscateSpec | None' = None, sampling: str = 'equal_u',
               n_points: 'int | None' = None) -> np.ndarray:
    """
    Return the points the five-order polynomial paths pass through.

    :param source: ``'control_points'`` (the lemniscate points of the spec, which lie on the
        exact lemniscate) or ``'nurbs_samples'`` (points sampled on the commanded NURBS).
    :param spec: lemniscate parameters; default LemniscateSpec().
    :param sampling: for 'nurbs_samples': ``'equal_u'`` or ``'equal_arc_length'``.
    :param n_points: for 'nurbs_samples': number of samples, default spec.n_points.
    :return: array (N, 3) in metres; last row == first row when the NURBS is closed.
    :raises PathSpecError: for an unknown source or sampling, or a bad n_points.
    """
    _check_choice('source', source, VIA_SOURCES)
    _check_choice('sampling', sampling, VIA_SAMPLINGS)
    spec = _default_spec(spec)
    if source == 'control_points':
        if n_points is not None and n_points != spec.n_points:
            raise PathSpecError(f'n_points={n_points!r} does not apply to source '
                                f"'control_points' (they are the spec's {spec.n_points} points)")
        return lemniscate_control_points(spec)
    if n_points is None:
        n_points = spec.n_points
    if isinstance(n_points, bool) or not isinstance(n_points, int) or n_points < 2:
        raise PathSpecError(f'n_points must be an integer >= 2, got {n_points!r}')
    nurbs = lemniscate_nurbs(spec)
    if sampling == 'equal_u':
        u = np.linspace(nurbs.u_start, nurbs.u_end, n_points)
    else:
        arc = ArcLengthMap(nurbs)
        u = arc.u_of_s(np.linspace(0.0, arc.length_m, n_points))
        u[0], u[-1] = nurbs.u_start, nurbs.u_end
    points = nurbs.derivatives(u, 0)[0]
    if nurbs.is_closed:
        points[-1] = points[0]
    return points


_VIA_OPTIONS = ('via_source', 'via_sampling', 'n_via')
_SPEC_FIELDS = tuple(f.name for f in fields(LemniscateSpec))


def build_path(name: str, **options: Any) -> ParametricCurve:
    """
    Build one of the comparison paths by name.

    Options: ``spec`` (a LemniscateSpec) and/or any LemniscateSpec field as an override
    (``a_m=0.05``); for the quintic paths also ``via_source`` (default 'control_points'),
    ``via_sampling`` (default 'equal_u'), ``n_via`` (see :func:`via_points`); for
    'quintic_spline' ``periodic`` (default: whether the via set is closed).

    :param name: one of ``PATH_NAMES``.
    :param options: see above.
    :return: the path, a ParametricCurve on u in [0, 1].
    :raises PathSpecError: for an unknown name or option, or bad values.
    """
    _check_choice('path name', name, PATH_NAMES)
    allowed = ('spec',) + _SPEC_FIELDS
    if name != 'nurbs':
        allowed += _VIA_OPTIONS
    if name == 'quintic_spline':
        allowed += ('periodic',)
    unknown = sorted(set(options) - set(allowed))
    if unknown:
        raise PathSpecError(f'unknown option(s) {", ".join(unknown)} for path {name!r}; '
                            f'allowed: {", ".join(allowed)}')
    spec = _default_spec(options.get('spec'))
    overrides = {key: options[key] for key in _SPEC_FIELDS if key in options}
    if overrides:
        spec = replace(spec, **overrides)
    if name == 'nurbs':
        return lemniscate_nurbs(spec)
    points = via_points(options.get('via_source', 'control_points'), spec,
                        options.get('via_sampling', 'equal_u'), options.get('n_via'))
    if name == 'quintic_rest_to_rest':
        return RestToRestQuinticPath(points)
    periodic = options.get('periodic')
    if periodic is None:
        periodic = bool(np.linalg.norm(points[0] - points[-1]) <= CLOSED_TOL_M)
    return QuinticSplinePath(points, periodic=periodic)
