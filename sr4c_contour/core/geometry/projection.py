"""
Foot point (closest point) of a point onto any ParametricCurve.

The foot point minimises g(u) = |r(u) - p|^2 / 2 (the problem:
:mod:`~sr4c_contour.core.geometry.projection_problem`). A safeguarded Newton iteration
(:mod:`~sr4c_contour.core.geometry.projection_newton`) solves its stationarity condition inside
a search window; when Newton does not converge within ``max_iterations``, a guaranteed fallback
(:mod:`~sr4c_contour.core.geometry.projection_fallback`) samples the window densely and refines
the best local minima. Without a guess the whole curve is sampled first: a global search.

Closed curves (``is_closed``) are periodic in u: the result is taken modulo the period. Open
curves clamp u to [u_start, u_end] and compare the interior stationary point with the end points
inside the window. The result type is :class:`~sr4c_contour.core.geometry.foot_point.FootPoint`.
"""

import math

import numpy as np

from sr4c_contour.core.geometry.curve import ParametricCurve
from sr4c_contour.core.geometry.foot_point import FootPoint, FootPointOutcome, ProjectionError
from sr4c_contour.core.geometry.projection_fallback import sample_minima, sampled_fallback
from sr4c_contour.core.geometry.projection_newton import safeguarded_newton
from sr4c_contour.core.geometry.projection_problem import ProjectionIterate, ProjectionProblem

GLOBAL_SAMPLES = 2048
WINDOW_SAMPLES = 64


def _window(problem: ProjectionProblem, u_guess: 'float | None',
            search_window: 'float | None') -> 'tuple[float, float, float, bool]':
    """
    Unwrapped search interval and start point.

    :param problem: the projection problem.
    :param u_guess: start parameter or None.
    :param search_window: half-width of the window in parameter units, or None.
    :return: (start, lo, hi, full): full means the whole curve is searched.
    """
    if u_guess is None:
        start = problem.u_start
    elif problem.closed:
        start = float(u_guess)
    else:
        start = min(max(float(u_guess), problem.u_start), problem.u_end)
    if search_window is None or (problem.closed and 2.0 * search_window >= problem.period):
        if problem.closed:
            return start, -math.inf, math.inf, True
        return start, problem.u_start, problem.u_end, True
    lo, hi = start - search_window, start + search_window
    if not problem.closed:
        lo, hi = max(lo, problem.u_start), min(hi, problem.u_end)
    full = not problem.closed and lo <= problem.u_start and hi >= problem.u_end
    return start, lo, hi, full


def _classify(problem: ProjectionProblem, it: ProjectionIterate, lo: float, hi: float,
              tol_u: float, method: str) -> str:
    """
    Name how and where the result was found.

    :param problem: the projection problem.
    :param it: the chosen iterate.
    :param lo: lower window bound.
    :param hi: upper window bound.
    :param tol_u: parameter tolerance.
    :param method: NEWTON or FALLBACK.
    :return: NEWTON, FALLBACK, END_POINT or WINDOW_EDGE.
    """
    for bound in (lo, hi):
        if math.isfinite(bound) and abs(it.s - bound) <= tol_u:
            is_curve_end = not problem.closed and bound in (problem.u_start, problem.u_end)
            return FootPointOutcome.END_POINT if is_curve_end else FootPointOutcome.WINDOW_EDGE
    return method


def project_point(curve: ParametricCurve, point_m, u_guess: 'float | None' = None, *,
                  search_window: 'float | None' = None, tolerance: float = 1e-12,
                  max_iterations: int = 20, samples: 'int | None' = None) -> FootPoint:
    """
    Find the foot point of ``point_m`` on ``curve``.

    Without ``u_guess`` the whole curve is sampled (``samples``, default 2048) and the best
    local minima are refined: a global search. With ``u_guess`` Newton starts there and is
    confined to [u_guess - search_window, u_guess + search_window] (wrapped on closed curves,
    clipped to the domain on open ones); without ``search_window`` the whole domain is allowed.

    :param curve: any ParametricCurve.
    :param point_m: the point, 3 coordinates in metres.
    :param u_guess: start parameter, or None for a global search.
    :param search_window: half-width of the search window in parameter units (> 0), or None.
    :param tolerance: convergence tolerance on the Newton step, relative to u_end - u_start.
    :param max_iterations: Newton iterations before the fallback (0 forces the fallback).
    :param samples: samples of the fallback / global search (default 2048 for the whole
        curve, 64 for a window).
    :return: the foot point; ``u`` is in [u_start, u_end) on closed curves.
    :raises ProjectionError: on a point that is not 3 finite numbers, a non-finite guess, a
        window without a guess, a non-positive window, tolerance or sample count, or a negative
        iteration count.
    """
    point = checked_point(point_m)
    check_guess(u_guess)
    if search_window is not None:
        if u_guess is None:
            raise ProjectionError('search_window needs a u_guess to centre the window on')
        if not (math.isfinite(search_window) and search_window > 0.0):
            raise ProjectionError(f'search_window must be finite and > 0, got {search_window!r}')
    check_iteration_options(tolerance, max_iterations)
    if samples is not None and (isinstance(samples, bool) or not isinstance(samples, int)
                                or samples < 3):
        raise ProjectionError(f'samples must be an integer >= 3, got {samples!r}')
    return project_checked(ProjectionProblem(curve, point), u_guess, search_window, tolerance,
                           max_iterations, samples)


def checked_point(point_m) -> np.ndarray:
    """
    Return the point as a float array, or raise.

    :param point_m: 3 coordinates in metres.
    :return: (3,) float array.
    :raises ProjectionError: if it is not 3 finite numbers.
    """
    point = np.asarray(point_m, dtype=float)
    if point.shape != (3,) or not all(map(math.isfinite, point.tolist())):
        raise ProjectionError(f'point_m must be 3 finite coordinates, got {point_m!r}')
    return point


def check_guess(u_guess: 'float | None') -> None:
    """Raise ProjectionError for a non-finite guess."""
    if u_guess is not None and not math.isfinite(u_guess):
        raise ProjectionError(f'u_guess must be finite, got {u_guess!r}')


def check_iteration_options(tolerance: float, max_iterations: int) -> None:
    """Raise ProjectionError for a non-positive tolerance or a bad iteration count."""
    if not (math.isfinite(tolerance) and tolerance > 0.0):
        raise ProjectionError(f'tolerance must be finite and > 0, got {tolerance!r}')
    if isinstance(max_iterations, bool) or not isinstance(max_iterations, int) \
            or max_iterations < 0:
        raise ProjectionError(f'max_iterations must be an integer >= 0, got {max_iterations!r}')


def project_checked(problem: ProjectionProblem, u_guess: 'float | None',
                    search_window: 'float | None', tolerance: float, max_iterations: int,
                    samples: 'int | None') -> FootPoint:
    """
    Do :func:`project_point` on arguments that were checked.

    :param problem: the curve and the point.
    :param u_guess: start parameter, or None for a global search.
    :param search_window: half-width of the search window, or None.
    :param tolerance: relative Newton tolerance.
    :param max_iterations: Newton iterations before the fallback.
    :param samples: samples of the fallback / global search, or None for the default.
    :return: the foot point.
    """
    tol_u = tolerance * problem.period
    start, lo, hi, full = _window(problem, u_guess, search_window)
    if samples is None:
        samples = GLOBAL_SAMPLES if full else WINDOW_SAMPLES
    iterations = 0

    if u_guess is None:
        # Global search: seed Newton at the best sample, confined to its bracket so it cannot
        # wander into another basin; the other candidate minima are tried too.
        best, method = None, FootPointOutcome.NEWTON
        for s, b_lo, b_hi in sample_minima(problem, lo, hi, samples):
            it, used, ok = safeguarded_newton(problem, s, b_lo, b_hi, tol_u, max_iterations)
            iterations += used
            if not ok:
                it, used = sampled_fallback(problem, b_lo, b_hi, WINDOW_SAMPLES, tol_u)
                iterations += used
            if best is None or it.g < best.g:
                best, method = it, FootPointOutcome.NEWTON if ok else FootPointOutcome.FALLBACK
        it = best
    else:
        it, iterations, ok = safeguarded_newton(problem, start, lo, hi, tol_u, max_iterations)
        method = FootPointOutcome.NEWTON
        if not ok:
            it, used = sampled_fallback(problem, lo, hi, samples, tol_u)
            iterations += used
            method = FootPointOutcome.FALLBACK

    if not problem.closed:
        for end in (problem.u_start, problem.u_end):
            if lo <= end <= hi and end != it.s:
                candidate = problem.iterate(end)
                if candidate.g < it.g:
                    it = candidate
    converged_by = _classify(problem, it, lo, hi, tol_u, method)
    point_on_curve = np.array(it.r)
    point_on_curve.setflags(write=False)
    return FootPoint(u=problem.wrap(it.s), point_m=point_on_curve, distance_m=math.sqrt(it.g),
                     iterations=iterations, converged_by=converged_by)
