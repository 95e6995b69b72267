"""
Tests of the local task frame (sr4c_contour.core.geometry.local_frame).

The test curves below implement the ParametricCurve protocol with analytic derivatives, so the
frame can be checked against closed-form results (helix Frenet frame, lemniscate curvature
3 rho / a^2, the planar Eqs. 13-14 with the Eq. 13 misprint corrected).
"""

import copy
import dataclasses
import math
import re

import numpy as np
import pytest

from sr4c_contour.core.geometry.curve import ParametricCurve
from sr4c_contour.core.geometry.lemniscate import lemniscate_nurbs
from sr4c_contour.core.geometry.local_frame import (
    DegenerateTangentError, LocalFrame, LocalFrameError, PlaneNormalError, SOURCE_ARBITRARY,
    SOURCE_FRENET, SOURCE_PLANE, SOURCE_PREVIOUS)
from sr4c_contour.core.geometry.local_frame_rules import local_frame
from sr4c_contour.core.geometry.local_frame_tracker import LocalFrameTracker
from sr4c_contour.core.geometry.plane_normal import plane_normal_of
from sr4c_contour.core.geometry.quintic_paths import RestToRestQuinticPath
from sr4c_contour.core.geometry.via_points import via_points

EPS = np.finfo(float).eps
# Orthonormality of a frame built from a few cross products and one normalisation: each entry
# carries a few ulps of rounding; 1e-14 (~45 ulp) is a bound that still catches any real error
# (a wrong sign or a missing normalisation is O(1)).
ORTHO_TOL = 1e-14


class Lemniscate:
    """Bernoulli's lemniscate y = a cos t / (1 + sin^2 t), z = a sin t cos t / (1 + sin^2 t)."""

    def __init__(self, a_m: float = 0.1, x_m: float = 0.42, z0_m: float = 0.715):
        """Store the half-width a and the plane x = x_m."""
        self.a = a_m
        self.origin = np.array([x_m, 0.0, z0_m])

    u_start = 0.0
    u_end = 2.0 * math.pi
    is_closed = True

    def derivatives(self, u, max_order=2):
        """Evaluate r^(k), k <= max_order, by the exact quotient rule f = g / h."""
        t = np.asarray(u, dtype=float)
        s, c = np.sin(t), np.cos(t)
        s2, c2 = np.sin(2 * t), np.cos(2 * t)
        a = self.a
        h = [1 + s * s, s2, 2 * c2, -4 * s2]
        g_y = [a * c, -a * s, -a * c, a * s]
        g_z = [0.5 * a * s2, a * c2, -2 * a * s2, -4 * a * c2]
        out = np.zeros((max_order + 1,) + t.shape + (3,))
        for axis, g in ((1, g_y), (2, g_z)):
            f = []
            for k in range(max_order + 1):
                acc = g[k] - sum(math.comb(k, i) * f[i] * h[k - i] for i in range(k))
                f.append(acc / h[0])
            for k in range(max_order + 1):
                out[k, ..., axis] = f[k]
        out[0] += self.origin
        return out


class Helix:
    """r = (R cos u, R sin u, c u): constant curvature R / (R^2 + c^2), non-planar."""

    def __init__(self, radius_m: float = 0.05, pitch_m: float = 0.02):
        """Store radius R and rise per radian c."""
        self.r, self.c = radius_m, pitch_m

    u_start, u_end, is_closed = 0.0, 4 * math.pi, False

    def derivatives(self, u, max_order=2):
        """Evaluate r^(k) analytically."""
        t = np.asarray(u, dtype=float)
        out = np.zeros((max_order + 1,) + t.shape + (3,))
        for k in range(max_order + 1):
            # d^k/du^k cos u = cos(u + k pi/2), same for sin.
            out[k, ..., 0] = self.r * np.cos(t + k * math.pi / 2)
            out[k, ..., 1] = self.r * np.sin(t + k * math.pi / 2)
        out[0, ..., 2] = self.c * t
        if max_order >= 1:
            out[1, ..., 2] = self.c
        return out

    def frame(self, u):
        """Return the analytic Frenet (t, n, b, kappa)."""
        s = math.hypot(self.r, self.c)
        t = np.array([-self.r * math.sin(u), self.r * math.cos(u), self.c]) / s
        n = np.array([-math.cos(u), -math.sin(u), 0.0])
        b = np.array([self.c * math.sin(u), -self.c * math.cos(u), self.r]) / s
        return t, n, b, self.r / s ** 2


class RestToRestQuintic:
    """Point-to-point quintics p_k + (p_k+1 - p_k) s(tau / T), s = 10x^3 - 15x^4 + 6x^5."""

    def __init__(self, vias_m, duration_s: float = 0.2):
        """Store the via points; u is time, each segment lasts duration_s."""
        self.vias = np.asarray(vias_m, dtype=float)
        self.duration = duration_s
        self.u_start, self.u_end = 0.0, duration_s * (len(self.vias) - 1)
        self.is_closed = False

    def derivatives(self, u, max_order=2):
        """Evaluate one scalar u (the left segment at a via, except at u = 0)."""
        u = float(np.clip(u, self.u_start, self.u_end))
        k = min(int(u // self.duration), len(self.vias) - 2)
        x = u / self.duration - k
        if k > 0 and x == 0.0:
            k, x = k - 1, 1.0
        delta = self.vias[k + 1] - self.vias[k]
        s = [10 * x**3 - 15 * x**4 + 6 * x**5, 30 * x**2 - 60 * x**3 + 30 * x**4,
             60 * x - 180 * x**2 + 120 * x**3, 60 - 360 * x + 360 * x**2]
        out = np.array([s[j] / self.duration ** j * delta for j in range(max_order + 1)])
        out[0] += self.vias[k]
        return out


def frames_along(curve, us, **tracker_kwargs):
    """Run a LocalFrameTracker along the parameters us; return the list of frames."""
    tracker = LocalFrameTracker(**tracker_kwargs)
    if isinstance(curve, RestToRestQuintic):
        return [tracker.update_from_curve(curve, u) for u in us]
    # One vectorised evaluation instead of one per sample (same values, faster test).
    derivs = curve.derivatives(np.asarray(us), 3)
    return [tracker.update(derivs[1, i], derivs[2, i], derivs[3, i]) for i in range(len(us))]


def assert_orthonormal_right_handed(frames):
    """Check |t| = |n| = |b| = 1, mutual orthogonality and t x n = b for one or many frames."""
    frames = [frames] if isinstance(frames, LocalFrame) else frames
    t = np.array([f.tangent for f in frames])
    n = np.array([f.normal for f in frames])
    b = np.array([f.binormal for f in frames])
    for x, y, expected in ((t, t, 1.0), (n, n, 1.0), (b, b, 1.0),
                           (t, n, 0.0), (n, b, 0.0), (b, t, 0.0)):
        np.testing.assert_allclose(np.einsum('ij,ij->i', x, y), expected, rtol=0,
                                   atol=ORTHO_TOL)
    np.testing.assert_allclose(np.cross(t, n), b, rtol=0, atol=ORTHO_TOL)


def lemniscate_samples(count: int = 4000) -> np.ndarray:
    """Dense parameters on [0, 2 pi) that include both passes through the crossing exactly."""
    us = np.linspace(0.0, 2 * math.pi, count, endpoint=False)
    return np.unique(np.concatenate((us, [math.pi / 2, 3 * math.pi / 2])))


def test_test_curves_implement_protocol_and_match_finite_differences():
    """The analytic test curves are what they claim (oracle for the oracles)."""
    # Central differences have truncation error h^2/6 |r^(k+2)| plus rounding eps |r^(k)| / h.
    # Lemniscate and helix (u in rad, |r^(k)| <= ~10 m): h = 1e-4 gives < 1e-7 m. Quintic
    # (u in s, T = 0.2 s, |r^(5)| = 720 |delta| / T^5 ~ 5e4 m/s^5): h = 1e-6 s gives < 1e-8.
    # 1e-6 absolute is safe and far below the size of any wrong-derivative error.
    for curve, us, h in ((Lemniscate(), np.linspace(0.1, 6.2, 13), 1e-4),
                         (Helix(), np.linspace(0.1, 12.0, 7), 1e-4),
                         (RestToRestQuintic([[0, 0, 0], [0.01, 0.02, 0.0], [0.0, 0.03, 0.01]]),
                          [0.05, 0.13, 0.27, 0.33], 1e-6)):
        assert isinstance(curve, ParametricCurve)
        for u in us:
            d = curve.derivatives(u, 3)
            lo, hi = curve.derivatives(u - h, 3), curve.derivatives(u + h, 3)
            for k in range(3):
                np.testing.assert_allclose((hi[k] - lo[k]) / (2 * h), d[k + 1], rtol=1e-6,
                                           atol=1e-6)


@pytest.mark.parametrize('mode', ['plane', 'frenet'])
def test_frame_orthonormal_and_right_handed_on_lemniscate(mode):
    """Every frame on a dense lemniscate sample, crossing included, is a rotation."""
    curve = Lemniscate()
    us = lemniscate_samples()
    kwargs = {'plane_normal': [1.0, 0.0, 0.0]} if mode == 'plane' else {}
    frames = frames_along(curve, us, **kwargs)
    assert_orthonormal_right_handed(frames)
    d1 = curve.derivatives(us, 1)[1]
    np.testing.assert_allclose([f.tangent for f in frames],
                               d1 / np.linalg.norm(d1, axis=1)[:, None], rtol=0, atol=1e-15)
    for frame in frames:
        np.testing.assert_array_equal(frame.matrix,
                                      np.vstack((frame.binormal, frame.normal, frame.tangent)))
    crossing = [f for u, f in zip(us, frames) if u == math.pi / 2][0]
    # Exactly at the crossing the Frenet binormal is 0/0: the plane normal or the kept
    # previous binormal is used instead.
    assert crossing.source == (SOURCE_PLANE if mode == 'plane' else SOURCE_PREVIOUS)
    assert abs(crossing.curvature_per_m) < 1e-12


def lemniscate_curvature(curve: Lemniscate, u) -> np.ndarray:
    """Return the analytic unsigned curvature 3 rho / a^2 of Bernoulli's lemniscate."""
    rho = np.linalg.norm(curve.derivatives(u, 0)[0] - curve.origin, axis=-1)
    return 3.0 * rho / curve.a ** 2


@pytest.mark.parametrize('mode', ['plane', 'frenet'])
def test_normal_continuous_through_inflection(mode):
    """The normal moves by at most kappa ds per sample: no flip at the lemniscate's crossing."""
    curve = Lemniscate()
    us = lemniscate_samples()
    kwargs = {'plane_normal': [1.0, 0.0, 0.0]} if mode == 'plane' else {}
    frames = frames_along(curve, us, **kwargs)
    normals = np.array([f.normal for f in frames])
    binormals = np.array([f.binormal for f in frames])
    # Frenet-Serret: |dn/ds| = kappa in a plane, so |n_k - n_(k-1)| <= max(kappa |r'|) du.
    # Sampling max(kappa |r'|) on the same grid underestimates its true maximum by O(du^2):
    # 1.1 covers that, while a flip gives |dn| = 2, ~400 times the bound (5e-3 with 4000 samples).
    rate = lemniscate_curvature(curve, us) * np.linalg.norm(curve.derivatives(us, 1)[1],
                                                            axis=-1)
    bound = 1.1 * rate.max() * np.diff(us).max()
    jumps = np.linalg.norm(np.diff(normals, axis=0), axis=1)
    assert jumps.max() <= bound, (jumps.max(), bound)
    assert bound < 0.01
    # Planar path: the binormal never moves (exactly the plane normal up to rounding).
    np.testing.assert_allclose(binormals, np.tile(binormals[0], (len(us), 1)), rtol=0,
                               atol=1e-15)
    assert abs(abs(binormals[0, 0]) - 1.0) < 1e-15


def test_naive_frenet_normal_flips_at_inflection():
    """
    Document why the fallback exists: the paper's Frenet normal (Eq. 18) flips at the crossing.

    Without continuity, b = r' x r'' / |r' x r''| turns from +x to -x (or back) as the
    curvature changes sign, so n jumps by |dn| = 2 between neighbouring samples.
    """
    curve = Lemniscate()
    us = lemniscate_samples()
    kept = frames_along(curve, us)
    derivs = curve.derivatives(us, 3)
    naive = [local_frame(derivs[1, i], derivs[2, i], derivs[3, i]) for i in range(len(us))]

    naive_n = np.array([f.normal for f in naive])
    naive_jumps = np.linalg.norm(np.diff(naive_n, axis=0), axis=1)
    kept_jumps = np.linalg.norm(np.diff(np.array([f.normal for f in kept]), axis=0), axis=1)
    # Two crossings per loop. The flip is within a few ulps of 2; the largest smooth change is
    # below 0.01 (previous test), so 1.9 separates the two cases cleanly.
    flips = np.flatnonzero(naive_jumps > 1.9)
    crossing_index = [int(np.searchsorted(us, v)) for v in (math.pi / 2, 3 * math.pi / 2)]
    assert len(flips) >= 2
    for i in flips:
        assert min(abs(i - c) for c in crossing_index) <= 1
    assert kept_jumps.max() < 0.01
    # Away from the crossing the continuous frame is the Frenet frame up to a sign of (n, b)
    # and the signed curvature carries that sign.
    frenet = np.array([f.source == SOURCE_FRENET for f in naive])
    assert frenet.sum() == len(us) - 2
    signs = np.einsum('ij,ij->i', [f.binormal for f in kept], [f.binormal for f in naive])
    np.testing.assert_allclose(np.abs(signs[frenet]), 1.0, atol=1e-14)
    np.testing.assert_allclose(np.array([f.normal for f in kept])[frenet],
                               signs[frenet, None] * naive_n[frenet], atol=1e-14)
    kappa_kept = np.array([f.curvature_per_m for f in kept])
    kappa_naive = np.array([f.curvature_per_m for f in naive])
    np.testing.assert_allclose(kappa_kept[frenet], signs[frenet] * kappa_naive[frenet],
                               rtol=1e-13, atol=1e-13)


def test_curvature_matches_analytic_lemniscate_and_changes_sign():
    """|kappa| = 3 rho / a^2 everywhere; the signed curvature of the plane frame changes sign."""
    curve = Lemniscate()
    us = lemniscate_samples()
    frames = frames_along(curve, us, plane_normal=[1.0, 0.0, 0.0])
    kappa = np.array([f.curvature_per_m for f in frames])
    # |r' x r''| / |r'|^3 from exact derivatives: relative rounding ~10 eps; the oracle uses a
    # different formula (distance to the centre), itself with relative error ~eps. Near the
    # crossing rho -> 0 and the absolute rounding of y, z (~eps a) gives 3 eps / a ~ 1e-14 /m.
    np.testing.assert_allclose(np.abs(kappa), lemniscate_curvature(curve, us), rtol=1e-12,
                               atol=1e-12)
    # Signed curvature (centre of curvature D + n / kappa): both lobes turn opposite ways.
    lobe_right = kappa[(us > 0.1) & (us < 1.4)]
    lobe_left = kappa[(us > 1.8) & (us < 4.4)]
    assert np.all(lobe_right * lobe_right[0] > 0) and np.all(lobe_left * lobe_left[0] > 0)
    assert lobe_right[0] * lobe_left[0] < 0


def test_planar_frame_matches_corrected_eqs_13_14():
    """For a curve in the xy plane with b = +z: t = (x', y')/|r'|, n = (-y', x')/|r'|."""
    rng = np.random.default_rng(1)
    for _ in range(20):
        d1 = np.append(rng.normal(size=2), 0.0)
        d2 = np.append(rng.normal(size=2), 0.0)
        frame = local_frame(d1, d2, plane_normal=[0.0, 0.0, 2.0])
        speed = math.hypot(d1[0], d1[1])
        np.testing.assert_allclose(frame.tangent, [d1[0] / speed, d1[1] / speed, 0.0],
                                   atol=1e-15)
        np.testing.assert_allclose(frame.normal, [-d1[1] / speed, d1[0] / speed, 0.0],
                                   atol=1e-15)
        np.testing.assert_allclose(frame.binormal, [0.0, 0.0, 1.0], atol=1e-15)
        # Signed planar curvature (x'y'' - y'x'') / |r'|^3.
        expected = (d1[0] * d2[1] - d1[1] * d2[0]) / speed ** 3
        np.testing.assert_allclose(frame.curvature_per_m, expected, rtol=1e-13)
        # Eq. 15: the (n, t) rows restricted to (x, y).
        np.testing.assert_allclose(frame.matrix[1:, :2],
                                   np.array([[-d1[1], d1[0]], [d1[0], d1[1]]]) / speed,
                                   atol=1e-15)


def test_helix_frame_equals_analytic_frenet_frame():
    """On a helix (non-planar, torsion != 0) the Frenet rules give the analytic frame."""
    helix = Helix()
    us = np.linspace(0.0, 4 * math.pi, 101)
    tracked = frames_along(helix, us)
    assert_orthonormal_right_handed(tracked)
    for u, frame in zip(us, tracked):
        fresh = local_frame(*helix.derivatives(u, 2)[1:])
        t, n, b, kappa = helix.frame(u)
        for candidate in (frame, fresh):
            assert candidate.source == SOURCE_FRENET
            # Exact derivatives, a few rounding steps: 1e-14 absolute on unit vectors.
            np.testing.assert_allclose(candidate.tangent, t, atol=1e-14)
            np.testing.assert_allclose(candidate.normal, n, atol=1e-14)
            np.testing.assert_allclose(candidate.binormal, b, atol=1e-14)
            np.testing.assert_allclose(candidate.curvature_per_m, kappa, rtol=1e-13)
    assert plane_normal_of(helix.derivatives(us, 0)[0]) is None


def test_rest_to_rest_quintic_tangent_is_segment_direction():
    """At a via point r' = r'' = 0: the tangent is the segment direction (from r''')."""
    vias = [[0.42, 0.0, 0.715], [0.43, 0.02, 0.715], [0.43, 0.03, 0.73]]
    path = RestToRestQuintic(vias)
    T = path.duration
    delta1 = np.subtract(vias[1], vias[0])
    delta2 = np.subtract(vias[2], vias[1])
    # At u = T (end of segment 1, r''' = 60 delta / T^3 > 0 along delta) and u = 0.
    for u, delta in ((0.0, delta1), (T, delta1), (2 * T, delta2)):
        d = path.derivatives(u, 3)
        assert not np.any(d[1]) and not np.any(d[2])
        frame = local_frame(d[1], d[2], d[3])
        np.testing.assert_allclose(frame.tangent, delta / np.linalg.norm(delta), atol=1e-15)
        assert frame.tangent_order == 3
        assert frame.curvature_per_m == 0.0
        assert_orthonormal_right_handed(frame)
    # The fallback is the limit of the regular tangent: no jump on approaching the via.
    # Here |r'| ~ 1.5e-4 |delta| is far above the relative threshold 1e-12 (|r''| + |r'''|).
    for u in (1e-3 * T, T - 1e-3 * T):
        frame = local_frame(*path.derivatives(u, 3)[1:])
        assert frame.tangent_order == 1
        np.testing.assert_allclose(frame.tangent, delta1 / np.linalg.norm(delta1), atol=1e-12)
    # Along the path with a tracker: the frame is defined everywhere and the tangent is the
    # segment direction on every sample of the segment, also just before the via, where |r'|
    # ~ 1e-12 |r'''| falls under the threshold and r'' (pointing backwards on arrival) is used
    # after being turned to agree with the previous tangent. The binormal of a straight
    # segment is kept from the previous sample (no Frenet binormal on a line).
    us = np.concatenate((np.linspace(0.0, T, 21)[:-1], [T * (1 - 1e-7)],
                         np.linspace(T, 2 * T, 21)))
    frames = frames_along(path, us)
    assert_orthonormal_right_handed(frames)
    arriving = frames[20]
    assert arriving.tangent_order == 2
    for u, frame in zip(us, frames):
        delta = delta1 if u <= T else delta2
        np.testing.assert_allclose(frame.tangent, delta / np.linalg.norm(delta), atol=1e-12)
        assert frame.curvature_per_m == 0.0
    assert frames[0].source == SOURCE_ARBITRARY
    assert all(f.source == SOURCE_PREVIOUS for f in frames[1:])


def test_second_derivative_fallback_and_kept_tangent():
    """Tangent fallback for r' = 0, r'' != 0: r'', turned to agree with the previous tangent."""
    accel = np.array([0.0, 3.0, 4.0])
    frame = local_frame(np.zeros(3), accel)
    np.testing.assert_allclose(frame.tangent, accel / 5.0, atol=1e-16)
    assert frame.tangent_order == 2 and frame.curvature_per_m == 0.0
    # Arriving at rest r'' points backwards; the previous tangent fixes the sign.
    arriving = local_frame(np.zeros(3), -accel, previous=frame)
    np.testing.assert_allclose(arriving.tangent, accel / 5.0, atol=1e-16)
    # Everything vanishes: keep the previous frame's tangent.
    kept = local_frame(np.zeros(3), np.zeros(3), np.zeros(3), previous=frame)
    assert kept.tangent_order == 0
    np.testing.assert_allclose(kept.tangent, frame.tangent, atol=0)
    np.testing.assert_allclose(kept.binormal, frame.binormal, atol=1e-16)
    with pytest.raises(DegenerateTangentError, match='all vanish'):
        local_frame(np.zeros(3), np.zeros(3), np.zeros(3))
    with pytest.raises(DegenerateTangentError, match='no previous frame'):
        LocalFrameTracker().update(np.zeros(3), np.zeros(3))
    # "Zero" is relative to the higher derivatives: tiny r' next to a large r''' is dropped.
    small = local_frame([1e-9, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 1e4, 0.0])
    assert small.tangent_order == 3
    regular = local_frame([1e-9, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 1e2, 0.0])
    assert regular.tangent_order == 1


def test_binormal_sign_continuity_and_kept_binormal():
    """The Frenet binormal is flipped to agree with the previous one; kept below the floor."""
    d1, d2 = np.array([1.0, 0.0, 0.0]), np.array([0.0, 2.0, 0.0])
    frenet = local_frame(d1, d2)
    np.testing.assert_allclose(frenet.binormal, [0, 0, 1], atol=1e-16)
    np.testing.assert_allclose(frenet.normal, [0, 1, 0], atol=1e-16)
    assert frenet.curvature_per_m == pytest.approx(2.0, rel=1e-15)
    # Same derivatives but the previous frame had b = -z: flip (b, n), curvature negative, so
    # the centre of curvature D + n / kappa is unchanged.
    previous = LocalFrame(tangent=[1, 0, 0], normal=[0, -1, 0], binormal=[0, 0, -1],
                          curvature_per_m=-1.0, source=SOURCE_FRENET)
    flipped = local_frame(d1, d2, previous=previous)
    np.testing.assert_allclose(flipped.binormal, [0, 0, -1], atol=1e-16)
    np.testing.assert_allclose(flipped.normal, [0, -1, 0], atol=1e-16)
    assert flipped.curvature_per_m == pytest.approx(-2.0, rel=1e-15)
    np.testing.assert_allclose(flipped.normal / flipped.curvature_per_m,
                               frenet.normal / frenet.curvature_per_m, atol=1e-16)
    # Straight line (r'' parallel to r'): keep the previous binormal made orthogonal to t.
    line = local_frame([1.0, 1.0, 0.0], [2.0, 2.0, 0.0], previous=previous)
    assert line.source == SOURCE_PREVIOUS
    np.testing.assert_allclose(line.binormal, [0, 0, -1], atol=1e-16)
    assert_orthonormal_right_handed(line)
    # Below a (raised) curvature floor the Frenet binormal is ignored.
    low = local_frame(d1, d2, previous=previous, curvature_floor_per_m=3.0)
    assert low.source == SOURCE_PREVIOUS
    # The new tangent lies along the previous binormal (an out-of-plane corner): the previous
    # normal is kept instead and the triad completed.
    corner = local_frame([0.0, 0.0, 1.0], [0.0, 0.0, 1.0], previous=previous)
    np.testing.assert_allclose(corner.normal, previous.normal, atol=1e-16)
    assert_orthonormal_right_handed(corner)


def test_arbitrary_binormal_is_deterministic():
    """With no previous frame at zero curvature the binormal is orthogonal and reproducible."""
    rng = np.random.default_rng(7)
    for d1 in [np.array([1.0, 0, 0]), np.array([0, 0, -2.0])] + list(rng.normal(size=(20, 3))):
        first = local_frame(d1, np.zeros(3))
        second = local_frame(d1.copy(), 3.0 * d1)
        assert first.source == second.source == SOURCE_ARBITRARY
        np.testing.assert_array_equal(first.binormal, second.binormal)
        assert_orthonormal_right_handed(first)


def test_bad_input_raises_specific_errors():
    """Malformed input raises LocalFrameError subclasses (ValueError) naming the problem."""
    with pytest.raises(LocalFrameError, match=r'shape \(3,\)'):
        local_frame([1.0, 0.0], [0.0, 1.0])
    with pytest.raises(LocalFrameError, match='finite'):
        local_frame([np.nan, 0.0, 0.0], [0.0, 1.0, 0.0])
    with pytest.raises(PlaneNormalError, match='non-zero'):
        local_frame([1.0, 0, 0], [0, 1.0, 0], plane_normal=[0.0, 0.0, 0.0])
    with pytest.raises(PlaneNormalError, match='leaves the plane'):
        local_frame([1.0, 0, 0.01], [0, 1.0, 0], plane_normal=[0.0, 0.0, 1.0])
    with pytest.raises(PlaneNormalError):
        LocalFrameTracker(plane_normal=[0.0, 0.0, 0.0])
    with pytest.raises(LocalFrameError, match='curvature_floor_per_m'):
        local_frame([1.0, 0, 0], [0, 1.0, 0], curvature_floor_per_m=-1.0)
    assert issubclass(LocalFrameError, ValueError)


def test_local_frame_transforms_are_inverse():
    """to_world(to_local(e)) = e, T^-1 = T^T (Eq. 11 for the 3-D frame), arrays read-only."""
    frame = local_frame([0.3, -0.2, 0.5], [0.1, 0.4, -0.2])
    rng = np.random.default_rng(3)
    e = rng.normal(size=(5, 3))
    eps = frame.to_local(e)
    np.testing.assert_allclose(eps[:, 0], e @ frame.binormal, atol=1e-16)
    np.testing.assert_allclose(eps[:, 2], e @ frame.tangent, atol=1e-16)
    np.testing.assert_allclose(frame.to_world(eps), e, atol=1e-15)
    np.testing.assert_allclose(np.linalg.inv(frame.matrix), frame.matrix.T, atol=1e-15)
    # Rows (b, n, t) are an odd permutation of the right-handed (t, n, b): T is orthogonal but
    # improper, det T = -1 (documented in the module docstring).
    assert np.linalg.det(frame.matrix) == pytest.approx(-1.0, abs=1e-15)
    proper = np.column_stack((frame.tangent, frame.normal, frame.binormal))
    assert np.linalg.det(proper) == pytest.approx(1.0, abs=1e-15)
    with pytest.raises(ValueError):
        frame.tangent[0] = 2.0


def test_plane_normal_of_detects_planar_paths():
    """SVD plane normal: exact for rotated planar points, None for helix/line/noisy points."""
    curve = Lemniscate()
    points = curve.derivatives(np.linspace(0, 2 * math.pi, 316), 0)[0]
    np.testing.assert_allclose(plane_normal_of(points), [1.0, 0.0, 0.0], atol=1e-15)
    # Rotate the plane: the normal follows, sign such that the largest component is positive.
    angle = 0.7
    rot = np.array([[math.cos(angle), -math.sin(angle), 0.0],
                    [math.sin(angle), math.cos(angle), 0.0], [0.0, 0.0, 1.0]])
    normal = plane_normal_of(points @ rot.T)
    expected = rot @ np.array([1.0, 0.0, 0.0])
    expected *= np.sign(expected[np.argmax(np.abs(expected))])
    # Rounding of the rotated points (~eps * 1 m) over an extent of 0.2 m: 1e-14 on the normal.
    np.testing.assert_allclose(normal, expected, atol=1e-14)
    frame = LocalFrameTracker(plane_normal=normal).update(
        *(curve.derivatives(0.3, 2)[1:] @ rot.T))
    assert frame.source == SOURCE_PLANE
    # 1 um of out-of-plane noise: not planar at the default 1 nm, planar at 10 um.
    rng = np.random.default_rng(5)
    noisy = points + np.outer(rng.uniform(-1e-6, 1e-6, len(points)), [1.0, 0.0, 0.0])
    assert plane_normal_of(noisy) is None
    np.testing.assert_allclose(plane_normal_of(noisy, tolerance_m=1e-5), [1, 0, 0], atol=1e-4)
    line = np.outer(np.linspace(0, 1, 10), [1.0, 2.0, 3.0])
    assert plane_normal_of(line) is None
    assert plane_normal_of(points[:2]) is None
    with pytest.raises(LocalFrameError, match=r'\(N, 3\)'):
        plane_normal_of(np.zeros((4, 2)))


def test_frame_on_paper_nurbs_lemniscate_is_continuous_and_matches_finite_differences():
    """
    The commanded NURBS (316 control points): plane detection, continuity, curvature.

    Oracle for the curvature: central differences of NURBS positions only (no derivative
    code), kappa = |r' x r''| / |r'|^3 with r' ~ (r+ - r-) / 2h, r'' ~ (r+ - 2r + r-) / h^2.
    """
    curve = lemniscate_nurbs()
    normal = plane_normal_of(curve.control_points)
    np.testing.assert_allclose(normal, [1.0, 0.0, 0.0], atol=1e-15)
    us = np.linspace(0.0, 1.0, 4001)
    derivs = curve.derivatives(us, 3)
    for kwargs in ({'plane_normal': normal}, {}):
        tracker = LocalFrameTracker(**kwargs)
        frames = [tracker.update(derivs[1, i], derivs[2, i], derivs[3, i])
                  for i in range(len(us))]
        assert_orthonormal_right_handed(frames)
        normals = np.array([f.normal for f in frames])
        # kappa_max ~ 34 /m, |r'| <= 1.9 m per unit u, du = 2.5e-4: |dn| <= 0.016; a flip: 2.
        assert np.linalg.norm(np.diff(normals, axis=0), axis=1).max() < 0.02
        binormals = np.array([f.binormal for f in frames])
        np.testing.assert_allclose(np.abs(binormals[:, 0]), 1.0, atol=1e-14)
        assert np.all(np.sign(binormals[:, 0]) == np.sign(binormals[0, 0]))
    kappa = np.array([f.curvature_per_m for f in frames])
    # The curvature changes sign twice per loop (two inflections near the crossing).
    assert np.count_nonzero(np.diff(np.sign(kappa)) != 0) == 2
    h = 1e-5
    check = us[5:-5:50]
    r0, rp, rm = (curve.derivatives(check + dh, 0)[0] for dh in (0.0, h, -h))
    d1_fd, d2_fd = (rp - rm) / (2 * h), (rp - 2 * r0 + rm) / h ** 2
    speed_fd = np.linalg.norm(d1_fd, axis=1)
    kappa_fd = np.linalg.norm(np.cross(d1_fd, d2_fd), axis=1) / speed_fd ** 3
    # Truncation ~h^2 |r''''| / 12 relative to |r''| ~ 1e-6; rounding of the second difference
    # eps |r| / h^2 ~ 2e-6 m against |r''| >= ~1 m: 1e-4 relative plus 1e-3 /m absolute
    # (where kappa -> 0 near the inflections) bound both.
    np.testing.assert_allclose(np.abs(kappa[5:-5:50]), kappa_fd, rtol=1e-4, atol=1e-3)


def test_rest_to_rest_quintic_path_of_the_package_at_its_via_points():
    """The package's rest-to-rest path: r' = r'' = 0 at every via, tangent = segment direction."""
    path = RestToRestQuinticPath(via_points('control_points'))
    vias, us = path.via_points, path.breakpoints
    for i in (0, 1, 100, 157, len(us) - 2, len(us) - 1):
        d = path.derivatives(us[i], 3)
        frame = local_frame(d[1], d[2], d[3])
        # At a breakpoint the piece to the right is evaluated; at u = 1 the last piece, whose
        # r'' there is rounding noise (~4e-11 against |r'''| ~ 4e6): it must not be taken as a
        # direction (that is what the relative zero test is for).
        j = min(i, len(us) - 2)
        delta = vias[j + 1] - vias[j]
        np.testing.assert_allclose(frame.tangent, delta / np.linalg.norm(delta), atol=1e-9)
        assert frame.tangent_order == 3
        assert frame.curvature_per_m == 0.0


def test_tracker_rows_refuse_non_finite_derivatives_by_name():
    """
    A derivative that is not finite is refused naming it, and the tracker keeps its frame.

    The rows go to the compiled rules as one array (``update_rows``, the controller's path);
    the check that names the derivative runs only when the compiled call finds a non-finite
    entry. A refused update leaves the previous frame in place for the next one.
    """
    tracker = LocalFrameTracker(plane_normal=[1.0, 0.0, 0.0])
    rows = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
    first = tracker.update_rows(rows)
    for i, name in enumerate(("r' (d1)", "r'' (d2)", "r''' (d3)")):
        bad = rows.copy()
        bad[i, 2] = np.inf
        with pytest.raises(LocalFrameError, match=re.escape(f'{name} must be finite')):
            tracker.update_rows(bad)
        assert tracker.frame is first
    with pytest.raises(LocalFrameError, match=re.escape("r'' (d2) must have shape (3,)")):
        tracker.update([0.0, 1.0, 0.0], [0.0, 1.0])
    np.testing.assert_array_equal(tracker.update(*rows).matrix, first.matrix)


def test_arbitrary_binormal_takes_the_first_least_aligned_axis():
    """
    On a straight line without a previous frame b comes from the world axis least aligned with t.

    Of equally aligned axes the first is taken: x for t along y or z, y for t along x.
    """
    for tangent, axis in (((0.0, 0.0, 1.0), 0), ((0.0, 1.0, 0.0), 0), ((1.0, 0.0, 0.0), 1)):
        d1 = np.array(tangent)
        frame = local_frame(d1, 2.0 * d1)
        assert frame.source == SOURCE_ARBITRARY and frame.tangent_order == 1
        np.testing.assert_array_equal(frame.binormal, np.eye(3)[axis])
        np.testing.assert_array_equal(frame.tangent, d1)


def test_tracker_rows_of_a_wrong_shape_are_refused():
    """Rows that are not 2 or 3 derivatives of 3 coordinates are refused with the shape."""
    tracker = LocalFrameTracker()
    with pytest.raises(LocalFrameError, match=re.escape('got shape (1, 3)')):
        tracker.update_rows(np.zeros((1, 3)))
    with pytest.raises(LocalFrameError, match=re.escape('must have shape (3,), got shape ()')):
        tracker.update_rows(np.array([1.0, 0.0, 0.0]))
    assert tracker.frame is None


def test_a_frame_from_its_matrix_has_read_only_rows_made_at_first_use():
    """from_matrix keeps T; tangent, normal and binormal are its rows, taken when first read."""
    matrix = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
    frame = LocalFrame.from_matrix(matrix.copy(), 2.5, 'plane', 1)
    assert 'tangent' not in frame.__dict__  # not made yet
    np.testing.assert_array_equal(frame.tangent, matrix[2])
    np.testing.assert_array_equal(frame.normal, matrix[1])
    np.testing.assert_array_equal(frame.binormal, matrix[0])
    assert frame.tangent is frame.tangent and frame.tangent.base is frame.matrix
    assert not frame.tangent.flags.writeable and not frame.matrix.flags.writeable
    built = LocalFrame(tangent=matrix[2], normal=matrix[1], binormal=matrix[0],
                       curvature_per_m=2.5, source='plane', tangent_order=1)
    assert repr(LocalFrame.from_matrix(matrix.copy(), 2.5, 'plane', 1)) == repr(built)
    copied = copy.deepcopy(LocalFrame.from_matrix(matrix.copy(), 2.5, 'plane', 1))
    np.testing.assert_array_equal(copied.normal, matrix[1])
    with pytest.raises(AttributeError, match="no attribute 'torsion'"):
        frame.torsion  # noqa: B018
    with pytest.raises(dataclasses.FrozenInstanceError):
        frame.normal = matrix[0]
