"""The frame rates of a non-planar path include the torsion: a helix against differences."""

import math

import numpy as np
from sr4c_contour.core.control.frame_rates import frame_kinematics, with_frenet_twist
from sr4c_contour.core.geometry.local_frame import SOURCE_FRENET
from sr4c_contour.core.geometry.local_frame_tracker import LocalFrameTracker

RADIUS, PITCH = 0.1, 0.04
TORSION = PITCH / (RADIUS ** 2 + PITCH ** 2)
PHI0, RATE, ACCEL = 0.4, 0.9, 0.6      # u = PHI0 + RATE t + ACCEL t^2 / 2


def _helix(u: float) -> np.ndarray:
    c, s = math.cos(u), math.sin(u)
    return np.array([[RADIUS * c, RADIUS * s, PITCH * u], [-RADIUS * s, RADIUS * c, PITCH],
                     [-RADIUS * c, -RADIUS * s, 0.0], [RADIUS * s, -RADIUS * c, 0.0]])


def _rates(t: float):
    u_dot = RATE + ACCEL * t
    d = _helix(PHI0 + RATE * t + 0.5 * ACCEL * t * t)
    plain = frame_kinematics(d[1:], d[1] * u_dot, d[2] * u_dot ** 2 + d[1] * ACCEL)
    return plain, with_frenet_twist(plain, d[1:])


def _frame(t: float) -> np.ndarray:
    """Columns t, n, b of the controller's own frame tracker (Frenet on a helix)."""
    d = _helix(PHI0 + RATE * t + 0.5 * ACCEL * t * t)
    frame = LocalFrameTracker().update(d[1], d[2], d[3])
    assert frame.source == SOURCE_FRENET
    return np.column_stack([frame.tangent, frame.normal, frame.binormal])


def test_angular_velocity_is_that_of_the_tracked_frenet_frame():
    """
    The twisted angular velocity is R' R^T of the tracker's frame, differenced in time.

    Central differences with h = 1e-5 s: truncation h^2 |w''| ~ 1e-10, rounding 1e-16 / h;
    1e-7 rad/s is a margin of 100. Without the twist the difference is tau s' t exactly.
    """
    h = 1e-5
    for t in np.linspace(0.0, 2.0, 7):
        t = float(t)
        plain, twisted = _rates(t)
        skew = (_frame(t + h) - _frame(t - h)) / (2 * h) @ _frame(t).T
        measured = np.array([skew[2, 1], skew[0, 2], skew[1, 0]])
        np.testing.assert_allclose(twisted.angular_velocity, measured, rtol=0.0, atol=1e-7)
        speed = math.hypot(RADIUS, PITCH) * (RATE + ACCEL * t)
        np.testing.assert_allclose(twisted.angular_velocity - plain.angular_velocity,
                                   TORSION * speed * plain.tangent, rtol=1e-12, atol=1e-15)
        # The tangent's own rates do not change.
        np.testing.assert_array_equal(twisted.tangent_rate, plain.tangent_rate)


def test_angular_acceleration_matches_differences_of_the_angular_velocity():
    """The angular acceleration of the Frenet frame against differences of w (same margins)."""
    h = 1e-5
    for t in np.linspace(0.0, 2.0, 7):
        t = float(t)
        _, twisted = _rates(t)
        difference = (_rates(t + h)[1].angular_velocity
                      - _rates(t - h)[1].angular_velocity) / (2 * h)
        np.testing.assert_allclose(twisted.angular_acceleration, difference, rtol=0.0,
                                   atol=1e-7)


def test_planar_and_resting_points_are_left_alone():
    """No torsion in a plane, no rates at rest: the rates come back unchanged."""
    d = np.array([[0.0, 0.1, 0.0], [0.0, 0.0, 0.1], [0.0, -0.1, 0.0]])
    plain = frame_kinematics(d, d[0] * 2.0, d[1] * 4.0)
    assert with_frenet_twist(plain, d) is plain
    rest = frame_kinematics(np.zeros((3, 3)), np.zeros(3), np.zeros(3))
    assert with_frenet_twist(rest, np.zeros((3, 3))) is rest
