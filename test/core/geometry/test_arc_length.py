"""Tests of the arc-length map s(u) and its inverse u(s) against analytic arc lengths."""

import math

import numpy as np
import pytest
from scipy.integrate import quad

from sr4c_contour.core.geometry.arc_length import ArcLengthError, ArcLengthMap
from sr4c_contour.core.geometry.lemniscate import exact_lemniscate, lemniscate_control_points
from sr4c_contour.core.geometry.quintic_paths import QuinticSplinePath, RestToRestQuinticPath


class _SlowHelix:
    """
    Helix r = (R cos phi, R sin phi, c phi) with phi(u) = pi (1 - cos(pi u)) on [0, 1].

    Its parametric speed K pi^2 sin(pi u), K = sqrt(R^2 + c^2), vanishes at both ends, and its
    arc length s(u) = K pi (1 - cos(pi u)) is known in closed form.
    """

    radius_m = 0.1
    pitch_m = 0.02
    u_start = 0.0
    u_end = 1.0
    is_closed = False

    def __init__(self):
        """Count derivative evaluations, to show where the curve is (not) used."""
        self.calls = 0

    @property
    def k_m(self):
        """Speed factor K = sqrt(R^2 + c^2)."""
        return math.hypot(self.radius_m, self.pitch_m)

    def exact_s(self, u):
        """Return the closed-form arc length."""
        return self.k_m * math.pi * (1.0 - np.cos(math.pi * np.asarray(u)))

    def derivatives(self, u, max_order=2):
        """Return r and r' (all this test needs)."""
        self.calls += 1
        u = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
        phi = math.pi * (1.0 - np.cos(math.pi * u))
        dphi = math.pi ** 2 * np.sin(math.pi * u)
        r = np.stack([self.radius_m * np.cos(phi), self.radius_m * np.sin(phi),
                      self.pitch_m * phi], axis=-1)
        dr = np.stack([-self.radius_m * np.sin(phi), self.radius_m * np.cos(phi),
                       np.full_like(phi, self.pitch_m)], axis=-1) * dphi[..., None]
        return np.stack([r, dr])[:max_order + 1]


def test_analytic_arc_length_with_stationary_ends():
    """s(u) matches the closed form, including near the ends where |r'| -> 0."""
    helix = _SlowHelix()
    arc = ArcLengthMap(helix)
    u = np.linspace(0.0, 1.0, 2001)
    # Gauss-Legendre of order 8 on 4096 intervals is exact to rounding for this smooth speed;
    # the cubic Hermite interpolant errs by h^4/384 max|s''''| ~ 1e-16 m (h = 1/4096).
    # 1e-13 m leaves room for the cumulative rounding of the table sum (4096 terms).
    np.testing.assert_allclose(arc.s_of_u(u), helix.exact_s(u), rtol=0.0, atol=1e-13)
    assert arc.length_m == pytest.approx(2.0 * math.pi * helix.k_m, rel=1e-14)
    assert arc.min_speed == 0.0


def test_inverse_round_trip_and_exact_inverse():
    """u_of_s inverts s_of_u to < 1e-9 m (in fact ~1e-13) and matches the analytic inverse."""
    helix = _SlowHelix()
    arc = ArcLengthMap(helix)
    s = np.linspace(0.0, arc.length_m, 5001)
    u = arc.u_of_s(s)
    assert np.max(np.abs(arc.s_of_u(u) - s)) < 1e-12
    exact_u = np.arccos(1.0 - s / (helix.k_m * math.pi)) / math.pi
    # du/ds = 1/|r'| is unbounded at the ends, so compare in u away from them, where an error
    # of 1e-13 m in s maps to < 1e-13 / min|r'| ~ 1e-12 in u.
    inner = (u > 0.05) & (u < 0.95)
    np.testing.assert_allclose(u[inner], exact_u[inner], rtol=0.0, atol=1e-11)
    # Near the stationary ends the inverse is still finite, monotone and in range.
    assert np.all(np.diff(u) > 0.0)
    assert u[0] == 0.0 and u[-1] == 1.0


def test_inverse_does_not_evaluate_the_curve_and_is_vectorised():
    """u_of_s uses only the table (binary search), so its cost does not grow with the curve."""
    helix = _SlowHelix()
    arc = ArcLengthMap(helix)
    calls = helix.calls
    scalar = arc.u_of_s(0.3)
    grid = arc.u_of_s(np.full((2, 3), 0.3))
    assert helix.calls == calls
    assert np.shape(scalar) == () and grid.shape == (2, 3)
    np.testing.assert_array_equal(grid, scalar)
    assert arc.u_of_s(-1.0) == 0.0 and arc.u_of_s(10.0) == 1.0


def test_scalar_inverse_agrees_with_vectorised_inverse():
    """A float s and the same s in an array give the same bits (one kernel), also at stops."""
    for arc in (ArcLengthMap(_SlowHelix()),
                ArcLengthMap(RestToRestQuinticPath(lemniscate_control_points()))):
        s = np.concatenate((np.linspace(-0.01, arc.length_m + 0.01, 1001), arc.s_grid_m[::7]))
        vectorised = arc.u_of_s(s)
        scalars = np.array([arc.u_of_s(float(x)) for x in s])
        assert isinstance(arc.u_of_s(0.1), float)
        np.testing.assert_array_equal(scalars, vectorised)


def test_exact_lemniscate_length_against_quad():
    """The exact lemniscate is about 524 mm long; quad of the analytic speed agrees to 1e-12."""
    curve = exact_lemniscate()
    arc = ArcLengthMap(curve)
    reference, error = quad(lambda u: np.linalg.norm(curve.derivatives(u, 1)[1]), 0.0, 1.0,
                            limit=200, epsabs=1e-14, epsrel=1e-14)
    assert error < 1e-12
    assert arc.length_m == pytest.approx(reference, rel=1e-12)
    assert 0.5235 < arc.length_m < 0.5255  # PAPER-NOTES: about 524 mm
    half, _ = quad(lambda u: np.linalg.norm(curve.derivatives(u, 1)[1]), 0.0, 0.5,
                   epsabs=1e-14, epsrel=1e-14)
    assert arc.s_of_u(0.5) == pytest.approx(half, rel=1e-12)


def test_circle_as_quintic_spline_has_length_two_pi_r():
    """A periodic quintic spline through 65 points of a circle has length 2 pi R."""
    radius = 0.1
    theta = np.linspace(0.0, 2.0 * math.pi, 65)
    points = np.column_stack([radius * np.cos(theta), radius * np.sin(theta), 0.0 * theta])
    points[-1] = points[0]
    spline = QuinticSplinePath(points)
    u = np.linspace(0.0, 1.0, 20001)
    radial_m = np.abs(np.linalg.norm(spline.derivatives(u, 0)[0], axis=-1) - radius)
    # Quintic interpolation error ~ h^6 R with h = 2 pi / 64: about 1e-11 m (measured 6e-12).
    assert radial_m.max() < 1e-10
    # A radial deviation delta changes the length by at most 2 pi max|delta| / R relative.
    arc = ArcLengthMap(spline)
    assert arc.length_m == pytest.approx(2.0 * math.pi * radius, rel=2.0 * math.pi * 1e-9)


def test_rest_to_rest_length_is_the_polygon_length():
    """A rest-to-rest quintic runs along straight chords: its length is the polygon's."""
    points = lemniscate_control_points()
    arc = ArcLengthMap(RestToRestQuinticPath(points))
    chords = np.linalg.norm(np.diff(points, axis=0), axis=1)
    # Each chord's speed is a degree-4 polynomial times |dp|: Gauss order 8 is exact.
    assert arc.length_m == pytest.approx(chords.sum(), rel=1e-13)
    # 1e-13 m: the power-basis coefficients are ~|dp| / h^5, so |r'| carries rounding of
    # ~1e-12 relative before it is summed over 316 spans.
    np.testing.assert_allclose(arc.s_of_u(np.linspace(0.0, 1.0, points.shape[0])),
                               np.concatenate(([0.0], np.cumsum(chords))), rtol=0.0,
                               atol=1e-13)
    # Zero speed at every via point: the interpolant still increases monotonically.
    s = arc.s_of_u(np.linspace(0.0, 1.0, 100001))
    assert np.all(np.diff(s) >= 0.0)
    targets = np.linspace(0.0, arc.length_m, 7919)
    assert np.max(np.abs(arc.s_of_u(arc.u_of_s(targets)) - targets)) < 1e-9


def test_zero_length_stretch_is_handled():
    """Repeated via points give a flat stretch of s(u); the inverse stays consistent."""
    points = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.1, 0.0, 0.0], [0.1, 0.2, 0.0]])
    arc = ArcLengthMap(RestToRestQuinticPath(points))
    assert arc.length_m == pytest.approx(0.3, rel=1e-14)
    assert arc.s_of_u(0.5) == pytest.approx(0.1, rel=1e-14)
    targets = np.linspace(0.0, 0.3, 301)
    u = arc.u_of_s(targets)
    assert np.all(np.isfinite(u)) and np.all(np.diff(u) >= 0.0)
    assert np.max(np.abs(arc.s_of_u(u) - targets)) < 1e-12


def test_grid_follows_breakpoints():
    """The table is aligned with the breakpoints, subdivided samples_per_span times."""
    path = RestToRestQuinticPath(lemniscate_control_points())
    arc = ArcLengthMap(path, samples_per_span=3)
    assert arc.u_grid.size == 3 * (path.breakpoints.size - 1) + 1
    assert np.all(np.isin(path.breakpoints, arc.u_grid))
    dense = ArcLengthMap(path, breakpoints=np.linspace(0.0, 1.0, 11), samples_per_span=2)
    assert dense.u_grid.size == 21


@pytest.mark.parametrize('kwargs, match', [
    ({'n_samples': 0}, 'n_samples must be a positive integer, got 0'),
    ({'samples_per_span': 2.5}, 'samples_per_span must be a positive integer, got 2.5'),
    ({'gauss_order': True}, 'gauss_order must be a positive integer, got True'),
])
def test_bad_sampling_parameters_raise(kwargs, match):
    """Non-positive or non-integer sampling parameters raise ArcLengthError naming them."""
    with pytest.raises(ArcLengthError, match=match):
        ArcLengthMap(_SlowHelix(), **kwargs)


def test_zero_length_curve_raises():
    """A curve that does not move has no arc-length parametrisation."""
    points = np.zeros((3, 3))
    with pytest.raises(ArcLengthError, match='curve length must be positive'):
        ArcLengthMap(RestToRestQuinticPath(points))
