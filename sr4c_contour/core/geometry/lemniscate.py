"""
The paper's lemniscate (Eq. 36): its readings, the exact curve and the commanded NURBS.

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
"""

from dataclasses import dataclass, replace
import enum
import math

import numpy as np

from sr4c_contour.core.geometry import kernels
from sr4c_contour.core.geometry.curve import UnitParameterDomain
from sr4c_contour.core.geometry.nurbs import NurbsCurve
from sr4c_contour.core.geometry.path_errors import check_choice, check_order, PathSpecError
from sr4c_contour.core.geometry.path_file import clamped_uniform_knots


class Parametrisation(enum.StrEnum):
    """The readings of Eq. 36 (see the module docstring)."""

    RATIONAL = 'rational'
    PAPER_LITERAL = 'paper_literal'
    PAPER_LOBES = 'paper_lobes'


PARAMETRISATIONS: tuple[str, ...] = tuple(member.value for member in Parametrisation)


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
        check_choice('LemniscateSpec.parametrisation', self.parametrisation, PARAMETRISATIONS)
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


def default_spec(spec: 'LemniscateSpec | None') -> LemniscateSpec:
    """Return spec, or LemniscateSpec() for None; raise PathSpecError for another type."""
    if spec is None:
        return LemniscateSpec()
    if not isinstance(spec, LemniscateSpec):
        raise PathSpecError(f'spec must be a LemniscateSpec, got {type(spec).__name__}')
    return spec


class ExactLemniscate(UnitParameterDomain):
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
    def is_closed(self) -> bool:
        """Return True: the lemniscate is a closed curve."""
        return True

    @property
    def a_m(self) -> float:
        """Half-width in metres."""
        return self._a_m

    #: The compiled evaluation of one parameter that compiled algorithms on the curve call
    #: (:mod:`~sr4c_contour.core.geometry.projection_newton`), with its data.
    point_kernel = staticmethod(kernels.lemniscate_point)

    @property
    def point_kernel_data(self) -> tuple:
        """Return the arguments of :attr:`point_kernel` that describe this curve."""
        return (self._x_m, self._z0_m, self._a_m)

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
        check_order(max_order)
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
    spec = default_spec(spec)
    return ExactLemniscate(spec.x_m, spec.center_z_m, spec.a_m)


def lemniscate_control_points(spec: 'LemniscateSpec | None' = None) -> np.ndarray:
    """
    Return the control points of the paper's NURBS (Eq. 36 in the chosen reading).

    :param spec: lemniscate parameters; default LemniscateSpec().
    :return: array (n_points, 3) in metres; for 'rational' the last row equals the first.
    """
    spec = default_spec(spec)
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
    spec = default_spec(spec)
    return NurbsCurve(spec.degree, clamped_uniform_knots(spec.n_points, spec.degree),
                      lemniscate_control_points(spec))


def lemniscate_plane_nurbs(spec: 'LemniscateSpec | None' = None) -> NurbsCurve:
    """
    Return the commanded NURBS in the lemniscate's own frame, to be placed anywhere.

    The crossing is the frame's origin and the figure lies in its xy plane; placed by
    :func:`~sr4c_contour.core.geometry.placement.sr4c_placement` with the centre
    ``(x_m, 0, center_z_m)`` it is :func:`lemniscate_nurbs` bit for bit (the frame's x is the
    base frame's -y, its y the base frame's z). ``x_m`` and ``center_z_m`` of the spec are
    not used.

    :param spec: lemniscate parameters; default LemniscateSpec().
    :return: a NurbsCurve on u in [0, 1] with control points (x, y, 0), m.
    """
    spec = default_spec(spec)
    points = lemniscate_control_points(replace(spec, x_m=0.0, center_z_m=0.0))
    local = np.column_stack((-points[:, 1], points[:, 2], np.zeros(len(points))))
    return NurbsCurve(spec.degree, clamped_uniform_knots(spec.n_points, spec.degree), local)
