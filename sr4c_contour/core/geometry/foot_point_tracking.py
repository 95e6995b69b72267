"""
The compiled update of a foot-point tracker: the common case of an update in one call.

The tracker is :class:`~sr4c_contour.core.geometry.foot_point_tracker.FootPointTracker`.

On a curve with a compiled point evaluation (the NURBS and the exact lemniscate) an update
without a hint runs as one compiled call (:func:`_track_points`): the warm start, the windowed
Newton solve and the bookkeeping of the branch. That call handles the common case only, a
Newton solve that converged inside the window, and hands every other point back, untouched, to
the tracker's general path written in Python.
"""

import math
from typing import Any, Callable

from sr4c_contour.core.geometry.curve import ParametricCurve
from sr4c_contour.core.geometry.projection_newton import newton_program
from sr4c_contour.core.geometry.projection_problem import wrap_parameter
from sr4c_contour.core.jit import bound_kernel, kernel


@kernel
def branch_increment(u_new, u, u_start, u_end, closed, window):
    """
    Return the parameter increment a tracker extrapolates from: u_new - u, or 0 for a jump.

    On a closed curve the increment is taken the short way round the seam. One beyond the
    window is no velocity along the branch (a hint far away, a window shift across a gap).

    :param u_new: the new foot-point parameter.
    :param u: the previous one.
    :param u_start: first parameter of the curve.
    :param u_end: last parameter.
    :param closed: whether the curve is periodic in u.
    :param window: half-width of the search window.
    :return: the increment, or 0.0.
    """
    step = u_new - u
    if closed:
        period = u_end - u_start
        step -= period * round(step / period)
    return step if abs(step) <= window else 0.0


def _track_points(data, points, scales, first, u_start, u_end, closed, window, tol_u,
                  max_iterations, predict, reseed_distance_m, corners, state, out_u, out_feet,
                  out_distance, out_iterations, work, r):
    """
    Update a tracker with points[first:] until a point needs the general (Python) path.

    Reads the global ``newton`` (the curve's compiled
    :func:`~sr4c_contour.core.geometry.projection_newton._newton_iterations`), bound per curve
    kind. A point is handled here when the warm-started Newton solve converged strictly inside
    the window, no end of an open curve and no corner lies in the window and the distance is
    within the re-seed bound; this is what :meth:`FootPointTracker.update` computes in that
    case. Any other point stops the loop before the tracker state changes.

    :param data: the curve, as its point kernel takes it.
    :param points: (n, 3) points, m (finite).
    :param scales: (n,) |p| of each point as ``math.hypot`` gives it (the descent test's slack).
    :param first: index of the first point to update.
    :param u_start: first parameter of the curve.
    :param u_end: last parameter.
    :param closed: whether the curve is periodic in u.
    :param window: half-width of the search window, parameter units.
    :param tol_u: Newton tolerance on the parameter.
    :param max_iterations: Newton iterations before the fallback.
    :param predict: whether the start is u + du (else u).
    :param reseed_distance_m: distance above which the general path re-seeds, m.
    :param corners: sorted parameters of the curve's corners (empty for a smooth curve).
    :param state: (2,) the tracker's (u, du), updated in place per handled point.
    :param out_u: (n,) written: foot-point parameter of each handled point.
    :param out_feet: (n, 3) written: foot point, m.
    :param out_distance: (n,) written: distance, m.
    :param out_iterations: (n,) written: Newton iterations.
    :param work: (3, 3) scratch for the curve evaluations.
    :param r: (3,) scratch: the curve point of the last Newton iterate.
    :return: index of the first point not handled (n when all were).
    """
    period = u_end - u_start
    for i in range(first, points.shape[0]):
        u, du = state[0], state[1]
        centre = u + du if predict else u
        # The search interval, as projection._window computes it for a guess and a window.
        if closed:
            if 2.0 * window >= period:
                lo, hi = -math.inf, math.inf
            else:
                lo, hi = centre - window, centre + window
        else:
            centre = min(max(centre, u_start), u_end)
            lo, hi = max(centre - window, u_start), min(centre + window, u_end)
            if lo <= u_start or hi >= u_end:
                return i  # an end of the curve is a candidate: compared in Python
        for j in range(corners.shape[0]):
            for shift in (-period, 0.0, period):
                if lo <= corners[j] + shift <= hi:
                    return i  # both sides of a corner are candidates: compared in Python
        s, r_norm, g, f, fp, used, converged = newton(  # noqa: F821
            data, points[i, 0], points[i, 1], points[i, 2], scales[i], u_start, u_end, closed,
            centre, lo, hi, tol_u, max_iterations, work, r)
        if not converged:
            return i  # the sampled fallback
        if (math.isfinite(lo) and abs(s - lo) <= tol_u) or (
                math.isfinite(hi) and abs(s - hi) <= tol_u):
            return i  # on the window edge: the window is shifted in Python
        distance = math.sqrt(g)
        if distance > reseed_distance_m:
            return i  # lost: a global search in Python
        u_new = wrap_parameter(s, u_start, u_end, closed)
        state[0] = u_new
        state[1] = branch_increment(u_new, u, u_start, u_end, closed, window)
        out_u[i] = u_new
        out_feet[i] = r
        out_distance[i] = distance
        out_iterations[i] = used
    return points.shape[0]


def tracking_program(curve: ParametricCurve) -> 'tuple[Callable, Any] | None':
    """
    Return the compiled tracking loop for a curve and its data, or None.

    :param curve: any ParametricCurve.
    :return: (loop, data) for a curve with ``point_kernel``; None for any other curve (its
        updates all take the general path).
    """
    point_kernel = getattr(curve, 'point_kernel', None)
    if point_kernel is None:
        return None
    newton, data = newton_program(curve)
    return bound_kernel(_track_points, f'_track_{point_kernel.__name__}', newton=newton), data
