"""
Foot point of a moving point, continued along the branch of the curve it is on.

A global projection (:func:`~sr4c_contour.core.geometry.projection.project_point` without a
guess) jumps between branches where a curve crosses or comes back close to itself; the tracker
searches only a window around a warm start instead, and re-seeds globally only when it is lost.
On a curve with a compiled point evaluation the common case of an update runs as one compiled
call (:mod:`sr4c_contour.core.geometry.foot_point_tracking`); every other point takes the
general path written here in Python (window shifts, the sampled fallback, the end points of an
open curve, a re-seed), so each of those rules has one implementation.
:meth:`FootPointTracker.update_many` feeds a whole sequence of points through the same call
(the offline loop and the bag analysis track every step of a run), with the same results, bit
for bit, as one ``update`` per point.
"""

import math
from typing import NamedTuple

import numpy as np

from sr4c_contour.core.geometry.curve import ParametricCurve
from sr4c_contour.core.geometry.curve_corners import (corner_parameters, corners_in,
                                                      nearest_across_corners)
from sr4c_contour.core.geometry.foot_point import FootPoint, FootPointOutcome, ProjectionError
from sr4c_contour.core.geometry.foot_point_tracking import branch_increment, tracking_program
from sr4c_contour.core.geometry.projection import (check_guess, check_iteration_options,
                                                   checked_point, project_checked,
                                                   project_point)
from sr4c_contour.core.geometry.projection_newton import newton_program
from sr4c_contour.core.geometry.projection_problem import curve_domain, ProjectionProblem

DEFAULT_WINDOW_FRACTION = 0.02


class TrackedPoints(NamedTuple):
    """Foot points of a sequence of points (:meth:`FootPointTracker.update_many`)."""

    u: np.ndarray
    """(n,) foot-point parameters."""
    point_m: np.ndarray
    """(n, 3) foot points, m."""
    distance_m: np.ndarray
    """(n,) distances from each point to its foot point, m."""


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
        self._tracking = tracking_program(curve)
        self._corners = corner_parameters(curve)
        self._work = np.empty((3, 3)), np.empty(3), np.empty(2)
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
        point = checked_point(point_m)
        if u_hint is None and self._tracking is not None:
            points = point.reshape(1, 3)
            tracked = TrackedPoints(np.empty(1), np.empty((1, 3)), np.empty(1))
            iterations = np.empty(1, np.int64)
            if self._compiled_updates(points, np.array([math.hypot(*point.tolist())]), 0,
                                      tracked, iterations):
                foot_point = tracked.point_m[0]
                foot_point.setflags(write=False)
                return FootPoint(float(tracked.u[0]), foot_point, float(tracked.distance_m[0]),
                                 int(iterations[0]), FootPointOutcome.NEWTON)
        return self._update_general(point, u_hint)

    def update_many(self, points_m) -> TrackedPoints:
        """
        Project a sequence of points in order, as one ``update`` each (same results).

        :param points_m: (n, 3) points, m.
        :return: their foot points (the last one is the next warm start).
        :raises ProjectionError: on an array that is not (n, 3) finite coordinates (nothing
            is updated then).
        """
        points = np.array(points_m, dtype=float)
        if points.ndim != 2 or points.shape[1] != 3:
            raise ProjectionError(f'points_m must have shape (n, 3), got {points.shape}')
        finite = np.isfinite(points).all(axis=1)
        if not finite.all():
            bad = int(np.argmin(finite))
            raise ProjectionError(f'points_m[{bad}] must be 3 finite coordinates, got '
                                  f'{points[bad].tolist()!r}')
        n = len(points)
        tracked = TrackedPoints(np.empty(n), np.empty((n, 3)), np.empty(n))
        iterations = np.empty(n, np.int64)
        scales = np.array([math.hypot(*p) for p in points.tolist()])
        i = 0
        while i < n:
            if self._tracking is not None:
                i = self._compiled_updates(points, scales, i, tracked, iterations)
                if i == n:
                    break
            foot = self._update_general(points[i], None)
            tracked.u[i], tracked.point_m[i], tracked.distance_m[i] = (
                foot.u, foot.point_m, foot.distance_m)
            i += 1
        return tracked

    def _compiled_updates(self, points: np.ndarray, scales: np.ndarray, first: int,
                          tracked: TrackedPoints, iterations: np.ndarray) -> int:
        """
        Run the compiled loop from points[first] (:func:`_track_points`), writing its results.

        :param points: (n, 3) finite points.
        :param scales: (n,) their norms, as ``math.hypot`` gives them.
        :param first: first index to update.
        :param tracked: arrays written for each point handled.
        :param iterations: (n,) written: Newton iterations of each point handled.
        :return: the index of the first point not handled (n when all were).
        """
        self._check_options_once()
        loop, data = self._tracking
        u_start, u_end, closed = self._domain
        work, r, state = self._work
        state[0], state[1] = self._u, self._du
        done = loop(data, points, scales, first, u_start, u_end, closed, self._window,
                    self._tolerance * (u_end - u_start), self._max_iterations, self._predict,
                    self._reseed_distance_m, self._corners, state, tracked.u, tracked.point_m,
                    tracked.distance_m, iterations, work, r)
        self._u, self._du = float(state[0]), float(state[1])
        return done

    def _check_options_once(self) -> None:
        """Check tolerance and max_iterations where project_point would, at the first update."""
        if not self._options_checked:
            check_iteration_options(self._tolerance, self._max_iterations)
            self._options_checked = True

    def _across_corners(self, problem: ProjectionProblem, foot: FootPoint,
                        centre: float) -> FootPoint:
        """Return the nearer of foot and the foot points beside the window's corners."""
        u_start, u_end, closed = self._domain
        period = u_end - u_start
        half = min(self._window, 0.5 * period)
        lo, hi = centre - half, centre + half
        if not closed:
            lo, hi = max(lo, u_start), min(hi, u_end)
        inside = corners_in(self._corners, lo, hi, period, closed)
        if not inside:
            return foot
        return nearest_across_corners(problem, foot, inside, lo, hi,
                                      self._tolerance * period, self._max_iterations)

    def _update_general(self, point, u_hint: 'float | None') -> FootPoint:
        """Update with any point, in Python (see :meth:`update`); ``point`` is checked."""
        u_start, u_end, closed = self._domain
        if u_hint is not None:
            centre = u_hint
        else:
            centre = self._u + self._du if self._predict else self._u
            if not closed:
                centre = min(max(centre, u_start), u_end)
        # The checks project_point makes, once per update instead of once per window.
        problem = ProjectionProblem(self._curve, point, self._domain, self._newton)
        check_guess(centre)
        self._check_options_once()
        iterations = 0
        for _ in range(self._max_window_shifts + 1):
            foot = project_checked(problem, centre, self._window, self._tolerance,
                                   self._max_iterations, None)
            iterations += foot.iterations
            if foot.converged_by != FootPointOutcome.WINDOW_EDGE:
                break
            centre = foot.u
        if self._corners.size:
            foot = self._across_corners(problem, foot, centre)
        if foot.distance_m > self._reseed_distance_m:
            seeded = project_point(self._curve, point, tolerance=self._tolerance,
                                   max_iterations=self._max_iterations)
            iterations += seeded.iterations
            if seeded.distance_m < foot.distance_m:
                foot = FootPoint(seeded.u, seeded.point_m, seeded.distance_m, 0,
                                 FootPointOutcome.RESEED)
        if iterations != foot.iterations:
            foot = FootPoint(foot.u, foot.point_m, foot.distance_m, iterations,
                             foot.converged_by)
        # A jump (re-seed, or a hint far away) is no velocity to extrapolate.
        self._du = (0.0 if foot.converged_by == FootPointOutcome.RESEED else
                    branch_increment(foot.u, self._u, u_start, u_end, closed, self._window))
        self._u = foot.u
        return foot
