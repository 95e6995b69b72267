"""
trace_markers: the executed TCP trace, coloured by the true contour error, for RViz.

Subscribes to ``path_definition`` (latched) and ``sim/true_joint_states`` (remap it to
``joint_states`` to draw the measured arm instead). Every ``trace_period_s`` of sim time (by the
samples' header stamps) it computes the TCP position with Pinocchio and its foot point on the
commanded path with the foot-point tracker of the offline experiment, and keeps the point and
its contour error (up to ``max_trace_points``, oldest dropped). Every ``publish_period_s`` of
wall time it publishes ``contour_trace`` (also when nothing changed, so that a viewer
started after the run still gets the trace)
(visualization_msgs/MarkerArray, :func:`sr4c_contour.ros.conversions.trace_marker_array`): the
trace as a coloured line strip (green at zero, red at ``color_full_scale_um`` or above; 0
means the largest error seen so far), the latest TCP, its foot point and a text label. With
``deviation_magnification`` m > 1 each trace point is drawn at foot + m (x - foot), so that
micrometre errors become visible on a 200 mm path (the label says so).

A sample stamped before the previous one (a bag played again, a new run) or a new path
definition clears the trace. Stamps of the markers come from the node clock, so run it with
``use_sim_time:=true`` in the graph. The node draws; it is not part of the control loop, and
the loop does not wait for it.
"""

import time

import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import JointState
from sr4c_contour.core.errors import Sr4cError
from sr4c_contour.core.experiment.run_path import path_from_definition
from sr4c_contour.core.geometry.foot_point_tracker import FootPointTracker
from sr4c_contour.core.robot.model import RobotModel
from sr4c_contour.ros import qos, topics
from sr4c_contour.ros.conversions import (arrays_from_joint_state, MessageError,
                                          parse_path_definition)
from sr4c_contour.ros.conversions import nice_full_scale, trace_marker_array, UM_PER_M
from sr4c_contour.ros.node_main import run_node
from sr4c_contour.ros.node_support import declare_parameters, NODE_PARAMETERS
from sr4c_contour.ros.parameters import python_value
from sr4c_contour.ros.transport import transport_note, use_udp_only
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray

NODE_NAME = 'trace_markers'
CONTOUR_TRACE = 'contour_trace'
NS_PER_S = 1_000_000_000


PARAMETERS = NODE_PARAMETERS[NODE_NAME]
_BY_NAME = {p.key: p for p in PARAMETERS}


class TraceMarkers(Node):
    """Publishes the executed TCP trace coloured by contour error as a MarkerArray."""

    def __init__(self, **kwargs) -> None:
        """
        Declare the parameters, create the topics and the publishing timer.

        :param kwargs: forwarded to Node (tests pass context= and parameter_overrides=).
        """
        super().__init__(NODE_NAME, **kwargs)
        try:
            parameters = declare_parameters(self, NODE_NAME)
            values = parameters.node
        except Exception:
            self.destroy_node()
            raise
        self._period_ns = int(round(values['trace_period_s'] * NS_PER_S))
        self._max_points = int(values['max_trace_points'])
        self._live = {k: float(values[k]) for k in
                      ('color_full_scale_um', 'deviation_magnification', 'line_width_m')}
        self.add_on_set_parameters_callback(self._on_set_parameters)

        # the arm of the run settings given to the node (robot.urdf_file, robot.tcp_frame),
        # the SR4C by default
        arm = parameters.run.robot
        self._model = RobotModel.from_description(arm.description)
        self._joint_names = arm.joint_names
        self._tracker = None
        self._path_text = None
        self.points_m: list = []
        self.feet_m: list = []
        self.errors_m: list[float] = []
        self._last_stamp_ns = None
        self._last_point_ns = None
        self.counters = {'samples': 0, 'samples_before_path': 0, 'rejected_samples': 0,
                         'resets': 0, 'published': 0}

        self._publisher = self.create_publisher(MarkerArray, CONTOUR_TRACE, qos.MARKER_QOS)
        self.create_subscription(String, topics.PATH_DEFINITION, self._on_path,
                                 qos.LATCHED_QOS)
        self.create_subscription(JointState, topics.TRUE_JOINT_STATES, self._on_state,
                                 qos.STATE_QOS)
        self._timer = self.create_timer(values['publish_period_s'], self.publish_markers,
                                        clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(
            f'trace every {values["trace_period_s"]} s of sim time from '
            f'{self.resolve_topic_name(topics.TRUE_JOINT_STATES)}, published on '
            f'{self.resolve_topic_name(CONTOUR_TRACE)} every {values["publish_period_s"]} s '
            f'(wall); up to {self._max_points} points; colour full scale '
            f'{self._live["color_full_scale_um"] or "auto"} um, deviation x'
            f'{self._live["deviation_magnification"]:g}; {transport_note()}')

    def _on_set_parameters(self, parameters) -> SetParametersResult:
        for parameter in parameters:
            spec = _BY_NAME.get(parameter.name)
            if spec is None or spec.read_only:
                continue
            try:
                spec.validate(python_value(parameter.value))
            except Sr4cError as error:
                return SetParametersResult(successful=False, reason=str(error))
        for parameter in parameters:
            if parameter.name in self._live:
                self._live[parameter.name] = float(parameter.value)
        return SetParametersResult(successful=True)

    def _clear(self) -> None:
        self.points_m.clear()
        self.feet_m.clear()
        self.errors_m.clear()
        self._last_point_ns = None

    def _on_path(self, msg: String) -> None:
        if msg.data == self._path_text:
            return
        try:
            path = path_from_definition(parse_path_definition(msg.data))
        except Sr4cError as error:
            self.get_logger().error(f'path_definition is not a valid path definition: {error}')
            return
        self._path_text = msg.data
        self._path = path
        self._tracker = FootPointTracker(path, path.u_start)
        if self.points_m:
            self.counters['resets'] += 1
        self._clear()
        self.get_logger().info(f'path: {msg.data.splitlines()[0] if msg.data else "?"} ...')

    def _on_state(self, msg: JointState) -> None:
        self.counters['samples'] += 1
        if self._tracker is None:
            self.counters['samples_before_path'] += 1
            return
        try:
            arrays = arrays_from_joint_state(msg, self._joint_names, require=('position',))
        except MessageError as error:
            self.counters['rejected_samples'] += 1
            self.get_logger().warning(f'joint state ignored: {error}',
                                      throttle_duration_sec=5.0)
            return
        stamp = arrays.stamp_ns
        if self._last_stamp_ns is not None and stamp < self._last_stamp_ns:
            self.counters['resets'] += 1
            self._tracker = FootPointTracker(self._path, self._path.u_start)
            self._clear()
        self._last_stamp_ns = stamp
        if self._last_point_ns is not None and stamp - self._last_point_ns < self._period_ns:
            return
        self._last_point_ns = stamp
        x = self._model.tcp_position(arrays.q)
        foot = self._tracker.update(x)
        self.points_m.append(x)
        self.feet_m.append(foot.point_m)
        self.errors_m.append(foot.distance_m)
        if len(self.points_m) > self._max_points:
            del self.points_m[0], self.feet_m[0], self.errors_m[0]

    def full_scale_m(self) -> float:
        """
        Return the contour error drawn in full red.

        :return: color_full_scale_um in m, or the rounded-up largest error kept if it is 0.
        """
        explicit = self._live['color_full_scale_um']
        if explicit > 0.0:
            return explicit / UM_PER_M
        return nice_full_scale(max(self.errors_m, default=0.0))

    def build_markers(self) -> MarkerArray:
        """
        Build the markers of the trace kept so far.

        :return: the MarkerArray (namespaces trace, tcp, foot_point, label).
        """
        points, feet = np.array(self.points_m), np.array(self.feet_m)
        magnification = self._live['deviation_magnification']
        drawn = feet + magnification * (points - feet)
        markers = trace_marker_array(
            drawn, self.errors_m, feet[-1], full_scale_m=self.full_scale_m(),
            stamp=self.get_clock().now().to_msg(), frame_id=topics.BASE_FRAME,
            line_width_m=self._live['line_width_m'])
        if magnification != 1.0:
            markers.markers[-1].text += f', deviation drawn x{magnification:g}'
        return markers

    def publish_markers(self) -> None:
        """Publish contour_trace (also when unchanged: a viewer may have joined late)."""
        if not self.points_m:
            return
        started = time.monotonic()
        self._publisher.publish(self.build_markers())
        self.counters['published'] += 1
        self.get_logger().debug(f'{len(self.points_m)} trace points published in '
                                f'{(time.monotonic() - started) * 1e3:.1f} ms')


def main(args=None) -> int:
    """
    Run the trace_markers node until SIGINT or SIGTERM.

    :param args: command line arguments; None for sys.argv.
    :return: exit code.
    """
    use_udp_only()  # off the critical path: see sr4c_contour.ros.transport
    return run_node(TraceMarkers, args)


if __name__ == '__main__':
    raise SystemExit(main())
