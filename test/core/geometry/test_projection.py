"""Foot-point projection: analytic circle, any ParametricCurve, seam, crossing, fallback."""

import dataclasses
import math

import numpy as np
import pytest
from sr4c_contour.core.geometry.foot_point import FootPoint, FootPointOutcome, ProjectionError
from sr4c_contour.core.geometry.foot_point_tracker import FootPointTracker
from sr4c_contour.core.geometry.lemniscate import exact_lemniscate
from sr4c_contour.core.geometry.nurbs import NurbsCurve
from sr4c_contour.core.geometry.path_file import clamped_uniform_knots
from sr4c_contour.core.geometry.projection import project_point

CENTER = np.array([0.42, 0.0, 0.715])
RADIUS = 0.05
X_AXIS = np.array([1.0, 0.0, 0.0])


class Helix:
    """Analytic open helix r(u) = (R cos u, R sin u, c u), u in [0, 4 pi]: not a NURBS."""

    u_start = 0.0
    u_end = 4.0 * math.pi
    is_closed = False
    radius = 0.2
    pitch = 0.05

    def derivatives(self, u, max_order=2):
        """
        Evaluate the helix and its derivatives.

        :param u: parameter(s), clipped to the domain.
        :param max_order: highest order.
        :return: array (max_order + 1, *shape(u), 3).
        """
        u = np.clip(np.asarray(u, dtype=float), self.u_start, self.u_end)
        c, s, one = np.cos(u), np.sin(u), np.ones_like(u)
        rows = [(self.radius * c, self.radius * s, self.pitch * u),
                (-self.radius * s, self.radius * c, self.pitch * one),
                (-self.radius * c, -self.radius * s, 0 * one),
                (self.radius * s, -self.radius * c, 0 * one)]
        return np.array([np.stack(row, axis=-1) for row in rows[:max_order + 1]])


class Ellipse:
    """Analytic closed ellipse in the xy plane, u in [0, 2 pi): not a NURBS."""

    u_start = 0.0
    u_end = 2.0 * math.pi
    is_closed = True
    a = 0.3
    b = 0.1

    def derivatives(self, u, max_order=2):
        """
        Evaluate the ellipse and its derivatives.

        :param u: parameter(s), clipped to the domain.
        :param max_order: highest order.
        :return: array (max_order + 1, *shape(u), 3).
        """
        u = np.clip(np.asarray(u, dtype=float), self.u_start, self.u_end)
        c, s, zero = np.cos(u), np.sin(u), np.zeros_like(u)
        rows = [(self.a * c, self.b * s), (-self.a * s, self.b * c), (-self.a * c, -self.b * s),
                (self.a * s, -self.b * c)]
        return np.array([np.stack(row + (zero,), axis=-1) for row in rows[:max_order + 1]])


class CountingCurve:
    """Wrap a curve and record the shape of every parameter it is evaluated at."""

    def __init__(self, curve):
        """
        Wrap ``curve``.

        :param curve: any ParametricCurve.
        """
        self.curve = curve
        self.u_start, self.u_end, self.is_closed = curve.u_start, curve.u_end, curve.is_closed
        self.shapes = []

    def derivatives(self, u, max_order=2):
        """
        Record and forward.

        :param u: parameter(s).
        :param max_order: highest order.
        :return: the wrapped curve's derivatives.
        """
        self.shapes.append(np.shape(u))
        return self.curve.derivatives(u, max_order)


def lemniscate(n: int = 316) -> NurbsCurve:
    """
    Build a clamped cubic NURBS through Bernoulli lemniscate points, a = 100 mm, at x = 420 mm.

    :param n: number of control points (t_i = 2 pi i / (n - 1): first == last, closed).
    :return: the figure-eight curve; its crossing is near u = 0.25 and u = 0.75.
    """
    t = 2.0 * np.pi * np.arange(n) / (n - 1)
    den = 1.0 + np.sin(t) ** 2
    points = np.column_stack((np.full(n, 0.42), 0.1 * np.cos(t) / den,
                              0.715 + 0.1 * np.sin(t) * np.cos(t) / den))
    return NurbsCurve(3, clamped_uniform_knots(n, 3), points)


def offset_points(curve, u: np.ndarray, delta_m: float, plane_normal=X_AXIS):
    """
    Points at distance delta along the in-plane normal: their foot point is r(u) exactly.

    r(u) + delta n(u) with n perpendicular to r'(u) satisfies r'.(r - p) = 0, and it is the
    local minimum of the distance while delta is below the radius of curvature.

    :param curve: a planar curve.
    :param u: parameters.
    :param delta_m: offset.
    :param plane_normal: normal of the curve's plane.
    :return: (points, curve points).
    """
    d = curve.derivatives(u, 1)
    tangent = d[1] / np.linalg.norm(d[1], axis=-1, keepdims=True)
    return d[0] + delta_m * np.cross(plane_normal, tangent), d[0]


def circle_oracle(p: np.ndarray) -> 'tuple[float, np.ndarray]':
    """
    Exact distance and foot point of p on the circle (CENTER, RADIUS, normal x).

    :param p: point.
    :return: (sqrt((rho - R)^2 + h^2), centre + R * in-plane direction).
    """
    rel = p - CENTER
    h = rel @ X_AXIS
    in_plane = rel - h * X_AXIS
    rho = float(np.linalg.norm(in_plane))
    return math.hypot(rho - RADIUS, h), CENTER + RADIUS * in_plane / rho


@pytest.fixture(scope='module')
def circle() -> NurbsCurve:
    """
    Exact NURBS circle of radius 50 mm in the YZ plane.

    :return: the circle.
    """
    return NurbsCurve.circle(CENTER, RADIUS, X_AXIS)


@pytest.fixture(scope='module')
def figure_eight() -> NurbsCurve:
    """
    Lemniscate NURBS, 316 control points.

    :return: the curve.
    """
    return lemniscate()


def test_circle_projection_matches_the_analytic_distance(circle):
    """
    Random points: distance = sqrt((rho - R)^2 + h^2), foot point on the ray from the centre.

    1e-12 m: Newton stops at |du| <= 1e-12 (|r'| ~ 0.3 m per unit u, so < 1e-12 m along the
    curve) and the distance is stationary there (error second order); rounding is ~1e-16 m.
    Points with rho < R / 5 are excluded: at the axis every point of the circle is a foot point.
    """
    rng = np.random.default_rng(11)
    for _ in range(100):
        p = CENTER + rng.uniform(-0.1, 0.1, 3)
        if np.linalg.norm((p - CENTER)[1:]) < RADIUS / 5:
            continue
        distance, foot = circle_oracle(p)
        result = project_point(circle, p)
        assert result.converged_by is FootPointOutcome.NEWTON
        assert abs(result.distance_m - distance) < 1e-12
        np.testing.assert_allclose(result.point_m, foot, rtol=0, atol=1e-12)
        assert 0.0 <= result.u < 1.0
        np.testing.assert_allclose(circle.point(result.u), result.point_m, rtol=0, atol=1e-15)


@pytest.mark.parametrize('u_true, guess', [(0.002, 0.995), (0.998, 0.004), (0.0, 0.99),
                                           (0.999, 0.001)])
def test_closed_curve_projection_wraps_around_the_seam(circle, u_true, guess):
    """
    A point near u = 0/1 converges to the right side of the seam, with no fake error.

    Without wrapping, Newton from 0.995 would stop at u = 1 and report ~|r'| * 0.002 = 600 um
    too much; the oracle is the analytic circle (1e-12 m, see above).
    """
    p = circle.point(u_true) + np.array([0.003, 0.004, -0.002])
    distance, foot = circle_oracle(p)
    result = project_point(circle, p, guess, search_window=0.05)
    assert result.converged_by == 'newton'
    assert abs(result.distance_m - distance) < 1e-12
    np.testing.assert_allclose(result.point_m, foot, rtol=0, atol=1e-12)
    assert 0.0 <= result.u < 1.0


def test_tracker_through_the_seam_of_the_lemniscate(figure_eight):
    """
    Tracking across u = 1 -> 0 keeps the distance at the offset: no fake error at the seam.

    The clamped cubic has a 3.4 degree tangent kink at the seam, so right at the kink the
    offset point's foot point can move: there only the distance bound d <= delta holds (the
    point r(u_k) is at delta). Away from it the foot point is r(u_k): 1e-12 m, 1e-9 in u.
    """
    u = np.concatenate((np.arange(0.95, 1.0, 1e-3), np.arange(0.0, 0.05, 1e-3)))
    delta = 2e-5
    points, _ = offset_points(figure_eight, u, delta)
    tracker = FootPointTracker(figure_eight, 0.95)
    for uk, p in zip(u, points):
        result = tracker.update(p)
        assert result.distance_m <= delta + 1e-12
        if min(uk, 1.0 - uk) > 2e-3:
            assert abs(result.u - uk) < 1e-9
            assert abs(result.distance_m - delta) < 1e-12
    assert tracker.u < 0.05


@pytest.mark.parametrize('max_iterations', [20, 0])
def test_tracker_stays_on_its_branch_at_the_crossing(figure_eight, max_iterations):
    """
    Near the lemniscate's crossing the tracker keeps the current branch; a global search jumps.

    Points 0.5 mm off the branch along its normal: the branches cross at ~90 degrees, so near
    the crossing the other branch is closer than 0.5 mm. The tracker must still return r(u_k)
    (1e-9 in u, 1e-12 m in distance, see the circle test). The global projection of the same
    points must jump somewhere, otherwise this test would not distinguish the two. With
    max_iterations = 0 every update takes the fallback: sampling only the window keeps it on
    the branch, sampling the whole curve would not.
    """
    u = np.arange(0.20, 0.30, 1e-3)
    delta = 5e-4
    points, _ = offset_points(figure_eight, u, delta)
    tracker = FootPointTracker(figure_eight, 0.20, max_iterations=max_iterations)
    jumps = 0
    for uk, p in zip(u, points):
        result = tracker.update(p)
        assert result.converged_by == ('newton' if max_iterations else 'fallback')
        assert abs(result.u - uk) < 1e-9
        assert abs(result.distance_m - delta) < 1e-12
        glob = project_point(figure_eight, p)
        jumps += abs(glob.u - uk) > 0.25
        assert glob.distance_m <= delta + 1e-12
    assert jumps >= 1


def test_tracker_evaluates_only_scalars():
    """
    A tracker update makes a few scalar evaluations only: cost independent of n.

    The point advances unevenly (0.5e-4 .. 1.5e-4 per call, ~3 knot spans of 3160) with 10 um
    off the curve. Newton from the previous foot point needs 3 evaluations (start, one step,
    the converged check: quadratic convergence from ~1e-4 reaches 1e-12 in two steps); the
    linear prediction starts closer, so on average it needs fewer. A bound of 4 leaves one
    evaluation of margin for a backtracking step.
    """
    means = {}
    for predict in (True, False):
        curve = CountingCurve(lemniscate(3160))
        tracker = FootPointTracker(curve, 0.3, predict=predict)
        k = np.arange(500)
        u = 0.3 + 1e-4 * k + 2e-3 * np.sin(k / 40.0)
        points, _ = offset_points(curve.curve, u, 1e-5)
        counts = []
        for uk, p in zip(u, points):
            curve.shapes.clear()
            result = tracker.update(p)
            assert abs(result.u - uk) < 1e-9
            assert all(shape == () for shape in curve.shapes)
            counts.append(len(curve.shapes))
        assert max(counts) <= 4
        means[predict] = np.mean(counts)
    assert means[True] < means[False]


@pytest.mark.parametrize('max_iterations, guess', [(0, 0.3), (1, 0.55), (0, None)])
def test_fallback_returns_the_true_foot_point(circle, max_iterations, guess):
    """
    Newton without iterations (or one from the far side) falls back to sampling + Brent.

    The fallback polishes Brent's result with Newton inside its bracket, so the analytic
    tolerance of 1e-12 m still holds.
    """
    p = CENTER + np.array([0.01, 0.03, 0.035])
    distance, foot = circle_oracle(p)
    result = project_point(circle, p, guess, max_iterations=max_iterations)
    assert result.converged_by is FootPointOutcome.FALLBACK
    assert abs(result.distance_m - distance) < 1e-12
    np.testing.assert_allclose(result.point_m, foot, rtol=0, atol=1e-12)


def test_any_parametric_curve_closed_ellipse():
    """
    Projection works on a non-NURBS closed curve, across its seam at 2 pi.

    Points outside the ellipse along its normal: foot point exactly r(u_k), tolerance as above
    scaled by the domain length 2 pi (|du| <= 2 pi 1e-12): 1e-11 in u, 1e-12 m in distance.
    """
    ellipse = Ellipse()
    u = np.array([0.01, 1.0, 2.5, 4.0, 6.27])
    points, _ = offset_points(ellipse, u, 0.02, plane_normal=np.array([0.0, 0.0, -1.0]))
    for uk, p in zip(u, points):
        for guess in (None, uk + 0.3, uk - 0.3):
            result = project_point(ellipse, p, guess, search_window=0.5 if guess else None)
            assert abs(result.u - uk) < 1e-11
            assert abs(result.distance_m - 0.02) < 1e-12


def test_any_parametric_curve_open_helix_and_its_ends():
    """
    Open (non-NURBS) helix: interior foot points exact, points beyond an end clamp to it.

    Inside: offset along the principal normal (towards the axis) by less than the radius of
    curvature. Beyond an end, along the tangent: the end point is the foot point, at exactly
    the offset (rounding only).
    """
    helix = Helix()
    d = helix.derivatives(np.array([2.0, 7.0]), 1)
    for k, uk in enumerate((2.0, 7.0)):
        p = d[0, k] - 0.05 * np.array([math.cos(uk), math.sin(uk), 0.0])
        for guess in (None, uk + 0.2):
            result = project_point(helix, p, guess)
            assert abs(result.u - uk) < 1e-11 and abs(result.distance_m - 0.05) < 1e-12
    ends = helix.derivatives(np.array([helix.u_start, helix.u_end]), 1)
    for k, sign in ((0, -1.0), (1, 1.0)):
        tangent = ends[1, k] / np.linalg.norm(ends[1, k])
        p = ends[0, k] + sign * 0.03 * tangent
        for guess in (None, 6.0, [helix.u_start, helix.u_end][k]):
            result = project_point(helix, p, guess)
            assert result.converged_by is FootPointOutcome.END_POINT
            assert result.u == [helix.u_start, helix.u_end][k]
            assert abs(result.distance_m - 0.03) < 1e-15


def test_window_edge_shift_and_reseed(circle):
    """
    A foot point outside the window is reported as 'window_edge'; the tracker slides to it.

    With no slides allowed the tracker stays at the window edge; with a distance bound it
    re-seeds globally and reports 'reseed'.
    """
    p = circle.point(0.2) + np.array([0.0, 0.002, 0.0])
    distance, _ = circle_oracle(p)
    edge = project_point(circle, p, 0.1, search_window=0.02)
    assert edge.converged_by == 'window_edge' and abs(edge.u - 0.12) < 1e-12
    sliding = FootPointTracker(circle, 0.1, window=0.02)
    result = sliding.update(p)
    assert result.converged_by == 'newton' and abs(result.distance_m - distance) < 1e-12
    stuck = FootPointTracker(circle, 0.1, window=0.02, max_window_shifts=0)
    assert stuck.update(p).converged_by == 'window_edge'
    seeded = FootPointTracker(circle, 0.1, window=0.02, max_window_shifts=0,
                              reseed_distance_m=0.01)
    result = seeded.update(p)
    assert result.converged_by == 'reseed' and abs(result.distance_m - distance) < 1e-12
    assert abs(seeded.u - result.u) == 0.0


def test_tracker_hint_and_reset(circle):
    """u_hint centres the window elsewhere; reset wraps the parameter on a closed curve."""
    p = circle.point(0.6) + np.array([0.001, 0.0, 0.0])
    tracker = FootPointTracker(circle, 0.1, window=0.02, max_window_shifts=0)
    assert abs(tracker.update(p, u_hint=0.59).u - 0.6) < 1e-12
    tracker.reset(1.25)
    assert tracker.u == 0.25
    assert tracker.window == 0.02
    assert FootPointTracker(circle, 0.0).window == pytest.approx(0.02)


def test_foot_point_is_immutable(circle):
    """Results are frozen dataclasses with a read-only point."""
    result = project_point(circle, CENTER + np.array([0.0, 0.06, 0.0]))
    assert isinstance(result, FootPoint)
    with pytest.raises(dataclasses.FrozenInstanceError):
        result.u = 0.0
    with pytest.raises(ValueError, match='read-only'):
        result.point_m[0] = 0.0


@pytest.mark.parametrize('args, kwargs, message', [
    (([0, 0],), {}, r'point_m must be 3 finite coordinates'),
    (([0, np.nan, 0],), {}, r'point_m must be 3 finite coordinates'),
    (([0, 0, 0], math.inf), {}, r'u_guess must be finite, got inf'),
    (([0, 0, 0],), {'search_window': 0.1}, r'search_window needs a u_guess'),
    (([0, 0, 0], 0.5), {'search_window': 0.0}, r'search_window must be finite and > 0, got 0'),
    (([0, 0, 0],), {'tolerance': 0.0}, r'tolerance must be finite and > 0, got 0'),
    (([0, 0, 0],), {'max_iterations': -1}, r'max_iterations must be an integer >= 0, got -1'),
    (([0, 0, 0],), {'samples': 2}, r'samples must be an integer >= 3, got 2'),
])
def test_invalid_projection_input(circle, args, kwargs, message):
    """Bad inputs raise ProjectionError naming the argument and the expected value."""
    with pytest.raises(ProjectionError, match=message):
        project_point(circle, *args, **kwargs)


@pytest.mark.parametrize('kwargs, message', [
    ({'window': -0.1}, r'window must be finite and > 0, got -0\.1'),
    ({'reseed_distance_m': 0.0}, r'reseed_distance_m must be > 0, got 0\.0'),
    ({'max_window_shifts': -1}, r'max_window_shifts must be an integer >= 0, got -1'),
])
def test_invalid_tracker_input(circle, kwargs, message):
    """Bad tracker settings raise ProjectionError."""
    with pytest.raises(ProjectionError, match=message):
        FootPointTracker(circle, 0.0, **kwargs)
    with pytest.raises(ProjectionError, match=r'u must be finite, got nan'):
        FootPointTracker(circle, math.nan)


@pytest.mark.parametrize('kind', ['nurbs', 'exact_lemniscate'])
def test_compiled_newton_equals_the_interpreted_one_bit_for_bit(kind, figure_eight):
    """
    The compiled Newton (curves with a point kernel) and the interpreted one give equal bits.

    Both run the same code; the interpreted one evaluates the curve through its
    ``derivatives`` (the wrapper hides the point kernel). Points around the whole lemniscate,
    off the curve by up to 2 mm, trackers through the seam and the crossing, windowed solves
    from a bad guess and global searches, and solves with no Newton iteration at all (the
    fallback).
    """
    curve = figure_eight if kind == 'nurbs' else exact_lemniscate()
    assert hasattr(curve, 'point_kernel')
    hidden = CountingCurve(curve)
    rng = np.random.default_rng(7)
    u = np.sort(rng.uniform(0.0, 1.0, 300))
    points = curve.derivatives(u, 0)[0] + rng.normal(0.0, 1e-3, (u.size, 3))
    trackers = (FootPointTracker(curve, float(u[0])), FootPointTracker(hidden, float(u[0])))
    solves = 0
    for k, p in enumerate(points):
        results = [tracker.update(p) for tracker in trackers]
        guess = float(u[k]) + 0.01
        for options in ({}, {'u_guess': guess}, {'u_guess': guess, 'search_window': 0.005},
                        {'u_guess': guess, 'max_iterations': 0} if k % 50 == 0 else None):
            if options is not None:
                results += [project_point(target, p, **options) for target in (curve, hidden)]
        for compiled, interpreted in zip(results[0::2], results[1::2]):
            assert compiled.u == interpreted.u
            assert compiled.distance_m == interpreted.distance_m
            assert compiled.iterations == interpreted.iterations
            assert compiled.converged_by == interpreted.converged_by
            np.testing.assert_array_equal(compiled.point_m, interpreted.point_m)
            solves += 1
    # The interpreted path really evaluated the curve: the compiled one did not go through it.
    assert len(hidden.shapes) > 3 * solves


def open_lemniscate_arc() -> NurbsCurve:
    """
    Return an open NURBS: the first 40 % of the lemniscate's control points.

    :return: a curve with ``point_kernel`` whose ends are foot-point candidates.
    """
    closed = lemniscate(316)
    n = 126
    curve = NurbsCurve(3, clamped_uniform_knots(n, 3), closed.control_points[:n])
    assert not curve.is_closed
    return curve


@pytest.mark.parametrize('kind', ['nurbs', 'exact_lemniscate', 'open_nurbs'])
@pytest.mark.parametrize('options', [{}, {'max_iterations': 0}, {'reseed_distance_m': 5e-4},
                                     {'predict': False, 'window': 0.004}])
def test_update_many_equals_one_interpreted_update_per_point(kind, options, figure_eight):
    """
    ``update_many`` gives the bits of one ``update`` per point on the interpreted path.

    The reference tracker follows the same curve behind a wrapper that hides its point kernel,
    so each of its updates runs the general path in Python. The points go around the curve in
    random steps (some beyond the window: shifts), off it by up to a few mm, with one far
    point (a re-seed or a fallback) and, on the open arc, both ends; the options force the
    fallback, re-seeds and a narrow window. Two calls continue each other.
    """
    curve = {'nurbs': figure_eight, 'exact_lemniscate': exact_lemniscate(),
             'open_nurbs': open_lemniscate_arc()}[kind]
    rng = np.random.default_rng(11)
    u = np.sort(rng.uniform(curve.u_start, curve.u_end, 400))
    points = curve.derivatives(u, 0)[0] + rng.normal(0.0, 1e-3, (u.size, 3))
    points[200] += 0.05
    batch = FootPointTracker(curve, float(u[0]), **options)
    reference = FootPointTracker(CountingCurve(curve), float(u[0]), **options)
    first, second = batch.update_many(points[:250]), batch.update_many(points[250:])
    expected = [reference.update(p) for p in points]
    np.testing.assert_array_equal(np.concatenate((first.u, second.u)), [f.u for f in expected])
    np.testing.assert_array_equal(np.concatenate((first.distance_m, second.distance_m)),
                                  [f.distance_m for f in expected])
    np.testing.assert_array_equal(np.concatenate((first.point_m, second.point_m)),
                                  [f.point_m for f in expected])
    assert batch.u == reference.u
    # The state carried on is the same too: the next single update agrees.
    later = points[-1] + 1e-4
    after, after_reference = batch.update(later), reference.update(later)
    assert (after.u, after.distance_m, after.iterations, after.converged_by) == (
        after_reference.u, after_reference.distance_m, after_reference.iterations,
        after_reference.converged_by)
    np.testing.assert_array_equal(after.point_m, after_reference.point_m)
    outcomes = {f.converged_by for f in expected}
    assert FootPointOutcome.NEWTON in outcomes or options.get('max_iterations') == 0
    assert len(outcomes) > 1, 'the points must take the general path too'


def test_update_many_runs_compiled_and_refuses_bad_points(figure_eight, monkeypatch):
    """
    A smooth sequence is tracked without a Python curve evaluation; bad input changes nothing.

    The curve's ``derivatives`` is replaced by one that fails: the compiled loop never calls
    it, the general path would. Points that are not (n, 3) finite coordinates are refused, and
    the tracker then continues as if they had not been passed.
    """
    u = np.linspace(0.3, 0.35, 200)
    points, on_curve = offset_points(figure_eight, u, 1e-5)
    expected = FootPointTracker(figure_eight, 0.3).update_many(points)
    tracker = FootPointTracker(figure_eight, 0.3)

    def no_python_evaluation(*args, **kwargs):
        raise AssertionError('the general path evaluated the curve')

    monkeypatch.setattr(figure_eight, 'derivatives', no_python_evaluation)
    bad = points.copy()
    bad[7, 1] = math.nan
    for value, message in ((bad, r'points_m\[7\] must be 3 finite coordinates'),
                           (points[:, :2], r'must have shape \(n, 3\), got \(200, 2\)'),
                           (points[0], r'must have shape \(n, 3\), got \(3,\)')):
        with pytest.raises(ProjectionError, match=message):
            tracker.update_many(value)
    tracked = tracker.update_many(points)
    np.testing.assert_array_equal(tracked.u, expected.u)
    np.testing.assert_allclose(tracked.point_m, on_curve, rtol=0, atol=1e-12)
    assert abs(tracker.update(points[-1]).u - tracked.u[-1]) < 1e-9
