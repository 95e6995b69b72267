"""
Tests of the tracking / contour error measures (sr4c_contour.core.geometry.contour_error).

Oracles: the exact line distance of Eq. 1, the analytic distance to a circle, and a brute-force
dense-sampling distance to the lemniscate that shares no code with the projection.
"""

import math

import numpy as np
import pytest

from sr4c_contour.core.geometry.contour_error import (contour_components, contour_error_local,
                                                      contour_error_vector, ContourErrorInputError,
                                                      ContourErrorSample, evaluate_contour_error,
                                                      osculating_circle_estimate,
                                                      osculating_in_plane_offset,
                                                      tangent_contour_estimate, tracking_error,
                                                      true_contour_error)
from sr4c_contour.core.geometry.local_frame import local_frame, LocalFrameTracker, plane_normal_of
from sr4c_contour.core.geometry.nurbs import NurbsCurve
from sr4c_contour.core.geometry.paths import lemniscate_nurbs
from sr4c_contour.core.geometry.projection import FootPointTracker

EPS = np.finfo(float).eps


class Line:
    """r(u) = p1 + u (p2 - p1) on [0, 1]."""

    def __init__(self, p1, p2):
        """Store the end points."""
        self.p1, self.s = np.asarray(p1, float), np.subtract(p2, p1).astype(float)

    u_start, u_end, is_closed = 0.0, 1.0, False

    def derivatives(self, u, max_order=2):
        """Evaluate r, r' = s, r'' = r''' = 0."""
        u = np.asarray(u, dtype=float)
        out = np.zeros((max_order + 1,) + u.shape + (3,))
        out[0] = self.p1 + u[..., None] * self.s
        if max_order >= 1:
            out[1] = self.s
        return out


class Circle:
    """r(u) = c + R (cos u p + sin u q), counter-clockwise about p x q."""

    def __init__(self, center_m, radius_m, p, q):
        """Store centre, radius and the orthonormal in-plane axes p, q."""
        self.c, self.r = np.asarray(center_m, float), float(radius_m)
        self.p, self.q = np.asarray(p, float), np.asarray(q, float)

    u_start, u_end, is_closed = 0.0, 2 * math.pi, True

    def derivatives(self, u, max_order=2):
        """Evaluate r^(k) analytically."""
        u = np.asarray(u, dtype=float)
        out = np.zeros((max_order + 1,) + u.shape + (3,))
        for k in range(max_order + 1):
            phase = u + k * math.pi / 2
            out[k] = self.r * (np.cos(phase)[..., None] * self.p
                               + np.sin(phase)[..., None] * self.q)
        out[0] += self.c
        return out

    def distance(self, x) -> float:
        """Return the analytic distance from x to the circle, sqrt(z^2 + (rho - R)^2)."""
        v = np.asarray(x, float) - self.c
        normal = np.cross(self.p, self.q)
        z = v @ normal
        rho = np.linalg.norm(v - z * normal)
        return math.hypot(z, rho - self.r)


class Lemniscate:
    """Bernoulli's lemniscate at x = x_m (same as in test_local_frame, analytic derivatives)."""

    def __init__(self, a_m: float = 0.1, x_m: float = 0.42, z0_m: float = 0.715):
        """Store the half-width and the plane."""
        self.a = a_m
        self.origin = np.array([x_m, 0.0, z0_m])

    u_start, u_end, is_closed = 0.0, 2 * math.pi, True

    def derivatives(self, u, max_order=2):
        """Evaluate r^(k) by the exact quotient rule f = g / h."""
        t = np.asarray(u, dtype=float)
        s, c, s2, c2 = np.sin(t), np.cos(t), np.sin(2 * t), np.cos(2 * t)
        a = self.a
        h = [1 + s * s, s2, 2 * c2, -4 * s2]
        out = np.zeros((max_order + 1,) + t.shape + (3,))
        for axis, g in ((1, [a * c, -a * s, -a * c, a * s]),
                        (2, [0.5 * a * s2, a * c2, -2 * a * s2, -4 * a * c2])):
            f = []
            for k in range(max_order + 1):
                f.append((g[k] - sum(math.comb(k, i) * f[i] * h[k - i] for i in range(k)))
                         / h[0])
                out[k, ..., axis] = f[k]
        out[0] += self.origin
        return out


def brute_force_distance(curve, x, u_lo: float, u_hi: float, samples: int = 2001,
                         levels: int = 4) -> 'tuple[float, float]':
    """
    Return (distance, u) of the closest point of curve(u), u in [u_lo, u_hi], by zoomed sampling.

    Each level samples the bracket around the previous best sample, so after 4 levels of 2001
    samples over 0.8 rad the parameter spacing is ~1e-13 rad (~1e-14 m of arc on the
    lemniscate): the distance is exact to rounding (~1e-16 m). Independent of projection.py.
    """
    x = np.asarray(x, float)
    lo, hi = u_lo, u_hi
    for _ in range(levels):
        us = np.linspace(lo, hi, samples)
        d = np.linalg.norm(curve.derivatives(us, 0)[0] - x, axis=1)
        i = int(np.argmin(d))
        lo, hi = us[max(i - 1, 0)], us[min(i + 1, samples - 1)]
    return float(d[i]), float(us[i])


def random_rotation(rng) -> np.ndarray:
    """Return a random proper rotation matrix."""
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q *= np.sign(np.diag(r))
    return q * np.linalg.det(q)


def test_tracking_error_is_actual_minus_desired():
    """E = X - X_d (Section 3 convention), element-wise and broadcast."""
    np.testing.assert_array_equal(tracking_error([1.0, 2.0, 3.0], [0.5, 2.5, 3.0]),
                                  [0.5, -0.5, 0.0])
    xs = np.arange(6.0).reshape(2, 3)
    np.testing.assert_array_equal(tracking_error(xs, [1.0, 1.0, 1.0]), xs - 1.0)
    with pytest.raises(ContourErrorInputError, match='shape'):
        tracking_error([1.0, 2.0], [0.0, 0.0])
    with pytest.raises(ContourErrorInputError, match='finite'):
        tracking_error([1.0, np.inf, 0.0], [0.0, 0.0, 0.0])


def eq1_line_distance(p, p1, p2) -> float:
    """Return the exact distance of p to the line p1 p2: |(P - P1) x (P2 - P1)| / |P2 - P1|."""
    s = np.subtract(p2, p1)
    return float(np.linalg.norm(np.cross(np.subtract(p, p1), s)) / np.linalg.norm(s))


def test_tangent_estimate_is_exact_on_a_straight_line():
    """On a line the tangent estimate is Eq. 1's exact distance, and equals hypot(eps_b, eps_n)."""
    # Dyadic coordinates with few significant bits: D = P1 + s / 2 and e = P - D are exact, so
    # both sides compute the same exact cross product and differ only in the final norm and
    # division (a few ulps): 1e-15 relative.
    p1 = np.array([0.25, -0.5, 0.125])
    p2 = np.array([0.75, -0.25, -0.625])
    line = Line(p1, p2)
    d = line.derivatives(0.5, 3)
    frame = local_frame(d[1], d[2], d[3])
    for offset in ([0.0625, 0.03125, -0.5], [1e-3, -2.5e-4, 3.0], [-0.375, 0.5, 0.25]):
        x = d[0] + np.array(offset)
        e = tracking_error(x, d[0])
        exact = eq1_line_distance(x, p1, p2)
        assert tangent_contour_estimate(e, d[1]) == pytest.approx(exact, rel=1e-15, abs=0)
        assert tangent_contour_estimate(e, frame.tangent) == pytest.approx(exact, rel=1e-15)
        eps = contour_components(frame, e)
        # eps = T e has rounding ~3 eps |e| per component; relative to the distance that is
        # 3 eps |e| / d, at most ~1e-14 for these offsets (|e| / d <= 15).
        assert contour_error_local(eps) == pytest.approx(exact, rel=1e-14)
        assert osculating_circle_estimate(e, frame) == pytest.approx(exact, rel=1e-14)
    # Generic coordinates: D = P1 + lam s rounds by ~eps |D| (|D| ~ 1 m), which moves the
    # distance by that much: |est - exact| <= 8 eps (|P| + |D|), with d down to 1 um.
    rng = np.random.default_rng(11)
    for _ in range(200):
        p1, p2 = rng.uniform(-1.0, 1.0, size=(2, 3))
        line = Line(p1, p2)
        lam = rng.uniform(0.0, 1.0)
        dd = line.derivatives(lam, 2)
        x = dd[0] + 10.0 ** rng.uniform(-6, -2) * rng.normal(size=3)
        exact = eq1_line_distance(x, p1, p2)
        bound = 8 * EPS * (np.linalg.norm(x) + np.linalg.norm(dd[0]))
        e = tracking_error(x, dd[0])
        assert abs(tangent_contour_estimate(e, dd[1]) - exact) <= bound
        frame = local_frame(dd[1], dd[2])
        assert abs(contour_error_local(contour_components(frame, e)) - exact) <= bound
        # The printed Eq. 7, |e| sqrt(1 - (e.s)^2 / (|e|^2 |s|^2)), is the same quantity; it
        # loses ~eps |e|^2 / d^2 to cancellation, fine for |e| / d < 1e3.
        cos2 = (e @ dd[1]) ** 2 / ((e @ e) * (dd[1] @ dd[1]))
        if np.linalg.norm(e) < 1e3 * exact:
            printed = np.linalg.norm(e) * math.sqrt(max(1.0 - cos2, 0.0))
            assert printed == pytest.approx(exact, rel=1e-9)


def test_contour_error_vector_is_the_part_of_e_orthogonal_to_t():
    """eps_b b + eps_n n = e - (e.t) t, orthogonal to t, with length hypot(eps_b, eps_n)."""
    rng = np.random.default_rng(2)
    for _ in range(50):
        frame = local_frame(rng.normal(size=3), rng.normal(size=3))
        e = rng.normal(scale=1e-3, size=3)
        eps = contour_components(frame, e)
        vec = contour_error_vector(frame, e)
        np.testing.assert_allclose(vec, eps[0] * frame.binormal + eps[1] * frame.normal,
                                   rtol=0, atol=1e-18)
        np.testing.assert_allclose(vec, e - (e @ frame.tangent) * frame.tangent, atol=1e-18)
        assert abs(vec @ frame.tangent) < 1e-18
        assert np.linalg.norm(vec) == pytest.approx(contour_error_local(eps), rel=1e-13)
        # e = T^T eps (Eq. 11 for the 3-D frame).
        np.testing.assert_allclose(frame.to_world(eps), e, atol=1e-18)
    many = rng.normal(size=(4, 3))
    assert contour_error_local(contour_components(frame, many)).shape == (4,)


def make_circle(rng, radius_m=0.05):
    """Return a circle with a random centre and a random orientation of its plane."""
    rot = random_rotation(rng)
    return Circle(rng.uniform(-1, 1, 3), radius_m, rot[:, 0], rot[:, 1])


@pytest.mark.parametrize('mode', ['frenet', 'plane+', 'plane-'])
def test_osculating_estimate_is_exact_on_a_circle(mode):
    """On a circle the osculating circle is the circle: exact at any tracking error size."""
    rng = np.random.default_rng(4)
    circle = make_circle(rng)
    normal = np.cross(circle.p, circle.q)
    plane_normal = {'frenet': None, 'plane+': normal, 'plane-': -normal}[mode]
    for u in rng.uniform(0, 2 * math.pi, 10):
        d = circle.derivatives(u, 3)
        frame = local_frame(d[1], d[2], d[3], plane_normal=plane_normal)
        # plane- puts n outwards: kappa = -1/R, and the centre is still D + n / kappa.
        assert frame.curvature_per_m == pytest.approx(
            -1 / circle.r if mode == 'plane-' else 1 / circle.r, rel=1e-14)
        np.testing.assert_allclose(d[0] + frame.normal / frame.curvature_per_m, circle.c,
                                   atol=1e-15)
        for size in (1e-9, 1e-6, 1e-4, 1e-2, 0.5, 1.0, 3.0):
            for out_of_plane in (0.0, 0.3):
                direction = rng.normal(size=3)
                direction -= (1.0 - out_of_plane) * (direction @ normal) * normal
                x = d[0] + size * circle.r * direction / np.linalg.norm(direction)
                exact = circle.distance(x)
                estimate = osculating_circle_estimate(tracking_error(x, d[0]), frame)
                # Rounding: D and c carry ~eps |c| (|c| <= 1.7 m), the oracle's rho - R and the
                # estimate ~eps (R + |e|); 1e-15 m + 1e-13 |e| bounds both (and is 1e-12
                # relative or better for every |e| >= 1e-3 R).
                tol = 1e-15 + 1e-13 * size * circle.r
                assert abs(estimate - exact) <= tol, (size, estimate, exact)
    # The centre itself is at distance R (the formula has no singularity there).
    frame = local_frame(*circle.derivatives(0.0, 3)[1:], plane_normal=plane_normal)
    centre_error = tracking_error(circle.c, circle.derivatives(0.0, 0)[0])
    assert osculating_circle_estimate(centre_error, frame) == pytest.approx(circle.r, rel=1e-14)


def test_tangent_estimate_error_is_order_kappa_e_squared_on_a_circle():
    """Tangent estimate error ~ kappa eps_t^2 / 2: it drops 4x when e is halved."""
    rng = np.random.default_rng(8)
    circle = make_circle(rng)
    kappa = 1 / circle.r
    for u in (0.3, 2.0, 4.5):
        d = circle.derivatives(u, 3)
        frame = local_frame(d[1], d[2], d[3])
        # Inside, ahead, slightly off-plane: eps_n, eps_t, eps_b all non-zero.
        direction = frame.to_world([0.2, 0.6, 0.77])
        errors, leading = [], []
        for h in circle.r * np.array([1e-2, 5e-3, 2.5e-3, 1.25e-3, 6.25e-4]):
            e = h * direction
            eps = frame.to_local(e)
            exact = circle.distance(d[0] + e)
            errors.append(tangent_contour_estimate(e, frame.tangent) - exact)
            # Expansion of sqrt(eps_b^2 + (eps_n - kappa eps_t^2 / 2)^2) around kappa = 0.
            leading.append(kappa * eps[2] ** 2 / 2 * eps[1] / math.hypot(eps[0], eps[1]))
        errors = np.array(errors)
        # The next term is O(kappa h) <= 1e-2 relative (observed 0.6 % at the largest h): the
        # ratio of successive errors is 4, and the error its leading term, to within 1 %.
        np.testing.assert_allclose(errors[:-1] / errors[1:], 4.0, rtol=0.01)
        np.testing.assert_allclose(errors, leading, rtol=0.01)


def test_osculating_offset_forms_agree_and_are_continuous_at_zero_curvature():
    """The cancellation-free delta_n equals 1/k - sign(k) sqrt(...) and tends to eps_n at k=0."""
    rng = np.random.default_rng(9)
    for _ in range(100):
        eps = rng.normal(scale=1e-3, size=3)
        kappa = rng.choice([-1, 1]) * 10.0 ** rng.uniform(-1, 2)
        direct = 1 / kappa - math.copysign(1.0, kappa) * math.hypot(eps[2], eps[1] - 1 / kappa)
        # The direct form loses ~eps / kappa absolute (<= 2e-15 m for kappa >= 0.1 /m).
        assert osculating_in_plane_offset(eps, kappa) == pytest.approx(direct, abs=1e-14)
        # Reversing n (and so the sign of kappa and eps_n) reverses the offset.
        flipped = eps * [1, -1, 1]
        assert osculating_in_plane_offset(flipped, -kappa) == pytest.approx(
            -osculating_in_plane_offset(eps, kappa), rel=1e-15, abs=1e-20)
        for tiny in (1e-300, -1e-300, 0.0):
            assert osculating_in_plane_offset(eps, tiny) == eps[1]


LEMNISCATE_POINTS = [0.4, 1.0, 2.2, 4.0, 5.5]


@pytest.mark.parametrize('u_d', LEMNISCATE_POINTS + [math.pi / 2])
def test_estimates_converge_to_true_contour_error_on_lemniscate(u_d):
    """
    Both estimates converge to the brute-force distance as the tracking error shrinks.

    Away from the crossing: tangent error O(kappa |e|^2) (ratio 4 per halving), osculating
    error O(kappa' |e|^3) (ratio 8), osculating always the better one. At the crossing
    (kappa = 0) the two estimates coincide.
    """
    curve = Lemniscate()
    d = curve.derivatives(u_d, 3)
    frame = local_frame(d[1], d[2], d[3], plane_normal=[1.0, 0.0, 0.0])
    direction = frame.to_world(np.array([0.3, 0.6, -0.74]))
    hs = 2e-3 * 0.5 ** np.arange(5)
    tangent_errors, osculating_errors = [], []
    for h in hs:
        x = d[0] + h * direction
        e = tracking_error(x, d[0])
        # Window +-0.4 rad along the current branch: at the crossing the other branch (u + pi)
        # also passes through D and is not what a local estimate approximates.
        exact, _ = brute_force_distance(curve, x, u_d - 0.4, u_d + 0.4)
        tangent_errors.append(abs(tangent_contour_estimate(e, frame.tangent) - exact))
        osculating_errors.append(abs(osculating_circle_estimate(e, frame) - exact))
        assert osculating_errors[-1] <= tangent_errors[-1] + 1e-16
    tangent_errors, osculating_errors = np.array(tangent_errors), np.array(osculating_errors)
    # Leading tangent error kappa eps_t^2 / 2 <= kappa_max h^2 / 2, kappa_max = 3 / a = 30 /m
    # (at the tips); 10 % slack for the O(kappa h) <= 0.06 higher-order terms. Relative to
    # |e| = h that is <= 3 % at h = 2 mm and 0.2 % at 125 um: the estimate converges.
    assert np.all(tangent_errors <= 1.1 * 0.5 * (3 / curve.a) * hs ** 2)
    if u_d == math.pi / 2:
        # kappa = 0: osculating and tangent estimates coincide (delta_n = eps_n), both third
        # order.
        np.testing.assert_allclose(osculating_errors, tangent_errors, rtol=1e-6, atol=1e-16)
        np.testing.assert_allclose(tangent_errors[:-1] / tangent_errors[1:], 8.0, rtol=0.01)
        return
    # Observed deviations of the ratios from 4 and 8 are <= 1.7 % and 4 % at the largest h,
    # shrinking linearly with h as an O(kappa h) correction should; 2.5 % and 5 % bound them.
    np.testing.assert_allclose(tangent_errors[:-1] / tangent_errors[1:], 4.0, rtol=0.025)
    np.testing.assert_allclose(osculating_errors[:-1] / osculating_errors[1:], 8.0, rtol=0.05)
    # One order better: at h = 2 mm already < 2 % of the tangent error (observed <= 1.2 %).
    assert np.all(osculating_errors < 0.02 * tangent_errors)


def test_brute_force_oracle_finds_the_global_distance_away_from_the_crossing():
    """The windowed oracle agrees with a global search where the branch choice is unambiguous."""
    curve = Lemniscate()
    for u_d in LEMNISCATE_POINTS:
        x = curve.derivatives(u_d, 0)[0] + np.array([1e-3, -2e-3, 1.5e-3])
        local, u_local = brute_force_distance(curve, x, u_d - 0.4, u_d + 0.4)
        global_, u_global = brute_force_distance(curve, x, 0.0, 2 * math.pi, samples=20001)
        assert local == pytest.approx(global_, abs=1e-15)
        # d(u) is flat at its minimum: d ~ d0 + c du^2 / 2 with c ~ |r'|^2 / d0 ~ 4 m/rad^2, so
        # rounding of ~1e-16 m in d leaves u undetermined by sqrt(2e-16 / c) ~ 1e-8 rad.
        assert abs(u_local - u_global) < 3e-8


def test_true_contour_error_uses_projection():
    """true_contour_error returns the foot point; its distance equals the oracles."""
    curve = Lemniscate()
    tracker = FootPointTracker(curve, u_initial=LEMNISCATE_POINTS[0])
    for u_d in LEMNISCATE_POINTS:
        x = curve.derivatives(u_d + 0.01, 0)[0] + np.array([2e-4, 1e-3, -5e-4])
        exact, u_exact = brute_force_distance(curve, x, u_d - 0.4, u_d + 0.4)
        # Global projection of a point 1 mm from the path, and the branch tracker restarted at
        # u_d: the foot point is where the brute force says, to the projection tolerance
        # (1e-12 of the period in u, so ~1e-13 m in distance, which is second order).
        for foot in (true_contour_error(curve, x), true_contour_error(curve, x, u_hint=u_d)):
            assert foot.distance_m == pytest.approx(exact, abs=1e-12)
            # u only to ~1e-8 rad: the oracle's distance is flat in u at the minimum.
            assert foot.u == pytest.approx(u_exact, abs=3e-8)
        tracker.reset(u_d)
        foot = true_contour_error(tracker, x)
        assert foot.distance_m == pytest.approx(exact, abs=1e-12)
        np.testing.assert_allclose(foot.point_m, curve.derivatives(foot.u, 0)[0], atol=1e-15)
    circle = make_circle(np.random.default_rng(6))
    x = circle.c + 0.3 * circle.r * circle.p + 0.01 * np.cross(circle.p, circle.q)
    assert true_contour_error(circle, x).distance_m == pytest.approx(circle.distance(x),
                                                                     abs=1e-14)
    with pytest.raises(ContourErrorInputError, match='FootPointTracker or a ParametricCurve'):
        true_contour_error(object(), x)
    with pytest.raises(ContourErrorInputError, match=r'shape \(3,\)'):
        true_contour_error(circle, [x, x])


def test_evaluate_contour_error_bundles_consistent_values():
    """The sample's fields agree with the individual functions and the oracle."""
    curve = Lemniscate()
    points = curve.derivatives(np.linspace(0, 2 * math.pi, 64, endpoint=False), 0)[0]
    frame_tracker = LocalFrameTracker(plane_normal=plane_normal_of(points))
    us = np.linspace(0.0, 2 * math.pi, 400, endpoint=False)
    foot_tracker = FootPointTracker(curve, u_initial=0.0)
    rng = np.random.default_rng(10)
    previous_n = None
    for u in us:
        x_d = curve.derivatives(u, 0)[0]
        # A lagging robot: 0.5 mm behind along the path, 0.2 mm off it, a little out of plane.
        x = curve.derivatives(u - 0.005, 0)[0] + rng.normal(scale=2e-4, size=3)
        sample = evaluate_contour_error(curve, u, x_d, x, frame_tracker, foot_tracker)
        assert isinstance(sample, ContourErrorSample)
        np.testing.assert_array_equal(sample.e_m, x - x_d)
        np.testing.assert_allclose(sample.eps_m, sample.frame.to_local(sample.e_m), atol=0)
        assert sample.tangent_estimate_m == pytest.approx(
            tangent_contour_estimate(sample.e_m, sample.frame.tangent), rel=1e-12)
        assert sample.osculating_estimate_m == osculating_circle_estimate(sample.e_m,
                                                                          sample.frame)
        np.testing.assert_allclose(sample.contour_vector_m,
                                   contour_error_vector(sample.frame, sample.e_m), atol=1e-18)
        exact, u_exact = brute_force_distance(curve, x, u - 0.4, u + 0.4)
        assert sample.true_error_m == pytest.approx(exact, abs=1e-12)
        # |e| <= ~1 mm: the osculating estimate is within O(kappa' |e|^3) ~ 1e-7 m of the truth.
        assert abs(sample.osculating_estimate_m - exact) < 2e-7
        if previous_n is not None:
            assert np.linalg.norm(sample.frame.normal - previous_n) < 0.05
        previous_n = sample.frame.normal
    bare = evaluate_contour_error(curve, 1.0, None, x, LocalFrameTracker())
    assert bare.true_error_m is None and bare.foot_u is None
    np.testing.assert_array_equal(bare.x_desired_m, curve.derivatives(1.0, 0)[0])
    with pytest.raises(ValueError):
        bare.e_m[0] = 1.0


def test_zero_tangent_and_bad_shapes_are_rejected():
    """Specific ContourErrorInputError (a ValueError) naming the problem."""
    assert issubclass(ContourErrorInputError, ValueError)
    with pytest.raises(ContourErrorInputError, match='non-zero'):
        tangent_contour_estimate([1e-3, 0, 0], [0.0, 0.0, 0.0])
    with pytest.raises(ContourErrorInputError, match=r'shape'):
        tangent_contour_estimate([[1e-3, 0, 0]], [1.0, 0.0, 0.0])
    with pytest.raises(ContourErrorInputError, match='curvature_per_m'):
        osculating_in_plane_offset([0, 0, 0], math.nan)


def test_osculating_estimate_is_exact_on_the_rational_nurbs_circle():
    """NurbsCurve.circle is an exact circle: osculating estimate and projection are exact."""
    center, radius = np.array([0.42, -0.03, 0.7]), 0.08
    normal = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    circle = NurbsCurve.circle(center, radius, normal)
    plane = plane_normal_of(circle.control_points)
    np.testing.assert_allclose(abs(plane @ normal), 1.0, atol=1e-14)
    rng = np.random.default_rng(12)

    def exact(x):
        v = x - center
        z = v @ normal
        return math.hypot(z, np.linalg.norm(v - z * normal) - radius)

    for tracker in (LocalFrameTracker(plane_normal=plane), LocalFrameTracker()):
        for u in np.linspace(0.0, 1.0, 41):  # knots at quarters included
            d = circle.derivatives(u, 3)
            frame = tracker.update(d[1], d[2], d[3])
            # Rational derivatives of an exact circle: kappa = 1/R to rounding (~1e-14).
            assert abs(frame.curvature_per_m) == pytest.approx(1 / radius, rel=1e-12)
            for size in (1e-7, 1e-4, 1e-2, 0.3, 2.0):
                x = d[0] + size * radius * rng.normal(size=3)
                estimate = osculating_circle_estimate(tracking_error(x, d[0]), frame)
                # As for the analytic circle, plus the NURBS point's rounding (~eps |c|).
                assert abs(estimate - exact(x)) <= 1e-15 + 1e-12 * size * radius
    x = center + 0.9 * radius * np.cross(normal, [1.0, 0.0, 0.0]) + 2e-3 * normal
    foot = true_contour_error(circle, x)
    assert foot.distance_m == pytest.approx(exact(x), abs=1e-14)


def test_evaluate_contour_error_on_the_paper_nurbs_through_the_crossing():
    """
    The commanded NURBS, sampled along a loop with a lagging, noisy actual point.

    The foot tracker's true error matches the brute-force distance on the NURBS; both
    estimates stay close to it; the frame does not jump at the two inflections.
    """
    curve = lemniscate_nurbs()
    frame_tracker = LocalFrameTracker(plane_normal=plane_normal_of(curve.control_points))
    foot_tracker = FootPointTracker(curve, u_initial=0.0)
    rng = np.random.default_rng(13)
    us = np.linspace(0.0, 1.0, 301)
    previous = None
    tangent_errors, osculating_errors = [], []
    for u in us:
        x_d = curve.derivatives(u, 0)[0]
        # 0.3-1 mm of lag along the path (|r'| ~ 0.5-1.9 m per unit u), 50 um of noise.
        x = curve.derivatives(u - 5e-4, 0)[0] + rng.normal(scale=5e-5, size=3)
        sample = evaluate_contour_error(curve, u, x_d, x, frame_tracker, foot_tracker)
        exact, _ = brute_force_distance(curve, x, u - 0.05, u + 0.05)
        assert sample.true_error_m == pytest.approx(exact, abs=1e-12)
        tangent_errors.append(abs(sample.tangent_estimate_m - exact))
        osculating_errors.append(abs(sample.osculating_estimate_m - exact))
        if previous is not None:
            # |dn| <= kappa_max |r'| du ~ 34 * 1.9 / 300 ~ 0.2; a flip would be 2.
            assert np.linalg.norm(sample.frame.normal - previous.normal) < 0.3
        previous = sample.frame
    tangent_errors, osculating_errors = np.array(tangent_errors), np.array(osculating_errors)
    # |e| <= ~1 mm, kappa <= 34 /m: tangent error <= kappa |e|^2 / 2 ~ 1.7e-5 m (observed
    # <= 3.6e-6 m). The osculating estimate is never worse here.
    assert tangent_errors.max() < 2e-5
    assert np.all(osculating_errors <= tangent_errors + 1e-12)
    # Away from the clamped ends it is three orders better (observed <= 1.8e-9 m against
    # 2.2e-6 m). Within 2 % of u from the ends the clamped knots make the parametric speed spike
    # and the curvature change fast (24 -> 10 /m), so kappa' |e|^3 is large: observed 3.8e-7 m,
    # a tenth of the tangent error there.
    interior = (us > 0.02) & (us < 0.98)
    assert osculating_errors[interior].max() < 1e-8
    assert osculating_errors.max() < 0.2 * tangent_errors.max()
