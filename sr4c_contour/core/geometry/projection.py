"""
Foot point (closest point) of a point onto any ParametricCurve.

The foot point minimises g(u) = |r(u) - p|^2 / 2. Its stationarity condition is
f(u) = r'(u) . (r(u) - p) = 0 with f'(u) = r''(u) . (r(u) - p) + |r'(u)|^2, solved by a
safeguarded Newton iteration: every step must stay in the search window and must not increase
the distance, otherwise it is halved (a bisection towards the current iterate); a non-positive
f' (the iterate sits where the distance is locally concave) gives a bounded descent step instead.
When Newton does not converge within ``max_iterations``, a guaranteed fallback samples the window
densely and refines the best local minima with Brent's bounded method, then polishes them with
Newton inside their bracket.

Closed curves (``is_closed``) are periodic in u: the search runs on an unwrapped parameter and
the result is taken modulo the period, so a point near the seam u_start/u_end converges to the
correct side instead of sticking at an end. Open curves clamp u to [u_start, u_end] and compare
the interior stationary point with the end points inside the window.

Every evaluation is a scalar ``curve.derivatives(u, 2)`` (local for NURBS), so the cost of a
Newton step does not depend on the number of control points. Only the global search and the
fallback evaluate arrays of samples.
"""

from dataclasses import dataclass
import enum
import math

import numpy as np
from scipy.optimize import minimize_scalar

from sr4c_contour.core.errors import GeometryError
from sr4c_contour.core.geometry.curve import ParametricCurve

GLOBAL_SAMPLES = 2048
WINDOW_SAMPLES = 64
CANDIDATE_MINIMA = 3
POLISH_ITERATIONS = 50
DEFAULT_WINDOW_FRACTION = 0.02
_EPS = float(np.finfo(float).eps)


class ProjectionError(GeometryError):
    """Invalid input to a foot-point projection (point, guess, window, tolerances)."""


class FootPointOutcome(enum.StrEnum):
    """How a foot point was found (a ``str``: members compare equal to their values)."""

    #: interior stationary point found by safeguarded Newton
    NEWTON = 'newton'
    #: Newton did not converge: dense sampling + Brent refinement
    FALLBACK = 'fallback'
    #: the closest point is an end of an open curve
    END_POINT = 'end_point'
    #: the minimum over the search window sits on its edge, not at a curve end: the true foot
    #: point probably lies outside the window
    WINDOW_EDGE = 'window_edge'
    #: FootPointTracker only: the windowed result was too far, a global search replaced it
    RESEED = 'reseed'


@dataclass(frozen=True)
class FootPoint:
    """Result of a foot-point projection; ``converged_by`` says how (:class:`FootPointOutcome`)."""

    u: float
    point_m: np.ndarray
    distance_m: float
    iterations: int
    converged_by: FootPointOutcome


@dataclass(slots=True)
class _Iterate:
    """Newton state on the unwrapped parameter s."""

    s: float
    r: np.ndarray
    r_norm: float
    g: float
    f: float
    fp: float


class _Problem:
    """One projection problem: the curve, the point, the parameter geometry."""

    def __init__(self, curve: ParametricCurve, point: np.ndarray,
                 domain: 'tuple[float, float, bool] | None' = None) -> None:
        """
        Cache the curve's domain and the point.

        :param curve: the curve.
        :param point: (3,) point in metres.
        :param domain: (u_start, u_end, is_closed) of the curve if the caller has them (a
            tracker reads them once); default: read from the curve.
        """
        self.curve = curve
        self.point = point
        if domain is None:
            domain = _domain(curve)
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
        if self.closed:
            u = self.u_start + (s - self.u_start) % self.period
            return self.u_start if u >= self.u_end else u
        return min(max(s, self.u_start), self.u_end)

    def iterate(self, s: float) -> _Iterate:
        """
        Evaluate distance and its derivatives at s.

        :param s: unwrapped parameter.
        :return: the Newton state at s.
        """
        d = self.curve.derivatives(self.wrap(s), 2)
        # Python floats: numpy's per-call overhead on 3-vectors exceeds the maths.
        (x, y, z), (x1, y1, z1), (x2, y2, z2) = d[:3].tolist()
        px, py, pz = self.point_xyz
        ex, ey, ez = x - px, y - py, z - pz
        return _Iterate(s, d[0], math.hypot(x, y, z), ex * ex + ey * ey + ez * ez,
                        x1 * ex + y1 * ey + z1 * ez,
                        x2 * ex + y2 * ey + z2 * ez + x1 * x1 + y1 * y1 + z1 * z1)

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
        slack = 8.0 * _EPS * (self.scale_m + r_norm)
        return math.sqrt(g_new) <= math.sqrt(g_old) + slack


def _domain(curve: ParametricCurve) -> 'tuple[float, float, bool]':
    """
    Return what a projection needs of a curve's parameter domain.

    :param curve: the curve.
    :return: (u_start, u_end, is_closed).
    """
    return float(curve.u_start), float(curve.u_end), bool(curve.is_closed)


def _newton(problem: _Problem, s0: float, lo: float, hi: float, tol_u: float,
            max_iterations: int) -> 'tuple[_Iterate, int, bool]':
    """
    Safeguarded Newton on f(s) = r' . (r - p) inside [lo, hi] (bounds may be infinite).

    :param problem: the projection problem.
    :param s0: start parameter (unwrapped).
    :param lo: lower bound of the window (unwrapped).
    :param hi: upper bound of the window (unwrapped).
    :param tol_u: convergence tolerance on the parameter step.
    :param max_iterations: Newton iterations allowed.
    :return: (last accepted iterate, iterations used, converged).
    """
    max_step = 0.5 * problem.period
    it = problem.iterate(min(max(s0, lo), hi))
    for iteration in range(1, max_iterations + 1):
        if it.fp > 0.0:
            step = -it.f / it.fp
        else:
            # Locally concave distance: Newton would climb. Step downhill, backtracking below
            # shortens it.
            step = -math.copysign(0.25 * max_step, it.f) if it.f != 0.0 else 0.25 * max_step
        step = max(-max_step, min(max_step, step))
        target = min(max(it.s + step, lo), hi)
        step = target - it.s
        if abs(step) <= tol_u:
            return it, iteration, True
        while True:
            trial = problem.iterate(target)
            if problem.not_worse(trial.g, it.g, it.r_norm):
                break
            step *= 0.5
            if abs(step) <= tol_u:
                # No descent along either half-step down to the tolerance: a minimum to
                # rounding.
                return it, iteration, True
            target = it.s + step
        it = trial
    return it, max_iterations, False


def _window(problem: _Problem, u_guess: 'float | None',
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


def _sample_minima(problem: _Problem, lo: float, hi: float,
                   samples: int) -> 'list[tuple[float, float, float]]':
    """
    Sample the window and return brackets around its best local minima.

    :param problem: the projection problem.
    :param lo: lower bound (finite, or -inf for a whole closed curve).
    :param hi: upper bound.
    :param samples: number of samples.
    :return: up to CANDIDATE_MINIMA (s_best, bracket_lo, bracket_hi), best first.
    """
    cyclic = math.isinf(lo)
    if cyclic:
        grid = problem.u_start + problem.period * np.arange(samples) / samples
    else:
        grid = np.linspace(lo, hi, samples)
    if problem.closed:
        u = problem.u_start + np.mod(grid - problem.u_start, problem.period)
        u[u >= problem.u_end] = problem.u_start
    else:
        u = grid
    e = problem.curve.derivatives(u, 0)[0] - problem.point
    g = np.einsum('ij,ij->i', e, e)
    if cyclic:
        left, right = np.roll(g, 1), np.roll(g, -1)
    else:
        left = np.concatenate(([np.inf], g[:-1]))
        right = np.concatenate((g[1:], [np.inf]))
    minima = np.flatnonzero((g <= left) & (g <= right))
    minima = minima[np.argsort(g[minima])][:CANDIDATE_MINIMA]
    spacing = problem.period / samples if cyclic else (hi - lo) / max(samples - 1, 1)
    brackets = []
    for i in minima:
        s = float(grid[i])
        b_lo, b_hi = s - spacing, s + spacing
        if not cyclic:
            b_lo, b_hi = max(b_lo, lo), min(b_hi, hi)
        brackets.append((s, b_lo, b_hi))
    return brackets


def _fallback(problem: _Problem, lo: float, hi: float, samples: int,
              tol_u: float) -> 'tuple[_Iterate, int]':
    """
    Dense sampling, Brent refinement and Newton polish of the best local minima.

    :param problem: the projection problem.
    :param lo: lower bound of the window (unwrapped, may be -inf for a whole closed curve).
    :param hi: upper bound of the window.
    :param samples: number of samples.
    :param tol_u: parameter tolerance.
    :return: (best iterate, iterations used).
    """
    best = None
    iterations = 0
    for s, b_lo, b_hi in _sample_minima(problem, lo, hi, samples):
        candidate = problem.iterate(s)
        if b_hi > b_lo:
            brent = minimize_scalar(problem.distance2, bounds=(b_lo, b_hi), method='bounded',
                                    options={'xatol': max(tol_u, 1e-15)})
            iterations += int(brent.nit)
            refined = problem.iterate(float(brent.x))
            if refined.g <= candidate.g:
                candidate = refined
            # Brent stops near sqrt(eps) relative in u because g is flat at its minimum;
            # Newton on g' inside the bracket restores full accuracy where it converges.
            polished, used, ok = _newton(problem, candidate.s, b_lo, b_hi, tol_u,
                                         POLISH_ITERATIONS)
            iterations += used
            if ok and problem.not_worse(polished.g, candidate.g, candidate.r_norm):
                candidate = polished
        if best is None or candidate.g < best.g:
            best = candidate
    return best, iterations


def _classify(problem: _Problem, it: _Iterate, lo: float, hi: float, tol_u: float,
              method: str) -> str:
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
    point = _checked_point(point_m)
    _check_guess(u_guess)
    if search_window is not None:
        if u_guess is None:
            raise ProjectionError('search_window needs a u_guess to centre the window on')
        if not (math.isfinite(search_window) and search_window > 0.0):
            raise ProjectionError(f'search_window must be finite and > 0, got {search_window!r}')
    _check_iteration_options(tolerance, max_iterations)
    if samples is not None and (isinstance(samples, bool) or not isinstance(samples, int)
                                or samples < 3):
        raise ProjectionError(f'samples must be an integer >= 3, got {samples!r}')
    return _project(_Problem(curve, point), u_guess, search_window, tolerance, max_iterations,
                    samples)


def _checked_point(point_m) -> np.ndarray:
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


def _check_guess(u_guess: 'float | None') -> None:
    """Raise ProjectionError for a non-finite guess."""
    if u_guess is not None and not math.isfinite(u_guess):
        raise ProjectionError(f'u_guess must be finite, got {u_guess!r}')


def _check_iteration_options(tolerance: float, max_iterations: int) -> None:
    """Raise ProjectionError for a non-positive tolerance or a bad iteration count."""
    if not (math.isfinite(tolerance) and tolerance > 0.0):
        raise ProjectionError(f'tolerance must be finite and > 0, got {tolerance!r}')
    if isinstance(max_iterations, bool) or not isinstance(max_iterations, int) \
            or max_iterations < 0:
        raise ProjectionError(f'max_iterations must be an integer >= 0, got {max_iterations!r}')


def _project(problem: _Problem, u_guess: 'float | None', search_window: 'float | None',
             tolerance: float, max_iterations: int, samples: 'int | None') -> FootPoint:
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
        for s, b_lo, b_hi in _sample_minima(problem, lo, hi, samples):
            it, used, ok = _newton(problem, s, b_lo, b_hi, tol_u, max_iterations)
            iterations += used
            if not ok:
                it, used = _fallback(problem, b_lo, b_hi, WINDOW_SAMPLES, tol_u)
                iterations += used
            if best is None or it.g < best.g:
                best, method = it, FootPointOutcome.NEWTON if ok else FootPointOutcome.FALLBACK
        it = best
    else:
        it, iterations, ok = _newton(problem, start, lo, hi, tol_u, max_iterations)
        method = FootPointOutcome.NEWTON
        if not ok:
            it, used = _fallback(problem, lo, hi, samples, tol_u)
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
        self._domain = _domain(curve)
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
        problem = _Problem(self._curve, _checked_point(point_m), self._domain)
        _check_guess(centre)
        if not self._options_checked:
            _check_iteration_options(self._tolerance, self._max_iterations)
            self._options_checked = True
        iterations = 0
        for _ in range(self._max_window_shifts + 1):
            foot = _project(problem, centre, self._window, self._tolerance,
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
