"""G-code paths: arcs against the analytic circle, lines, joints, corners, blocks, round trip."""

import math
import pathlib

import numpy as np
import pytest
from sr4c_contour.core.geometry.arc_length import ArcLengthMap
from sr4c_contour.core.geometry.block_feed_law import BlockFeedTimeLaw
from sr4c_contour.core.geometry.corner_blend import turn_angle
from sr4c_contour.core.geometry.curve_corners import corner_parameters
from sr4c_contour.core.geometry.foot_point_tracker import FootPointTracker
from sr4c_contour.core.geometry.gcode_path import gcode_path, GcodeOptions, load_gcode
from sr4c_contour.core.geometry.gcode_words import GcodeError
from sr4c_contour.core.geometry.local_frame_rules import local_frame
from sr4c_contour.core.geometry.path_file import (load_feed_blocks, load_nurbs_path,
                                                  nurbs_to_mapping)
from sr4c_contour.core.geometry.plane_normal import plane_normal_of
import yaml

POCKET = pathlib.Path(__file__).resolve().parents[3] / 'config' / 'pocket_outline.nc'
U = np.linspace(0.0, 1.0, 20001)


def _angles(points: np.ndarray, center: np.ndarray, a: int, b: int) -> np.ndarray:
    """Unwrapped polar angle of points about a centre, in the plane of axes a, b."""
    return np.unwrap(np.arctan2(points[:, b] - center[b], points[:, a] - center[a]))


@pytest.mark.parametrize(('plane', 'axes'), [('G17', (0, 1, 2)), ('G18', (2, 0, 1)),
                                             ('G19', (1, 2, 0))])
@pytest.mark.parametrize(('motion', 'sign'), [('G3', 1.0), ('G2', -1.0)])
@pytest.mark.parametrize('turns', [0.5, 0.75, 1.0])
def test_arcs_are_the_analytic_circle(plane, axes, motion, sign, turns):
    """
    Every point of an arc lies at its radius from its centre, in its plane, with its sweep.

    The program: from (a, b) = (12.5, 0) mm round the centre (0, 0) (I J K form), half, three
    quarters or a full turn. Oracle: the circle of radius 12.5 mm; |p - c| = r to 1e-12
    relative (the rational quadratic is exact, only rounding remains), the normal coordinate
    constant (the plane), the polar angle monotone in the direction G3 (counter-clockwise from
    a to b) or G2 gives, and its total change the sweep.
    """
    a, b, n = axes
    letters = 'XYZ'
    offsets = 'IJK'
    radius = 0.0125
    angle = sign * 2.0 * math.pi * turns
    end = [0.0, 0.0, 0.0]
    end[a], end[b] = 12.5 * math.cos(angle), 12.5 * math.sin(angle)
    if turns == 1.0:
        end = [0.0] * 3
        end[a] = 12.5
    text = (f'G21 {plane} G0 {letters[a]}12.5 {letters[b]}0 {letters[n]}3\n'
            f'{motion} {letters[a]}{end[a]:.15f} {letters[b]}{end[b]:.15f} '
            f'{offsets[a]}-12.5 {offsets[b]}0 F600')
    path = gcode_path(text)
    points = path.curve.point(U)
    center = np.zeros(3)
    center[n] = 0.003
    np.testing.assert_allclose(np.linalg.norm(points - center, axis=1) / radius, 1.0,
                               rtol=0, atol=1e-12)
    np.testing.assert_allclose(points[:, n], 0.003, rtol=0, atol=1e-18)
    angles = _angles(points, center, a, b)
    assert np.all(sign * np.diff(angles) > 0.0)
    assert angles[-1] - angles[0] == pytest.approx(angle, rel=1e-12)
    assert path.report.arcs == 1 and path.report.lines == 0


def test_lines_are_the_straight_segment_at_uniform_speed():
    """
    A G1 move is the segment: every point on it, at the fraction u of its length.

    The degree-raised line has control points A, (A + B) / 2, B and unit weights: r(u) = A +
    u (B - A) exactly up to rounding (1e-17 m on a 30 mm segment).
    """
    path = gcode_path('G21 G0 X1 Y2 Z3\nG1 X21 Y-8 Z7 F600')
    start, end = np.array([1.0, 2.0, 3.0]) * 1e-3, np.array([21.0, -8.0, 7.0]) * 1e-3
    np.testing.assert_allclose(path.curve.point(U), start + U[:, None] * (end - start),
                               rtol=0, atol=1e-17)


def test_joints_are_continuous_and_tangent_where_the_program_is():
    """
    At every joint of the pocket outline the pieces meet and share their tangent.

    Positions at each interior knot from the left and the right span agree to rounding; unit
    tangents agree to 1e-9 rad (the program's arcs and lines are tangent to its written
    digits).
    """
    curve = load_gcode(POCKET).curve
    for knot in np.unique(curve.knots[3:-3]).tolist():
        left = curve.derivatives(np.nextafter(knot, -math.inf), 1)
        right = curve.derivatives(knot, 1)
        np.testing.assert_allclose(left[0], right[0], rtol=0, atol=1e-16)
        assert turn_angle(left[1] / np.linalg.norm(left[1]),
                          right[1] / np.linalg.norm(right[1])) < 1e-9


def test_the_shipped_pocket_outline():
    """
    config/pocket_outline.nc: 520 mm, closed, planar (z normal), no corner, four feeds.

    Oracle for the length: 120 + 2 * 60 + 2 * 30 mm of lines, four quarter circles of 20 mm,
    two of 10 mm and a half circle of 20 mm: 300 + 70 pi mm.
    """
    path = load_gcode(POCKET)
    assert path.curve.is_closed
    assert ArcLengthMap(path.curve).length_m == pytest.approx(0.3 + 0.07 * math.pi, rel=1e-12)
    np.testing.assert_allclose(plane_normal_of(path.curve.control_points), [0, 0, 1])
    assert path.report.corners == () and (path.report.lines, path.report.arcs) == (6, 7)
    assert sorted({block.feed_m_s for block in path.blocks}) == [0.025, 0.04, 0.05]
    assert not any(block.stop for block in path.blocks)


def _square(tolerance_m: float, **options):
    text = 'G21 G0 X0 Y0\nG1 X40 F3000\nG1 Y30\nG1 X0 F1500\nG1 Y0'
    return gcode_path(text, GcodeOptions(corner_tolerance_m=tolerance_m, **options))


def test_right_angle_corners_are_rounded_by_the_analytic_arc():
    """
    Between two lines the blend is the circular arc tangent to both within the tolerance.

    Oracle: for a turn beta the arc of radius R = tol cos(beta/2) / (1 - cos(beta/2)) passes
    at tol from the corner and touches the lines d = R tan(beta/2) from it. Right angles,
    tol 20 um: d = R = 48.28 um; every blend point at R from the arc's centre (1e-12
    relative), the nearest point of the blend at tol from the corner.
    """
    tol = 20e-6
    path = _square(tol)
    half = 0.25 * math.pi
    radius = tol * math.cos(half) / (1.0 - math.cos(half))
    assert path.report.rounded_corners == 3 and path.report.kept_corners == 0
    for corner in path.report.corners:
        assert corner.cut_m == pytest.approx(radius * math.tan(half), rel=1e-9)
        assert corner.deviation_m == pytest.approx(tol, rel=1e-6)
    # the first corner, at (40, 0) mm: the arc's centre is (40 - R, R) mm; the blend is the
    # second block (its own feed), sampled on its parameter span
    center = np.array([0.04 - radius, radius, 0.0])
    corner = np.array([0.04, 0.0, 0.0])
    blend = path.curve.point(np.linspace(path.blocks[0].u_end, path.blocks[1].u_end, 200_001))
    np.testing.assert_allclose(np.linalg.norm(blend - center, axis=1) / radius, 1.0,
                               rtol=0, atol=1e-12)
    np.testing.assert_allclose(blend[[0, -1]], [[0.04 - radius, 0, 0], [0.04, radius, 0]],
                               rtol=0, atol=1e-17)
    # 200 000 samples of a 76 um arc: the sampled minimum exceeds the true one by < 1e-16 m
    assert np.min(np.linalg.norm(blend - corner, axis=1)) == pytest.approx(tol, rel=1e-9)


def test_a_corner_between_a_line_and_an_arc_stays_within_the_tolerance():
    """
    A line meeting an arc at 90 deg: the blend stays within tol of the programmed path.

    Oracle: the distance of dense points near the corner to the programmed line (the x axis)
    and arc (radius 10 mm round (20, 0) mm, leaving (30, 0) mm upwards), computed here; and the
    curve is tangent at both ends of the blend (G1).
    """
    tol = 20e-6
    text = 'G21 G0 X0 Y0\nG1 X30 F3000\nG3 X20 Y10 I-10 J0'
    path = gcode_path(text, GcodeOptions(corner_tolerance_m=tol))
    (corner,) = path.report.corners
    assert not corner.kept and corner.turn_rad == pytest.approx(0.5 * math.pi, rel=1e-12)
    points = path.curve.point(np.linspace(0.0, 1.0, 400_001))
    to_line = np.where(points[:, 0] <= 0.03, np.abs(points[:, 1]),
                       np.linalg.norm(points - [0.03, 0.0, 0.0], axis=1))
    to_arc = np.abs(np.linalg.norm(points - [0.02, 0.0, 0.0], axis=1) - 0.01)
    assert np.max(np.minimum(to_line, to_arc)) <= tol * (1 + 1e-9)
    # the blend (the second block) passes within tol of the corner: sampled on its own span
    blend = path.curve.point(np.linspace(path.blocks[0].u_end, path.blocks[1].u_end, 200_001))
    assert np.min(np.linalg.norm(blend - [0.03, 0.0, 0.0], axis=1)) <= tol * (1 + 1e-9)
    for knot in np.unique(path.curve.knots[3:-3]).tolist():
        left = path.curve.derivatives(np.nextafter(knot, -math.inf), 1)[1]
        right = path.curve.derivatives(knot, 1)[1]
        assert turn_angle(left / np.linalg.norm(left), right / np.linalg.norm(right)) < 1e-9


def test_blend_feeds_are_the_lower_neighbour_capped_by_the_normal_acceleration():
    """A blend of radius R runs at most at sqrt(a_n R) and at the lower of the two feeds."""
    path = _square(20e-6, normal_accel_m_s2=0.1)
    radius = 20e-6 * math.cos(0.25 * math.pi) / (1.0 - math.cos(0.25 * math.pi))
    feeds = [block.feed_m_s for block in path.blocks]
    assert feeds[1] == pytest.approx(math.sqrt(0.1 * radius), rel=1e-9)
    assert feeds[0] == 0.05 and feeds[-1] == 0.025
    assert len(path.blocks) == 7


def test_kept_corners_stop_the_motion_and_the_foot_point_turns_them():
    """
    With tolerance 0 the corners stay sharp: the time law stops on each, the tangent jumps.

    Then the foot point of a point just inside the corner, moving along the outgoing line, is
    on the path (oracle: its distance to the nearer of the two lines, computed here), not
    stuck on the incoming line's extension; the planar local frame keeps the plane normal on
    both sides.
    """
    path = _square(0.0)
    corners = corner_parameters(path.curve)
    assert len(corners) == 3 and path.report.kept_corners == 3
    assert [block.stop for block in path.blocks] == [True, True, True, False]
    np.testing.assert_array_equal([block.u_end for block in path.blocks[:3]], corners)
    law = BlockFeedTimeLaw(ArcLengthMap(path.curve), path.blocks, 0.5, 10.0)
    np.testing.assert_array_equal(law.junction_speeds_m_s[1:4], 0.0)
    # along the outgoing line x = 40 mm, 3 um inside the square (x = 39.997 mm), 2 um off
    # the plane
    tracker = FootPointTracker(path.curve, float(corners[0]) - 1e-4)
    for y in np.linspace(-0.001e-3, 0.2e-3, 60):
        point = np.array([0.04 - 3e-6, y, 2e-6])
        foot = tracker.update(point)
        to_incoming = math.hypot(y, 2e-6)  # x = 39.997 mm lies within the incoming segment
        to_outgoing = math.hypot(3e-6, 2e-6) if y >= 0.0 else math.hypot(3e-6, y, 2e-6)
        assert foot.distance_m == pytest.approx(min(to_incoming, to_outgoing), rel=1e-9), y
    normal = np.array([0.0, 0.0, 1.0])
    knot = float(corners[0])
    for u, tangent in ((np.nextafter(knot, -math.inf), [1, 0, 0]), (knot, [0, 1, 0])):
        d = path.curve.derivatives(u, 3)
        frame = local_frame(d[1], d[2], d[3], plane_normal=normal)
        np.testing.assert_allclose(frame.tangent, tangent, atol=1e-15)
        np.testing.assert_allclose(frame.binormal, normal, atol=1e-15)


def test_sharp_reversals_are_kept_even_with_a_tolerance():
    """A 175 deg turn is not rounded (the blend would be a hairpin): kept, with the reason."""
    angle = math.radians(175.0)
    text = (f'G21 G0 X0 Y0\nG1 X10 F600\n'
            f'G1 X{10 + 10 * math.cos(angle):.12f} Y{10 * math.sin(angle):.12f}')
    (corner,) = gcode_path(text).report.corners
    assert corner.kept and 'more than 170' in corner.reason


def test_round_trip_through_the_path_definition():
    """
    A G-code path written as a path definition and read back is the same path and law.

    The definition is what a bag stores (metres, so the control points come back bit for bit);
    the feed blocks come back equal and the time law built from them gives the same bits.
    """
    path = load_gcode(POCKET)
    definition = yaml.safe_load(yaml.safe_dump(nurbs_to_mapping(path.curve, 'm', path.blocks)))
    curve = load_nurbs_path(definition)
    assert curve.control_points.tobytes() == path.curve.control_points.tobytes()
    assert curve.knots.tobytes() == path.curve.knots.tobytes()
    assert curve.weights.tobytes() == path.curve.weights.tobytes()
    blocks = load_feed_blocks(definition)
    assert blocks == path.blocks
    t = np.linspace(0.0, 14.0, 501)
    original = BlockFeedTimeLaw(ArcLengthMap(path.curve), path.blocks, 0.5, 10.0).evaluate(t)
    rebuilt = BlockFeedTimeLaw(ArcLengthMap(curve), blocks, 0.5, 10.0).evaluate(t)
    assert original.u.tobytes() == rebuilt.u.tobytes()
    assert original.du_dt.tobytes() == rebuilt.du_dt.tobytes()


def test_unreadable_file_and_bad_options_are_refused(tmp_path):
    """A missing file names it; a negative tolerance is refused."""
    with pytest.raises(GcodeError, match='cannot read the G-code file'):
        load_gcode(tmp_path / 'missing.nc')
    with pytest.raises(GcodeError, match='corner_tolerance_m must be a finite number >= 0'):
        GcodeOptions(corner_tolerance_m=-1.0)
