"""
Time arithmetic of a graph experiment: progress lines, per-run accounting, the closing line.

Plain code (the runner passes times in). A run's *slot* is the wall time from the end of the
previous run's lockstep (for the first run: from the start of its nodes) to the end of its own
lockstep, as the supervisor saw them; its *lockstep* is robot_sim's own wall time from the
first command to the last step; the difference is what the run cost outside the lockstep
(start-up, discovery, the release, and whatever of the previous run's shutdown was not hidden
under this run's start-up). The slots add up to the wall time of the runs; the closing line
splits the whole command into lockstep, analysis and the rest.
"""

from dataclasses import asdict, dataclass
import math
import statistics
from typing import Optional, Sequence

PREFIX = '[run_graph]'


def minutes(seconds: float) -> str:
    """
    Return a duration for a progress line: seconds below two minutes, else minutes.

    :param seconds: the duration (s).
    :return: e.g. '45 s' or '3.5 min'.
    """
    return f'{seconds:.0f} s' if seconds < 120 else f'{seconds / 60:.1f} min'


def ratio(a: float, b: float, default: float = 0.0) -> float:
    """
    Return a / b, or default when b is not positive.

    :param a: numerator.
    :param b: denominator.
    :param default: the value for b <= 0.
    :return: the ratio.
    """
    return a / b if b > 0.0 else default


@dataclass(frozen=True)
class RunTiming:
    """
    The wall time of one attempt of a run.

    :param run: the run's name.
    :param attempt: the attempt (1, 2, ...).
    :param sim_s: its sim time (s).
    :param lockstep_s: robot_sim's wall time from the first command to the last step (s).
    :param slot_s: wall time from the previous lockstep's end to this one's (s).
    :param prepared_s: how long before its release its nodes were started (s).
    """

    run: str
    attempt: int
    sim_s: float
    lockstep_s: float
    slot_s: float
    prepared_s: float

    @property
    def overhead_s(self) -> float:
        """Return the wall time of the slot outside the lockstep (s)."""
        return self.slot_s - self.lockstep_s

    def as_dict(self) -> dict:
        """Return the fields and the overhead, for JSON."""
        return {**asdict(self), 'overhead_s': self.overhead_s}


def progress_line(label: str, sim_s: float, end_s: float, rtf: float, later_sim_s: float,
                  later_runs: int, overhead_per_run_s: float) -> str:
    """
    Return the progress line of a run under way.

    :param label: ``'<run> (<i> of <n>)'``.
    :param sim_s: sim time done (s).
    :param end_s: the run's sim time (s).
    :param rtf: the real-time factor to extrapolate with (> 0).
    :param later_sim_s: sim time of the runs after this one (s).
    :param later_runs: how many runs come after this one.
    :param overhead_per_run_s: wall time per run outside the lockstep so far (s).
    :return: the line.
    """
    left_s = max(0.0, end_s - sim_s) / rtf if rtf > 0.0 else math.inf
    total_s = left_s + (later_sim_s / rtf if rtf > 0.0 else 0.0) + \
        later_runs * overhead_per_run_s
    return (f'{PREFIX} run {label}: sim time {sim_s:.1f} of {end_s:.1f} s '
            f'({100.0 * ratio(sim_s, end_s):.0f} %), real-time factor {rtf:.2f}, about '
            f'{minutes(left_s)} left in this run'
            + (f', {minutes(total_s)} in all' if later_runs else ''))


def progress_rtf(reported: Optional[float], seen: Optional[tuple[float, float]],
                 before: float) -> float:
    """
    Choose the real-time factor of a progress line.

    :param reported: robot_sim's own (sim time over wall time of the stepping), if > 0.
    :param seen: (sim s, wall s) advanced since the first report with sim time > 0, if any.
    :param before: the real-time factor of the previous runs (or a guess).
    :return: the first of these that is usable.
    """
    if reported is not None and reported > 0.0 and math.isfinite(reported):
        return reported
    if seen is not None and seen[1] > 0.0 and seen[0] > 0.0:
        return seen[0] / seen[1]
    return before


def run_line(timing: RunTiming) -> str:
    """
    Return the line printed after an attempt: its lockstep and what it cost beside.

    :param timing: the attempt's timing.
    :return: the line.
    """
    return (f'{PREFIX} run {timing.run}: {timing.sim_s:.6g} s of sim time in '
            f'{timing.lockstep_s:.1f} s of lockstep (real-time factor '
            f'{ratio(timing.sim_s, timing.lockstep_s):.2f}); {timing.slot_s:.1f} s since the '
            f'previous lockstep ended, {timing.overhead_s:.1f} s of it outside the lockstep '
            f'(its nodes were started {timing.prepared_s:.1f} s before its release)')


def closing_line(n_runs: int, sim_s: float, wall_s: float, lockstep_s: float,
                 analyze_s: float) -> str:
    """
    Return the closing line: all runs' sim time against the wall time, split.

    :param n_runs: the runs of the scenario that were run.
    :param sim_s: sim time stepped (every attempt) (s).
    :param wall_s: wall time of the whole command (s).
    :param lockstep_s: wall time of all lockstep (s).
    :param analyze_s: wall time of ``analyze`` (s).
    :return: the line.
    """
    rest_s = wall_s - lockstep_s - analyze_s
    return (f'{PREFIX} {n_runs} run(s): {sim_s:.1f} s of sim time in {wall_s:.1f} s of wall '
            f'time (real-time factor {ratio(sim_s, wall_s):.2f} overall): lockstep '
            f'{lockstep_s:.1f} s (real-time factor {ratio(sim_s, lockstep_s):.2f}), analyze '
            f'{analyze_s:.1f} s, the rest (planning, process start-up, discovery, bag checks, '
            f'shutdown) {rest_s:.1f} s')


@dataclass(frozen=True)
class Spread:
    """
    Median and spread of a series of numbers.

    :param n: how many.
    :param median: their median.
    :param low: the smallest.
    :param high: the largest.
    :param q1: the first quartile.
    :param q3: the third quartile.
    """

    n: int
    median: float
    low: float
    high: float
    q1: float
    q3: float


def spread(values: Sequence[float]) -> Spread:
    """
    Return median, quartiles and range of a series.

    :param values: at least one number.
    :return: the spread (quartiles by statistics.quantiles, 'inclusive').
    :raises ValueError: for an empty series.
    """
    if not values:
        raise ValueError('no values')
    ordered = sorted(values)
    if len(ordered) == 1:
        q1 = q3 = ordered[0]
    else:
        q1, _, q3 = statistics.quantiles(ordered, n=4, method='inclusive')
    return Spread(len(ordered), statistics.median(ordered), ordered[0], ordered[-1], q1, q3)


def overhead_line(timings: Sequence[RunTiming]) -> str:
    """
    Return the line on the wall time per run outside the lockstep.

    :param timings: every attempt's timing.
    :return: median, quartiles and range.
    """
    s = spread([t.overhead_s for t in timings])
    return (f'{PREFIX} outside the lockstep per run: median {s.median:.2f} s (quartiles '
            f'{s.q1:.2f}-{s.q3:.2f} s, range {s.low:.2f}-{s.high:.2f} s, {s.n} runs)')
