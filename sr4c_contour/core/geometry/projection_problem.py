"""
One foot-point problem: the squared distance from a point to a curve and its derivatives in u.

The foot point minimises g(u) = |r(u) - p|^2 / 2. Its stationarity condition is
f(u) = r'(u) . (r(u) - p) = 0 with f'(u) = r''(u) . (r(u) - p) + |r'(u)|^2; the solvers
(:mod:`~sr4c_contour.core.geometry.projection_newton`,
:mod:`~sr4c_contour.core.geometry.projection_fallback`) work on the values computed here.

Closed curves (``is_closed``) are periodic in u: the solvers run on an unwrapped parameter s and
the problem maps it back modulo the period, so a point near the seam u_start/u_end converges to
the correct side instead of sticking at an end. Open curves clamp u to [u_start, u_end].

Every evaluation is a scalar ``curve.derivatives(u, 2)`` (local for NURBS), so the cost of a
Newton step does not depend on the number of control points. :func:`wrap_parameter` and
:func:`distance_terms` are the formulas; the compiled Newton and :meth:`ProjectionProblem.iterate`
both call them.
"""

from dataclasses import dataclass
import math

import numpy as np

from sr4c_contour.core.geometry.curve import ParametricCurve
from sr4c_contour.core.jit import kernel

_EPS = float(np.finfo(float).eps)
#: A step is accepted when the distance grows by at most this many eps times |p| + |r|.
SLACK_EPS = 8.0 * _EPS


@kernel
def wrap_parameter(s, u_start, u_end, closed):
    """
    Map an unwrapped parameter to [u_start, u_end) (closed curve) or clip it (open curve).

    :param s: unwrapped parameter.
    :param u_start: first parameter of the curve.
    :param u_end: last parameter.
    :param closed: whether the curve is closed (periodic in u).
    :return: curve parameter.
    """
    if closed:
        u = u_start + (s - u_start) % (u_end - u_start)
        return u_start if u >= u_end else u
    return min(max(s, u_start), u_end)


@kernel
def descent_accepted(g_new, g_old, scale_m, r_norm):
    """
    Accept a step whose distance did not grow beyond rounding (see ``not_worse``).

    :param g_new: squared distance after the step.
    :param g_old: squared distance before.
    :param scale_m: |p|, the point's distance from the origin.
    :param r_norm: |r| of the current curve point.
    :return: whether the step may be taken.
    """
    return math.sqrt(g_new) <= math.sqrt(g_old) + SLACK_EPS * (scale_m + r_norm)


@kernel
def distance_terms(d, px, py, pz):
    """
    Return |r|, g = |r - p|^2, f = r' . (r - p) and f' = r'' . (r - p) + |r'|^2.

    :param d: (>= 3, 3) rows r, r', r'' at one parameter.
    :param px: x of the point p.
    :param py: y of p.
    :param pz: z of p.
    :return: (|r|, g, f, f').
    """
    x, y, z = d[0, 0], d[0, 1], d[0, 2]
    x1, y1, z1 = d[1, 0], d[1, 1], d[1, 2]
    x2, y2, z2 = d[2, 0], d[2, 1], d[2, 2]
    ex, ey, ez = x - px, y - py, z - pz
    return (math.sqrt(x * x + y * y + z * z), ex * ex + ey * ey + ez * ez,
            x1 * ex + y1 * ey + z1 * ez,
            x2 * ex + y2 * ey + z2 * ez + x1 * x1 + y1 * y1 + z1 * z1)


@dataclass(slots=True)
class ProjectionIterate:
    """Newton state on the unwrapped parameter s."""

    s: float
    r: np.ndarray
    r_norm: float
    g: float
    f: float
    fp: float


class ProjectionProblem:
    """One projection problem: the curve, the point, the parameter geometry."""

    def __init__(self, curve: ParametricCurve, point: np.ndarray,
                 domain: 'tuple[float, float, bool] | None' = None,
                 newton: 'tuple | None' = None) -> None:
        """
        Cache the curve's domain and the point.

        :param curve: the curve.
        :param point: (3,) point in metres.
        :param domain: (u_start, u_end, is_closed) of the curve if the caller has them (a
            tracker reads them once); default: read from the curve.
        :param newton: the curve's Newton iteration and its data
            (:func:`~sr4c_contour.core.geometry.projection_newton.newton_program`) if the
            caller has them; default: chosen at the first Newton solve.
        """
        self.curve = curve
        self.newton = newton
        self.point = point
        if domain is None:
            domain = curve_domain(curve)
        self.u_start, self.u_end, self.closed = domain
        self.period = self.u_end - self.u_start
        self.point_xyz = point.tolist()
        self.scale_m = math.hypot(*self.point_xyz)

    def wrap(self, s: float) -> float:
        """
        Map an unwrapped parameter to [u_start, u_end) (closed) or clip it (open).

        :param s: unwrapped parameter.
        :return: curve parameter.
        """
        return wrap_parameter(s, self.u_start, self.u_end, self.closed)

    def iterate(self, s: float) -> ProjectionIterate:
        """
        Evaluate distance and its derivatives at s.

        :param s: unwrapped parameter.
        :return: the Newton state at s.
        """
        d = np.ascontiguousarray(self.curve.derivatives(self.wrap(s), 2), dtype=float)
        r_norm, g, f, fp = distance_terms(d, *self.point_xyz)
        return ProjectionIterate(s, d[0], r_norm, g, f, fp)

    def distance2(self, s: float) -> float:
        """
        Squared distance at s.

        :param s: unwrapped parameter.
        :return: |r(s) - p|^2.
        """
        e = self.curve.derivatives(self.wrap(s), 0)[0] - self.point
        return float(e @ e)

    def not_worse(self, g_new: float, g_old: float, r_norm: float) -> bool:
        """
        Accept a step whose distance did not grow beyond rounding.

        Near the minimum, g = |r - p|^2 is flat to rounding: each component of r - p carries an
        error of a few eps * (|r| + |p|), so distances are compared with that absolute slack
        instead of exactly (an exact test would reject correct last Newton steps).

        :param g_new: squared distance after the step.
        :param g_old: squared distance before.
        :param r_norm: norm of the current curve point, for the rounding scale.
        :return: True when the step may be taken.
        """
        return descent_accepted(g_new, g_old, self.scale_m, r_norm)


def curve_domain(curve: ParametricCurve) -> 'tuple[float, float, bool]':
    """
    Return what a projection needs of a curve's parameter domain.

    :param curve: the curve.
    :return: (u_start, u_end, is_closed).
    """
    return float(curve.u_start), float(curve.u_end), bool(curve.is_closed)
