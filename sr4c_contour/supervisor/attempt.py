"""
One attempt of one run: its four node processes from start to verdict.

An :class:`Attempt` starts every node of :data:`~sr4c_contour.supervisor.graph_nodes.GRAPH_NODES`
at once on its ROS domain (robot_sim holding step 0), possibly at a lower priority while
another run steps. The runner promotes it and, once the recorder has the start-up topics,
releases robot_sim; from then :meth:`Attempt.poll` follows it: the lockstep's end (robot_sim's
diagnostics, then its exit), a node that dies, the run's timeout; then the others get SIGINT,
a node that does not exit within the stop timeout has its stacks dumped into its log and is
killed, the bag is rebuilt if its recorder did not close it and checked (in the runner's
worker thread), and :func:`~sr4c_contour.supervisor.verdict.decide` says what it was.
"""

from concurrent.futures import Future as ThreadFuture, ThreadPoolExecutor
from dataclasses import dataclass
import enum
import math
import re
import signal
import time
from typing import Callable, Optional

from sr4c_contour.analysis.reindex import describe, reindex
from sr4c_contour.supervisor import verdict as verdicts
from sr4c_contour.supervisor.bag_check import check_bag, Completeness
from sr4c_contour.supervisor.graph_nodes import (
    BAG_PATH, CONTROLLER, GRAPH_NODES, LOGGER, node_arguments, ROBOT_SIM, TRAJECTORY)
from sr4c_contour.supervisor.plan import GraphRun
from sr4c_contour.supervisor.processes import describe_status, Launcher, NodeProcess
from sr4c_contour.supervisor.watch import (controller_ready, CONTROLLER_STATUS,
                                           CONTROLLER_WAIT, DomainWatch,
                                           missing_startup_topics, RECORDER,
                                           release_failure, SIMULATION)

SUMMARY = re.compile(r'run (complete|NOT complete|FAILED)|interrupted:')
WALL_TIME = re.compile(r', wall time ([0-9.]+) s, real-time factor')
ENDED_STATES = ('done', 'failed')
"""robot_sim's diagnostics states after its last step."""


class Phase(enum.Enum):
    """Where an attempt is."""

    STARTING = 'starting'    # nodes started, robot_sim holding step 0
    STEPPING = 'stepping'    # released; the lockstep runs (or has just ended)
    STOPPING = 'stopping'    # SIGINT sent; waiting for the nodes to exit
    CHECKING = 'checking'    # every node exited; the bag is being checked
    DONE = 'done'


@dataclass(frozen=True)
class AttemptState:
    """
    What the schedule needs to know of an attempt.

    :param phase: where it is.
    :param released: whether robot_sim was released.
    :param lockstep_running: released and its lockstep not ended.
    :param remaining_s: wall time its lockstep still needs at robot_sim's real-time factor
        (s), None when not known (not running, or no report yet).
    :param running_s: wall time since its release (s), 0 before.
    """

    phase: Phase
    released: bool
    lockstep_running: bool
    remaining_s: Optional[float] = None
    running_s: float = 0.0


@dataclass(frozen=True)
class Limits:
    """
    The supervisor's wall-time limits (s) and the attempts a run gets.

    :param stop_timeout_s: a node has this long to exit after SIGINT.
    :param gate_timeout_s: from robot_sim's first report (it is up and publishing step 0),
        the recorder has this long to record the start-up topics.
    :param startup_bound_s: from its promotion, robot_sim has this long to report at all (its
        start-up may include a compilation of the plant's kernels: tens of seconds).
    :param max_attempts: attempts of a run whose recorder missed samples.
    """

    stop_timeout_s: float = 15.0
    gate_timeout_s: float = 60.0
    startup_bound_s: float = 600.0
    max_attempts: int = 3


def inspect_bag(run: GraphRun) -> tuple[Optional[Completeness], Optional[str], Optional[str]]:
    """
    Rebuild a bag its recorder did not close, then check it (runs in a worker thread).

    :param run: the run.
    :return: (what it lacks or None, why it could not be checked or None, a note on a rebuild).
    """
    bag = run.bag
    if not bag.is_dir() or not any(bag.glob('*.mcap')):
        return None, 'no bag was written', None
    note = None
    try:
        if not (bag / 'metadata.yaml').is_file():
            note = 'the recorder did not close its bag: ' + describe(reindex(bag))
        return check_bag(bag, run.n_steps, run.control_hz), None, note
    except (OSError, ValueError) as error:  # reindex's and the readers' errors
        return None, f'cannot be read ({error})', note


class Attempt:
    """
    One attempt of a run (see the module docstring).

    :param run: the run.
    :param number: the attempt (1, 2, ...).
    :param label: ``'<run> (<i> of <n>)'`` for progress lines.
    :param watch: the view of its ROS domain.
    :param launcher: how executables start.
    :param env: the nodes' environment (its ROS_DOMAIN_ID is the watch's).
    :param nice: the nice increment its nodes start with (0 when nothing else steps).
    :param limits: the wall-time limits.
    :param say: prints a line (``say(text, error=False)``).
    """

    def __init__(self, run: GraphRun, number: int, label: str, watch: DomainWatch,
                 launcher: Launcher, env: dict, nice: int, limits: Limits,
                 say: Callable[..., None]) -> None:
        """Start the run's nodes (the recorder first), all at once."""
        self.run, self.number, self.label = run, number, label
        self.watch, self.limits, self._say = watch, limits, say
        self.phase = Phase.STARTING
        self.started = time.monotonic()
        self.promoted: Optional[float] = None if nice else self.started
        self.released: Optional[float] = None
        self.slot_start = self.started
        self.lockstep_end: Optional[float] = None
        self.stop_reason: Optional[str] = None
        self.verdict: Optional[verdicts.Verdict] = None
        self.bag_note: Optional[str] = None
        self._asked: dict[str, float] = {}      # node -> when it got SIGINT
        self._early: set[str] = set()
        self._exits: dict[str, tuple[int, bool]] = {}   # node -> (status, on its own)
        self._stacks: dict[str, bool] = {}
        self._release = None
        self._check: Optional[ThreadFuture] = None
        self.sim: dict[str, str] = {}
        self._sim_up: Optional[float] = None   # when robot_sim's first report came
        watch.reset()
        run.logs.mkdir(parents=True, exist_ok=True)
        run.bag.parent.mkdir(parents=True, exist_ok=True)
        per_run = {BAG_PATH: str(run.bag)}
        self.procs: dict[str, NodeProcess] = {}
        for node in GRAPH_NODES:
            name = node.executable
            command = launcher.command(name) + node_arguments(node, run.params, per_run)
            self.procs[name] = NodeProcess(name, command, run.logs / f'{name}.log',
                                           run.logs / f'{name}.pid', env, nice,
                                           launcher.wrapped)

    # ----------------------------------------------------------------------- the release

    def promote(self) -> None:
        """Bring the nodes back to the supervisor's priority (its turn has come)."""
        if self.promoted is None:
            for proc in self.procs.values():
                proc.set_nice(0)
            self.promoted = time.monotonic()

    def gate(self) -> list[str]:
        """
        Return what the release still waits for (empty: release now).

        :return: the start-up topics the recorder lacks, the controller's readiness (its path
            and compiled step), or robot_sim's parameter service.
        """
        missing = missing_startup_topics(self.watch.values(RECORDER))
        if not missing and not controller_ready(self.watch.values(CONTROLLER_STATUS)):
            missing = [CONTROLLER_WAIT]
        if not missing and not self.watch.release_ready:
            missing = [f'/{ROBOT_SIM}/set_parameters']
        return missing

    def release(self) -> None:
        """Clear robot_sim's hold: the lockstep starts."""
        self._release = self.watch.release()
        self.released = time.monotonic()
        self.phase = Phase.STEPPING

    @property
    def lockstep_running(self) -> bool:
        """Tell whether this attempt's lockstep is under way (released, not ended)."""
        return self.phase is Phase.STEPPING and self.lockstep_end is None

    def state(self) -> AttemptState:
        """Return what the schedule needs to know of it."""
        remaining = None
        if self.lockstep_running:
            try:
                sim_s, rtf = float(self.sim['sim_time_s']), float(self.sim['real_time_factor'])
            except (KeyError, ValueError):
                sim_s, rtf = 0.0, math.nan
            if sim_s > 0.0 and rtf > 0.0:
                remaining = max(0.0, self.run.end_time_s - sim_s) / rtf
        running = time.monotonic() - self.released if self.released is not None else 0.0
        return AttemptState(self.phase, self.released is not None, self.lockstep_running,
                            remaining, running)

    # ----------------------------------------------------------------------- following

    def _record_exits(self) -> list[str]:
        new = []
        for name, proc in self.procs.items():
            status = proc.status
            if status is not None and name not in self._exits:
                self._exits[name] = (status, name not in self._asked)
                new.append(name)
        return new

    def _ask(self, names, early: bool) -> None:
        now = time.monotonic()
        for name in names:
            proc = self.procs[name]
            if name in self._asked or not proc.alive():
                continue
            self._asked[name] = now
            if early:
                self._early.add(name)
            proc.signal(signal.SIGINT)

    def stop(self, reason: Optional[str] = None) -> None:
        """
        Stop the attempt now (a fault, or the supervisor's interrupt): SIGINT to every node.

        :param reason: why, for the verdict; None when a node's exit already says it.
        """
        if reason is not None and self.stop_reason is None:
            self.stop_reason = reason
        if self.lockstep_end is None and self.released is not None:
            self.lockstep_end = time.monotonic()
        self._ask(self.procs, early=True)
        if self.phase in (Phase.STARTING, Phase.STEPPING):
            self.phase = Phase.STOPPING

    def poll(self, checker: ThreadPoolExecutor) -> None:
        """
        Follow the attempt one step (called every tick of the runner).

        :param checker: the worker that checks bags.
        """
        now = time.monotonic()
        exited = self._record_exits()
        if self.phase in (Phase.STARTING, Phase.STEPPING, Phase.STOPPING):
            # afterwards the domain may already serve the next attempt
            self.sim = self.watch.values(SIMULATION) or self.sim
        if self.phase is Phase.STARTING:
            self._poll_starting(now, exited)
        elif self.phase is Phase.STEPPING:
            self._poll_stepping(now, exited)
        if self.phase is Phase.STOPPING:
            self._poll_stopping(now, checker)
        elif self.phase is Phase.CHECKING and self._check.done():
            self._finish()

    def _poll_starting(self, now: float, exited: list[str]) -> None:
        if self.sim and self._sim_up is None:
            self._sim_up = now
        if exited:
            self.stop()
        elif self._sim_up is not None and self.promoted is not None and \
                now - max(self._sim_up, self.promoted) > self.limits.gate_timeout_s and \
                missing_startup_topics(self.watch.values(RECORDER)):  # the controller: bound
            recorder = self.watch.values(RECORDER)
            self.stop(f'{self.limits.gate_timeout_s:g} s passed before error_logger had '
                      f'recorded {", ".join(self.gate())} (its counts: '
                      f'{recorder or "not reported"})')
        elif self.promoted is not None and now - self.promoted > self.limits.startup_bound_s:
            who = 'robot_sim' if self._sim_up is None else 'the release (' + ', '.join(
                self.gate()) + ')'
            self.stop(f'{who} of run {self.run.name} was not ready within '
                      f'{self.limits.startup_bound_s:g} s of its start')

    def _poll_stepping(self, now: float, exited: list[str]) -> None:
        if self._release is not None and self._release.done():
            failure = release_failure(self._release)
            self._release = None
            if failure is not None:
                self.stop(f'run {self.run.name}: the release of step 0 failed: {failure}')
                return
        if self.lockstep_end is None and self.sim.get('state') in ENDED_STATES:
            self.lockstep_end = now
        if ROBOT_SIM in exited:
            self.lockstep_end = self.lockstep_end or now
            self._ask((LOGGER, TRAJECTORY, CONTROLLER), early=False)
            self.phase = Phase.STOPPING
        elif LOGGER in exited or TRAJECTORY in exited:
            self.stop()
        elif now - self.released > self.run.timeout_s:
            self._say(f'run_graph: run {self.run.name} did not finish within '
                      f'{self.run.timeout_s:g} s: stopping it', error=True)
            self.stop(f'run {self.run.name} did not finish within {self.run.timeout_s:g} s')
        elif (self.lockstep_end is not None
              and now - self.lockstep_end > self.limits.stop_timeout_s):
            self._ask(self.procs, early=False)  # robot_sim ended its run but does not exit
            self.phase = Phase.STOPPING

    def _poll_stopping(self, now: float, checker: ThreadPoolExecutor) -> None:
        for name, asked in self._asked.items():
            proc = self.procs[name]
            if proc.alive() and not proc.killed and now - asked > self.limits.stop_timeout_s:
                self._stacks[name] = proc.dump_stacks()
                proc.kill()
                where = (f'its Python stacks are in {proc.log}' if self._stacks[name]
                         else 'it wrote no Python stacks')
                self._say(f'run_graph: {name} (pid {proc.pid}) did not exit '
                          f'{self.limits.stop_timeout_s:g} s after SIGINT: SIGKILL ({where})',
                          error=True)
        if any(proc.alive() for proc in self.procs.values()):
            return
        self._record_exits()
        self.phase = Phase.CHECKING
        self._check = checker.submit(inspect_bag, self.run)

    def _finish(self) -> None:
        bag, bag_error, self.bag_note = self._check.result()
        nodes = {}
        for name, proc in self.procs.items():
            status, on_its_own = self._exits[name]
            nodes[name] = verdicts.NodeEnd(
                name, status, proc.log, on_its_own=on_its_own,
                stopped_early=name in self._early, killed=proc.killed,
                stacks=self._stacks.get(name))
        step = self.sim.get('step')
        self.verdict = verdicts.decide(verdicts.Facts(
            run=self.run.name, nodes=nodes, stop_reason=self.stop_reason,
            sim_outcome=self.sim.get('outcome') if self.sim else None,
            sim_step=int(step) if step is not None else None, n_steps=self.run.n_steps,
            bag=bag, bag_error=bag_error, attempt=self.number,
            max_attempts=self.limits.max_attempts, stop_timeout_s=self.limits.stop_timeout_s))
        self.phase = Phase.DONE

    # ----------------------------------------------------------------------- the report

    def summary(self) -> str:
        """Return robot_sim's last summary line (run complete / NOT complete / FAILED)."""
        log = self.procs[ROBOT_SIM].log
        try:
            lines = [line for line in log.read_text(errors='replace').splitlines()
                     if SUMMARY.search(line)]
        except OSError:
            lines = []
        return lines[-1].split(']: ', 1)[-1] if lines else 'no summary from robot_sim'

    def lockstep_s(self) -> float:
        """Return robot_sim's wall time of the lockstep (its report, else as seen here)."""
        try:
            return float(self.sim['wall_time_s'])
        except (KeyError, ValueError):
            pass
        match = WALL_TIME.search(self.summary())
        if match:
            return float(match.group(1))
        if self.released is None or self.lockstep_end is None:
            return 0.0
        return self.lockstep_end - self.released

    def alive(self) -> bool:
        """Tell whether a process of the attempt still runs."""
        return any(proc.alive() for proc in self.procs.values())

    def status_lines(self) -> list[str]:
        """Return 'node: exit status' of every node that ended, for the log."""
        return [f'{name} {describe_status(status)}'
                for name, (status, _) in sorted(self._exits.items())]
