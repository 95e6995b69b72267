"""The control-step grid: stamps, indices and times against exact rational arithmetic."""

from fractions import Fraction

import numpy as np
import pytest
from sr4c_contour.core.sim.step_time import (
    NS_PER_S, stamp_time_s, step_index, step_stamp_ns, step_time_s, step_times_s)


@pytest.mark.parametrize('hz', [1000, 3000, 7, 20000])
def test_step_stamps_are_exact_nearest_nanoseconds(hz):
    """t_k in ns equals k / hz rounded to the nearest ns (Fraction oracle), without drift."""
    for k in (0, 1, 2, 999, 10**6 + 1, 36 * 10**6):
        exact = Fraction(k * 10**9, hz)
        assert abs(step_stamp_ns(k, hz) - exact) <= Fraction(1, 2)
    if 10**9 % hz == 0:
        assert step_stamp_ns(123457, hz) == 123457 * (10**9 // hz)


@pytest.mark.parametrize('control_hz', [1000, 3000, 7, 20000])
def test_step_time_and_index_match_offline_grid(control_hz):
    """step_time_s is np.arange(n) * period bitwise; step_index inverts rounded ns stamps."""
    period = 1.0 / control_hz
    n = 50000
    grid = np.arange(n) * period  # the oracle: what the offline loop always used
    assert np.array_equal(step_times_s(n, period), grid)
    assert all(step_time_s(k, period) == grid[k] for k in range(n))
    # Stamps as an exact rational k / rate rounded to ns (the oracle: Fraction arithmetic).
    stamps = [round(Fraction(k * NS_PER_S, control_hz)) for k in range(0, n, 13)]
    assert [step_stamp_ns(k, control_hz) for k in range(0, n, 13)] == stamps
    assert [step_index(ns, control_hz) for ns in stamps] == list(range(0, n, 13))
    assert all(stamp_time_s(ns, control_hz) == grid[k]
               for k, ns in zip(range(0, n, 13), stamps))


def test_off_grid_stamps():
    """A stamp more than 1 us from the grid is not a step and keeps its own exact time."""
    assert step_index(1_001_000, 1000) == 1  # 1 us off: still step 1
    assert step_index(1_001_001, 1000) is None
    assert step_index(1_500_000, 1000) is None
    assert step_index(-1_000_000, 1000) is None
    assert stamp_time_s(1_500_000, 1000) == float(Fraction(1_500_000, NS_PER_S))
