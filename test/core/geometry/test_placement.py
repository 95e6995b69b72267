"""Placement of a path in the base frame: the SR4C defaults against today's path and tool."""

import math

import numpy as np
import pytest

from sr4c_contour.core.geometry.lemniscate import (lemniscate_nurbs, lemniscate_plane_nurbs,
                                                   LemniscateSpec)
from sr4c_contour.core.geometry.nurbs import NurbsCurve
from sr4c_contour.core.geometry.placement import (bounding_box_center, place_nurbs,
                                                  place_points, Placement, PlacementError,
                                                  sr4c_placement, tool_rotation)
from sr4c_contour.core.robot.tool_orientation import tool_orientation


def test_sr4c_defaults_give_todays_lemniscate_bit_for_bit():
    """The lemniscate in its plane, placed by the SR4C defaults, is lemniscate_nurbs' bytes."""
    spec = LemniscateSpec()
    today = lemniscate_nurbs(spec)
    placed = place_nurbs(lemniscate_plane_nurbs(spec),
                         sr4c_placement((spec.x_m, 0.0, spec.center_z_m)))
    assert placed.control_points.tobytes() == today.control_points.tobytes()
    assert placed.knots.tobytes() == today.knots.tobytes()
    assert placed.weights.tobytes() == today.weights.tobytes()


@pytest.mark.parametrize('parametrisation', ['paper_literal', 'paper_lobes'])
def test_sr4c_defaults_give_the_paper_readings_as_numbers(parametrisation):
    """
    The two broken readings come back equal as numbers.

    Their clipped radius is 0 at some points, where today's y is -0.0 and the placed one +0.0
    (adding the centre's y = 0.0): equal numbers, not equal bytes.
    """
    spec = LemniscateSpec(parametrisation=parametrisation)
    placed = place_nurbs(lemniscate_plane_nurbs(spec), sr4c_placement())
    np.testing.assert_array_equal(placed.control_points, lemniscate_nurbs(spec).control_points)


@pytest.mark.parametrize('pitch_deg', [45.0, 0.0, -30.0, 90.0, 12.3])
def test_sr4c_defaults_give_todays_tool_orientation_bit_for_bit(pitch_deg):
    """tool_rotation on the SR4C plane is tool_orientation's matrix, byte for byte."""
    pitch = math.radians(pitch_deg)
    assert tool_rotation(sr4c_placement(), pitch).tobytes() == tool_orientation(pitch).tobytes()


def _random_placement(rng) -> Placement:
    normal = rng.standard_normal(3)
    x_axis = np.cross(normal, rng.standard_normal(3))
    return Placement(rng.uniform(-1.0, 1.0, 3), normal * 3.0, x_axis * 0.2)


def test_placing_a_nurbs_places_every_point_of_it():
    """
    Affine invariance: the placed curve at u is the placed point of the curve at u.

    The oracle applies R p + c to evaluated points; 1e-15 m: rounding of both evaluations of a
    curve within 1 m of the origin.
    """
    rng = np.random.default_rng(5)
    curve = NurbsCurve.circle([0.01, -0.02, 0.03], 0.05, [0.3, 0.2, 0.9])
    for _ in range(5):
        placement = _random_placement(rng)
        anchor = rng.uniform(-0.1, 0.1, 3)
        u = np.linspace(0.0, 1.0, 101)
        expected = (curve.point(u) - anchor) @ placement.rotation.T + np.array(
            placement.center_m)
        placed = place_nurbs(curve, placement, anchor)
        np.testing.assert_allclose(placed.point(u), expected, rtol=0, atol=1e-15)
        np.testing.assert_array_equal(placed.weights, curve.weights)
        # the rotation is proper and its columns are the frame's axes
        rotation = placement.rotation
        np.testing.assert_allclose(rotation.T @ rotation, np.eye(3), atol=1e-15)
        assert np.linalg.det(rotation) == pytest.approx(1.0, abs=1e-15)
        normal = np.array(placement.normal) / np.linalg.norm(placement.normal)
        np.testing.assert_allclose(rotation[:, 2], normal, atol=1e-15)


def test_tool_axis_follows_pitch_yaw_and_spin():
    """
    The tool axis is -normal tilted by pitch towards the frame's +y, the tilt turned by yaw.

    Oracle: the axis from the stated geometry, cos(p) (-n) + sin(p) (cos(yaw) y - sin(yaw) x);
    spin turns the tool about that axis and leaves it.
    """
    rng = np.random.default_rng(11)
    placement = _random_placement(rng)
    x, y, n = placement.rotation.T
    pitch, yaw, spin = 0.4, 0.7, 1.1
    axis = tool_rotation(placement, pitch, yaw)[:, 2]
    expected = -math.cos(pitch) * n + math.sin(pitch) * (math.cos(yaw) * y - math.sin(yaw) * x)
    np.testing.assert_allclose(axis, expected, atol=1e-15)
    spun = tool_rotation(placement, pitch, yaw, spin)
    np.testing.assert_allclose(spun[:, 2], axis, atol=1e-15)
    unspun = tool_rotation(placement, pitch, yaw)
    assert math.acos(np.clip(spun[:, 0] @ unspun[:, 0], -1, 1)) == pytest.approx(spin, 1e-12)


def test_bounding_box_center_of_a_circle_is_its_centre():
    """The centre of a circle's box is its centre (the knots include the quarter points)."""
    center = np.array([0.1, -0.2, 0.3])
    curve = NurbsCurve.circle(center, 0.05, [0, 0, 1])
    np.testing.assert_allclose(bounding_box_center(curve), center, rtol=0, atol=1e-15)


@pytest.mark.parametrize(('kwargs', 'message'), [
    ({'normal': (0, 0, 0)}, 'Placement.normal must be non-zero'),
    ({'x_axis': (1, 0, 0)}, 'must be orthogonal to the normal'),
    ({'center_m': (0, float('nan'), 0)}, 'center_m must be 3 finite numbers'),
    ({'center_m': (0, 1)}, 'center_m must be 3 finite numbers'),
])
def test_bad_placements_are_refused(kwargs, message):
    """A zero axis, non-orthogonal axes, a non-finite or short centre raise PlacementError."""
    with pytest.raises(PlacementError, match=message):
        Placement(**kwargs)


def test_bad_points_and_angles_are_refused():
    """place_points wants (N, 3) finite points; tool_rotation finite angles."""
    with pytest.raises(PlacementError, match=r'points_m must be a finite \(N, 3\)'):
        place_points(np.zeros((3, 2)), sr4c_placement())
    with pytest.raises(PlacementError, match='pitch_rad must be a finite angle'):
        tool_rotation(sr4c_placement(), float('inf'))
