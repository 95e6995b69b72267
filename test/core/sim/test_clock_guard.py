"""ClockGuard: the run's own tick sequence is followed, stray and jumping ticks are not."""

import pytest
from sr4c_contour.core.sim.clock_guard import ACCEPTED, ClockGuard, REFUSED, Tick
from sr4c_contour.core.sim.step_time import step_stamp_ns

HZ = 1000


def feed(guard: ClockGuard, steps) -> list[Tick]:
    """Classify the ticks of the given steps (None: an off-grid stamp) and return the kinds."""
    return [guard.classify(step_stamp_ns(k, HZ) if k is not None else 1_500_000)
            for k in steps]


def test_the_run_sequence_is_followed_with_repeats_of_step_0():
    """0, 0, 0, 1, 2, ... : first, repeats (start-up re-publication), then next steps."""
    guard = ClockGuard(HZ)
    assert guard.step is None and guard.time_ns is None
    kinds = feed(guard, [0, 0, 0, 1, 2, 3])
    assert kinds == [Tick.FIRST, Tick.REPEAT, Tick.REPEAT, Tick.NEXT, Tick.NEXT, Tick.NEXT]
    assert guard.step == 3 and guard.time_ns == 3_000_000 and guard.refused == 0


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
    assert kinds == [Tick.FIRST, Tick.NEXT, Tick.NEXT, Tick.JUMP_FORWARD, Tick.RESYNC,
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
    """Every kind is accepted, refused, or the repeat: no kind is in both or neither."""
    assert not ACCEPTED & REFUSED
    assert ACCEPTED | REFUSED | {Tick.REPEAT} == set(Tick)


def test_a_clock_every_n_steps_is_followed_tick_by_tick():
    """rates.clock_period_steps = 10: the next tick is 10 steps on; steps between are off grid."""
    guard = ClockGuard(HZ, 10)
    kinds = feed(guard, [0, 0, 10, 20, 25, 30, 1, 50, 60, 70])
    assert kinds == [Tick.FIRST, Tick.REPEAT, Tick.NEXT, Tick.NEXT, Tick.OFF_GRID, Tick.NEXT,
                     Tick.OFF_GRID, Tick.JUMP_FORWARD, Tick.RESYNC, Tick.NEXT]
    assert guard.step == 70 and guard.time_ns == 70_000_000 and guard.refused == 3


@pytest.mark.parametrize('period', [0, -10, 2.0, True])
def test_the_clock_period_is_a_positive_integer(period):
    """A period that is not a whole number of steps >= 1 is refused with its value."""
    with pytest.raises(ValueError, match=r'period_steps must be an integer >= 1, got'):
        ClockGuard(HZ, period)
