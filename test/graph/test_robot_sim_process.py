"""
Multi-process: the real robot_sim executable runs a lockstep run against a probe controller.

The last test runs robot_sim, trajectory and controller, all three as executables, while a
second /clock publisher (a node of this process) sends stray ticks into the run; the run is
held at step 0 until this process has matched the graph (see StrayClock).

The parameter file is the one the experiment command emits for ``nurbs_ideal`` (every run
setting), shortened to a 0.3 s linear time law. robot_sim runs in its own process group with
ROS_DOMAIN_ID set explicitly; the probe (this process, private context) answers every
joint_states with gravity compensation, waits for discovery by counting matched endpoints and
reads the counters from the diagnostics. A process still running at the end is killed through
its process group, never by name.
"""

import pathlib
import signal

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped
import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from sr4c_contour.analysis.experiment_cli import main as experiment_main
from sr4c_contour.core.robot.model import RobotModel
from sr4c_contour.core.sim.step_time import NS_PER_S
from sr4c_contour.ros import qos, topics
from sr4c_contour.ros.conversions import clock_msg, joint_state_msg, ns_from_time
from sr4c_contour.ros.topics import JOINT_NAMES
from std_msgs.msg import Bool
import yaml

REPO = pathlib.Path(__file__).resolve().parents[2]
SCENARIO = REPO / 'config' / 'paper_experiment.yaml'
START_TIMEOUT_S = 30.0  # interpreter re-exec, imports, build_setup and discovery
RUN_TIMEOUT_S = 60.0    # 401 lockstep steps take well under 1 s unloaded
EXIT_TIMEOUT_S = 15.0
STALL_S = 10.0  # the probe gives up draining a backlog after this long without a message
DURATION_S = 0.3
SETTLE_S = 0.1
N_STEPS = 401  # (0.3 + 0.1) s at 1 kHz, plus step 0
PERIOD_NS = 1_000_000


def write_params(tmp_path: pathlib.Path, **node_parameters) -> pathlib.Path:
    """Emit nurbs_ideal's parameters, shorten the run, add robot_sim parameters."""
    emitted = tmp_path / 'emitted.yaml'
    assert experiment_main([str(SCENARIO), '--emit-ros-params', 'nurbs_ideal',
                            str(emitted)]) == 0
    data = yaml.safe_load(emitted.read_text())
    parameters = data['/**']['ros__parameters']
    parameters.update({'time_law.duration_s': DURATION_S, 'time_law.type': 'linear',
                       'time_law.settle_s': SETTLE_S})
    data['robot_sim'] = {'ros__parameters': {'diagnostics_period_s': 0.1, **node_parameters}}
    path = tmp_path / 'params.yaml'
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.fixture
def start_sim(start_node):
    """Provide ``start(params, name='robot_sim') -> NodeProcess`` with a params file."""
    def start(params: pathlib.Path, name: str = 'robot_sim'):
        return start_node(name, ['--ros-args', '--params-file', str(params)])
    return start


class Controller:
    """A probe controller: gravity compensation at every measured q, for the first N steps."""

    def __init__(self, context, answer_steps: int) -> None:
        """Create the node; answer the first ``answer_steps`` distinct stamps."""
        self.node = rclpy.create_node('robot_sim_process_probe', context=context)
        self.model = RobotModel(armature_kg_m2=[0.01, 0.01, 0.006, 0.0025, 0.0025, 0.0025])
        self.answer_steps = answer_steps
        self.stamps: list[int] = []
        self.answered: set[int] = set()
        self.diagnostics: dict[str, str] = {}
        self.pub = self.node.create_publisher(JointState, topics.JOINT_EFFORT_COMMAND,
                                              qos.COMMAND_QOS)
        self.subs = [
            self.node.create_subscription(JointState, topics.JOINT_STATES, self._on_state,
                                          qos.RECORD_QOS),
            self.node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS,
                                          self._on_diagnostics, qos.DIAGNOSTICS_QOS)]

    def _on_state(self, msg: JointState) -> None:
        stamp = ns_from_time(msg.header.stamp)
        self.stamps.append(stamp)
        if stamp in self.answered or len(self.answered) >= self.answer_steps:
            return
        self.answered.add(stamp)
        tau = self.model.gravity(np.array(msg.position))
        self.pub.publish(joint_state_msg(JOINT_NAMES, effort=tau, stamp=stamp))

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name.endswith('simulation'):
                self.diagnostics = {kv.key: kv.value for kv in status.values}

    def matched(self) -> bool:
        """Tell whether every endpoint of the probe matched robot_sim's."""
        return (self.pub.get_subscription_count() >= 1
                and all(sub.get_publisher_count() >= 1 for sub in self.subs))


def _run(ros_context, spin_until, sim, answer_steps: int,
         spin_while_progressing) -> Controller:
    """
    Answer until robot_sim exits; return the probe with what it saw.

    robot_sim exits once DDS acknowledged its last samples, i.e. they are in the probe's
    reader, not yet taken: after the safe state (up to real time) the probe works
    the backlog off for as long as it needs (seconds on a loaded machine) up to the final
    diagnostics.
    """
    probe = Controller(ros_context, answer_steps)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(probe.node)
    try:
        assert spin_until(executor, lambda: not sim.alive() or probe.matched(),
                          START_TIMEOUT_S), sim.output()
        assert sim.alive(), sim.output()
        assert spin_until(executor, lambda: not sim.alive(), RUN_TIMEOUT_S), sim.output()
        spin_while_progressing(
            executor, lambda: probe.diagnostics.get('state') in ('done', 'failed'),
            lambda: len(probe.stamps), STALL_S)
    finally:
        executor.shutdown()
        probe.node.destroy_node()
    return probe


def test_lockstep_run_completes_with_every_step(ros_context, spin_until, start_sim, tmp_path,
                                                spin_while_progressing):
    """A full short run: exit 0, every step published once in order and answered."""
    sim = start_sim(write_params(tmp_path))
    probe = _run(ros_context, spin_until, sim, N_STEPS, spin_while_progressing)
    code = sim.wait(EXIT_TIMEOUT_S)
    output = sim.output()
    assert code == 0, output
    distinct = sorted(set(probe.stamps))
    assert distinct == [k * PERIOD_NS for k in range(N_STEPS)], output
    # step 0 may arrive more than once: re-published while the probe was being discovered
    assert 0 <= len(probe.stamps) - len(distinct) <= int(probe.diagnostics['republished_step_0'])
    assert probe.diagnostics['state'] == 'done', probe.diagnostics
    assert int(probe.diagnostics['steps']) == N_STEPS
    for key in ('command_timeouts', 'rejected_commands', 'stale_commands', 'safe_state_steps'):
        assert probe.diagnostics[key] == '0', (key, probe.diagnostics)
    assert f'run complete: {N_STEPS}/{N_STEPS} steps' in output, output


def test_controller_that_stops_answering_leads_to_the_safe_state(ros_context, spin_until,
                                                                 start_sim, tmp_path,
                                                                 spin_while_progressing):
    """The probe goes silent after 100 steps: timeout, SAFE STATE to the end, exit 3."""
    answered = 100
    sim = start_sim(write_params(tmp_path, command_timeout_s=0.5))
    probe = _run(ros_context, spin_until, sim, answered, spin_while_progressing)
    code = sim.wait(EXIT_TIMEOUT_S)
    output = sim.output()
    assert code == 3, output  # the run reached its end, but not under control
    assert 'command timeout' in output and 'SAFE STATE' in output, output
    assert f'run NOT complete, it ended in the SAFE STATE: {N_STEPS}/{N_STEPS} steps' in output
    assert 'run complete' not in output, output
    assert probe.diagnostics['state'] == 'done', probe.diagnostics
    assert probe.diagnostics['outcome'] == 'safe_state', probe.diagnostics
    assert int(probe.diagnostics['steps']) == N_STEPS
    assert int(probe.diagnostics['command_timeouts']) == 1
    assert int(probe.diagnostics['safe_state_steps']) == N_STEPS - answered
    assert max(probe.stamps) == (N_STEPS - 1) * PERIOD_NS


@pytest.mark.parametrize('signum', [signal.SIGINT, signal.SIGTERM])
def test_an_interrupted_run_exits_with_128_plus_the_signal(ros_context, spin_until, start_sim,
                                                           tmp_path, signum):
    """
    SIGINT or SIGTERM mid-run (issue 25, 5d): not a result, so not exit 0.

    The probe answers 150 of the 401 steps and then waits (the command timeout is long, so
    robot_sim waits too, mid-run); the signal ends robot_sim with 128 + its number.
    """
    answered = 150
    sim = start_sim(write_params(tmp_path, command_timeout_s=600.0))
    probe = Controller(ros_context, answered)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(probe.node)
    try:
        assert spin_until(executor, lambda: not sim.alive() or probe.matched(),
                          START_TIMEOUT_S), sim.output()
        assert spin_until(executor, lambda: answered * PERIOD_NS in probe.stamps,
                          RUN_TIMEOUT_S), sim.output()
    finally:
        executor.shutdown()
        probe.node.destroy_node()
    sim.signal(signum)
    code = sim.wait(EXIT_TIMEOUT_S)
    output = sim.output()
    assert code == 128 + signum, output
    assert f'interrupted: run running: {answered}/{N_STEPS} steps' in output, output
    assert 'run complete' not in output and 'Traceback' not in output, output


def test_refused_configuration_exits_2_naming_the_key(start_sim, tmp_path):
    """rates.plant_hz that is no multiple of the control rate: exit 2, the key in the log."""
    params = write_params(tmp_path)
    data = yaml.safe_load(params.read_text())
    data['/**']['ros__parameters']['rates.plant_hz'] = 5500
    params.write_text(yaml.safe_dump(data))
    sim = start_sim(params)
    code = sim.wait(START_TIMEOUT_S)
    output = sim.output()
    assert code == 2, output
    assert 'rates.plant_hz' in output and 'Traceback' not in output, output


def test_no_controller_exits_1_after_the_startup_timeout(start_sim, tmp_path):
    """Nobody answers step 0: exit 1 after startup_timeout_s, with the reason."""
    sim = start_sim(write_params(tmp_path, startup_timeout_s=1.0))
    code = sim.wait(START_TIMEOUT_S)
    output = sim.output()
    assert code == 1, output
    assert 'no valid command for step 0' in output and 'Traceback' not in output, output


class StrayClock:
    """
    A second /clock publisher (its own node) and an observer of the run's outcome.

    It follows robot_sim's /clock, injects the stray ticks when the run reaches given steps
    (as this observer sees it: its view lags the run), records trajectory_done and keeps the
    last diagnostics of each node.

    The run must not start before this process is part of the graph: DDS discovery between two
    processes sometimes takes seconds (TOOLCHAIN.md), longer than the whole lockstep run, and
    an observer that discovers robot_sim late sees no tick to send its strays at. So the
    controller runs with ``min_error_subscribers: 1`` (it holds the first command until
    tracking_error and contour_error_local each have a subscriber and joint_effort_command a
    second one), and :meth:`open_gate` creates those subscriptions only once :meth:`ready`
    holds: every endpoint the stray ticks and the observation use has matched, seen from both
    ends where rclpy can tell.
    """

    def __init__(self, context, strays: dict[int, int]) -> None:
        """Create the observer and the stray publisher; ``strays``: {at step: stamp ns}."""
        self.node = rclpy.create_node('stray_clock_observer', context=context)
        self.stray_node = rclpy.create_node('stray_clock', context=context)
        self.stray = self.stray_node.create_publisher(Clock, topics.CLOCK, qos.STATE_QOS)
        self.strays = dict(strays)
        self.sent: list[int] = []
        self.step = -1
        self.sent_at: list[int] = []
        self.done_at: list[int] = []
        self.status: dict[str, dict[str, str]] = {}
        self.subs = [
            self.node.create_subscription(Clock, topics.CLOCK, self._on_clock, qos.STATE_QOS),
            self.node.create_subscription(Bool, topics.TRAJECTORY_DONE, self._on_done,
                                          qos.LATCHED_QOS),
            self.node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS,
                                          self._on_diagnostics, qos.DIAGNOSTICS_QOS)]
        self.gate: list = []

    def _on_clock(self, msg: Clock) -> None:
        ns = ns_from_time(msg.clock)
        if ns in self.sent:
            return  # our own stray tick
        self.step = max(self.step, ns // PERIOD_NS)
        for at, stamp in list(self.strays.items()):
            if self.step >= at:
                del self.strays[at]
                self.sent.append(stamp)
                self.sent_at.append(self.step)
                self.stray.publish(clock_msg(stamp))

    def _on_done(self, msg: Bool) -> None:
        if msg.data:
            self.done_at.append(self.step)

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            self.status[status.name.split(':')[0]] = {kv.key: kv.value for kv in status.values}

    def ready(self) -> bool:
        """
        Tell whether the graph is complete for the stray ticks and their observation.

        - the stray publisher has matched every /clock subscription of the graph, among them
          trajectory's and controller's;
        - trajectory and controller report a second /clock publisher matched to their
          subscriptions (their side of the same match);
        - robot_sim reports a second /clock publisher: it has discovered this process, whose
          /clock subscription it must deliver to;
        - this observer's subscriptions matched robot_sim's /clock, trajectory_done and the
          diagnostics of all three nodes.
        """
        clock_subscribers = self.stray_node.get_subscriptions_info_by_topic(topics.CLOCK)
        nodes = {info.node_name for info in clock_subscribers}
        if not ({'trajectory', 'controller'} <= nodes
                and self.stray.get_subscription_count() >= len(clock_subscribers)):
            return False
        graph = {'/robot_sim', '/trajectory', '/controller'}
        if not graph <= set(self.status):
            return False
        if int(self.status['/robot_sim']['clock_publishers']) < 2 or any(
                int(self.status[name]['clock_publishers_max']) < 2
                for name in ('/trajectory', '/controller')):
            return False
        clock, done, diagnostics = self.subs
        return (clock.get_publisher_count() >= 2 and done.get_publisher_count() >= 1
                and diagnostics.get_publisher_count() >= len(graph))

    def open_gate(self) -> None:
        """Subscribe to what the controller waits for (the errors and its commands)."""
        ignore = lambda msg: None  # noqa: E731
        self.gate = [self.node.create_subscription(Vector3Stamped, topic, ignore,
                                                   qos.RECORD_QOS)
                     for topic in (topics.TRACKING_ERROR, topics.CONTOUR_ERROR_LOCAL)]
        self.gate.append(self.node.create_subscription(JointState, topics.JOINT_EFFORT_COMMAND,
                                                       ignore, qos.RECORD_QOS))

    def destroy(self) -> None:
        """Destroy both nodes."""
        self.stray_node.destroy_node()
        self.node.destroy_node()


def test_stray_clock_ticks_from_a_second_publisher_do_not_end_the_run(
        ros_context, spin_until, start_sim, tmp_path, spin_while_progressing):
    """
    Issue 9, bug 4, on the real graph: /clock at 1000 s and a jump back, mid-run.

    robot_sim, trajectory and controller run as processes (lockstep); a second publisher in
    this process sends {sec: 1000} at step 100 and a tick back at step 50 when the run is at
    step 200. Before the fix the trajectory latched trajectory_done at the stray tick, the
    controller took every real setpoint for an old one and stopped, robot_sim braked to the end
    and still exited 0 with 'run complete'. Now: the run completes under control (no timeout,
    no safe-state step, every step commanded), done comes at the end, and trajectory and
    controller report the jumps and the second publisher.
    """
    params = write_params(tmp_path, startup_timeout_s=START_TIMEOUT_S * 2)
    data = yaml.safe_load(params.read_text())
    # the 100 mm lemniscate in 0.3 s is beyond the arm under control: a 5 mm one is not
    data['/**']['ros__parameters']['path.a_mm'] = 5.0
    for node in ('trajectory', 'controller'):
        data[node] = {'ros__parameters': {'diagnostics_period_s': 0.1}}
    data['controller']['ros__parameters']['min_error_subscribers'] = 1  # see StrayClock
    params.write_text(yaml.safe_dump(data))
    observer = StrayClock(ros_context, {100: 1000 * NS_PER_S, 200: 50 * PERIOD_NS})
    executor = SingleThreadedExecutor(context=ros_context)
    for node in (observer.node, observer.stray_node):
        executor.add_node(node)
    nodes = [start_sim(params, name) for name in ('trajectory', 'controller', 'robot_sim')]
    sim = nodes[-1]
    logs = lambda: '\n'.join(n.output() for n in nodes)  # noqa: E731
    try:
        # robot_sim waits at step 0 (re-published) for the controller, which holds its first
        # command until the gate opens: the run cannot begin before this process is in the graph
        assert spin_until(executor, lambda: observer.ready() or not sim.alive(),
                          START_TIMEOUT_S), (observer.status, logs())
        assert sim.alive(), logs()
        assert observer.step <= 0, observer.step  # the run had not started
        observer.open_gate()
        assert spin_until(executor, lambda: not sim.alive(), RUN_TIMEOUT_S), logs()
        done = {'/robot_sim', '/trajectory', '/controller'}
        spin_while_progressing(  # the last diagnostics of each node
            executor, lambda: done <= set(observer.status)
            and observer.status['/robot_sim']['state'] == 'done'
            and int(observer.status['/controller']['commands_sent']) == N_STEPS,
            lambda: (observer.step, len(observer.status)), STALL_S)
    finally:
        executor.shutdown()
        observer.destroy()
    code = sim.wait(EXIT_TIMEOUT_S)
    assert code == 0, logs()
    assert observer.sent == [1000 * NS_PER_S, 50 * PERIOD_NS], (observer.sent, logs())
    # no tick lost (reliable, STATE_DEPTH > N_STEPS), none missed by a late discovery
    assert observer.sent_at == [100, 200], observer.sent_at
    assert f'run complete: {N_STEPS}/{N_STEPS} steps' in sim.output(), logs()
    simulation = observer.status['/robot_sim']
    assert simulation['outcome'] == 'complete', simulation
    assert simulation['command_timeouts'] == '0' and simulation['safe_state_steps'] == '0'
    trajectory = observer.status['/trajectory']
    assert observer.done_at, logs()  # done came, and with the setpoint of the last step:
    assert trajectory['done_stamp_ns'] == str((N_STEPS - 1) * PERIOD_NS), trajectory
    assert trajectory['clock_jumps_forward'] == '1' and trajectory['clock_jumps_back'] == '1'
    assert int(trajectory['clock_publishers_max']) >= 2, trajectory
    controller = observer.status['/controller']
    assert controller['commands_sent'] == str(N_STEPS), controller
    assert controller['clock_jumps'] == '2' and controller['stale_states'] == '0', controller
    assert int(controller['clock_publishers_max']) >= 2, controller
