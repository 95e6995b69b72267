"""
In-process tests of the controller node: a probe node plays robot_sim (and the trajectory).

The oracle is the offline code path: a ControllerStack (or run_closed_loop) fed the same
measurements and setpoints. Messages carry float64 values exactly, so the commands must be
equal bit for bit, not merely close.
"""

import math
import re

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import Vector3Stamped
import numpy as np
import pytest
import rclpy
from rclpy.duration import Duration
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from sr4c_contour.core.experiment.closed_loop import run_closed_loop
from sr4c_contour.core.experiment.controller_stack import ControllerStack
from sr4c_contour.core.experiment.plant_setup import make_plant
from sr4c_contour.core.experiment.run_path import path_definition
from sr4c_contour.core.experiment.run_setup import build_setup, reference_geometry
from sr4c_contour.core.experiment.scenario import make_run_config
from sr4c_contour.core.experiment.setpoint_window import sample_row, SetpointBuffer
from sr4c_contour.core.experiment.setpoints import SetpointGenerator
from sr4c_contour.nodes.controller import ControllerNode
from sr4c_contour.nodes.trajectory import TrajectoryNode
from sr4c_contour.ros import qos, topics
from sr4c_contour.ros.conversions import (
    clock_msg, joint_state_msg, ns_from_time, path_definition_yaml, setpoint_msg,
    setpoint_window_msg)
from sr4c_contour.ros.topics import JOINT_NAMES
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

DISCOVERY_TIMEOUT_S = 10.0  # TOOLCHAIN.md: matching usually takes 50 ms, sometimes 2-3 s
DELIVERY_TIMEOUT_S = 10.0
# A small lemniscate (a = 3 mm) at 50 mm/s with the jerk-limited law: 371 steps at 1 kHz, no
# torque saturation (a clipped torque would hide differences), the realistic plant's noise.
SHORT_RUN = {'path.a_mm': 3.0, 'time_law.type': 'constant_feed', 'time_law.feed_mm_s': 50.0,
             'time_law.accel_mm_s2': 2000.0, 'time_law.jerk_mm_s3': 1e5,
             'time_law.settle_s': 0.01}
PERIOD_NS = 1_000_000  # rates.control_hz = 1000 (the default)
GAIN = 'controller.local_frame_ccc.contour_bandwidth_hz'


@pytest.fixture
def offline():
    """Return the offline run: config (realistic plant: noisy, quantised q), setup, generator."""
    config = make_run_config('offline', {**SHORT_RUN, 'plant.preset': 'realistic'})
    setup = build_setup(config)
    return config, setup, SetpointGenerator(setup.commanded_path, setup.time_law)


class Probe:
    """The controller's environment: publishes its inputs and records its outputs."""

    def __init__(self, ros_context, executor, spin_until) -> None:
        """Create the probe node with every publisher and subscription the tests use."""
        self.node = rclpy.create_node('probe', context=ros_context)
        executor.add_node(self.node)
        self.executor, self.spin_until = executor, spin_until
        node = self.node
        self.clock_pub = node.create_publisher(Clock, topics.CLOCK, qos.STATE_QOS)
        self.state_pub = node.create_publisher(JointState, topics.JOINT_STATES, qos.STATE_QOS)
        self.setpoint_pub = node.create_publisher(JointTrajectory, topics.SETPOINT,
                                                  qos.WINDOW_QOS)
        self.definition_pub = node.create_publisher(String, topics.PATH_DEFINITION,
                                                    qos.LATCHED_QOS)
        self.robot_pub = node.create_publisher(String, topics.ROBOT_DESCRIPTION,
                                               qos.LATCHED_QOS)
        self.commands, self.tracking, self.contour, self.diagnostics = [], [], [], []
        self.subs = [
            node.create_subscription(JointState, topics.JOINT_EFFORT_COMMAND,
                                     self.commands.append, qos.COMMAND_QOS),
            node.create_subscription(Vector3Stamped, topics.TRACKING_ERROR,
                                     self.tracking.append, qos.STATE_QOS),
            node.create_subscription(Vector3Stamped, topics.CONTOUR_ERROR_LOCAL,
                                     self.contour.append, qos.STATE_QOS),
            node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS,
                                     self.diagnostics.append, qos.DIAGNOSTICS_QOS)]

    def wait_matched(self, setpoint_publisher: bool = True) -> None:
        """Wait until the controller matched every topic (clock: its time source)."""
        pubs = [self.clock_pub, self.state_pub, self.definition_pub, self.robot_pub]
        pubs += [self.setpoint_pub] if setpoint_publisher else []
        assert self.spin_until(self.executor, lambda: (
            all(p.get_subscription_count() >= 1 for p in pubs)
            and all(s.get_publisher_count() >= 1 for s in self.subs)), DISCOVERY_TIMEOUT_S)

    def spin(self, predicate, what: str) -> None:
        """Spin until a predicate holds; fail naming what did not happen."""
        assert self.spin_until(self.executor, predicate, DELIVERY_TIMEOUT_S), what

    def send_path(self, definition) -> None:
        """Publish a path definition (latched)."""
        self.definition_pub.publish(String(data=path_definition_yaml(definition)))

    def give_robot(self, controller: ControllerNode, text: str | None = None) -> None:
        """Publish robot_description as robot_sim does (its run's URDF) and wait for it."""
        self.robot_pub.publish(String(
            data=controller.config.robot.description.urdf_xml if text is None else text))
        self.spin(lambda: (controller.pairing.description is not None
                           or controller.fault is not None), 'robot_description not taken')

    def give_path(self, controller: ControllerNode, definition) -> None:
        """
        Publish a path definition and wait until the controller has taken it.

        Topics are not ordered with each other, so a joint state published right after the
        path could overtake it (and be skipped, as it must be); robot_sim covers this by
        re-publishing step 0, the probe by waiting.
        """
        if controller.pairing.description is None:
            self.give_robot(controller)
        self.send_path(definition)
        self.spin(lambda: controller.has_path, 'path definition not taken')

    def clock(self, ns: int) -> None:
        """Publish /clock."""
        self.clock_pub.publish(clock_msg(ns))

    def state(self, ns: int, q) -> None:
        """Publish a measured joint state."""
        self.state_pub.publish(joint_state_msg(JOINT_NAMES, q=q, stamp=ns))

    def setpoint(self, ns: int, sample) -> None:
        """Publish a setpoint from a SetpointSample."""
        self.setpoint_pub.publish(setpoint_msg(
            sample.position_m, sample.velocity_m_s, sample.acceleration_m_s2, sample.u,
            sample.du_dt, sample.d2u_dt2, stamp=ns))

    def window(self, stamps_ns, samples) -> None:
        """Publish a setpoint window of many points from SetpointSamples."""
        self.setpoint_pub.publish(setpoint_window_msg(
            list(stamps_ns), [sample_row(sample) for sample in samples]))

    def command(self, index: int) -> JointState:
        """Wait for the command number ``index`` (0-based) and return it."""
        self.spin(lambda: len(self.commands) > index, f'no command number {index}')
        return self.commands[index]

    def step(self, k: int, q, sample=None) -> JointState:
        """
        Publish clock, the setpoint (a one-point window, unless None) and state of step k.

        Topics are not ordered with each other: the state goes out once the controller's reader
        has the setpoint (acknowledged), as the trajectory node's windows are in long before
        their states.
        """
        index = len(self.commands)
        self.clock(k * PERIOD_NS)
        if sample is not None:
            self.setpoint(k * PERIOD_NS, sample)
            assert self.setpoint_pub.wait_for_all_acked(Duration(seconds=DELIVERY_TIMEOUT_S))
        self.state(k * PERIOD_NS, q)
        return self.command(index)


@pytest.fixture
def probe(ros_context, executor, spin_until):
    """Yield the Probe; destroy its node afterwards."""
    harness = Probe(ros_context, executor, spin_until)
    try:
        yield harness
    finally:
        harness.node.destroy_node()


def effort(msg: JointState) -> list[float]:
    """Return the efforts of a command, checking names and empty position/velocity."""
    assert list(msg.name) == list(JOINT_NAMES)
    assert len(msg.position) == 0 and len(msg.velocity) == 0
    return list(msg.effort)


def vector(msg: Vector3Stamped) -> list[float]:
    """Return x, y, z of a Vector3Stamped."""
    return [msg.vector.x, msg.vector.y, msg.vector.z]


def offline_stack(config, setup, q0) -> ControllerStack:
    """Build the oracle stack from the path definition mapping (no YAML, no ROS)."""
    return ControllerStack(config, *reference_geometry(config, path_definition(config)), q0)


def bad_state(ns: int, names=JOINT_NAMES, q=None) -> JointState:
    """Build a JointState without validation (to send malformed ones)."""
    msg = JointState()
    msg.header.stamp = clock_msg(ns).clock
    msg.name = list(names)
    msg.position = [0.1] * len(names) if q is None else list(q)
    return msg


# --------------------------------------------------------------------------- lockstep


@pytest.mark.parametrize('window_points, critical_inputs',
                         [(1, 'thread'), (7, 'thread'), (1, 'executor'), (7, 'executor')])
def test_lockstep_commands_equal_offline_stack(make_node, probe, offline, window_points,
                                               critical_inputs):
    """
    N lockstep steps on a noisy plant: command and errors equal the offline stack's.

    The setpoints come as windows of ``window_points`` points published ahead (1: one per
    step, right before its state). The inputs of a step are taken by the node's own thread
    or by the executor (``critical_inputs``): the same commands.
    """
    config, setup, generator = offline
    controller = make_node(ControllerNode, critical_inputs=critical_inputs)
    probe.wait_matched()
    probe.give_path(controller, path_definition(config))
    plant = make_plant(config, setup.q0)
    t = np.arange(setup.n_steps) * config.control_period_s
    q = plant.measure()
    stack = offline_stack(config, setup, q)
    for k in range(40):
        if k:
            q = plant.measure()
        sample = generator.sample(t[k])
        if k % window_points == 0:
            ks = range(k, k + window_points)
            probe.window([j * PERIOD_NS for j in ks], [generator.sample(t[j]) for j in ks])
        msg = probe.step(k, q)
        expected = stack.step(q, sample)
        assert ns_from_time(msg.header.stamp) == k * PERIOD_NS
        assert effort(msg) == expected.tau_nm.tolist(), f'torque differs at step {k}'
        probe.spin(lambda: len(probe.contour) > k, 'no contour error')
        assert vector(probe.tracking[k]) == expected.tracking_error_m.tolist()
        assert vector(probe.contour[k]) == expected.contour_components_m.tolist()
        assert probe.tracking[k].header.frame_id == topics.BASE_FRAME
        assert probe.contour[k].header.frame_id == topics.LOCAL_TASK_FRAME
        plant.step(expected.tau_nm, config.control_period_s)
    assert np.array_equal(controller.stack.q0, stack.q0)  # q0 = the first measurement
    assert controller.counters['commands_sent'] == 40
    assert controller.counters['skipped_no_setpoint'] == 0


@pytest.mark.parametrize('every', [0, 3])
def test_tracking_error_every_steps_thins_only_that_topic(make_node, probe, offline, every):
    """tracking_error only for k % N == 0 (never for 0); commands and contour every step."""
    config, setup, generator = offline
    controller = make_node(ControllerNode, tracking_error_every_steps=every)
    probe.wait_matched()
    probe.give_path(controller, path_definition(config))
    plant = make_plant(config, setup.q0)
    t = np.arange(setup.n_steps) * config.control_period_s
    probe.window([j * PERIOD_NS for j in range(12)], [generator.sample(t[j]) for j in range(12)])
    q = plant.measure()
    stack = offline_stack(config, setup, q)
    expected_tracking = {}
    for k in range(12):
        if k:
            q = plant.measure()
        probe.step(k, q)
        expected = stack.step(q, generator.sample(t[k]))
        if every and k % every == 0:
            expected_tracking[k * PERIOD_NS] = expected.tracking_error_m.tolist()
        plant.step(expected.tau_nm, config.control_period_s)
    probe.spin(lambda: len(probe.contour) == 12, 'not every step got a contour error')
    if expected_tracking:  # the last one published is for step 9: wait for it
        probe.spin(lambda: len(probe.tracking) == len(expected_tracking), 'tracking missing')
    got = {ns_from_time(m.header.stamp): vector(m) for m in probe.tracking}
    assert got == expected_tracking
    assert controller.counters['commands_sent'] == 12


def test_graph_in_process_reproduces_offline_run(make_node, probe, offline):
    """Trajectory + controller driven by a probe plant give run_closed_loop's torques."""
    config, setup, _ = offline
    record = run_closed_loop(config, setup=setup)
    # The trajectory node publishes its first windows before the controller exists: they
    # reach it because the windows are latched (WINDOW_QOS).
    make_node(TrajectoryNode, **SHORT_RUN, setpoint_horizon_steps=50, setpoint_refill_steps=10)
    controller = make_node(ControllerNode, **SHORT_RUN)  # one run: the trajectory node's
    probe.wait_matched(setpoint_publisher=False)
    probe.spin(lambda: controller.has_path, 'no path definition from the trajectory node')
    probe.give_robot(controller)
    probe.spin(lambda: controller.counters['setpoint_windows'] == 5, 'start-up windows missing')
    plant = make_plant(config, setup.q0)
    for k in range(setup.n_steps):
        q = plant.measure()
        probe.clock(k * PERIOD_NS)  # robot_sim: clock first, then the state
        probe.state(k * PERIOD_NS, q)
        msg = probe.command(k)
        assert ns_from_time(msg.header.stamp) == k * PERIOD_NS
        assert effort(msg) == record.tau_nm[k].tolist(), f'torque differs at step {k}'
        plant.step(np.array(effort(msg)), config.control_period_s)
    probe.spin(lambda: len(probe.contour) == setup.n_steps, 'contour errors missing')
    assert np.array_equal([vector(m) for m in probe.contour], record.eps_local_m)
    assert controller.counters['commands_sent'] == setup.n_steps
    assert controller.counters['waited_for_setpoint'] == 0
    assert controller.buffer.counters.points == setup.n_steps  # every step once, none beyond


# --------------------------------------------------------------------------- safety


def test_no_command_before_path_setpoint_and_state(make_node, probe, offline):
    """Without the path, or before the first setpoint window, nothing is commanded."""
    config, setup, generator = offline
    controller = make_node(ControllerNode)
    probe.wait_matched()
    probe.state(0, setup.q0)  # before robot_description: not even held
    probe.spin(lambda: controller.counters['skipped_no_description'] == 1,
               'state before robot_description')
    probe.give_robot(controller)
    probe.state(0, setup.q0)
    probe.spin(lambda: controller.counters['skipped_no_path'] == 1, 'state before path')
    assert controller.stack is None
    probe.give_path(controller, path_definition(config))
    # Step 1: the state alone creates the stack but waits for the first window.
    probe.state(PERIOD_NS, setup.q0)
    probe.spin(lambda: controller.stack is not None, 'stack not created')
    probe.state(3 * PERIOD_NS, setup.q0)  # a newer state supersedes it, still waiting
    probe.spin(lambda: controller.counters['skipped_no_setpoint'] == 1, 'state 1 superseded')
    assert probe.commands == [] and controller.fault is None  # waiting is not a fault
    # The first window answers the state that waited: nothing else was sent before it.
    probe.window([3 * PERIOD_NS, 4 * PERIOD_NS],
                 [generator.sample(0.003), generator.sample(0.004)])
    msg = probe.command(0)
    assert ns_from_time(msg.header.stamp) == 3 * PERIOD_NS
    assert effort(msg) == offline_stack(config, setup, setup.q0).step(
        setup.q0, generator.sample(0.003)).tau_nm.tolist()
    msg = probe.step(4, setup.q0)
    assert ns_from_time(msg.header.stamp) == 4 * PERIOD_NS
    assert len(probe.commands) == 2
    assert controller.counters['commands_sent'] == 2


def test_stale_joint_state_is_not_answered(make_node, probe, offline):
    """A state more than stale_state_s behind the sim clock gets no command and is counted."""
    config, setup, generator = offline
    controller = make_node(ControllerNode, stale_state_s=0.05)
    probe.wait_matched()
    probe.give_path(controller, path_definition(config))
    now = 1_000_000_000
    probe.clock(now - PERIOD_NS)  # the clock is followed from its second consecutive tick
    probe.clock(now)
    probe.spin(lambda: controller.sim_time_ns == now, 'clock not followed')
    old = now - 51 * PERIOD_NS  # 51 ms behind > 50 ms
    probe.setpoint(old, generator.sample(0.0))
    probe.state(old, setup.q0)
    probe.spin(lambda: controller.counters['stale_states'] == 1, 'stale state not counted')
    assert controller.stack is None  # a stale state does not start the controller either
    within = now - 50 * PERIOD_NS  # exactly at the bound: still fresh
    msg = probe.step(within // PERIOD_NS, setup.q0, generator.sample(0.0))
    assert ns_from_time(msg.header.stamp) == within
    assert len(probe.commands) == 1
    assert controller.counters['stale_states'] == 1


def test_malformed_inputs_are_rejected(make_node, probe, offline):
    """NaN, wrong-size, unknown-name joint states and a NaN setpoint are rejected, counted."""
    config, setup, generator = offline
    controller = make_node(ControllerNode)
    probe.wait_matched()
    probe.give_path(controller, path_definition(config))
    sample = generator.sample(0.0)
    nan_q = setup.q0.tolist()
    nan_q[3] = math.nan
    # one at a time: the controller reads only the newest joint state (qos.LATEST_QOS)
    for count, msg in enumerate((bad_state(0, q=nan_q),
                                 bad_state(0, q=setup.q0.tolist()[:5], names=JOINT_NAMES),
                                 bad_state(0, names=JOINT_NAMES[:5] + ('joint_7',))), 1):
        probe.state_pub.publish(msg)
        probe.spin(lambda: controller.counters['rejected_joint_states'] == count,
                   f'rejection {count} not counted')
    bad_setpoint = setpoint_msg(sample.position_m, sample.velocity_m_s,
                                sample.acceleration_m_s2, sample.u, sample.du_dt,
                                sample.d2u_dt2, stamp=0)
    bad_setpoint.points[0].velocities[1] = math.inf
    probe.setpoint_pub.publish(bad_setpoint)
    probe.spin(lambda: controller.counters['rejected_joint_states'] == 3
               and controller.counters['rejected_setpoints'] == 1, 'rejections not counted')
    assert controller.stack is None
    # The rejected inputs did not touch the controller: the first command is the offline one.
    msg = probe.step(0, setup.q0, sample)
    assert effort(msg) == offline_stack(config, setup, setup.q0).step(
        setup.q0, sample).tau_nm.tolist()
    assert len(probe.commands) == 1


def test_invalid_or_changed_path_definition_is_rejected(make_node, probe, offline):
    """Bad YAML is rejected; a different path after the stack started is refused."""
    config, setup, generator = offline
    controller = make_node(ControllerNode)
    probe.wait_matched()
    probe.definition_pub.publish(String(data='type: [unclosed'))
    probe.spin(lambda: controller.counters['rejected_path_definitions'] == 1, 'bad YAML')
    probe.give_path(controller, path_definition(config))
    probe.step(0, setup.q0, generator.sample(0.0))
    other = path_definition(make_run_config('other', {'path.a_mm': 90.0}))
    probe.send_path(other)
    probe.spin(lambda: controller.counters['rejected_path_definitions'] == 2, 'changed path')


# --------------------------------------------------------------------------- windows


def latest_status(probe):
    """Return the controller's newest diagnostics status (or None)."""
    statuses = [m.status[0] for m in probe.diagnostics if 'controller' in m.status[0].name]
    return statuses[-1] if statuses else None


def test_a_state_beyond_the_window_waits_for_it_warn_and_is_answered(make_node, probe, offline):
    """
    A state beyond the last point: no command yet, counted, WARN; answered when its window comes.

    The trajectory node behind (descheduled on a loaded machine) pauses the lockstep run, it
    does not end it; the command after the wait is the one for that state's stamp.
    """
    config, setup, generator = offline
    controller = make_node(ControllerNode, diagnostics_period_s=0.05)
    probe.wait_matched()
    probe.give_path(controller, path_definition(config))
    t = np.arange(10) * config.control_period_s
    probe.window([k * PERIOD_NS for k in range(5)], [generator.sample(t[k]) for k in range(5)])
    for k in range(5):
        probe.step(k, setup.q0)
    probe.state(5 * PERIOD_NS, setup.q0)  # the window ended at step 4
    probe.spin(lambda: controller.counters['waited_for_setpoint'] == 1, 'wait not counted')
    probe.spin(lambda: (latest_status(probe) is not None
                        and latest_status(probe).message.startswith('waiting for the setpoint')),
               'no wait in diagnostics')
    status = latest_status(probe)
    assert status.level == DiagnosticStatus.WARN
    assert 't = 0.005000 s' in status.message and controller.fault is None
    assert {kv.key: kv.value for kv in status.values}['waited_for_setpoint'] == '1'
    assert len(probe.commands) == 5
    probe.window([k * PERIOD_NS for k in range(5, 10)],
                 [generator.sample(t[k]) for k in range(5, 10)])
    msg = probe.command(5)
    assert ns_from_time(msg.header.stamp) == 5 * PERIOD_NS
    assert controller.counters['commands_sent'] == 6 and controller.fault is None


def test_state_between_points_gets_the_interpolated_setpoint(make_node, probe, offline):
    """A stamp between two window points is answered with the buffer's quintic sample."""
    config, setup, generator = offline
    controller = make_node(ControllerNode)
    probe.wait_matched()
    probe.give_path(controller, path_definition(config))
    stamps = [0, 4 * PERIOD_NS]
    samples = [generator.sample(0.0), generator.sample(0.004)]
    probe.window(stamps, samples)
    oracle = SetpointBuffer(1000)
    oracle.insert(stamps, [sample_row(s) for s in samples])
    msg = probe.step(2, setup.q0)  # 2 ms: between the points
    expected = offline_stack(config, setup, setup.q0).step(setup.q0, oracle.sample(2 * PERIOD_NS))
    assert effort(msg) == expected.tau_nm.tolist()
    assert controller.buffer.counters.interpolated == 1


# --------------------------------------------------------------------------- pairing


def test_duplicate_stamp_answered_from_cache(make_node, probe, offline):
    """A repeated state re-sends the cached command without stepping the controller again."""
    config, setup, generator = offline
    controller = make_node(ControllerNode)
    probe.wait_matched()
    probe.give_path(controller, path_definition(config))
    stack = offline_stack(config, setup, setup.q0)
    t = np.arange(3) * config.control_period_s
    first = probe.step(0, setup.q0, generator.sample(t[0]))
    expected = stack.step(setup.q0, generator.sample(t[0])).tau_nm.tolist()
    probe.setpoint(0, generator.sample(t[0]))  # a repeated setpoint is not answered
    probe.state(0, setup.q0)                   # a repeated state is, from the cache
    again = probe.command(1)
    assert effort(first) == effort(again) == expected
    assert ns_from_time(again.header.stamp) == 0
    assert controller.counters['duplicates_answered'] == 1
    assert controller.counters['commands_sent'] == 1
    # The stack was stepped once for step 0: step 1 still equals the offline stack's.
    q1 = setup.q0 + 1e-4
    msg = probe.step(1, q1, generator.sample(t[1]))
    assert effort(msg) == stack.step(q1, generator.sample(t[1])).tau_nm.tolist()
    assert len(probe.commands) == 3


# --------------------------------------------------------------------------- gains


def test_gain_change_at_run_time(make_node, probe, offline):
    """An in-range gain applies from the next command; an out-of-range one is refused."""
    config, setup, generator = offline
    controller = make_node(ControllerNode)
    probe.wait_matched()
    probe.give_path(controller, path_definition(config))
    changed = offline_stack(config, setup, setup.q0)
    unchanged = offline_stack(config, setup, setup.q0)
    t = np.arange(10) * config.control_period_s
    # A slowly drifting measurement so that the contour error, and the gain's effect, is
    # not zero.
    qs = [setup.q0 + 2e-4 * k for k in range(10)]
    for k in range(5):
        msg = probe.step(k, qs[k], generator.sample(t[k]))
        assert effort(msg) == changed.step(qs[k], generator.sample(t[k])).tau_nm.tolist()
        unchanged.step(qs[k], generator.sample(t[k]))

    result, = controller.set_parameters([Parameter(GAIN, value=35.0)])
    assert result.successful, result.reason
    changed.update_gains(config.with_values(
        controller__local_frame_ccc__contour_bandwidth_hz=35.0))
    assert controller.config[GAIN] == 35.0

    refused, = controller.set_parameters([Parameter(GAIN, value=500.0)])  # range [0.1, 200]
    assert not refused.successful
    assert GAIN in refused.reason and '500' in refused.reason
    assert controller.get_parameter(GAIN).value == 35.0
    assert controller.config[GAIN] == 35.0

    for k in range(5, 10):
        msg = probe.step(k, qs[k], generator.sample(t[k]))
        new = changed.step(qs[k], generator.sample(t[k])).tau_nm.tolist()
        old = unchanged.step(qs[k], generator.sample(t[k])).tau_nm.tolist()
        assert effort(msg) == new, f'step {k} does not use the new gain'
        assert new != old, 'the gain change has no effect: the test cannot see it'


def test_read_only_setting_cannot_change(make_node):
    """Structural settings (the controller type) are read-only while running."""
    controller = make_node(ControllerNode)
    result, = controller.set_parameters([Parameter('controller.type', value='joint_pd')])
    assert not result.successful
    assert controller.config['controller.type'] == 'local_frame_ccc'


def test_diagnostics_report_counters(make_node, probe, offline):
    """Diagnostics carry the counters (period shortened for the test)."""
    config, setup, generator = offline
    controller = make_node(ControllerNode, diagnostics_period_s=0.05)
    probe.wait_matched()
    probe.give_path(controller, path_definition(config))
    probe.state_pub.publish(bad_state(0, q=[math.nan] * 6))
    # taken before the next state replaces it (the controller reads the newest state only)
    probe.spin(lambda: controller.counters['rejected_joint_states'] == 1, 'not rejected')
    probe.step(0, setup.q0, generator.sample(0.0))

    def latest():
        if not probe.diagnostics:
            return {}
        return {kv.key: kv.value for kv in probe.diagnostics[-1].status[0].values}

    probe.spin(lambda: latest().get('commands_sent') == '1', 'no diagnostics with the count')
    values = latest()
    assert values['rejected_joint_states'] == '1'
    assert values['controller_type'] == 'local_frame_ccc'
    assert probe.diagnostics[-1].status[0].level == b'\x01'  # WARN: a rejected input
    assert controller.counters['commands_sent'] == 1


def test_first_command_waits_for_the_recorder(make_node, probe, offline, ros_context,
                                              executor):
    """
    With min_error_subscribers = 2 the first command waits for a second recorder.

    The probe is one subscriber of each output; the command also needs one more for the
    simulator, so the recorder subscribes to it twice (each subscription is one match).
    """
    config, setup, generator = offline
    controller = make_node(ControllerNode, min_error_subscribers=2)
    probe.wait_matched()
    probe.give_path(controller, path_definition(config))
    q = make_plant(config, setup.q0).measure()
    sample = generator.sample(0.0)
    for _ in range(3):  # robot_sim re-publishes step 0 until it is answered
        probe.clock(0)
        probe.setpoint(0, sample)
        probe.state(0, q)
        probe.spin(lambda: controller.counters['waiting_for_subscribers'] > 0, 'no wait')
    executor.spin_once(timeout_sec=0.2)
    assert probe.commands == []
    recorder = rclpy.create_node('recorder', context=ros_context)
    executor.add_node(recorder)
    try:
        subs = [recorder.create_subscription(cls, name, lambda _: None, profile)
                for cls, name, profile in (
                    (JointState, topics.JOINT_EFFORT_COMMAND, qos.COMMAND_QOS),
                    (JointState, topics.JOINT_EFFORT_COMMAND, qos.COMMAND_QOS),
                    (Vector3Stamped, topics.TRACKING_ERROR, qos.STATE_QOS),
                    (Vector3Stamped, topics.CONTOUR_ERROR_LOCAL, qos.STATE_QOS))]
        probe.spin(lambda: all(s.get_publisher_count() >= 1 for s in subs), 'no match')
        msg = probe.step(0, q, sample)
        expected = offline_stack(config, setup, q).step(q, sample)
        assert effort(msg) == expected.tau_nm.tolist()  # nothing was stepped while waiting
    finally:
        executor.remove_node(recorder)
        recorder.destroy_node()


# --------------------------------------------------------------------------- newest state


@pytest.mark.parametrize('critical_inputs', ['thread', 'executor'])
def test_a_backlog_of_states_is_answered_with_the_newest_only(make_node, probe, offline,
                                                              critical_inputs):
    """
    Issue 9, bug 5: 50 steps queued while the controller did not run: one command, the newest.

    The setpoints of the 50 steps are buffered first (one window, as the trajectory node sends
    them ahead); then the probe publishes clock and state of the 50 steps and waits until the
    controller's readers acknowledged all of them (reliable: they are in its history, or were
    replaced there), before the controller runs again: the executor is not spun meanwhile,
    and the node's own input thread is stalled as by a long callback of the node (the probe
    holds the node's lock). With a queue of every state the controller would step through all
    50 in order (50 commands, the last one 50 steps late); it must answer the newest pair and
    nothing older.
    """
    config, setup, generator = offline
    controller = make_node(ControllerNode, critical_inputs=critical_inputs)
    probe.wait_matched()
    probe.give_path(controller, path_definition(config))
    plant = make_plant(config, setup.q0)
    steps = 50
    # the setpoints are ahead, as the trajectory node's windows are: buffered first
    probe.window([k * PERIOD_NS for k in range(steps)],
                 [generator.sample(k * config.control_period_s) for k in range(steps)])
    probe.spin(lambda: controller.counters['setpoint_windows'] == 1, 'window not buffered')
    with controller.lock:  # never spin the executor here: its callbacks take this lock too
        for k in range(steps):
            probe.clock(k * PERIOD_NS)
            probe.state(k * PERIOD_NS, plant.measure())
        for publisher in (probe.clock_pub, probe.state_pub):
            assert publisher.wait_for_all_acked(Duration(seconds=DELIVERY_TIMEOUT_S))
    newest = (steps - 1) * PERIOD_NS
    probe.spin(lambda: controller.answered_stamp_ns == newest, 'the newest state not answered')
    assert controller.counters['commands_sent'] == 1
    probe.spin(lambda: controller.sim_time_ns == newest, 'clock ticks not all taken')
    assert controller.counters['commands_sent'] == 1 and controller.counters['clock_jumps'] == 0
    [msg] = probe.commands
    assert ns_from_time(msg.header.stamp) == newest


def test_a_stray_clock_tick_does_not_make_the_states_stale(make_node, probe, offline):
    """
    Issue 9, bug 4: /clock at 1000 s from a second publisher between a tick and its state.

    Without the guard the controller's clock stood at 1000 s when the state of step 5 came, the
    state was more than stale_state_s behind it and got no command (robot_sim then times out
    into the safe state). A real second node sends the stray tick.
    """
    config, setup, generator = offline
    controller = make_node(ControllerNode, diagnostics_period_s=0.05)
    probe.wait_matched()
    probe.give_path(controller, path_definition(config))
    plant = make_plant(config, setup.q0)
    steps = 10
    probe.window([k * PERIOD_NS for k in range(steps)],
                 [generator.sample(k * config.control_period_s) for k in range(steps)])
    stray = rclpy.create_node('stray_clock', context=probe.node.context)
    try:
        stray_clock = stray.create_publisher(Clock, topics.CLOCK, qos.STATE_QOS)
        # The controller's one /clock subscription (issue 10: no second one of its TimeSource),
        # as the graph sees it (the node's input thread takes it, not the executor).
        probe.spin(lambda: stray_clock.get_subscription_count() >= 1, 'stray not matched')
        readers = [info.node_name for info in stray.get_subscriptions_info_by_topic('/clock')]
        assert readers.count(controller.get_name()) == 1, readers
        q = plant.measure()
        for k in range(steps):
            if k == 5:
                index = len(probe.commands)
                probe.clock(k * PERIOD_NS)
                probe.spin(lambda: controller.get_clock().now().nanoseconds == k * PERIOD_NS,
                           'tick not followed')
                stray_clock.publish(clock_msg(1000 * 10**9))
                probe.spin(lambda: controller.counters['clock_jumps'] == 1,
                           'the stray tick did not arrive')
                # nor did it reach the node clock (its stamps)
                assert controller.get_clock().now().nanoseconds == k * PERIOD_NS
                probe.state(k * PERIOD_NS, q)
                msg = probe.command(index)
            else:
                msg = probe.step(k, q)
            assert ns_from_time(msg.header.stamp) == k * PERIOD_NS
            plant.step(np.array(effort(msg)), config.control_period_s)
            q = plant.measure()
    finally:
        stray.destroy_node()
    counters = controller.counters
    assert counters['commands_sent'] == steps and counters['stale_states'] == 0
    assert counters['clock_jumps'] == 1 and controller.sim_time_ns == (steps - 1) * PERIOD_NS
    probe.spin(lambda: any(kv.key == 'clock_publishers_max' and int(kv.value) >= 2
                           for m in probe.diagnostics for s in m.status for kv in s.values),
               'the second /clock publisher was not reported')


def test_a_urdf_arm_takes_and_answers_with_its_own_joint_names(make_node, probe):
    """robot.urdf_file: states with the SR4C's names are refused; the UR5's are answered."""
    arm = {'robot.urdf_file': 'example-robot-data:ur_description/urdf/ur5_robot.urdf',
           'robot.tcp_frame': 'tool0', 'path.x_mm': 400.0, 'path.center_z_mm': 400.0,
           'tool.ik_seed_rad': [0.0, -1.0, 1.5, -0.5, 1.57, 0.0]}
    config = make_run_config('ur5', {**SHORT_RUN, **arm})
    setup = build_setup(config)
    sample = SetpointGenerator(setup.commanded_path, setup.time_law).sample(0.0)
    names = config.robot.joint_names
    assert names[0] == 'shoulder_pan_joint'
    controller = make_node(ControllerNode, **arm)
    probe.wait_matched()
    probe.give_path(controller, path_definition(config))
    probe.state_pub.publish(bad_state(0, names=JOINT_NAMES, q=setup.q0.tolist()))
    probe.spin(lambda: controller.counters['rejected_joint_states'] == 1,
               "the SR4C's joint names were not refused")
    probe.clock(0)
    probe.setpoint(0, sample)
    probe.state_pub.publish(joint_state_msg(names, q=setup.q0, stamp=0))
    msg = probe.command(0)
    assert list(msg.name) == list(names)
    assert list(msg.effort) == offline_stack(config, setup, setup.q0).step(
        setup.q0, sample).tau_nm.tolist()


UR5_ARM = {'robot.urdf_file': 'example-robot-data:ur_description/urdf/ur5_robot.urdf',
           'robot.tcp_frame': 'tool0', 'tool.ik_seed_rad': [0.0, -1.0, 1.5, -0.5, 1.57, 0.0]}


@pytest.mark.parametrize('arm, edit, match', [
    (UR5_ARM, ('name="elbow_joint"', 'name="elbow"'),
     r"robot_description refused: .* are not the run's .*: missing elbow_joint, not of the "
     r'run elbow'),
    ({}, ('<mass value="', '<mass value="1'),
     "not the URDF generated from the paper's tables"),
])
def test_a_robot_description_of_another_arm_is_refused(make_node, probe, arm, edit, match):
    """The model comes from robot_description: another arm's is refused, never commanded."""
    controller = make_node(ControllerNode, **arm)
    probe.wait_matched()
    text = controller.config.robot.description.urdf_xml
    assert edit[0] in text, 'the edit must apply'
    probe.give_robot(controller, text.replace(edit[0], edit[1], 1))
    assert controller.pairing.description is None
    assert re.search(match, controller.fault), controller.fault
    assert controller.refusal == controller.fault
