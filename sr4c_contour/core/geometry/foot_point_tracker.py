"""
Foot point of a moving point, continued along the branch of the curve it is on.

A global projection (:func:`~sr4c_contour.core.geometry.projection.project_point` without a
guess) jumps between branches where a curve crosses or comes back close to itself; the tracker
searches only a window around a warm start instead, and re-seeds globally only when it is lost.

Compiled updates. On a curve with a compiled point evaluation (the NURBS and the exact
lemniscate) an update without a hint runs as one compiled call (:func:`_track_points`): the
warm start, the windowed Newton solve and the bookkeeping of the branch. That call handles the
common case only, a Newton solve that converged inside the window, and hands every other point
back, untouched, to the general path written in Python (window shifts, the sampled fallback,
the end points of an open curve, a re-seed), so each of those rules has one implementation.
:meth:`FootPointTracker.update_many` feeds a whole sequence of points through the same call
(the offline loop and the bag analysis track every step of a run), with the same results, bit
for bit, as one ``update`` per point.
"""

import math
from typing import Any, Callable, NamedTuple

import numpy as np

from sr4c_contour.core.geometry.curve import ParametricCurve
from sr4c_contour.core.geometry.curve_corners import (corner_parameters, corners_in,
                                                      nearest_across_corners)
from sr4c_contour.core.geometry.foot_point import FootPoint, FootPointOutcome, ProjectionError
from sr4c_contour.core.geometry.projection import (check_guess, check_iteration_options,
                                                   checked_point, project_checked,
                                                   project_point)
from sr4c_contour.core.geometry.projection_newton import newton_program
from sr4c_contour.core.geometry.projection_problem import (curve_domain, ProjectionProblem,
                                                           wrap_parameter)
from sr4c_contour.core.jit import bound_kernel, kernel

DEFAULT_WINDOW_FRACTION = 0.02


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
