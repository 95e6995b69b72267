"""
Foot point of a moving point, continued along the branch of the curve it is on.

A global projection (:func:`~sr4c_contour.core.geometry.projection.project_point` without a
guess) jumps between branches where a curve crosses or comes back close to itself; the tracker
searches only a window around a warm start instead, and re-seeds globally only when it is lost.
"""

import math

from sr4c_contour.core.geometry.curve import ParametricCurve
from sr4c_contour.core.geometry.foot_point import FootPoint, FootPointOutcome, ProjectionError
from sr4c_contour.core.geometry.projection import (check_guess, check_iteration_options,
                                                   checked_point, project_checked,
                                                   project_point)
from sr4c_contour.core.geometry.projection_newton import newton_program
from sr4c_contour.core.geometry.projection_problem import curve_domain, ProjectionProblem

DEFAULT_WINDOW_FRACTION = 0.02


class FootPointTracker:
    """
    Foot point of a moving point, continued along the current branch of the curve.

    Each ``update`` warm-starts Newton at the previous parameter plus the previous increment
    (a linear prediction, off with ``predict=False``), or at ``u_hint`` (e.g. the commanded
    parameter of the time law), and searches only a window of half-width ``window`` around that
    start. Why a window and not a global search: where the curve crosses itself (the
    lemniscate's centre) or comes back close to itself, the nearest point of the *other*
    branch can be closer than the point we are tracking on the current one; a global projection
    then jumps between branches and the contour error and its Frenet frame jump with it. The
    window must be smaller than the parameter distance between such branches and larger than the
    parameter advance between two calls.

    If the true foot point leaves the window (the point moved faster than the window per call),
    the windowed minimum sits on the window edge; the window is then re-centred there and the
    search repeated, up to ``max_window_shifts`` times, which still follows the branch. If the
    resulting distance exceeds ``reseed_distance_m`` (the point is lost, e.g. after a reset or a
    large disturbance), a global search re-seeds the tracker; that result is reported with
    ``converged_by == FootPointOutcome.RESEED`` and may be on another branch. The default bound
    is infinite: never re-seed.

    Cost per call: a few scalar curve evaluations (local for NURBS, so independent of the
    number of control points), unless Newton fails and the windowed fallback runs.
    """

    def __init__(self, curve: ParametricCurve, u_initial: float,
                 window: 'float | None' = None, *, reseed_distance_m: float = math.inf,
                 max_window_shifts: int = 8, tolerance: float = 1e-12,
                 max_iterations: int = 20, predict: bool = True) -> None:
        """
        Start tracking at ``u_initial``.

        :param curve: any ParametricCurve.
        :param u_initial: initial parameter of the foot point.
        :param window: half-width of the search window in parameter units (> 0); default
            2 % of u_end - u_start.
        :param reseed_distance_m: distance above which a global search re-seeds (> 0, may be
            inf).
        :param max_window_shifts: re-centrings allowed when the minimum is on the window edge.
        :param tolerance: Newton tolerance relative to u_end - u_start.
        :param max_iterations: Newton iterations before the windowed fallback.
        :param predict: start from u + (u - u_previous) instead of u: for a point moving
            smoothly the start error becomes second order, which saves Newton iterations when
            the point advances over several knot spans per call.
        :raises ProjectionError: on a non-finite u_initial, a non-positive window or bound, or
            a negative shift count.
        """
        if window is None:
            window = DEFAULT_WINDOW_FRACTION * (float(curve.u_end) - float(curve.u_start))
        if not (math.isfinite(window) and window > 0.0):
            raise ProjectionError(f'window must be finite and > 0, got {window!r}')
        if not reseed_distance_m > 0.0:
            raise ProjectionError(f'reseed_distance_m must be > 0, got {reseed_distance_m!r}')
        if isinstance(max_window_shifts, bool) or not isinstance(max_window_shifts, int) \
                or max_window_shifts < 0:
            raise ProjectionError(
                f'max_window_shifts must be an integer >= 0, got {max_window_shifts!r}')
        self._curve = curve
        self._domain = curve_domain(curve)
        self._newton = newton_program(curve)
        # tolerance and max_iterations are checked where project_point would check them, at
        # the first update, and then known to be valid.
        self._options_checked = False
        self._window = float(window)
        self._reseed_distance_m = float(reseed_distance_m)
        self._max_window_shifts = max_window_shifts
        self._tolerance = tolerance
        self._max_iterations = max_iterations
        self._predict = bool(predict)
        self._u = 0.0
        self._du = 0.0
        self.reset(u_initial)

    @property
    def u(self) -> float:
        """Parameter of the last foot point (or of the last reset)."""
        return self._u

    @property
    def window(self) -> float:
        """Half-width of the search window in parameter units."""
        return self._window

    def reset(self, u: float) -> None:
        """
        Restart the branch continuation at parameter u (and forget the last increment).

        :param u: new parameter (wrapped on closed curves, clipped on open ones).
        :raises ProjectionError: on a non-finite u.
        """
        if not math.isfinite(u):
            raise ProjectionError(f'u must be finite, got {u!r}')
        problem_u = float(u)
        start, end = float(self._curve.u_start), float(self._curve.u_end)
        if self._curve.is_closed:
            problem_u = start + (problem_u - start) % (end - start)
            problem_u = start if problem_u >= end else problem_u
        else:
            problem_u = min(max(problem_u, start), end)
        self._u = problem_u
        self._du = 0.0

    def update(self, point_m, u_hint: 'float | None' = None) -> FootPoint:
        """
        Project a new point, continuing the current branch.

        :param point_m: the point, 3 coordinates in metres.
        :param u_hint: centre of the search window instead of the previous foot point.
        :return: the foot point (also stored as the next warm start).
        :raises ProjectionError: on a bad point or hint.
        """
        u_start, u_end, closed = self._domain
        if u_hint is not None:
            centre = u_hint
        else:
            centre = self._u + self._du if self._predict else self._u
            if not closed:
                centre = min(max(centre, u_start), u_end)
        # The checks project_point makes, once per update instead of once per window.
        problem = ProjectionProblem(self._curve, checked_point(point_m), self._domain,
                                    self._newton)
        check_guess(centre)
        if not self._options_checked:
            check_iteration_options(self._tolerance, self._max_iterations)
            self._options_checked = True
        iterations = 0
        for _ in range(self._max_window_shifts + 1):
            foot = project_checked(problem, centre, self._window, self._tolerance,
                                   self._max_iterations, None)
            iterations += foot.iterations
            if foot.converged_by != FootPointOutcome.WINDOW_EDGE:
                break
            centre = foot.u
        if foot.distance_m > self._reseed_distance_m:
            seeded = project_point(self._curve, point_m, tolerance=self._tolerance,
                                   max_iterations=self._max_iterations)
            iterations += seeded.iterations
            if seeded.distance_m < foot.distance_m:
                foot = FootPoint(seeded.u, seeded.point_m, seeded.distance_m, 0,
                                 FootPointOutcome.RESEED)
        if iterations != foot.iterations:
            foot = FootPoint(foot.u, foot.point_m, foot.distance_m, iterations,
                             foot.converged_by)
        du = foot.u - self._u
        if closed:
            period = u_end - u_start
            du -= period * round(du / period)
        # A jump (re-seed, or a hint far away) is no velocity to extrapolate.
        reseeded = foot.converged_by == FootPointOutcome.RESEED
        self._du = du if abs(du) <= self._window and not reseeded else 0.0
        self._u = foot.u
        return foot
