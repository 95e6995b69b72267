"""ClockGuard: the run's own tick sequence is followed, stray and jumping ticks are not."""

import pytest
from sr4c_contour.core.sim.clock_guard import ACCEPTED, ClockGuard, REFUSED, Tick, WAITING
from sr4c_contour.core.sim.step_time import step_stamp_ns

HZ = 1000


def feed(guard: ClockGuard, steps) -> list[Tick]:
    """Classify the ticks of the given steps (None: an off-grid stamp) and return the kinds."""
    return [guard.classify(step_stamp_ns(k, HZ) if k is not None else 1_500_000)
            for k in steps]


def test_the_run_sequence_is_followed_with_repeats_of_step_0():
    """0, 0, 0, 1, 2, ... : step 0 waits (re-published at start-up), 1 confirms it, then next."""
    guard = ClockGuard(HZ)
    assert guard.step is None and guard.time_ns is None
    kinds = feed(guard, [0, 0, 0])
    assert kinds == [Tick.UNCONFIRMED, Tick.REPEAT, Tick.REPEAT]
    assert guard.step is None and guard.time_ns is None  # one tick is no clock yet
    kinds = feed(guard, [1, 2, 3])
    assert kinds == [Tick.FIRST, Tick.NEXT, Tick.NEXT]
    assert guard.step == 3 and guard.time_ns == 3_000_000 and guard.refused == 0


@pytest.mark.parametrize('stray_first', [True, False], ids=['stray first', 'run first'])
def test_a_stray_tick_at_start_up_is_not_taken_for_the_run_time(stray_first):
    """
    Issue 25 item 3: {sec: 1000} present when the consumer starts, before or after step 0.

    Before, the first tick anchored the guard: a stray 1000 s first made every state of the
    run 1000 s old. Whatever comes first, the run's step 0 then 1 is what is accepted.
    """
    guard = ClockGuard(HZ)
    stray = 1000 * 10**9
    order = [stray, 0, 0, stray, 0] if stray_first else [0, stray, 0, stray, 0]
    kinds = [guard.classify(ns) for ns in order]
    assert guard.time_ns is None and Tick.FIRST not in kinds, kinds
    assert guard.classify(step_stamp_ns(1, HZ)) is Tick.FIRST
    assert guard.classify(stray) is Tick.JUMP_FORWARD
    assert guard.classify(step_stamp_ns(2, HZ)) is Tick.NEXT
    assert guard.step == 2


def test_a_stray_publisher_interleaving_its_ticks_at_start_up_does_not_hide_the_run():
    """ros2 topic pub -r 1000 /clock {sec: 1000} from the start: 0, stray, 1 is confirmed."""
    guard = ClockGuard(HZ)
    stray = 1000 * 10**9
    kinds = [guard.classify(ns) for ns in (stray, 0, stray, step_stamp_ns(1, HZ), stray)]
    assert kinds == [Tick.UNCONFIRMED, Tick.UNCONFIRMED, Tick.UNCONFIRMED, Tick.FIRST,
                     Tick.JUMP_FORWARD]
    assert guard.step == 1


@pytest.mark.parametrize('stray', [1_000_000, 10, 0, None])
def test_a_single_stray_tick_is_not_followed(stray):
    """The issue's case: {sec: 1000} in the middle of a run (and back jumps, off-grid)."""
    guard = ClockGuard(HZ)
    feed(guard, range(0, 501))
    kinds = feed(guard, [stray, 501, 502])
    expected = {1_000_000: Tick.JUMP_FORWARD, 10: Tick.JUMP_BACK, 0: Tick.JUMP_BACK,
                None: Tick.OFF_GRID}[stray]
    assert kinds == [expected, Tick.NEXT, Tick.NEXT]
    assert guard.step == 502 and guard.refused == 1
    assert guard.last_refused_ns == (1_500_000 if stray is None else step_stamp_ns(stray, HZ))


def test_a_stray_publisher_repeating_its_stamp_is_never_followed():
    """ros2 topic pub -r N /clock {sec: 1000}: the same stamp again and again, interleaved."""
    guard = ClockGuard(HZ)
    feed(guard, range(0, 100))
    for k in range(100, 200):
        assert guard.classify(1000 * 10**9) is Tick.JUMP_FORWARD
        assert guard.classify(step_stamp_ns(k, HZ)) is Tick.NEXT
    assert guard.step == 199 and guard.counts[Tick.JUMP_FORWARD] == 100


def test_two_consecutive_steps_after_a_gap_resynchronise():
    """Ticks lost by a slow consumer (real time): k, k + 5, k + 6 follows from k + 6 on."""
    guard = ClockGuard(HZ)
    kinds = feed(guard, [0, 1, 2, 7, 8, 9])
    assert kinds == [Tick.UNCONFIRMED, Tick.FIRST, Tick.NEXT, Tick.JUMP_FORWARD, Tick.RESYNC,
                     Tick.NEXT]
    assert guard.step == 9


def test_a_second_simulator_interleaved_with_the_run_is_not_followed():
    """Another clock counting its own steps between ours never gets two in a row."""
    guard = ClockGuard(HZ)
    feed(guard, range(0, 500))
    for j, k in zip(range(20, 120), range(500, 600)):
        assert guard.classify(step_stamp_ns(j, HZ)) is Tick.JUMP_BACK
        assert guard.classify(step_stamp_ns(k, HZ)) is Tick.NEXT
    assert guard.step == 599


def test_accepted_and_refused_partition_the_kinds():
    """Every kind is accepted, refused, or waiting: no kind is in two or in none."""
    assert not ACCEPTED & REFUSED and not ACCEPTED & WAITING and not REFUSED & WAITING
    assert ACCEPTED | REFUSED | WAITING == set(Tick)


def test_a_clock_every_n_steps_is_followed_tick_by_tick():
    """rates.clock_period_steps = 10: the next tick is 10 steps on; steps between are off grid."""
    guard = ClockGuard(HZ, 10)
    kinds = feed(guard, [0, 0, 10, 20, 25, 30, 1, 50, 60, 70])
    assert kinds == [Tick.UNCONFIRMED, Tick.REPEAT, Tick.FIRST, Tick.NEXT, Tick.OFF_GRID,
                     Tick.NEXT, Tick.OFF_GRID, Tick.JUMP_FORWARD, Tick.RESYNC, Tick.NEXT]
    assert guard.step == 70 and guard.time_ns == 70_000_000 and guard.refused == 3


@pytest.mark.parametrize('period', [0, -10, 2.0, True])
def test_the_clock_period_is_a_positive_integer(period):
    """A period that is not a whole number of steps >= 1 is refused with its value."""
    with pytest.raises(ValueError, match=r'period_steps must be an integer >= 1, got'):
        ClockGuard(HZ, period)
