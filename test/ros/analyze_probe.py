"""
A probe graph for the analysis tests: the contract topics of an offline run into a real recorder.

:class:`Graph` publishes what the node graph publishes, from a probe node, into an in-process
error_logger writing a real bag; :func:`publish_run` publishes the steps of the short offline
run. Shared by ``test_analyze.py`` and ``test_analyze_faults.py`` (their fixtures are in this
directory's ``conftest.py``).
"""

import pathlib

from geometry_msgs.msg import Vector3Stamped
import numpy as np
import rclpy
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from sr4c_contour.core.experiment.run_path import path_definition
from sr4c_contour.core.experiment.setpoints import SetpointGenerator
from sr4c_contour.nodes.error_logger import ErrorLogger
from sr4c_contour.ros import qos, topics
from sr4c_contour.ros.conversions import (experiment_config_yaml, joint_state_msg, setpoint_msg,
                                          vector3_stamped)
from sr4c_contour.ros.topics import JOINT_NAMES, LOCAL_TASK_FRAME
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory
import yaml

DISCOVERY_TIMEOUT_S = 10.0  # TOOLCHAIN.md: matching usually takes 50 ms, sometimes 2-3 s
DELIVERY_TIMEOUT_S = 10.0
RECORDED = [topics.EXPERIMENT_CONFIG, topics.PATH_DEFINITION, topics.SETPOINT,
            topics.TRUE_JOINT_STATES, topics.CONTOUR_ERROR_LOCAL, topics.JOINT_EFFORT_COMMAND,
            topics.TRACKING_ERROR, topics.DIAGNOSTICS]


class Graph:
    """A probe publishing the contract topics into an in-process error_logger."""

    def __init__(self, context, executor, spin_until, bag: pathlib.Path) -> None:
        """Create the probe, publish the latched topics, start the logger, wait for matching."""
        self.executor, self.spin_until = executor, spin_until
        self.probe = rclpy.create_node('analyze_probe', context=context)
        executor.add_node(self.probe)
        self.latched = {
            name: self.probe.create_publisher(String, name, qos.LATCHED_QOS)
            for name in (topics.EXPERIMENT_CONFIG, topics.PATH_DEFINITION)}
        # a whole run is published as a burst: deep publishers (qos.py, STATE_DEPTH note)
        self.setpoint = self.probe.create_publisher(JointTrajectory, topics.SETPOINT,
                                                    qos.RECORD_LATCHED_QOS)
        self.truth = self.probe.create_publisher(JointState, topics.TRUE_JOINT_STATES,
                                                 qos.RECORD_QOS)
        self.contour = self.probe.create_publisher(Vector3Stamped, topics.CONTOUR_ERROR_LOCAL,
                                                   qos.RECORD_QOS)
        self.command = self.probe.create_publisher(JointState, topics.JOINT_EFFORT_COMMAND,
                                                   qos.RECORD_QOS)
        self.bag = bag
        self.logger = None
        self.sent: dict[str, int] = {}

    def start_logger(self, context) -> None:
        """Start the logger (after the latched samples, as in the graph) and wait for it."""
        self.logger = ErrorLogger(context=context, parameter_overrides=[
            Parameter('bag_path', value=str(self.bag)), Parameter('topics', value=RECORDED)])
        self.executor.add_node(self.logger)
        publishers = [*self.latched.values(), self.setpoint, self.truth, self.contour,
                      self.command]
        assert self.spin_until(self.executor, lambda: all(
            p.get_subscription_count() >= 1 for p in publishers), DISCOVERY_TIMEOUT_S)

    def publish(self, publisher, msg) -> None:
        """Publish one message and count it under its topic."""
        publisher.publish(msg)
        self.sent[publisher.topic_name] = self.sent.get(publisher.topic_name, 0) + 1

    def close(self) -> None:
        """Wait until the logger has every message, close the bag, destroy the nodes."""
        def received():
            counts = self.logger.message_counts
            return all(counts[topic] >= n for topic, n in self.sent.items())
        try:
            assert self.spin_until(self.executor, received, DELIVERY_TIMEOUT_S), \
                self.logger.message_counts
            self.logger.on_shutdown()
        finally:
            self.logger.destroy_node()
            self.probe.destroy_node()


def publish_run(g: Graph, offline, steps, *, skip=(), latched=True) -> None:
    """
    Publish the offline run's steps as the graph would.

    :param g: the graph.
    :param offline: the offline fixture.
    :param steps: step indices to publish.
    :param skip: (topic, k) pairs not to publish.
    :param latched: publish experiment_config and path_definition.
    """
    config, record, setup, q_steps = offline
    if latched:
        g.publish(g.latched[topics.EXPERIMENT_CONFIG],
                  String(data=experiment_config_yaml(config)))
        g.publish(g.latched[topics.PATH_DEFINITION],
                  String(data=yaml.safe_dump(path_definition(config))))
    generator = SetpointGenerator(setup.commanded_path, setup.time_law)
    for k in steps:
        stamp = k * 1_000_000  # t_k in ns at 1 kHz
        sample = generator.sample(record.t_s[k])
        np.testing.assert_array_equal(sample.position_m, record.x_desired_m[k])
        messages = {
            topics.TRUE_JOINT_STATES: (g.truth, joint_state_msg(
                JOINT_NAMES, q_steps[k], stamp=stamp)),
            topics.SETPOINT: (g.setpoint, setpoint_msg(
                sample.position_m, sample.velocity_m_s, sample.acceleration_m_s2, sample.u,
                sample.du_dt, sample.d2u_dt2, stamp=stamp)),
            topics.CONTOUR_ERROR_LOCAL: (g.contour, vector3_stamped(
                record.eps_local_m[k], stamp=stamp, frame_id=LOCAL_TASK_FRAME)),
            topics.JOINT_EFFORT_COMMAND: (g.command, joint_state_msg(
                JOINT_NAMES, effort=record.tau_nm[k], stamp=stamp)),
        }
        for topic, (publisher, msg) in messages.items():
            if (topic, k) not in skip:
                g.publish(publisher, msg)
