"""
StepProtocol on its own: lockstep and real-time stepping, timeouts, safe state, counters.

No ROS and no clock: the tests pass wall times in, so every timing rule is checked exactly.
The oracle for the simulation is an independent plant (``make_plant`` of the same run) driven
with the same torques: the samples the protocol prepares must equal its states bit for bit,
which also proves that ``measure()`` is called once per step.
"""

import numpy as np
import pytest
from sr4c_contour.core.experiment.plant_setup import make_plant
from sr4c_contour.core.experiment.run_setup import plan_run
from sr4c_contour.core.experiment.scenario import make_run_config
from sr4c_contour.core.robot.model import RobotModel
from sr4c_contour.core.sim.brake import brake_damping, safe_torque
from sr4c_contour.core.sim.protocol import StepProtocol
from sr4c_contour.core.sim.protocol_settings import Mode, ProtocolConfigError, ProtocolSettings
from sr4c_contour.core.sim.protocol_states import NoticeKind, Outcome, RunOutcome, SimState
from sr4c_contour.core.sim.step_time import step_stamp_ns

ARMATURE = [0.01, 0.01, 0.006, 0.0025, 0.0025, 0.0025]
MS = 1_000_000  # ns
PERIOD_NS = MS  # 1 kHz
T0 = 10**12     # an arbitrary wall-clock origin, ns


def short_run(preset: str = 'realistic', settle_s: float = 0.01):
    """Return (config, plan) of a 0.03 s linear run (31 + settle steps)."""
    config = make_run_config('protocol', {
        'time_law.type': 'linear', 'time_law.duration_s': 0.03, 'time_law.settle_s': settle_s,
        'path.n_points': 40, 'robot.armature_kg_m2': ARMATURE, 'plant.preset': preset})
    return config, plan_run(config)


def settings(plan, mode=Mode.LOCKSTEP, **changes) -> ProtocolSettings:
    """Return protocol settings for a plan: 1 s command timeout, 30 s start-up, 100 ms."""
    values = dict(mode=mode, control_hz=1000, n_steps=plan.n_steps,
                  command_timeout_ns=1000 * MS, startup_timeout_ns=30_000 * MS,
                  republish_ns=100 * MS, max_command_age_s=0.02)
    values.update(changes)
    return ProtocolSettings(**values)


class Brake:
    """The safe-state torque the node uses: damping fixed where braking starts."""

    def __init__(self, time_constant_s: float = 0.05) -> None:
        """Build the model; the damping comes with the first call."""
        self.model = RobotModel(armature_kg_m2=ARMATURE)
        self.time_constant_s = time_constant_s
        self.damping = None
        self.calls = 0

    def __call__(self, q, v):
        """Return gravity compensation minus the joint damping at (q, v)."""
        self.calls += 1
        if self.damping is None:
            self.damping = brake_damping(self.model, q, self.time_constant_s)
        return safe_torque(self.model, q, v, self.damping)


def make(preset='realistic', mode=Mode.LOCKSTEP, settle_s=0.01, **changes):
    """Return (protocol, config, plan, brake), the protocol started at T0."""
    config, plan = short_run(preset, settle_s)
    brake = Brake()
    protocol = StepProtocol(settings(plan, mode, **changes), make_plant(config, plan.q0),
                            brake, T0)
    return protocol, config, plan, brake


def gravity_answer(model: RobotModel, k: int, q: np.ndarray) -> np.ndarray:
    """Gravity at the measured q plus a step-dependent torque (so steps differ)."""
    return model.gravity(q) + 0.02 * np.sin(0.3 * k + np.arange(6))


def assert_sample_equals(sample, plant, q_measured) -> None:
    """Check the protocol's sample of a step against the oracle plant's state, bit for bit."""
    np.testing.assert_array_equal(sample.q, plant.q)
    np.testing.assert_array_equal(sample.v, plant.v)
    np.testing.assert_array_equal(sample.applied_torque_nm, plant.applied_torque)
    np.testing.assert_array_equal(sample.q_measured, q_measured)


# ----------------------------------------------------------------------------- lockstep


@pytest.mark.parametrize('preset', ['ideal', 'realistic'])
def test_lockstep_equals_an_independent_plant(preset):
    """One command per step, each at its stamp: the samples are the oracle's, bit for bit."""
    protocol, config, plan, _ = make(preset)
    model = RobotModel(armature_kg_m2=ARMATURE)
    oracle = make_plant(config, plan.q0)
    now = T0
    for k in range(plan.n_steps):
        sample = protocol.sample
        assert protocol.k == sample.k == k and sample.stamp_ns == step_stamp_ns(k, 1000)
        assert_sample_equals(sample, oracle, oracle.measure())
        protocol.mark_published(now)
        tau = gravity_answer(model, k, sample.q_measured)
        now += 300_000  # 0.3 ms to answer
        outcome = protocol.command(tau, sample.stamp_ns, now)
        oracle.step(tau, config.control_period_s)
        assert outcome is (Outcome.ENDED if k == plan.n_steps - 1 else Outcome.NEW_STEP)
    assert protocol.state is SimState.DONE and protocol.outcome is RunOutcome.COMPLETE
    np.testing.assert_array_equal(protocol.plant.q, oracle.q)
    counters = protocol.counters(now)
    assert counters['steps'] == plan.n_steps
    assert counters['latency_samples'] == plan.n_steps
    assert counters['latency_p50_ms'] == counters['latency_p99_ms'] == pytest.approx(0.3)
    # the run started with the first command, at T0 + 0.3 ms, and ended at the last one
    assert counters['wall_time_s'] == pytest.approx((plan.n_steps - 1) * 0.3e-3, abs=1e-12)
    notices = protocol.take_notices()
    assert [n.kind for n in notices] == [NoticeKind.RUN_STARTED]
    assert protocol.take_notices() == []


def test_startup_republishes_step_0_and_times_out():
    """Step 0 again every republish_ns (counted from its last publication); then give up."""
    protocol, _, _, _ = make(startup_timeout_ns=1000 * MS)
    measured = protocol.sample.q_measured
    protocol.mark_published(T0)
    assert protocol.watchdog(T0 + 99 * MS) is Outcome.NONE
    assert protocol.watchdog(T0 + 100 * MS) is Outcome.REPUBLISH
    protocol.mark_published(T0 + 100 * MS)
    assert protocol.watchdog(T0 + 150 * MS) is Outcome.NONE
    assert protocol.watchdog(T0 + 200 * MS) is Outcome.REPUBLISH
    np.testing.assert_array_equal(protocol.sample.q_measured, measured)  # not measured again
    assert protocol.k == 0 and protocol.state is SimState.STARTUP
    assert protocol.watchdog(T0 + 1000 * MS) is not Outcome.ENDED  # at the bound: not yet
    assert protocol.watchdog(T0 + 1000 * MS + 1) is Outcome.ENDED
    assert protocol.state is SimState.FAILED and protocol.outcome is RunOutcome.FAILED
    assert 'no valid command for step 0 within startup_timeout_s = 1 s' in protocol.failure
    assert protocol.counters(T0)['republished_step_0'] == 3  # the one at the bound, too
    assert [n.kind for n in protocol.take_notices()] == [NoticeKind.FAILED]


def test_stale_and_duplicate_commands_do_not_advance():
    """Another step's stamp is stale, the previous step's a duplicate; neither steps."""
    protocol, _, plan, _ = make()
    tau = RobotModel(armature_kg_m2=ARMATURE).gravity(plan.q0)
    assert protocol.command(tau, 5 * MS, T0) is Outcome.NONE  # never published
    assert protocol.state is SimState.STARTUP  # a stale command does not start the run
    assert protocol.command(tau, 0, T0) is Outcome.NEW_STEP
    assert protocol.command(tau, 0, T0) is Outcome.NONE  # step 0 again
    assert protocol.command(tau, MS + 1, T0) is Outcome.NONE  # 1 ns off
    c = protocol.counters(T0)
    assert (c['steps'], c['stale_commands'], c['duplicate_commands']) == (1, 2, 1)
    assert protocol.k == 1


def test_command_timeout_enters_the_safe_state_until_the_end():
    """No command for command_timeout_ns: safe state, braked steps to the end, SAFE outcome."""
    protocol, config, plan, brake = make(settle_s=0.1, command_timeout_ns=200 * MS)
    model = RobotModel(armature_kg_m2=ARMATURE)
    oracle = make_plant(config, plan.q0)
    oracle.measure()
    answered = 10
    now = T0
    for k in range(answered):
        protocol.mark_published(now)
        tau = gravity_answer(model, k, protocol.sample.q_measured)
        assert protocol.command(tau, protocol.stamp_ns, now) is Outcome.NEW_STEP
        oracle.step(tau, config.control_period_s)
        oracle.measure()
    protocol.mark_published(now)
    protocol.take_notices()
    assert protocol.watchdog(now + 200 * MS) is Outcome.NONE
    assert protocol.state is SimState.RUNNING  # at the bound: not yet
    assert protocol.watchdog(now + 200 * MS + 1) is Outcome.NONE
    assert protocol.state is SimState.SAFE_STATE
    [notice] = protocol.take_notices()
    assert notice.kind is NoticeKind.SAFE_STATE and notice.step == answered
    assert 'command timeout: no valid command for step 10' in notice.text
    tau = model.gravity(plan.q0)
    assert protocol.command(tau, protocol.stamp_ns, now) is Outcome.NONE  # too late: ignored
    outcomes = []
    while not protocol.done:
        outcomes.append(protocol.safe_step(now))
    assert outcomes == [Outcome.NEW_STEP] * (plan.n_steps - answered - 1) + [Outcome.ENDED]
    assert protocol.state is SimState.DONE and protocol.outcome is RunOutcome.SAFE_STATE
    # the oracle brake: damping fixed at the entry configuration, on the true state
    damping = brake_damping(RobotModel(armature_kg_m2=ARMATURE), oracle.q, 0.05)
    for _ in range(plan.n_steps - answered):
        oracle.step(safe_torque(model, oracle.q, oracle.v, damping), config.control_period_s)
        oracle.measure()
    np.testing.assert_array_equal(protocol.plant.q, oracle.q)
    np.testing.assert_array_equal(brake.damping, damping)
    c = protocol.counters(now)
    assert c['steps'] == plan.n_steps and c['command_timeouts'] == 1
    assert c['safe_state_steps'] == brake.calls == plan.n_steps - answered
    assert c['ignored_commands'] == 1
    assert protocol.safe_step(now) is Outcome.NONE  # after the end


def test_plant_error_fails_the_run():
    """A torque that drives a joint into its hard stop ends the run as FAILED, with why."""
    protocol, _, _, _ = make(settle_s=1.0)
    outcome = Outcome.NEW_STEP
    while outcome is Outcome.NEW_STEP:
        outcome = protocol.command(np.array([0.0] * 5 + [50.0]), protocol.stamp_ns, T0)
    assert outcome is Outcome.ENDED and protocol.state is SimState.FAILED
    assert protocol.outcome is RunOutcome.FAILED
    assert 'plant error at step' in protocol.failure and 'joint_6' in protocol.failure
    assert protocol.take_notices()[-1].kind is NoticeKind.FAILED


# ----------------------------------------------------------------------------- real time


def test_realtime_holds_the_newest_command_and_counts_deadlines():
    """Ticks integrate with the newest command held; late ticks count skipped periods."""
    protocol, config, plan, _ = make('ideal', Mode.REALTIME, max_command_age_s=10.0)
    model = RobotModel(armature_kg_m2=ARMATURE)
    oracle = make_plant(config, plan.q0)
    oracle.measure()
    protocol.mark_published(T0)
    tau0 = gravity_answer(model, 0, protocol.sample.q_measured)
    assert protocol.tick(T0) is Outcome.NONE  # not running yet
    assert protocol.command(tau0, 0, T0 + 100_000) is Outcome.NONE
    assert protocol.state is SimState.RUNNING
    assert protocol.start_ticks() == T0 + 100_000 + PERIOD_NS
    assert [n.kind for n in protocol.take_notices()] == [NoticeKind.RUN_STARTED]
    due = protocol.start_ticks()
    assert protocol.tick(due) is Outcome.NEW_STEP  # step 0 with tau0
    oracle.step(tau0, config.control_period_s)
    oracle.measure()
    assert_sample_equals(protocol.sample, oracle, protocol.sample.q_measured)
    # no answer to step 1: the tick holds tau0 (not fresh), 3.5 periods late
    protocol.mark_published(due)
    assert protocol.tick(due + PERIOD_NS + 3 * PERIOD_NS + PERIOD_NS // 2) is Outcome.NEW_STEP
    oracle.step(tau0, config.control_period_s)
    oracle.measure()
    np.testing.assert_array_equal(protocol.sample.q, oracle.q)
    c = protocol.counters(due)
    assert (c['missed_deadlines'], c['skipped_periods']) == (1, 3)
    assert c['steps_without_fresh_command'] == 1
    # the answer to step 1 comes while step 2 is published: still newer than the held one
    tau1 = tau0 + 0.01
    assert protocol.command(tau1, MS, due) is Outcome.NONE
    assert protocol.command(tau1, MS, due) is Outcome.NONE  # the same again: duplicate
    assert protocol.command(tau1, 0, due) is Outcome.NONE  # older than held: stale
    assert protocol.command(tau1, 5 * MS, due) is Outcome.NONE  # a step not published: stale
    c = protocol.counters(due)
    assert (c['duplicate_commands'], c['stale_commands']) == (1, 2)
    protocol.tick(due + 5 * PERIOD_NS)  # integrates step 2 with tau1
    oracle.step(tau1, config.control_period_s)
    np.testing.assert_array_equal(protocol.sample.q, oracle.q)


def test_realtime_old_command_enters_the_safe_state():
    """The held command gets older than max_command_age_s: braked at once, SAFE outcome."""
    protocol, _, plan, brake = make('ideal', Mode.REALTIME, max_command_age_s=0.0035)
    tau = RobotModel(armature_kg_m2=ARMATURE).gravity(plan.q0)
    protocol.command(tau, 0, T0)
    protocol.take_notices()
    due = protocol.start_ticks()
    for k in range(4):  # held step 0; ages 0, 1, 2, 3 ms at steps 0..3
        assert protocol.tick(due + k * PERIOD_NS) is Outcome.NEW_STEP
        assert protocol.state is SimState.RUNNING
    assert protocol.tick(due + 4 * PERIOD_NS) is Outcome.NEW_STEP  # 4 ms > 3.5 ms
    assert protocol.state is SimState.SAFE_STATE and brake.calls == 1
    [notice] = protocol.take_notices()
    assert 'the command held is 4.0 ms old at step 4' in notice.text
    while not protocol.done:
        protocol.tick(due)
    assert protocol.outcome is RunOutcome.SAFE_STATE
    assert protocol.counters(due)['safe_state_steps'] == plan.n_steps - 4


def test_realtime_timeout_counts_from_the_last_command():
    """Real time: the timeout is the wall time since the last valid command (any step)."""
    protocol, _, plan, _ = make('ideal', Mode.REALTIME, command_timeout_ns=50 * MS,
                                max_command_age_s=10.0)
    tau = RobotModel(armature_kg_m2=ARMATURE).gravity(plan.q0)
    protocol.command(tau, 0, T0)
    protocol.tick(protocol.start_ticks())
    protocol.command(tau, MS, T0 + 30 * MS)
    protocol.watchdog(T0 + 80 * MS)
    assert protocol.state is SimState.RUNNING
    protocol.watchdog(T0 + 80 * MS + 1)
    assert protocol.state is SimState.SAFE_STATE


# ----------------------------------------------------------------------------- settings


@pytest.mark.parametrize('changes, match', [
    ({'mode': 'lockstep'}, "mode = 'lockstep'; expected one of lockstep, realtime"),
    ({'control_hz': 0}, 'control_hz = 0; expected an integer >= 1'),
    ({'n_steps': 1.5}, 'n_steps = 1.5'),
    ({'command_timeout_ns': 0}, 'command_timeout_ns = 0'),
    ({'max_command_age_s': float('nan')}, 'max_command_age_s = nan'),
])
def test_invalid_settings_are_refused_naming_the_field(changes, match):
    """Every setting is checked at construction; the message names it and the range."""
    _, plan = short_run()
    with pytest.raises(ProtocolConfigError, match=match):
        settings(plan, **changes)
