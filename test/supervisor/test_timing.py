"""
The supervisor's time arithmetic (supervisor.timing): progress lines, accounting, spread.

The progress line is checked against the pattern test/test_readme.py holds the command's
output to; the spread against numpy's percentiles (linear interpolation, which is what
``statistics.quantiles(method='inclusive')`` computes), an independent implementation.
"""

import math
import re

import numpy as np
import pytest
from sr4c_contour.supervisor.timing import (
    closing_line, minutes, overhead_line, progress_line, progress_rtf, run_line, RunTiming,
    spread)

README_PROGRESS = re.compile(
    r'\[run_graph\] run readme_short \(1 of 1\): sim time [0-9.]+ of 1\.2 s \(\d+ %\), '
    r'real-time factor [0-9.]+, about [0-9.]+ (?:s|min) left in this run')


def test_progress_line_has_the_readme_form_and_extrapolates_the_rest():
    """0.5 of 1.249 s at RTF 0.5: 1.5 s left; later runs at the same RTF plus overhead."""
    line = progress_line('readme_short (1 of 1)', 0.5, 1.249, 0.5, 0.0, 0, 3.0)
    assert README_PROGRESS.fullmatch(line), line
    assert 'about 1 s left in this run' in line and 'in all' not in line
    line = progress_line('a (1 of 3)', 1.0, 11.0, 0.5, 100.0, 2, 3.0)
    # (11 - 1) / 0.5 = 20 s here, 100 / 0.5 = 200 s and 2 x 3 s later: 226 s = 3.8 min
    assert line.endswith('about 20 s left in this run, 3.8 min in all'), line


@pytest.mark.parametrize('reported, seen, before, expected', [
    (0.8, (1.0, 2.0), 0.3, 0.8),           # robot_sim's own factor first
    (math.nan, (1.0, 2.0), 0.3, 0.5),       # else what was seen
    (None, (0.0, 2.0), 0.3, 0.3),           # else the previous runs'
    (-1.0, None, 0.4, 0.4),
])
def test_progress_rtf_takes_the_first_usable_factor(reported, seen, before, expected):
    """The factor of a progress line: reported, seen, previous runs'."""
    assert progress_rtf(reported, seen, before) == pytest.approx(expected)


def test_minutes():
    """Below two minutes in seconds, else minutes with one decimal."""
    assert minutes(119.4) == '119 s' and minutes(150.0) == '2.5 min'


def test_run_timing_overhead_and_lines():
    """The overhead is the slot minus the lockstep; the lines carry the numbers."""
    timing = RunTiming('r', 1, 10.737, 12.5, 14.75, 20.0)
    assert timing.overhead_s == pytest.approx(2.25)
    assert timing.as_dict()['overhead_s'] == pytest.approx(2.25)
    line = run_line(timing)
    assert line.startswith('[run_graph] run r: 10.737 s of sim time in 12.5 s of lockstep '
                           '(real-time factor 0.86); 14.8 s since the previous lockstep '
                           'ended, 2.2 s of it outside the lockstep'), line
    closing = closing_line(1, 1.249, 20.0, 2.0, 5.0)
    assert re.search(r'\[run_graph\] 1 run\(s\): 1\.2 s of sim time in [0-9.]+ s of wall time '
                     r'\(real-time factor [0-9.]+ overall\): lockstep [0-9.]+ s', closing)
    assert closing.endswith('shutdown) 13.0 s')


@pytest.mark.parametrize('values', [[2.5], [3.0, 1.0], [5.0, 1.0, 2.0, 9.0, 2.5],
                                    list(np.linspace(0.5, 7.0, 26) ** 1.3)])
def test_spread_against_numpy(values):
    """Median and quartiles equal numpy's linear percentiles; the range is min..max."""
    s = spread(values)
    q1, median, q3 = np.percentile(values, [25, 50, 75])
    assert (s.n, s.low, s.high) == (len(values), min(values), max(values))
    assert (s.q1, s.median, s.q3) == pytest.approx((q1, median, q3), rel=1e-12)


def test_spread_refuses_nothing():
    """An empty series has no median."""
    with pytest.raises(ValueError):
        spread([])


def test_overhead_line():
    """Median, quartiles and range of the overheads of the attempts."""
    timings = [RunTiming(f'r{i}', 1, 1.0, 1.0, 1.0 + x, 0.0) for i, x in enumerate([1, 2, 4])]
    assert overhead_line(timings) == ('[run_graph] outside the lockstep per run: median 2.00 s '
                                      '(quartiles 1.50-3.00 s, range 1.00-4.00 s, 3 runs)')
