"""
Run a plan's runs through the graph, one lockstep at a time, the next run prepared meanwhile.

Scheduling. Each run in flight has a ROS domain of its own (a *slot*), so the nodes of two
runs never see each other. At most one lockstep runs at a time. The next attempt's nodes are
started (:attr:`Schedule.prepare`):

- ``lockstep``: while the current lockstep runs, once it has at most :data:`PREPARE_LEAD_S`
  left (at robot_sim's real-time factor, known from its first report) and a slot is
  free, at nice :data:`PREPARE_NICE`, so that their start-up (about 1.5 s of CPU per
  interpreter) takes only what the lockstep leaves idle, and they do not wait long at step 0
  (its re-publication ten times a second is recorded); they get the supervisor's priority
  back when their turn comes. Needs the permission to raise a priority again (CAP_SYS_NICE,
  or RLIMIT_NICE); without it the schedule falls back to ``end``;
- ``end``: when the current lockstep has ended (its shutdown and bag check overlap the next
  run's start-up);
- ``never``: when the previous run is completely finished (one domain suffices).

A started attempt is released (robot_sim's held step 0) when no other lockstep runs and its
recorder has the start-up topics. Its verdict comes once its nodes exited and its bag was
checked; a repeat is queued first. The worker thread that reindexes and checks bags runs at
nice :data:`PREPARE_NICE` too (nice values are per thread), so that it takes what the lockstep
leaves.
"""

from collections import deque
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
import os
import shutil
import threading
import time
from typing import Callable, Optional, Sequence

from sr4c_contour.supervisor.attempt import Attempt, AttemptState, Limits, Phase
from sr4c_contour.supervisor.plan import GraphPlan, GraphRun
from sr4c_contour.supervisor.processes import Launcher
from sr4c_contour.supervisor.timing import (
    overhead_line, PREFIX, progress_line, progress_rtf, ratio, run_line, RunTiming)
from sr4c_contour.supervisor.verdict import Outcome, Verdict
from sr4c_contour.supervisor.watch import DomainWatch

PREPARE_NICE = 19
"""Nice increment of the nodes started while another run steps, and of the bag worker."""
TICK_S = 0.02
"""Period of the supervisor's loop (s): how late it sees an exit or a lockstep's end."""
PREPARE = ('lockstep', 'end', 'never')
UNKNOWN_REMAINING_S = 5.0
"""A lockstep whose remaining time is still unknown after this long (s) counts as ending now."""
PREPARE_LEAD_S = 20.0
"""Under ``lockstep``, the next run's nodes start once the current lockstep has this much wall
time left (s): enough for four interpreters' start-up on the idle CPU of a 2-core machine."""


@dataclass(frozen=True)
class Schedule:
    """
    How runs follow each other.

    :param prepare: when the next run's nodes start (see the module docstring).
    :param domains: the ROS domains of the slots (the first for the first run).
    :param progress_s: wall time between two progress lines of a run (s).
    """

    prepare: str
    domains: tuple[int, ...]
    progress_s: float = 10.0


def may_start(prepare: str, states: Sequence[AttemptState], free_slot: bool) -> bool:
    """
    Tell whether the next attempt may start its nodes now.

    :param prepare: ``lockstep``, ``end`` or ``never``.
    :param states: the states of the attempts in flight.
    :param free_slot: whether a domain is free (no process of an earlier attempt runs on it).
    :return: the decision: never while one is starting; ``never`` waits for none in flight,
        ``end`` for no lockstep running or to come, ``lockstep`` for a free slot and a
        lockstep that ends within :data:`PREPARE_LEAD_S`.
    """
    if not free_slot or any(s.phase is Phase.STARTING for s in states):
        return False
    if prepare == 'never':
        return not states
    if prepare == 'end':
        return not any(s.lockstep_running or not s.released for s in states)
    return all(_ends_soon(s) for s in states if s.lockstep_running)


def _ends_soon(state: AttemptState) -> bool:
    if state.remaining_s is None:  # no report yet: soon only if none comes
        return state.running_s > UNKNOWN_REMAINING_S
    return state.remaining_s <= PREPARE_LEAD_S


def nice_for(prepare: str, states: Sequence[AttemptState]) -> int:
    """
    Return the nice increment of an attempt that starts now.

    :param prepare: the schedule's ``prepare``.
    :param states: the states of the attempts in flight.
    :return: :data:`PREPARE_NICE` while another lockstep runs under ``lockstep``, else 0.
    """
    if prepare == 'lockstep' and any(s.lockstep_running for s in states):
        return PREPARE_NICE
    return 0


def _nice_worker() -> None:
    os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), PREPARE_NICE)


class Runner:
    """
    Run the plan (see the module docstring).

    :param plan: the checked plan.
    :param schedule: how runs follow each other.
    :param launcher: how executables start.
    :param env: the nodes' environment (ROS_DOMAIN_ID is set per slot).
    :param limits: wall-time limits and attempts.
    :param say: prints a line (``say(text, error=False)``).
    :param interrupted: returns the signal that interrupted the supervisor, or None.
    """

    def __init__(self, plan: GraphPlan, schedule: Schedule, launcher: Launcher, env: dict,
                 limits: Limits, say: Callable[..., None],
                 interrupted: Callable[[], Optional[int]]) -> None:
        """Create a watch per domain and the bag worker; nothing starts yet."""
        self.plan, self.schedule, self.launcher = plan, schedule, launcher
        self.env, self.limits, self._say, self._interrupted = env, limits, say, interrupted
        self.watches = [DomainWatch(domain) for domain in schedule.domains]
        self._slots: list[Optional[Attempt]] = [None] * len(self.watches)
        self._checker = ThreadPoolExecutor(max_workers=1, thread_name_prefix='bag_check',
                                           initializer=_nice_worker)
        self.verdicts: dict[str, Verdict] = {}
        self.timings: list[RunTiming] = []
        self.sim_s = 0.0
        self._index = {run.name: i + 1 for i, run in enumerate(plan.runs)}
        self._stepped: Optional[Attempt] = None   # the attempt released last
        self._next_progress = 0.0

    # ----------------------------------------------------------------------- the loop

    def run(self) -> Optional[int]:
        """
        Run every run of the plan.

        :return: None when all ran, else the signal that interrupted the supervisor (every
            node it started is stopped by then).
        """
        queue = deque((run, 1) for run in self.plan.runs)
        active: list[Attempt] = []
        while queue or active:
            signum = self._interrupted()
            if signum is not None:
                self.stop_all(active)
                return signum
            for attempt in active:
                attempt.poll(self._checker)
            states = [attempt.state() for attempt in active]
            if queue and may_start(self.schedule.prepare, states, self._free_slot() is not None):
                run, number = queue.popleft()
                active.append(self._start(run, number, nice_for(self.schedule.prepare, states)))
            self._release_next(active)
            self._progress(active)
            for attempt in [a for a in active if a.phase is Phase.DONE]:
                active.remove(attempt)
                repeat = self._report(attempt)
                if repeat:
                    queue.appendleft((attempt.run, attempt.number + 1))
            time.sleep(TICK_S)
        return None

    def _free_slot(self) -> Optional[int]:
        for index, attempt in enumerate(self._slots):
            if attempt is None or not attempt.alive() and attempt.phase in (
                    Phase.CHECKING, Phase.DONE):
                return index
        return None

    def _start(self, run: GraphRun, number: int, nice: int) -> Attempt:
        slot = self._free_slot()
        watch = self.watches[slot]
        env = dict(self.env, ROS_DOMAIN_ID=str(watch.domain_id))
        label = f'{run.name} ({self._index[run.name]} of {len(self.plan.runs)})'
        self._say(f'{PREFIX} run {run.name}: {run.n_steps} steps, {run.end_time_s:.9g} s of '
                  f'sim time (timeout {run.timeout_s:g} s); ROS_DOMAIN_ID={watch.domain_id}; '
                  f'logs {run.logs}' + (f'; started at nice {nice} while another run steps'
                                        if nice else ''))
        attempt = Attempt(run, number, label, watch, self.launcher, env, nice, self.limits,
                          self._say)
        self._slots[slot] = attempt
        return attempt

    def _release_next(self, active: list[Attempt]) -> None:
        if any(a.lockstep_running for a in active):
            return
        waiting = [a for a in active if a.phase is Phase.STARTING]
        if not waiting:
            return
        attempt = waiting[0]
        attempt.promote()
        if not attempt.gate():
            # its slot of wall time begins where the previous lockstep ended
            previous = self._stepped
            attempt.slot_start = (previous.lockstep_end if previous is not None
                                  and previous.lockstep_end is not None else attempt.started)
            attempt.release()
            self._stepped = attempt
            self._next_progress = time.monotonic() + self.schedule.progress_s

    def stop_all(self, active: Sequence[Attempt]) -> None:
        """
        Stop every node of every attempt (SIGINT, then stacks and SIGKILL after the timeout).

        :param active: the attempts in flight.
        """
        for attempt in active:
            attempt.stop('the supervisor was interrupted')
        while any(a.alive() for a in active):
            for attempt in active:
                attempt.poll(self._checker)
            time.sleep(TICK_S)

    def close(self) -> None:
        """Stop the bag worker and every watch."""
        self._checker.shutdown(wait=True)
        for watch in self.watches:
            watch.close()

    # ----------------------------------------------------------------------- output

    def _progress(self, active: Sequence[Attempt]) -> None:
        now = time.monotonic()
        stepping = [a for a in active if a.lockstep_running]
        if not stepping or now < self._next_progress:
            return
        self._next_progress += self.schedule.progress_s
        attempt = stepping[0]
        try:
            sim_s = float(attempt.sim['sim_time_s'])
            reported = float(attempt.sim.get('real_time_factor', 'nan'))
        except (KeyError, ValueError):
            sim_s, reported = 0.0, None
        if sim_s <= 0.0:
            self._say(f'{PREFIX} run {attempt.label}: waiting for the lockstep to start')
            return
        done = self.timings
        before = ratio(sum(t.sim_s for t in done), sum(t.lockstep_s for t in done), 0.3)
        seen = (sim_s, now - attempt.released)
        later = self.plan.runs[self._index[attempt.run.name]:]
        overhead = ratio(sum(t.overhead_s for t in done), len(done), 3.0)
        self._say(progress_line(attempt.label, sim_s, attempt.run.end_time_s,
                                progress_rtf(reported, seen, before),
                                sum(r.end_time_s for r in later), len(later), overhead))

    def _report(self, attempt: Attempt) -> bool:
        """Print an attempt's end; return whether the run is to be repeated."""
        run, verdict = attempt.run, attempt.verdict
        self._say(f'{PREFIX} run {run.name}: {attempt.summary()}')
        if attempt.released is not None:
            end = attempt.lockstep_end or time.monotonic()
            timing = RunTiming(run.name, attempt.number, run.end_time_s, attempt.lockstep_s(),
                               end - attempt.slot_start, attempt.released - attempt.started)
            self.timings.append(timing)
            self.sim_s += run.end_time_s
            self._say(run_line(timing))
        if attempt.bag_note:
            self._say(f'run_graph: run {run.name}: {attempt.bag_note}', error=True)
        for line in verdict.warnings:
            self._say(f'run_graph: WARNING: {line}', error=True)
        for line in verdict.errors + verdict.notes:
            self._say(f'run_graph: {line}', error=True)
        if verdict.outcome is Outcome.REPEAT:
            aside = run.logs / f'attempt_{attempt.number}'
            aside.mkdir(parents=True, exist_ok=True)
            for path in list(run.logs.glob('*.log')) + list(run.logs.glob('*.pid')):
                shutil.move(str(path), str(aside / path.name))
            shutil.move(str(run.bag), str(aside / 'bag'))
            self._say(f'{PREFIX} run {run.name}: the recorder missed steps; running it again '
                      f'(attempt {attempt.number + 1} of {self.limits.max_attempts}; attempt '
                      f'{attempt.number} kept in {aside})')
            return True
        self.verdicts[run.name] = verdict
        if verdict.outcome is Outcome.FAILED:
            self._say(f'{PREFIX} run {run.name} FAILED', error=True)
        return False

    def overhead_line(self) -> Optional[str]:
        """Return the line on the time per run outside the lockstep, None without runs."""
        return overhead_line(self.timings) if self.timings else None
