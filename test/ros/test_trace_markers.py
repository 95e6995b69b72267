"""
The trace markers: the colour scale, and the trace_markers node on real rclpy.

The node is fed the exact circle of ``config/example_path.yaml`` (radius 50 mm in the plane
x = 420 mm, centre z = 715 mm) as its path definition and joint states whose TCP was put, by
inverse kinematics, at chosen radial offsets d from the circle. The oracle is the circle's
geometry: contour error |d|, foot point centre + 50 mm in the direction of the point, colour
the linear interpolation green - yellow - red written out here.
"""

import math
import pathlib

import numpy as np
import pytest
import rclpy
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from sr4c_contour.core.robot.inverse_kinematics import solve_ik
from sr4c_contour.core.robot.model import RobotModel
from sr4c_contour.core.robot.tables import dh_forward_kinematics
from sr4c_contour.core.robot.tool_orientation import tool_orientation
from sr4c_contour.nodes.trace_markers import CONTOUR_TRACE, TraceMarkers
from sr4c_contour.ros import qos, topics
from sr4c_contour.ros.conversions import (
    error_colors, joint_state_msg, MarkerInputError, nice_full_scale, trace_marker_array)
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray

REPO = pathlib.Path(__file__).resolve().parents[2]
CENTRE_M = np.array([0.420, 0.0, 0.715])
RADIUS_M = 0.050
GREEN, YELLOW, RED = (0.10, 0.75, 0.20), (0.95, 0.80, 0.10), (0.85, 0.10, 0.10)
TIMEOUT_S = 10.0
# IK converges to 1e-10 m; the tracker's Newton projection to ~1e-12 m on this circle.
POSITION_TOLERANCE_M = 1e-9


def _mix(a, b, f):
    return tuple((1 - f) * x + f * y for x, y in zip(a, b))


def test_error_colors_run_green_yellow_red_and_saturate():
    """0 -> green, half -> yellow, full and beyond -> red, linear in between."""
    scale = 200e-6
    errors = [0.0, 50e-6, 100e-6, 150e-6, 200e-6, 1.0, -1e-6]
    expected = [GREEN, _mix(GREEN, YELLOW, 0.5), YELLOW, _mix(YELLOW, RED, 0.5), RED, RED,
                GREEN]
    np.testing.assert_allclose(error_colors(errors, scale), expected, rtol=0, atol=1e-15)
    for bad in (0.0, -1.0, math.nan, math.inf):
        with pytest.raises(MarkerInputError, match='full_scale_m must be finite and > 0'):
            error_colors([0.0], bad)
    with pytest.raises(MarkerInputError, match='errors_m must be finite'):
        error_colors([math.nan], scale)


@pytest.mark.parametrize('value, scale', [
    (180.5e-6, 200e-6), (200e-6, 200e-6), (1.15e-6, 2e-6), (0.7e-6, 1e-6), (3e-3, 5e-3),
    (5.01e-3, 10e-3), (0.0, 1e-6), (math.nan, 1e-6)])
def test_nice_full_scale_rounds_up_to_1_2_5(value, scale):
    """The colour scale is the next 1, 2 or 5 x 10^n at or above the largest error."""
    assert nice_full_scale(value) == pytest.approx(scale, rel=1e-12)


def test_trace_marker_array_refuses_bad_shapes():
    """Mismatched errors and points, or a wrong foot point, are named in the message."""
    stamp = rclpy.time.Time().to_msg()
    with pytest.raises(MarkerInputError, match=r'errors_m must have shape \(2,\)'):
        trace_marker_array(np.zeros((2, 3)), [0.0], np.zeros(3), full_scale_m=1.0, stamp=stamp,
                           frame_id='base_link')
    with pytest.raises(MarkerInputError, match='points_m must have shape'):
        trace_marker_array(np.zeros((2, 2)), [0.0, 0.0], np.zeros(3), full_scale_m=1.0,
                           stamp=stamp, frame_id='base_link')


def circle_targets(offsets_m, angles_rad) -> np.ndarray:
    """Return points at radial offset d from the circle, at the given angles in the y-z plane."""
    return np.array([CENTRE_M + (RADIUS_M + d) * np.array([0.0, math.cos(a), math.sin(a)])
                     for d, a in zip(offsets_m, angles_rad)])


@pytest.fixture(scope='module')
def ik_states():
    """Joint positions putting the TCP at radial offsets 0, 100, 200, 400, -150 um."""
    model = RobotModel()
    offsets = np.array([0.0, 100e-6, 200e-6, 400e-6, -150e-6])
    angles = np.linspace(0.2, 0.6, offsets.size)
    targets = circle_targets(offsets, angles)
    q = np.zeros(6)
    qs = []
    for target in targets:
        q = solve_ik(model, target, tool_orientation(math.pi / 4), q).q
        qs.append(q)
    return offsets, angles, targets, np.array(qs)


class Probe:
    """Publishes the path and joint states, collects contour_trace."""

    def __init__(self, context) -> None:
        """Create the publishers and the subscription."""
        self.node = rclpy.create_node('trace_probe', context=context)
        self.path_pub = self.node.create_publisher(String, topics.PATH_DEFINITION,
                                                   qos.LATCHED_QOS)
        self.state_pub = self.node.create_publisher(JointState, topics.TRUE_JOINT_STATES,
                                                    qos.RECORD_QOS)
        self.received: list[MarkerArray] = []
        self.sub = self.node.create_subscription(MarkerArray, CONTOUR_TRACE,
                                                 self.received.append, qos.MARKER_QOS)

    def matched(self) -> bool:
        """Tell whether the node's endpoints and the probe's matched."""
        return (self.path_pub.get_subscription_count() >= 1
                and self.state_pub.get_subscription_count() >= 1
                and self.sub.get_publisher_count() >= 1)


def _by_ns(msg: MarkerArray) -> dict:
    return {m.ns: m for m in msg.markers}


def _foot(point: np.ndarray) -> np.ndarray:
    radial = point - CENTRE_M
    radial[0] = 0.0
    return CENTRE_M + RADIUS_M * radial / np.linalg.norm(radial)


@pytest.mark.parametrize('magnification', [1.0, 20.0])
def test_node_draws_the_trace_coloured_by_the_true_contour_error(
        ros_context, executor, spin_until, ik_states, magnification):
    """Points, colours, foot point and label follow the circle's geometry."""
    offsets, _, targets, qs = ik_states
    # IK put the TCP where intended (checked against numpy DH, not the node's Pinocchio)
    np.testing.assert_allclose([dh_forward_kinematics(q)[-1][:3, 3] for q in qs], targets,
                               rtol=0, atol=POSITION_TOLERANCE_M)
    node = TraceMarkers(context=ros_context, parameter_overrides=[
        Parameter('publish_period_s', value=0.05), Parameter('color_full_scale_um', value=400.0),
        Parameter('deviation_magnification', value=magnification)])
    probe = Probe(ros_context)
    executor.add_node(node)
    executor.add_node(probe.node)
    try:
        assert spin_until(executor, probe.matched, TIMEOUT_S)
        probe.path_pub.publish(String(data=(REPO / 'config' / 'example_path.yaml').read_text()))
        assert spin_until(executor, lambda: node._tracker is not None, TIMEOUT_S)
        # 5 samples 10 ms apart become trace points; samples in between (5 ms) do not
        for k, q in enumerate(qs):
            probe.state_pub.publish(joint_state_msg(topics.JOINT_NAMES, q,
                                                    stamp=k * 10_000_000))
            probe.state_pub.publish(joint_state_msg(topics.JOINT_NAMES, qs[0],
                                                    stamp=k * 10_000_000 + 5_000_000))

        def complete() -> bool:
            return bool(probe.received) and \
                len(_by_ns(probe.received[-1])['trace'].points) == len(qs)
        assert spin_until(executor, complete, TIMEOUT_S), \
            [len(_by_ns(m)['trace'].points) for m in probe.received]
        markers = _by_ns(probe.received[-1])
        feet = np.array([_foot(t) for t in targets])
        drawn = feet + magnification * (targets - feet)
        points = np.array([(p.x, p.y, p.z) for p in markers['trace'].points])
        np.testing.assert_allclose(points, drawn, rtol=0,
                                   atol=magnification * POSITION_TOLERANCE_M)
        colors = np.array([(c.r, c.g, c.b) for c in markers['trace'].colors])
        expected = [GREEN, _mix(GREEN, YELLOW, 0.5), YELLOW, RED, _mix(GREEN, YELLOW, 0.75)]
        # a colour moves by 1 / (200 um) per metre of error: 1e-9 m is 5e-6 in colour
        np.testing.assert_allclose(colors, expected, rtol=0, atol=1e-5)
        foot = markers['foot_point'].pose.position
        np.testing.assert_allclose((foot.x, foot.y, foot.z), feet[-1], rtol=0,
                                   atol=POSITION_TOLERANCE_M)
        np.testing.assert_allclose(node.errors_m, np.abs(offsets), rtol=0,
                                   atol=POSITION_TOLERANCE_M)
        assert markers['label'].text.startswith('contour error 150.0 um (red >= 400 um)')
        assert ('deviation drawn x20' in markers['label'].text) == (magnification == 20.0)
        assert all(m.header.frame_id == 'base_link' for m in markers.values())

        # a stamp before the last one (a bag played again) starts a new trace
        probe.state_pub.publish(joint_state_msg(topics.JOINT_NAMES, qs[3], stamp=0))
        assert spin_until(executor, lambda: len(
            _by_ns(probe.received[-1])['trace'].points) == 1, TIMEOUT_S)
        assert node.counters['resets'] == 1
    finally:
        for n in (node, probe.node):
            executor.remove_node(n)
            n.destroy_node()


def test_live_parameters_are_range_checked(make_node):
    """color_full_scale_um takes a new value; out of range is refused with the range."""
    node = make_node(TraceMarkers)
    assert node.set_parameters([Parameter('color_full_scale_um', value=250.0)])[0].successful
    assert node.full_scale_m() == pytest.approx(250e-6, rel=1e-15)
    result = node.set_parameters([Parameter('deviation_magnification', value=0.5)])[0]
    assert not result.successful
    assert 'deviation_magnification' in result.reason
    result = node.set_parameters([Parameter('trace_period_s', value=0.5)])[0]
    assert not result.successful  # read-only


def test_rviz_config_shows_the_topics_the_package_publishes():
    """config/sr4c.rviz parses and subscribes to the package's topics with compatible QoS."""
    import yaml
    config = yaml.safe_load((REPO / 'config' / 'sr4c.rviz').read_text())
    manager = config['Visualization Manager']
    assert manager['Global Options']['Fixed Frame'] == topics.BASE_FRAME
    subscribed = {}
    for display in manager['Displays']:
        topic = display.get('Description Topic') or display.get('Topic')
        if topic:
            subscribed[topic['Value']] = (display['Class'], topic['Durability Policy'])
    assert subscribed == {
        '/' + topics.ROBOT_DESCRIPTION: ('rviz_default_plugins/RobotModel', 'Transient Local'),
        '/' + topics.PATH: ('rviz_default_plugins/Path', 'Transient Local'),
        '/' + CONTOUR_TRACE: ('rviz_default_plugins/MarkerArray', 'Volatile'),
        '/path_markers': ('rviz_default_plugins/MarkerArray', 'Transient Local')}
    # a transient-local reader needs a transient-local writer: the latched topics are latched
    assert topics.topic_spec(topics.ROBOT_DESCRIPTION).latched
    assert topics.topic_spec(topics.PATH).latched


def test_unknown_or_invalid_overrides_are_refused(ros_context):
    """A misspelt parameter or a value out of range stops the node with the key named."""
    from sr4c_contour.ros.parameters import ParameterError
    with pytest.raises(ParameterError, match='color_full_scale_um'):
        TraceMarkers(context=ros_context,
                     parameter_overrides=[Parameter('colour_full_scale_um', value=1.0)])
    with pytest.raises(ParameterError, match='trace_period_s'):
        TraceMarkers(context=ros_context,
                     parameter_overrides=[Parameter('trace_period_s', value=0.0)])
