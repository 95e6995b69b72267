"""Curvature, torsion and the Frenet frame's rates: a helix (analytic) and finite differences."""

import math

import numpy as np
import pytest
from sr4c_contour.core.geometry.frenet_rates import FrameRatesError, frenet_rates

RADIUS, PITCH = 0.12, 0.05       # helix r(u) = (R cos u, R sin u, h u), m


def _helix(u: float) -> list[np.ndarray]:
    c, s = math.cos(u), math.sin(u)
    return [np.array([RADIUS * c, RADIUS * s, PITCH * u]),
            np.array([-RADIUS * s, RADIUS * c, PITCH]),
            np.array([-RADIUS * c, -RADIUS * s, 0.0]),
            np.array([RADIUS * s, -RADIUS * c, 0.0]),
            np.array([RADIUS * c, RADIUS * s, 0.0])]


def _bowl(u: float) -> list[np.ndarray]:
    """Return r = (cos u, sin u, 0.3 u^2) / 5 and its derivatives (varying kappa and tau)."""
    c, s = math.cos(u), math.sin(u)
    return [np.array([c, s, 0.3 * u * u]) / 5, np.array([-s, c, 0.6 * u]) / 5,
            np.array([-c, -s, 0.6]) / 5, np.array([s, -c, 0.0]) / 5, np.array([c, s, 0.0]) / 5]


def _law(t: float) -> tuple[float, float, float]:
    """u(t) = 0.4 t + 0.15 t^2 + 0.05 sin(3 t): u', u'' change along the way."""
    return (0.4 * t + 0.15 * t * t + 0.05 * math.sin(3 * t),
            0.4 + 0.3 * t + 0.15 * math.cos(3 * t), 0.3 - 0.45 * math.sin(3 * t))


def _rates(curve, t):
    u, u1, u2 = _law(t)
    d = curve(u)
    return frenet_rates(d[1], d[2], d[3], d[4], u_dot=u1, u_ddot=u2)


def _frenet_frame(curve, t: float) -> np.ndarray:
    """Columns t, n, b built from r' and r'' by cross products (no curvature formula)."""
    d = curve(_law(t)[0])
    tangent = d[1] / np.linalg.norm(d[1])
    binormal = np.cross(d[1], d[2])
    binormal /= np.linalg.norm(binormal)
    return np.column_stack([tangent, np.cross(binormal, tangent), binormal])


def _angular_velocity_by_differences(curve, t: float, dt: float = 1e-5) -> np.ndarray:
    """Return w from R' R^T, R the frame, by central differences (error O(dt^2) ~ 1e-10)."""
    rate = (_frenet_frame(curve, t + dt) - _frenet_frame(curve, t - dt)) / (2 * dt)
    skew = rate @ _frenet_frame(curve, t).T
    return np.array([skew[2, 1], skew[0, 2], skew[1, 0]])


def test_helix_has_the_analytic_curvature_and_torsion():
    """
    Curvature and torsion are R / (R^2 + h^2) and h / (R^2 + h^2).

    Both are constant, so their arc-length rates are zero.
    """
    for t in np.linspace(0.0, 4.0, 9):
        rates = _rates(_helix, float(t))
        assert rates.curvature_per_m == pytest.approx(RADIUS / (RADIUS ** 2 + PITCH ** 2),
                                                      rel=1e-12)
        assert rates.torsion_per_m == pytest.approx(PITCH / (RADIUS ** 2 + PITCH ** 2),
                                                    rel=1e-12)
        assert abs(rates.curvature_rate_per_m2) < 1e-9 and abs(rates.torsion_rate_per_m2) < 1e-9
        u, u1, _ = _law(float(t))
        assert rates.speed_m_s == pytest.approx(math.hypot(RADIUS, PITCH) * u1, rel=1e-12)


@pytest.mark.parametrize('curve', [_helix, _bowl], ids=['helix', 'bowl'])
def test_angular_velocity_is_that_of_the_frenet_frame(curve):
    """
    The Darboux vector w = s' (tau t + kappa b) equals R' R^T of the Frenet frame.

    R is differenced in time.

    Central differences with dt = 1e-5 s have truncation ~dt^2 |w''| ~ 1e-9 and rounding
    ~1e-16 / dt = 1e-11 rad/s: 1e-7 rad/s leaves a margin of 100.
    """
    for t in np.linspace(0.1, 3.0, 12):
        rates = _rates(curve, float(t))
        np.testing.assert_allclose(rates.angular_velocity_rad_s,
                                   _angular_velocity_by_differences(curve, float(t)),
                                   rtol=0.0, atol=1e-7)
        # The torsion part is really there: without it w would miss tau s' t.
        assert abs(rates.torsion_per_m * rates.speed_m_s) > 1e-3


@pytest.mark.parametrize('curve', [_helix, _bowl], ids=['helix', 'bowl'])
def test_angular_acceleration_and_arc_length_rates_match_differences(curve):
    """
    The rates agree with differences: w' in time, dkappa/ds and dtau/ds in arc length.

    Same step and margins as above; the arc length between the samples is (s'_+ + s'_-) dt.
    """
    dt = 1e-5
    for t in np.linspace(0.1, 3.0, 12):
        t = float(t)
        rates = _rates(curve, t)
        ahead, behind = _rates(curve, t + dt), _rates(curve, t - dt)
        np.testing.assert_allclose(
            rates.angular_acceleration_rad_s2,
            (ahead.angular_velocity_rad_s - behind.angular_velocity_rad_s) / (2 * dt),
            rtol=0.0, atol=1e-7)
        ds = (ahead.speed_m_s + behind.speed_m_s) * dt    # arc length between the samples
        assert rates.curvature_rate_per_m2 == pytest.approx(
            (ahead.curvature_per_m - behind.curvature_per_m) / ds, rel=1e-6, abs=1e-6)
        assert rates.torsion_rate_per_m2 == pytest.approx(
            (ahead.torsion_per_m - behind.torsion_per_m) / ds, rel=1e-6, abs=1e-6)
    if curve is _bowl:
        # The bowl's torsion does change, and r'''' carries part of that change.
        assert abs(rates.torsion_rate_per_m2) > 0.3
        d = curve(_law(3.0)[0])
        without = frenet_rates(d[1], d[2], d[3], None, u_dot=_law(3.0)[1],
                               u_ddot=_law(3.0)[2])
        assert abs(without.torsion_rate_per_m2 - rates.torsion_rate_per_m2) > 0.1


def test_straight_lines_have_no_frenet_frame_and_bad_input_is_refused():
    """On a line kappa, tau and w are zero; r' = 0 or NaN are named errors."""
    line = frenet_rates([0.1, 0.0, 0.0], [0.02, 0.0, 0.0], [0.0, 0.0, 0.0], u_dot=1.0,
                        u_ddot=0.0)
    assert line.curvature_per_m == 0.0 and line.torsion_per_m == 0.0
    assert not line.angular_velocity_rad_s.any()
    with pytest.raises(FrameRatesError, match="r' is zero"):
        frenet_rates([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], u_dot=1.0, u_ddot=0.0)
    with pytest.raises(FrameRatesError, match="r''"):
        frenet_rates([1.0, 0.0, 0.0], [math.nan, 0.0, 0.0], [0.0, 1.0, 0.0], u_dot=1.0,
                     u_ddot=0.0)
    with pytest.raises(FrameRatesError, match='u_dot'):
        frenet_rates([1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], u_dot=math.inf,
                     u_ddot=0.0)
