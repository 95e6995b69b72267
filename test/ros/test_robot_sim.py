"""
robot_sim in process: the lockstep and real-time protocols of doc/node_graph.md.

Each test runs a RobotSim and a probe node (the controller's role) on one private context and
one executor. The oracle for the simulation is an independent ``make_plant(config, q0)`` driven
with the torques the probe sent: in lockstep its measurements and states must equal what the
node published bit for bit (same code, same operations, same seeded noise), which also proves
that ``measure()`` is called exactly once per step. Runs are short (tens to hundreds of steps).
"""

import math
import signal

from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from sr4c_contour.core.errors import Sr4cError
from sr4c_contour.core.experiment.plant_setup import make_plant
from sr4c_contour.core.experiment.scenario import ScenarioError
from sr4c_contour.core.robot.model import RobotModel
from sr4c_contour.core.robot.path_feasibility import PathInfeasibleError
from sr4c_contour.core.robot.tables import EFFORT_LIMIT_NM
from sr4c_contour.core.sim.brake import brake_damping, safe_torque
from sr4c_contour.nodes.robot_sim import exit_code as robot_sim_exit_code, RobotSim
from sr4c_contour.ros import qos, topics
from sr4c_contour.ros.conversions import joint_state_msg, ns_from_time, time_from_ns
from sr4c_contour.ros.parameters import ParameterError
from sr4c_contour.ros.sim_support import SimConfigError
from sr4c_contour.ros.topics import JOINT_NAMES

ARMATURE = [0.01, 0.01, 0.006, 0.0025, 0.0025, 0.0025]  # paper_experiment.yaml
DISCOVERY_TIMEOUT_S = 10.0
RUN_TIMEOUT_S = 20.0
STALL_S = 10.0  # a probe draining a backlog gives up after this long without a message
PERIOD_NS = 1_000_000  # rates.control_hz 1000


def short_run(**overrides) -> list[Parameter]:
    """Return parameter overrides for a short lockstep run (41 steps by default)."""
    values = {'time_law.type': 'linear', 'time_law.duration_s': 0.03, 'time_law.settle_s': 0.01,
              'path.n_points': 40, 'robot.armature_kg_m2': ARMATURE, 'plant.preset': 'ideal',
              'exit_when_done': False, 'diagnostics_period_s': 0.05}
    values.update(overrides)
    return [Parameter(key, value=value) for key, value in values.items()]


def perturbed_gravity(model: RobotModel, amplitude_nm: float = 0.02):
    """Return an answer function: gravity at the measured q plus a step-dependent torque."""
    def answer(k: int, q: np.ndarray) -> np.ndarray:
        return model.gravity(q) + amplitude_nm * np.sin(0.3 * k + np.arange(6))
    return answer


class Probe:
    """The controller's role: records every output of the sim and answers joint_states."""

    def __init__(self, context, answer=None) -> None:
        """
        Create the probe node.

        :param context: the test's context.
        :param answer: ``answer(n, q_measured) -> tau or None`` for the n-th new stamp; None
            answers nothing.
        """
        self.node = rclpy.create_node('robot_sim_probe', context=context)
        self.answer = answer
        self.pub = self.node.create_publisher(JointState, topics.JOINT_EFFORT_COMMAND,
                                              qos.COMMAND_QOS)
        self.states: list[JointState] = []
        self.true_states: list[JointState] = []
        self.clock_ns: list[int] = []
        self.diagnostics: dict[str, str] = {}
        self.sent: dict[int, np.ndarray] = {}
        self.subs = [
            self.node.create_subscription(JointState, topics.JOINT_STATES, self._on_state,
                                          qos.RECORD_QOS),
            self.node.create_subscription(JointState, topics.TRUE_JOINT_STATES,
                                          self.true_states.append, qos.RECORD_QOS),
            self.node.create_subscription(
                Clock, topics.CLOCK, lambda m: self.clock_ns.append(ns_from_time(m.clock)),
                qos.RECORD_QOS),
            self.node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS,
                                          self._on_diagnostics, qos.DIAGNOSTICS_QOS)]

    def _on_state(self, msg: JointState) -> None:
        self.states.append(msg)
        stamp = ns_from_time(msg.header.stamp)
        if self.answer is None or stamp in self.sent:
            return
        tau = self.answer(len(self.sent), np.array(msg.position))
        if tau is not None:
            self.send(tau, stamp)

    def send(self, tau, stamp_ns: int) -> None:
        """Publish a valid command and remember it."""
        self.sent[stamp_ns] = np.asarray(tau, dtype=float)
        self.pub.publish(joint_state_msg(JOINT_NAMES, effort=tau, stamp=stamp_ns))

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name.endswith('simulation'):
                self.diagnostics = {kv.key: kv.value for kv in status.values}

    def state_stamps(self) -> list[int]:
        """Return the joint_states stamps in arrival order, repeats of step 0 removed."""
        out: list[int] = []
        for msg in self.states:
            stamp = ns_from_time(msg.header.stamp)
            if not out or stamp != out[-1]:
                out.append(stamp)
        return out

    def matched(self) -> bool:
        """Tell whether the probe and the sim discovered each other."""
        return (self.pub.get_subscription_count() >= 1
                and all(sub.get_publisher_count() >= 1 for sub in self.subs))


@pytest.fixture
def graph(ros_context, spin_until):
    """Provide ``start(overrides, answer) -> (sim, probe, executor)``; nodes destroyed after."""
    nodes = []
    executor = SingleThreadedExecutor(context=ros_context)

    def start(overrides, answer=None):
        sim = RobotSim(context=ros_context, parameter_overrides=overrides)
        probe = Probe(ros_context, answer)
        nodes.extend([sim, probe.node])
        executor.add_node(sim)
        executor.add_node(probe.node)
        assert spin_until(executor, probe.matched, DISCOVERY_TIMEOUT_S), 'no discovery'
        return sim, probe, executor

    try:
        yield start
    finally:
        executor.shutdown()
        for node in nodes:
            node.destroy_node()


def oracle_run(sim: RobotSim, torques):
    """Drive an independent plant: ([(measured q, q, v, applied effort) per step], plant)."""
    plant = make_plant(sim.config, sim.setup.q0)
    out = []
    for tau in torques:
        out.append((plant.measure(), plant.q, plant.v, plant.applied_torque))
        plant.step(tau, sim.config.control_period_s)
    return out, plant


# ----------------------------------------------------------------------------- lockstep


@pytest.mark.parametrize('preset', ['ideal', 'realistic'])
def test_lockstep_steps_once_per_command_and_equals_an_independent_plant(graph, spin_until,
                                                                         preset):
    """Step 0 waits (re-published, measured once); each command advances one exact step."""
    model = RobotModel(armature_kg_m2=ARMATURE)
    sim, probe, executor = graph(short_run(**{'plant.preset': preset}))
    # No answers yet: step 0 is re-published, the sim does not advance.
    assert spin_until(executor, lambda: len(probe.states) >= 3, 2.0), 'step 0 not re-published'
    assert sim.step_index == 0 and sim.state == 'startup'
    assert {ns_from_time(m.header.stamp) for m in probe.states} == {0}
    assert len({tuple(m.position) for m in probe.states}) == 1, 'measure() called again'

    probe.answer = perturbed_gravity(model)
    assert spin_until(executor, lambda: sim.done, RUN_TIMEOUT_S), sim.summary()
    assert spin_until(executor, lambda: probe.diagnostics.get('state') == 'done', 2.0)
    n = sim.n_steps
    assert n == 41  # (0.03 + 0.01) s at 1 kHz, plus step 0
    expected = [k * PERIOD_NS for k in range(n)]
    assert probe.state_stamps() == expected
    assert sorted(set(probe.clock_ns)) == expected
    assert sorted(probe.sent) == expected
    assert [ns_from_time(m.header.stamp) for m in probe.true_states][-n:] == expected

    torques = [probe.sent[stamp] for stamp in expected]
    oracle, _ = oracle_run(sim, torques)
    states = {ns_from_time(m.header.stamp): m for m in probe.states}
    trues = {ns_from_time(m.header.stamp): m for m in probe.true_states}
    for stamp, (q_meas, q, v, effort) in zip(expected, oracle):
        np.testing.assert_array_equal(states[stamp].position, q_meas)
        np.testing.assert_array_equal(trues[stamp].position, q)
        np.testing.assert_array_equal(trues[stamp].velocity, v)
        np.testing.assert_array_equal(trues[stamp].effort, effort)
    assert len(states[expected[0]].velocity) == 0 and len(states[expected[0]].effort) == 0
    if preset == 'realistic':  # the test would not see a measure() too many otherwise
        assert not np.array_equal(oracle[5][0], oracle[5][1])

    counters = probe.diagnostics
    assert int(counters['steps']) == n
    assert int(counters['rejected_commands']) == 0
    assert int(counters['stale_commands']) == 0
    assert int(counters['command_timeouts']) == 0
    assert int(counters['safe_state_steps']) == 0
    assert int(counters['republished_step_0']) >= 2
    assert int(counters['latency_samples']) == n
    assert 0.0 < float(counters['latency_p50_ms']) <= float(counters['latency_p99_ms'])
    assert float(counters['real_time_factor']) > 0.0


BAD_COMMANDS = [
    ('non_finite', list(JOINT_NAMES), [0.0] * 5 + [math.nan]),
    ('non_finite', list(JOINT_NAMES), [0.0] * 5 + [-math.inf]),
    ('wrong_length', list(JOINT_NAMES), [0.0] * 5),
    ('unknown_names', list(JOINT_NAMES[:5]) + ['joint_7'], [0.0] * 6),
    ('duplicate_names', list(JOINT_NAMES[:5]) + ['joint_1'], [0.0] * 6),
    ('missing_names', list(JOINT_NAMES[:5]), [0.0] * 5),
]


def test_bad_and_stale_commands_are_counted_and_do_not_advance(graph, spin_until):
    """Rejected (per reason), stale and duplicate commands leave the step where it is."""
    model = RobotModel(armature_kg_m2=ARMATURE)
    sim, probe, executor = graph(short_run())
    assert spin_until(executor, lambda: len(probe.states) >= 1, 2.0)
    probe.send(model.gravity(sim.setup.q0), 0)
    assert spin_until(executor, lambda: probe.state_stamps()[-1:] == [PERIOD_NS], 2.0)
    assert sim.step_index == 1

    def settled(key: str, value: int):
        return lambda: probe.diagnostics.get(key) == str(value)

    expected: dict[str, int] = {}
    for reason, names, effort in BAD_COMMANDS:
        expected[reason] = expected.get(reason, 0) + 1
        msg = JointState(name=names, effort=effort)
        msg.header.stamp = time_from_ns(PERIOD_NS)
        probe.pub.publish(msg)
        assert spin_until(executor, settled(f'rejected_commands.{reason}', expected[reason]),
                          2.0), (reason, probe.diagnostics)
    assert spin_until(executor, settled('rejected_commands', len(BAD_COMMANDS)), 2.0)

    tau = model.gravity(sim.setup.q0)
    probe.send(tau, 5 * PERIOD_NS)  # a step that was never published
    assert spin_until(executor, settled('stale_commands', 1), 2.0)
    probe.send(tau, 0)  # the step already answered
    assert spin_until(executor, settled('duplicate_commands', 1), 2.0)
    probe.send(tau, PERIOD_NS + 1)  # 1 ns off
    assert spin_until(executor, settled('stale_commands', 2), 2.0)
    assert sim.step_index == 1 and probe.state_stamps()[-1] == PERIOD_NS
    assert probe.diagnostics['steps'] == '1'

    probe.send(tau, PERIOD_NS)  # a valid command for the awaited step still advances it
    assert spin_until(executor, lambda: probe.state_stamps()[-1:] == [2 * PERIOD_NS], 2.0)
    assert sim.step_index == 2 and sim.counters()['command_timeouts'] == 0


@pytest.mark.parametrize('preset', ['ideal', 'realistic'])
def test_timeout_enters_the_safe_state_and_the_arm_comes_to_rest(graph, spin_until, capfd,
                                                                 spin_while_progressing,
                                                                 preset):
    """
    No command for command_timeout_s: logged, safe state, stepping on, the arm stops.

    The run does not count as complete: outcome 'safe_state', exit code 3.

    The brake must be exactly the documented one: an oracle plant continued with
    ``safe_torque(g - D v)``, ``D = brake_damping(q at entry, tau_b)`` on the true state ends
    in bitwise the same state. Physically: 0.5 s of braking is 10 time constants tau_b =
    0.05 s; each joint alone decays with tau_b, and allowing the coupled arm's slowest mode
    to be two times slower, the speeds must fall to e^-5 of those at entry and the TCP may
    coast at most 2 tau_b |x_dot| (a single first-order mode coasts tau_b |x_dot|).

    The safe state steps at up to real time (``safe_state_real_time_factor``): ~500 steps of
    three messages each, which this one Python executor works off one callback per wait (1-3.5
    ms each on a loaded machine, measured): the last step may arrive after the sim is done,
    so the wait for it lasts as long as messages keep coming, not a fixed time.
    """
    answered = 30
    model = RobotModel(armature_kg_m2=ARMATURE)
    # 4 % of the rated torques: twice the realistic plant's Coulomb friction, so it moves
    push = 0.04 * np.array(EFFORT_LIMIT_NM) * np.array([1, -1, 1, -1, 1, -1])
    sim, probe, executor = graph(short_run(**{
        'plant.preset': preset, 'time_law.settle_s': 0.5, 'command_timeout_s': 0.2}),
        answer=lambda n, q: model.gravity(q) + push if n < answered else None)
    assert spin_until(executor, lambda: sim.done, RUN_TIMEOUT_S), sim.summary()
    n = sim.n_steps
    counters = sim.counters()
    assert sim.state == 'done' and counters['steps'] == n
    assert sim.outcome == 'safe_state' and sim.exit_code == 3
    assert counters['command_timeouts'] == 1
    assert counters['safe_state_steps'] == n - answered
    assert counters['stale_commands'] == 0 and counters['rejected_commands'] == 0
    err = capfd.readouterr().err
    assert 'command timeout' in err and 'SAFE STATE' in err, err
    assert 'run NOT complete, it ended in the SAFE STATE' in err, err

    stamps = [k * PERIOD_NS for k in range(answered)]
    _, plant = oracle_run(sim, [probe.sent[s] for s in stamps])
    q_entry, v_entry = plant.q, plant.v
    brake = RobotModel(armature_kg_m2=ARMATURE)
    damping = brake_damping(brake, q_entry, 0.05)
    for _ in range(n - answered):
        plant.measure()
        plant.step(safe_torque(brake, plant.q, plant.v, damping), sim.config.control_period_s)
    np.testing.assert_array_equal(sim.plant.q, plant.q)
    np.testing.assert_array_equal(sim.plant.v, plant.v)

    speed_entry = np.abs(v_entry).max()
    assert speed_entry > 0.05, 'the arm was not moving: the test would prove nothing'
    assert np.abs(sim.plant.v).max() <= math.exp(-5.0) * speed_entry
    h = 1e-6  # finite-difference TCP speed at entry; relative error ~h, irrelevant here
    x_entry = model.tcp_pose(q_entry)[0]
    tcp_speed = np.linalg.norm(model.tcp_pose(q_entry + h * v_entry)[0] - x_entry) / h
    coast = np.linalg.norm(model.tcp_pose(sim.plant.q)[0] - x_entry)
    assert coast <= 2.0 * 0.05 * tcp_speed, (coast, tcp_speed)
    last_stamp = (n - 1) * PERIOD_NS
    assert spin_while_progressing(
        executor, lambda: ns_from_time(probe.true_states[-1].header.stamp) == last_stamp,
        lambda: len(probe.true_states), STALL_S), \
        f'the last safe-state step did not arrive ({len(probe.true_states)} of {n} did)'
    assert [ns_from_time(m.header.stamp) for m in probe.true_states] == \
        [k * PERIOD_NS for k in range(n)]  # none lost in the burst
    assert all(np.all(np.isfinite(m.position)) for m in probe.true_states)


def test_startup_timeout_fails_the_run(graph, spin_until, capfd):
    """Without any controller the sim gives up after startup_timeout_s with exit code 1."""
    sim, probe, executor = graph(short_run(startup_timeout_s=0.3))
    assert spin_until(executor, lambda: sim.done, 5.0)
    assert sim.state == 'failed' and sim.exit_code == 1 and sim.step_index == 0
    assert 'startup_timeout_s' in sim.failure
    assert spin_until(executor, lambda: probe.diagnostics.get('state') == 'failed', 2.0)
    assert 'no valid command for step 0' in capfd.readouterr().err


def test_plant_error_stops_the_run_without_non_finite_output(graph, spin_until):
    """A torque that drives a joint through its hard stop ends the run, exit code 1."""
    sim, probe, executor = graph(short_run(**{'time_law.settle_s': 1.0}),
                                 answer=lambda n, q: [0.0, 0.0, 0.0, 0.0, 0.0, 50.0])
    assert spin_until(executor, lambda: sim.done, RUN_TIMEOUT_S)
    assert sim.state == 'failed' and sim.exit_code == 1
    assert 'plant error' in sim.failure and 'joint_6' in sim.failure, sim.failure
    assert sim.step_index < sim.n_steps - 1
    assert all(np.all(np.isfinite(m.position)) for m in probe.states)
    assert all(np.all(np.isfinite(m.velocity)) for m in probe.true_states)


def test_exit_when_done_shuts_the_context_down(ros_context, graph, spin_until):
    """With exit_when_done the sim ends its context after the last step (run_node exits)."""
    model = RobotModel(armature_kg_m2=ARMATURE)
    sim, probe, executor = graph(short_run(exit_when_done=True), answer=perturbed_gravity(model))
    assert spin_until(executor, lambda: sim.done or not ros_context.ok(), RUN_TIMEOUT_S)
    assert sim.state == 'done' and sim.outcome == 'complete' and sim.exit_code == 0
    assert not ros_context.ok()


def test_a_held_step_0_takes_no_command_until_released(graph, spin_until):
    """
    A held step 0 waits for its release (hold_first_step), then the run goes on.

    Step 0 is re-published, a command for it changes nothing and the start-up timeout does not
    run out; once the parameter is cleared the step goes out again at once and the run
    completes. Holding again is refused.
    """
    model = RobotModel(armature_kg_m2=ARMATURE)
    sim, probe, executor = graph(short_run(hold_first_step=True, startup_timeout_s=0.3))
    assert spin_until(executor, lambda: len(probe.states) >= 1, 2.0)
    probe.send(model.gravity(sim.setup.q0), 0)
    # re-published six times (0.6 s) after the command: longer than startup_timeout_s
    assert spin_until(executor, lambda: int(probe.diagnostics.get('republished_step_0', '0'))
                      >= 6, 5.0)
    assert sim.step_index == 0 and sim.state == 'startup' and not sim.done
    assert probe.diagnostics['latency_samples'] == '0'  # the command was not taken
    before = len(probe.states)
    [result] = sim.set_parameters([Parameter('hold_first_step', value=False)])
    assert result.successful, result.reason
    assert spin_until(executor, lambda: len(probe.states) > before, 2.0)
    probe.sent.clear()
    probe.answer = perturbed_gravity(model)
    probe.send(model.gravity(sim.setup.q0), 0)
    assert spin_until(executor, lambda: sim.done, RUN_TIMEOUT_S), sim.summary()
    assert sim.outcome == 'complete' and sim.exit_code == 0
    [refused] = sim.set_parameters([Parameter('hold_first_step', value=True)])
    assert not refused.successful and 'can only be set false' in refused.reason


def test_exit_code_of_an_interrupted_run(ros_context):
    """128 + the signal for a run that had not ended; None (no signal) keeps the outcome."""
    sim = RobotSim(context=ros_context, parameter_overrides=short_run())
    try:
        assert robot_sim_exit_code(sim, signal.SIGINT) == 130
        assert robot_sim_exit_code(sim, signal.SIGTERM) == 143
        assert robot_sim_exit_code(sim, None) == 0
    finally:
        sim.destroy_node()


# ----------------------------------------------------------------------------- configuration


@pytest.mark.parametrize('overrides, error, match', [
    ({'rates.plant_hz': 5500}, ScenarioError, 'rates.plant_hz'),
    ({'time_law.duration_s': -1.0}, ScenarioError, 'time_law.duration_s'),
    ({'mode': 'fast'}, ParameterError, "'mode'"),
    ({'command_timeout_s': 0.0}, ParameterError, 'command_timeout_s'),
    ({'command_timeout_s': 'long'}, ParameterError, 'command_timeout_s'),
    ({'brake_time_constant_s': 0.002}, SimConfigError, 'brake_time_constant_s'),
    ({'path.x_mm': 800.0, 'path.a_mm': 400.0}, PathInfeasibleError, 'start point of the path'),
])
def test_invalid_configuration_is_refused_at_construction(ros_context, overrides, error, match):
    """A bad run setting or node parameter raises a Sr4cError naming it (exit code 2)."""
    with pytest.raises(error, match=match) as info:
        RobotSim(context=ros_context, parameter_overrides=short_run(**overrides))
    assert isinstance(info.value, Sr4cError)


def test_the_whole_path_is_not_checked_here(ros_context):
    """The path is checked once, by the trajectory node: robot_sim needs its start only."""
    sim = RobotSim(context=ros_context, parameter_overrides=short_run(**{'path.a_mm': 400.0}))
    try:  # this path leaves the workspace at u = 0.021 (the trajectory node refuses it)
        assert sim.state == 'startup' and sim.n_steps == 41
    finally:
        sim.destroy_node()


def test_use_sim_time_is_switched_off(ros_context):
    """robot_sim publishes /clock: a use_sim_time: true from a shared file is overridden."""
    sim = RobotSim(context=ros_context,
                   parameter_overrides=short_run(use_sim_time=True))
    try:
        assert sim.get_parameter('use_sim_time').value is False
        assert not sim.get_clock().ros_time_is_active
    finally:
        sim.destroy_node()


# ----------------------------------------------------------------------------- real time


def test_realtime_holds_the_latest_command_and_counts_consistently(graph, spin_until):
    """
    Real-time mode: wall-rate ticks, zero-order hold of the newest command, counters agree.

    Ideal plant (no delay, no saturation), so the effort in sim/true_joint_states at t_k+1 is
    exactly the command held during step k: it must be one the probe sent for a step <= k,
    never going back, and the steps where it was not the one stamped t_k are exactly
    ``steps_without_fresh_command``. The timer grid makes the run at most as fast as wall
    time (a real-time factor above 1 would be a bug, below it is load).
    """
    model = RobotModel(armature_kg_m2=ARMATURE)
    # max_command_age_s is raised so that a loaded machine cannot turn this into a safe-state
    # test (that rule has its own test below).
    sim, probe, executor = graph(short_run(**{'mode': 'realtime', 'time_law.duration_s': 0.15,
                                              'time_law.settle_s': 0.05,
                                              'max_command_age_s': 10.0}),
                                 answer=perturbed_gravity(model))
    assert spin_until(executor, lambda: sim.done, RUN_TIMEOUT_S), sim.summary()
    assert spin_until(executor, lambda: probe.diagnostics.get('state') == 'done', 2.0)
    n = sim.n_steps
    c = {key: float(value) for key, value in probe.diagnostics.items()
         if key not in ('mode', 'state', 'outcome', 'commander', 'run_digest', 'foreign_senders',
                        'contested')}
    assert c['steps'] == n and c['command_timeouts'] == 0 and c['safe_state_steps'] == 0
    assert 1 <= c['latency_samples'] <= n
    assert c['latency_p50_ms'] <= c['latency_p99_ms']
    assert c['skipped_periods'] >= c['missed_deadlines'] >= 0
    assert 0.0 < c['real_time_factor'] <= 1.05
    assert c['wall_time_s'] >= 0.95 * (n - 1) * 1e-3

    by_torque = {tuple(tau): stamp for stamp, tau in probe.sent.items()}
    trues = {ns_from_time(m.header.stamp): m for m in probe.true_states}
    assert sorted(trues) == [k * PERIOD_NS for k in range(n)]
    held_steps = [by_torque[tuple(trues[(k + 1) * PERIOD_NS].effort)] // PERIOD_NS
                  for k in range(n - 1)]
    assert all(j <= k for k, j in enumerate(held_steps))
    assert held_steps == sorted(held_steps)
    not_fresh = sum(j != k for k, j in enumerate(held_steps))
    assert not_fresh <= c['steps_without_fresh_command'] <= not_fresh + 1  # last step unseen


def test_realtime_timeout_enters_the_safe_state(graph, spin_until):
    """Real time: after command_timeout_s without a command the sim brakes at the tick rate."""
    model = RobotModel(armature_kg_m2=ARMATURE)
    answer = perturbed_gravity(model)
    sim, probe, executor = graph(
        short_run(**{'mode': 'realtime', 'time_law.duration_s': 0.05,
                     'time_law.settle_s': 0.25, 'command_timeout_s': 0.05,
                     'max_command_age_s': 10.0}),
        answer=lambda n, q: answer(n, q) if n < 20 else None)
    assert spin_until(executor, lambda: sim.done, RUN_TIMEOUT_S), sim.summary()
    c = sim.counters()
    assert sim.state == 'done' and c['steps'] == sim.n_steps
    assert sim.outcome == 'safe_state' and sim.exit_code == 3
    assert c['command_timeouts'] == 1
    # 50 ms of ticks between the last command and the timeout ran on the held command
    assert 0 < c['safe_state_steps'] < sim.n_steps - 20
    assert c['steps_without_fresh_command'] + c['safe_state_steps'] >= sim.n_steps - 20


def test_realtime_late_commands_enter_the_safe_state(graph, spin_until):
    """
    Real time: a command that is too old (the controller lags) brakes the arm.

    The probe answers the first five states only; command_timeout_s is long, so only the age
    rule can act: the held command (stamped at step <= 4) is older than max_command_age_s =
    10 ms from step 15 on, at the latest, so at least n_steps - 16 steps run in the safe state.
    """
    model = RobotModel(armature_kg_m2=ARMATURE)
    answer = perturbed_gravity(model)
    sim, probe, executor = graph(
        short_run(**{'mode': 'realtime', 'time_law.duration_s': 0.05,
                     'time_law.settle_s': 0.1, 'command_timeout_s': 10.0,
                     'max_command_age_s': 0.01}),
        answer=lambda n, q: answer(n, q) if n < 5 else None)
    assert spin_until(executor, lambda: sim.done, RUN_TIMEOUT_S), sim.summary()
    c = sim.counters()
    assert sim.state == 'done' and c['steps'] == sim.n_steps
    assert sim.outcome == 'safe_state' and sim.exit_code == 3
    assert c['command_timeouts'] == 1
    assert c['safe_state_steps'] >= sim.n_steps - 16
