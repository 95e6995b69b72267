"""The controller's setpoint buffer: sampling, refill, out-of-window stamps, time going back."""

from dataclasses import replace

import numpy as np
import pytest
from sr4c_contour.core.experiment.run_setup import build_setup
from sr4c_contour.core.experiment.scenario import make_run_config
from sr4c_contour.core.experiment.setpoint_window import (
    BeforeWindowError, OutOfWindowError, PRUNE_AT, quintic_hermite, ROW_SIZE, sample_row,
    SetpointBuffer, WindowInputError, WindowRanOutError, WindowSource)
from sr4c_contour.core.experiment.setpoints import SetpointGenerator
from sr4c_contour.core.sim.step_time import NS_PER_S, step_index, step_stamp_ns, step_time_s

HZ = 1000
PERIOD_NS = NS_PER_S // HZ


def _rows(n: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).normal(size=(n, ROW_SIZE))


def _stamps(first_k: int, n: int) -> list[int]:
    return [(first_k + i) * PERIOD_NS for i in range(n)]


def _as_row(sample) -> np.ndarray:
    return np.array(sample_row(sample))


def test_samples_on_the_grid_are_the_points_bit_for_bit():
    """A stamp of a point returns that point's values and the offline loop's t_k."""
    buffer = SetpointBuffer(HZ)
    rows = _rows(50)
    buffer.insert(_stamps(0, 50), rows)
    grid = np.arange(50) * (1.0 / HZ)  # what run_closed_loop uses
    for k in (0, 1, 2, 17, 49, 3):  # forward, then back within the buffer
        sample = buffer.sample(k * PERIOD_NS)
        assert sample.t_s == grid[k]
        assert _as_row(sample).tobytes() == rows[k].tobytes()
    assert buffer.counters.exact == 6 and buffer.counters.interpolated == 0


def test_window_of_generator_samples_equals_the_generator():
    """Rows of SetpointGenerator.sample(t_k) sampled back are the offline setpoints exactly."""
    config = make_run_config('w', {'time_law': {'duration_s': 0.05, 'settle_s': 0.01}})
    setup = build_setup(config)
    generator = SetpointGenerator(setup.commanded_path, setup.time_law)
    period = config.control_period_s
    n = setup.n_steps
    buffer = SetpointBuffer(HZ)
    buffer.insert(_stamps(0, n), [sample_row(generator.sample(step_time_s(k, period)))
                                  for k in range(n)])
    t = np.arange(n) * period
    for k in range(n):
        got, want = buffer.sample(k * PERIOD_NS), generator.sample(t[k])
        assert got.t_s == want.t_s
        assert (got.u, got.du_dt, got.d2u_dt2) == (want.u, want.du_dt, want.d2u_dt2)
        for name in ('position_m', 'velocity_m_s', 'acceleration_m_s2'):
            assert getattr(got, name).tobytes() == getattr(want, name).tobytes(), (k, name)


def test_between_points_the_quintic_is_exact_for_a_quintic():
    """Interpolation reproduces a degree-5 polynomial (its own oracle: analytic p, v, a)."""
    rng = np.random.default_rng(7)
    coefficients = rng.normal(size=(4, 6))  # per channel c0..c5, time in s

    def row(t_s: float) -> np.ndarray:
        powers = t_s ** np.arange(6)
        p = coefficients @ powers
        v = coefficients[:, 1:] @ (np.arange(1, 6) * t_s ** np.arange(5))
        a = coefficients[:, 2:] @ (np.arange(2, 6) * np.arange(1, 5) * t_s ** np.arange(4))
        return np.concatenate((p, v, a))

    knots_ns = [0, 40_000_000, 130_000_000, 200_000_000]  # unequal spacing, 40-90 ms
    buffer = SetpointBuffer(HZ)
    buffer.insert(knots_ns, [row(t / NS_PER_S) for t in knots_ns])
    for t_ns in (1_000_000, 39_999_999, 40_000_001, 77_777_777, 199_000_000):
        got = _as_row(buffer.sample(t_ns))
        # Values are O(1-10) for t < 0.2 s; rounding of the Hermite form stays below 1e-12.
        np.testing.assert_allclose(got, row(t_ns / NS_PER_S), rtol=0, atol=1e-11)
    assert buffer.counters.interpolated == 5


def test_quintic_meets_both_end_rows():
    """At s = 0 and s = h the interpolant is the end rows (to rounding)."""
    r0, r1 = _rows(2, seed=3)
    h = 0.004
    np.testing.assert_allclose(quintic_hermite(r0, r1, h, 0.0), r0, rtol=0, atol=0)
    # At s = h the terms cancel in floating point: the coefficients reach ~250 |row| / h^k
    # for the k-th derivative, so rounding is ~1000 eps |row| / h^k (k = 0, 1, 2 per block).
    end = quintic_hermite(r0, r1, h, h)
    scale = 1000 * np.finfo(float).eps * np.abs(np.concatenate((r0, r1))).max()
    for k, block in enumerate((slice(0, 4), slice(4, 8), slice(8, 12))):
        np.testing.assert_allclose(end[block], r1[block], rtol=0, atol=scale / h**k)


def test_refill_appends_and_sampling_crosses_window_boundaries():
    """Windows that start where the last ended append; every step is found once."""
    buffer = SetpointBuffer(HZ)
    rows = _rows(300)
    for first in range(0, 300, 100):
        assert buffer.insert(_stamps(first, 100), rows[first:first + 100]) == 0
    for k in range(300):
        assert _as_row(buffer.sample(k * PERIOD_NS)).tobytes() == rows[k].tobytes()
    counters = buffer.counters
    assert (counters.windows, counters.points, counters.replaced) == (3, 300, 0)
    assert buffer.ahead_ns(250 * PERIOD_NS) == 49 * PERIOD_NS


def test_a_window_replaces_the_points_from_its_first_stamp():
    """An overlapping window replaces the overlap and later points; earlier points stay."""
    buffer = SetpointBuffer(HZ)
    old, new = _rows(100, seed=1), _rows(20, seed=2)
    buffer.insert(_stamps(0, 100), old)
    assert buffer.insert(_stamps(40, 20), new) == 60
    assert _as_row(buffer.sample(39 * PERIOD_NS)).tobytes() == old[39].tobytes()
    assert _as_row(buffer.sample(45 * PERIOD_NS)).tobytes() == new[5].tobytes()
    assert buffer.end_ns == 59 * PERIOD_NS
    with pytest.raises(WindowRanOutError, match='ran out'):
        buffer.sample(60 * PERIOD_NS)


def test_out_of_window_stamps_are_refused_never_held():
    """Empty, after the last point, before the first: each raises, naming the stamp."""
    buffer = SetpointBuffer(HZ)
    with pytest.raises(WindowRanOutError, match='no point'):
        buffer.sample(0)
    buffer.insert(_stamps(10, 5), _rows(5))
    with pytest.raises(WindowRanOutError, match=f'{15 * PERIOD_NS} ns'):
        buffer.sample(15 * PERIOD_NS)
    with pytest.raises(BeforeWindowError, match='went back'):
        buffer.sample(9 * PERIOD_NS)
    assert issubclass(WindowRanOutError, OutOfWindowError)
    assert issubclass(BeforeWindowError, OutOfWindowError)


def test_time_going_back_within_and_past_the_buffer():
    """
    Going back works while points are held, past the pruned ones only after a new window.

    A window from the earlier time (a restarted publisher) then replaces everything after it.
    """
    n = PRUNE_AT + 200
    rows = _rows(n)
    buffer = SetpointBuffer(HZ)
    buffer.insert(_stamps(0, n), rows)
    buffer.sample(100 * PERIOD_NS)
    assert _as_row(buffer.sample(20 * PERIOD_NS)).tobytes() == rows[20].tobytes()
    buffer.sample((PRUNE_AT + 10) * PERIOD_NS)  # far enough ahead to drop the old points
    assert len(buffer) < n
    with pytest.raises(BeforeWindowError):
        buffer.sample(20 * PERIOD_NS)
    restart = _rows(30, seed=9)
    held = len(buffer)  # every point held is at or after 0 ns: the restart replaces them all
    assert buffer.insert(_stamps(0, 30), restart) == held
    assert buffer.start_ns == 0 and buffer.end_ns == 29 * PERIOD_NS
    assert _as_row(buffer.sample(20 * PERIOD_NS)).tobytes() == restart[20].tobytes()


@pytest.mark.parametrize('stamps, rows, match', [
    ([], np.zeros((0, ROW_SIZE)), 'at least one point'),
    ([0, 2, 1], np.zeros((3, ROW_SIZE)), 'increase strictly: point 2'),
    ([0, 0], np.zeros((2, ROW_SIZE)), 'increase strictly'),
    ([-1, 5], np.zeros((2, ROW_SIZE)), 'stamp 0 is -1'),
    ([0.5, 1], np.zeros((2, ROW_SIZE)), 'integer'),
    ([0, 1], np.zeros((2, 11)), r'shape \(2, 11\)'),
    ([0, 1], np.zeros((3, ROW_SIZE)), r'shape \(3, 12\)'),
    ([0, 1], np.array([[0.0] * 11 + [np.nan], [0.0] * 12]), 'point 0 .* not finite'),
])
def test_bad_windows_are_refused_and_leave_the_buffer_alone(stamps, rows, match):
    """The error names what is wrong; the points held before stay."""
    buffer = SetpointBuffer(HZ)
    good = _rows(3)
    buffer.insert(_stamps(0, 3), good)
    with pytest.raises(WindowInputError, match=match):
        buffer.insert(stamps, rows)
    assert len(buffer) == 3 and buffer.counters.windows == 1
    assert _as_row(buffer.sample(2 * PERIOD_NS)).tobytes() == good[2].tobytes()


@pytest.mark.parametrize('rate', [0, -5, 2.5, True])
def test_bad_rate_is_refused(rate):
    """The control rate must be a positive integer."""
    with pytest.raises(WindowInputError, match='control_hz'):
        SetpointBuffer(rate)


# --------------------------------------------------------------------------- the source side


def _short_generator():
    config = make_run_config('w', {'time_law': {'duration_s': 0.05, 'settle_s': 0.01}})
    setup = build_setup(config)
    return SetpointGenerator(setup.commanded_path, setup.time_law), setup.n_steps


def test_source_covers_every_step_once_and_stays_ahead():
    """Windows of refill points, consecutive, never less than horizon - refill ahead."""
    generator, n = _short_generator()
    assert n == 61
    horizon, refill = 30, 10
    source = WindowSource(generator, HZ, n, horizon, refill)
    published = []
    for k in range(n):
        for stamps, rows in source.advance(k):
            assert len(stamps) == refill or stamps[-1] == step_stamp_ns(n - 1, HZ)
            published.extend(zip(stamps, rows))
        end = source.published_end_step
        assert end == n or end - k > horizon - refill, (k, end)
        assert len(published) == end
    assert [t for t, _ in published] == [step_stamp_ns(k, HZ) for k in range(n)]
    t = np.arange(n) * (1.0 / HZ)
    for k, (_, row) in enumerate(published):
        assert np.array(row).tobytes() == _as_row(generator.sample(t[k])).tobytes(), k
    assert source.advance(n + 5) == []  # nothing beyond the run


def test_source_first_advance_fills_the_horizon_and_restart_goes_back():
    """The first call publishes the whole horizon; restart(k) publishes from k again."""
    generator, n = _short_generator()
    source = WindowSource(generator, HZ, n, 25, 10)
    first = source.advance(0)
    assert [len(s) for s, _ in first] == [10, 10]  # 20 of 25 ready, 5 pending
    assert source.published_end_step == 20
    source.restart(3)
    again = source.advance(3)
    assert again[0][0][0] == step_stamp_ns(3, HZ)
    assert [len(s) for s, _ in again] == [10, 10]


class _NanAfter:
    """A generator whose setpoints stop being finite from time t_bad on."""

    def __init__(self, generator, t_bad_s: float) -> None:
        self.generator, self.t_bad_s = generator, t_bad_s

    def sample(self, t_s: float):
        sample = self.generator.sample(t_s)
        if t_s < self.t_bad_s:
            return sample
        return replace(sample, u=float('nan'))


def test_source_stops_before_a_non_finite_setpoint():
    """The points before it are published, none from it on: the buffer will run out there."""
    generator, n = _short_generator()
    source = WindowSource(_NanAfter(generator, 0.0125), HZ, n, 40, 10)
    windows = source.advance(0)
    steps = [step_index(t, HZ) for stamps, _ in windows for t in stamps]
    assert steps == list(range(13))
    assert source.failed_step == 13
    assert source.advance(30) == []


@pytest.mark.parametrize('horizon, refill, match', [
    (10, 11, 'must not exceed'), (0, 1, 'horizon_steps'), (5, 0, 'refill_steps')])
def test_source_refuses_bad_counts(horizon, refill, match):
    """The counts are positive and a window fits in the horizon."""
    generator, n = _short_generator()
    with pytest.raises(WindowInputError, match=match):
        WindowSource(generator, HZ, n, horizon, refill)
