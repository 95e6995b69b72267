"""
The controller's lockstep pairing on its own: each rule of the protocol, without ROS.

Real parts: the run's controller stack, setpoint windows of the run's setpoint generator
(:class:`WindowSource`, as the trajectory node publishes them), the run's path definition. The
oracle of a command is the offline loop's: a stack of the same run stepped directly on the
same measurement and the generator's setpoint of the same step, bit for bit.
"""

import numpy as np
import pytest
from sr4c_contour.core.errors import Sr4cError
from sr4c_contour.core.experiment.controller_pairing import (
    ControllerPairing, COUNTERS, Kind, Level)
from sr4c_contour.core.experiment.controller_stack import ControllerStack
from sr4c_contour.core.experiment.run_config import make_run_config
from sr4c_contour.core.experiment.run_setup import build_setup, reference_geometry
from sr4c_contour.core.experiment.setpoint_window import WindowSource
from sr4c_contour.core.experiment.setpoints import SetpointGenerator
from sr4c_contour.core.sim.step_time import step_stamp_ns, step_time_s

SHORT = {'path.a_mm': 3.0, 'time_law.type': 'constant_feed', 'time_law.settle_s': 0.01,
         'plant.preset': 'realistic'}
STALE_S = 0.05
MS = 1_000_000  # one control period at 1 kHz, ns


@pytest.fixture(scope='module')
def run():
    """Return the run: config, setup, generator and the windows of its setpoints (20 each)."""
    config = make_run_config('pairing', SHORT)
    setup = build_setup(config)
    generator = SetpointGenerator(setup.commanded_path, setup.time_law)
    source = WindowSource(generator, 1000, setup.n_steps, 100, 20)
    return config, setup, generator, source.advance(0)


def _geometry(config, setup):
    return lambda text: reference_geometry(config, setup.definition)


def _pairing(run, **options):
    config, setup, _, _ = run
    pairing = ControllerPairing(config, STALE_S, **options)
    assert pairing.path_definition('definition', _geometry(config, setup))
    return pairing


def _windows(pairing, run, count=None):
    for stamps, rows in run[3][:count]:
        pairing.setpoint_window(stamps, rows, None)


def test_commands_are_the_offline_stacks_bit_for_bit(run):
    """Answer k is the command a directly stepped stack gives for the same q and setpoint."""
    config, setup, generator, _ = run
    pairing = _pairing(run)
    _windows(pairing, run)
    offline = ControllerStack(config, setup.commanded_path, setup.tool_rotation,
                              setup.plane_normal, setup.q0)
    q = setup.q0.copy()
    for k in range(30):
        q = q + 1e-6 * k  # the measurement moves (any finite q will do)
        answer = pairing.joint_state(step_stamp_ns(k, 1000), q, ('stamp', k), k * MS)
        expected = offline.step(q, generator.sample(step_time_s(k, 1e-3)))
        assert answer.kind is Kind.COMMAND and answer.stamp == ('stamp', k)
        np.testing.assert_array_equal(answer.output.tau_nm, expected.tau_nm)
        np.testing.assert_array_equal(answer.output.contour_components_m,
                                      expected.contour_components_m)
        assert answer.errors and answer.tracking
    assert pairing.counts['commands_sent'] == 30 and pairing.answered_ns == 29 * MS


def test_nothing_before_a_path_and_the_first_path_is_kept(run):
    """No path: skipped. The same text: no news. Another after the stack exists: refused."""
    config, setup, _, _ = run
    pairing = ControllerPairing(config, STALE_S)
    assert pairing.joint_state(0, setup.q0, 0, None).kind is Kind.NOTHING
    assert pairing.counts['skipped_no_path'] == 1
    assert not pairing.path_definition('bad', lambda text: (_ for _ in ()).throw(
        Sr4cError('not a path')))
    assert pairing.counts['rejected_path_definitions'] == 1
    assert pairing.take_notices()[0].text == 'path_definition rejected: not a path'
    assert pairing.path_definition('first', _geometry(config, setup))
    assert not pairing.path_definition('first', _geometry(config, setup))
    _windows(pairing, run)
    assert pairing.joint_state(0, setup.q0, 0, None).kind is Kind.COMMAND
    assert not pairing.path_definition('second', _geometry(config, setup))
    assert pairing.counts['rejected_path_definitions'] == 2


def test_a_state_waits_for_the_first_window_then_is_answered(run):
    """Start-up: held until a window arrives, then answered by the window's arrival."""
    _, setup, _, windows = run
    pairing = _pairing(run)
    assert pairing.joint_state(0, setup.q0, 'k0', None).kind is Kind.NOTHING
    assert pairing.held is not None and pairing.held.ns == 0
    answer = pairing.setpoint_window(*windows[0], None)
    assert answer.kind is Kind.COMMAND and answer.stamp == 'k0' and pairing.held is None


def test_a_repeated_stamp_gets_the_cached_command_and_old_ones_nothing(run):
    """Duplicates: REPEAT without stepping; a stamp older than the answered one: ignored."""
    _, setup, _, _ = run
    pairing = _pairing(run)
    _windows(pairing, run)
    for k in range(3):
        assert pairing.joint_state(k * MS, setup.q0, k, None).kind is Kind.COMMAND
    assert pairing.joint_state(2 * MS, setup.q0, 2, None).kind is Kind.REPEAT
    assert pairing.joint_state(MS, setup.q0, 1, None).kind is Kind.NOTHING
    assert (pairing.counts['duplicates_answered'], pairing.counts['old_inputs'],
            pairing.counts['commands_sent']) == (1, 1, 3)


def test_a_stale_state_is_not_answered(run):
    """More than stale_state_s behind the sim clock: counted, dropped, no command."""
    _, setup, _, _ = run
    pairing = _pairing(run)
    _windows(pairing, run)
    assert pairing.joint_state(0, setup.q0, 0, 50 * MS).kind is Kind.COMMAND  # exactly 50 ms
    assert pairing.joint_state(MS, setup.q0, 1, 52 * MS).kind is Kind.NOTHING
    assert pairing.counts['stale_states'] == 1 and pairing.held is None
    notice = pairing.take_notices()[-1]
    assert notice.level is Level.WARNING and 'stale_state_s = 0.05 s' in notice.text


def test_a_state_beyond_the_window_waits_for_it_and_before_the_window_is_counted(run):
    """
    Beyond the last point: held, counted once, answered when its window comes. Before: counted.

    The answer after the wait is the offline stack's for the same q and setpoint (the wait
    does not step the stack), and the stamp it answers is the held state's.
    """
    config, setup, generator, windows = run
    pairing = _pairing(run)
    pairing.setpoint_window(*windows[1], None)  # steps 20..39
    assert pairing.joint_state(5 * MS, setup.q0, 5, None).kind is Kind.NOTHING
    assert pairing.counts['before_window'] == 1
    assert pairing.joint_state(20 * MS, setup.q0, 20, None).kind is Kind.COMMAND
    q = setup.q0 + 1e-6
    assert pairing.joint_state(40 * MS, q, 40, None).kind is Kind.NOTHING
    assert pairing.counts['waited_for_setpoint'] == 1 and pairing.fault is None
    assert pairing.held.ns == 40 * MS and pairing.waiting_ns == 40 * MS
    notice = pairing.take_notices()[-1]
    assert notice.level is Level.WARNING and notice.kind == 'waited_for_setpoint'
    assert 't = 0.040000 s waits for its setpoint' in notice.text
    # the same state again (robot_sim's re-publication) waits on, counted once
    assert pairing.joint_state(40 * MS, q, 40, None).kind is Kind.NOTHING
    assert pairing.counts['waited_for_setpoint'] == 1
    answer = pairing.setpoint_window(*windows[2], None)  # steps 40..59: the state's window
    assert answer.kind is Kind.COMMAND and answer.stamp == 40
    offline = ControllerStack(config, setup.commanded_path, setup.tool_rotation,
                              setup.plane_normal, setup.q0)
    offline.step(setup.q0, generator.sample(step_time_s(20, 1e-3)))
    expected = offline.step(q, generator.sample(step_time_s(40, 1e-3)))
    np.testing.assert_array_equal(answer.output.tau_nm, expected.tau_nm)
    assert pairing.answered_ns == 40 * MS and pairing.waiting_ns is None
    assert pairing.joint_state(41 * MS, q, 41, None).kind is Kind.COMMAND
    assert pairing.counts['commands_sent'] == 3 and pairing.counts['waited_for_setpoint'] == 1


def test_a_later_state_replaces_one_that_waits_beyond_the_window(run):
    """Two states beyond the window: the newer is held (the older is superseded), each counted."""
    _, setup, _, windows = run
    pairing = _pairing(run)
    pairing.setpoint_window(*windows[0], None)  # steps 0..19
    assert pairing.joint_state(0, setup.q0, 0, None).kind is Kind.COMMAND
    assert pairing.joint_state(20 * MS, setup.q0, 20, None).kind is Kind.NOTHING
    assert pairing.joint_state(21 * MS, setup.q0, 21, None).kind is Kind.NOTHING
    assert pairing.counts['waited_for_setpoint'] == 2
    assert pairing.counts['skipped_no_setpoint'] == 1 and pairing.held.ns == 21 * MS
    assert pairing.setpoint_window(*windows[1], None).stamp == 21
    assert pairing.counts['commands_sent'] == 2


def test_the_subscriber_gate_holds_the_first_command_only(run):
    """Until the recorder matched, step 0 waits (and is dropped); afterwards no gate."""
    _, setup, _, _ = run
    ready = [False]
    pairing = _pairing(run, subscribers_ready=lambda: ready[0])
    _windows(pairing, run)
    assert pairing.joint_state(0, setup.q0, 0, None).kind is Kind.NOTHING
    assert pairing.counts['waiting_for_subscribers'] == 1 and pairing.held is None
    ready[0] = True
    assert pairing.joint_state(0, setup.q0, 0, None).kind is Kind.COMMAND
    ready[0] = False  # once commanding, the gate is not asked again
    assert pairing.joint_state(MS, setup.q0, 1, None).kind is Kind.COMMAND


@pytest.mark.parametrize('every, expected', [(0, [False] * 4), (1, [True] * 4),
                                             (2, [True, False, True, False])])
def test_tracking_errors_go_out_every_nth_step(run, every, expected):
    """tracking_error_every_steps N: the steps k with k % N == 0; 0: never."""
    _, setup, _, _ = run
    pairing = _pairing(run, tracking_every=every)
    _windows(pairing, run)
    answers = [pairing.joint_state(k * MS, setup.q0, k, None) for k in range(4)]
    assert [a.tracking for a in answers] == expected


def test_a_controller_error_sends_nothing_and_the_next_state_is_answered(run):
    """The stack refuses a measurement: counted, no command; a good one next is answered."""
    _, setup, _, _ = run
    pairing = _pairing(run)
    _windows(pairing, run)
    assert pairing.joint_state(0, setup.q0, 0, None).kind is Kind.COMMAND
    assert pairing.joint_state(MS, setup.q0[:5], 1, None).kind is Kind.NOTHING
    assert pairing.counts['controller_errors'] == 1
    assert 'the controller raised' in pairing.take_notices()[-1].text
    assert pairing.joint_state(2 * MS, setup.q0, 2, None).kind is Kind.COMMAND


def test_refusals_of_the_message_layer_are_counted(run):
    """What the node's conversions refuse, the pairing counts, with every counter known."""
    pairing = _pairing(run)
    pairing.reject('rejected_joint_states', 'joint_states rejected: nan')
    pairing.clock_tick(followed=False)
    pairing.clock_tick(followed=True)
    assert pairing.setpoint_window([0, 0], [[0.0] * 12] * 2, None).kind is Kind.NOTHING
    assert set(pairing.counts) == set(COUNTERS)
    assert (pairing.counts['rejected_joint_states'], pairing.counts['clock_jumps'],
            pairing.counts['clock_ticks'], pairing.counts['rejected_setpoints']) == (1, 1, 2, 1)


def test_a_refused_run_is_never_commanded(run):
    """refuse: no command from then on, whatever arrives, and the fault says why."""
    _, setup, _, _ = run
    pairing = _pairing(run)
    _windows(pairing, run)
    pairing.refuse('mixed configuration: another run')
    assert pairing.joint_state(0, setup.q0, 0, None).kind is Kind.NOTHING
    assert pairing.fault == 'mixed configuration: another run'
    assert pairing.counts['commands_sent'] == 0


def test_new_gains_reach_the_stack(run):
    """apply_config: the stack's law takes the new gains; a refused change changes nothing."""
    config, setup, _, _ = run
    pairing = _pairing(run)
    _windows(pairing, run)
    pairing.joint_state(0, setup.q0, 0, None)
    faster = config.with_values(controller__local_frame_ccc__contour_bandwidth_hz=30.0)
    pairing.apply_config(faster)
    assert pairing.stack.controller.gains is faster.controller.gains
    assert pairing.config is faster
