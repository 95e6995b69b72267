"""
What the end of a run means: a result, a repeat, or a failure, and the words that say why.

Plain code: :func:`decide` gets the facts of one attempt of a run (how each node ended, why
the supervisor stopped the run if it did, what the bag holds) and returns a :class:`Verdict`.
The rules, in the order they are reported:

- robot_sim stopped by a signal this supervisor did not send (exit 130/143) was interrupted by
  the operator: not a result, and not repeated;
- a recorder that exited by itself, before it was asked to stop, was lost: the run's numbers
  are not a result without its bag (not repeated: a full disk or a kill would come again);
- any other node that exited during the run, robot_sim's own failures (1, 2, the safe state's
  3), a run the supervisor had to stop (timeout, a dead node), a node that ended its shutdown
  with a non-zero status: not a result;
- a node that did not exit after SIGINT and had to be killed is reported loudly, with where
  its stacks are, but does not fail a run whose bag is complete; nor does a robot_sim that
  reported its run complete and then had to be stopped;
- a bag that lacks steps although nothing else went wrong is a recorder that missed samples:
  the run is repeated (the lockstep is deterministic) up to the attempts allowed; a bag that
  lacks steps after another fault is said to, beside that fault.

Exit codes of the command (:func:`exit_code`): 0 when every run is a result and the analysis
succeeded, 1 otherwise, 130/143 when the supervisor itself was interrupted (SIGINT/SIGTERM),
2 for bad arguments (decided before any run).
"""

from dataclasses import dataclass, field
import enum
import pathlib
import signal
from typing import Mapping, Optional, Sequence

from sr4c_contour.supervisor.bag_check import Completeness
from sr4c_contour.supervisor.graph_nodes import LOGGER, ROBOT_SIM
from sr4c_contour.supervisor.processes import describe_status, SIGNAL_EXIT_BASE

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_USAGE = 2
INTERRUPT_SIGNALS = (signal.SIGINT, signal.SIGTERM)
SIM_COMPLETE = 'complete'
"""robot_sim's diagnostics outcome of a completed run."""


class Outcome(enum.StrEnum):
    """What becomes of an attempt of a run."""

    RESULT = 'result'
    REPEAT = 'repeat'
    FAILED = 'failed'


@dataclass(frozen=True)
class NodeEnd:
    """
    How one node of an attempt ended.

    :param name: the node.
    :param status: its exit status (128 + N for signal N), None if it never started.
    :param log: its log file.
    :param on_its_own: it exited before the supervisor asked it to stop.
    :param stopped_early: the supervisor stopped it before the run's end, because of another
        fault (which is reported instead of its exit status).
    :param killed: it did not exit after SIGINT and was SIGKILLed.
    :param stacks: whether its Python stacks were saved to its log before the kill (None when
        it was not killed).
    """

    name: str
    status: Optional[int]
    log: pathlib.Path
    on_its_own: bool = False
    stopped_early: bool = False
    killed: bool = False
    stacks: Optional[bool] = None


@dataclass(frozen=True)
class Facts:
    """
    The facts of one attempt of a run.

    :param run: the run's name.
    :param nodes: node name -> how it ended.
    :param stop_reason: why the supervisor stopped the run before robot_sim ended it (a
        sentence), or None.
    :param sim_outcome: robot_sim's outcome from its last diagnostics ('complete',
        'safe_state', 'failed', '' while running), None if none was seen.
    :param sim_step: the last step robot_sim reported, None if none.
    :param n_steps: the run's steps.
    :param bag: what the bag lacks, None when it could not be checked.
    :param bag_error: why the bag could not be checked (no bag, unreadable), or None.
    :param attempt: this attempt's number (1, 2, ...).
    :param max_attempts: the attempts allowed for a recorder that missed samples.
    :param stop_timeout_s: how long a node had to exit after SIGINT (s).
    """

    run: str
    nodes: Mapping[str, NodeEnd]
    stop_reason: Optional[str] = None
    sim_outcome: Optional[str] = None
    sim_step: Optional[int] = None
    n_steps: int = 0
    bag: Optional[Completeness] = None
    bag_error: Optional[str] = None
    attempt: int = 1
    max_attempts: int = 3
    stop_timeout_s: float = 15.0


@dataclass(frozen=True)
class Verdict:
    """
    The decision on an attempt.

    :param outcome: a result, a repeat, or a failure.
    :param errors: why it is not a result (loud lines).
    :param warnings: what went wrong without changing that (a node that had to be killed).
    :param notes: further lines (what the bag lacks).
    """

    outcome: Outcome
    errors: tuple[str, ...] = ()
    warnings: tuple[str, ...] = ()
    notes: tuple[str, ...] = field(default_factory=tuple)


def _signal_name(status: int) -> str:
    try:
        return signal.Signals(status - SIGNAL_EXIT_BASE).name
    except ValueError:
        return f'signal {status - SIGNAL_EXIT_BASE}'


def _interrupted_by_operator(sim: NodeEnd) -> bool:
    interrupts = {SIGNAL_EXIT_BASE + s for s in INTERRUPT_SIGNALS}
    return sim.status in interrupts and sim.on_its_own and not sim.stopped_early


def _stopped_after_its_end(facts: Facts, sim: NodeEnd) -> bool:
    return (sim.status not in (None, 0) and not sim.on_its_own and not sim.stopped_early
            and not sim.killed and facts.sim_outcome == SIM_COMPLETE)


def _step_text(facts: Facts) -> str:
    if facts.sim_step is None:
        return ''
    return f' at step {facts.sim_step} of {facts.n_steps}'


def _node_errors(facts: Facts, end: NodeEnd) -> list[str]:
    """Return the errors of a node's exit status (not for an interrupt or a lost recorder)."""
    if end.status in (None, 0) or end.killed or end.stopped_early:
        return []
    what = f'{end.name} of run {facts.run} {describe_status(end.status)} (see {end.log})'
    if end.on_its_own and end.name != ROBOT_SIM:
        return [f'{end.name} exited during run {facts.run} (see {end.log})', what]
    return [what]


def _killed_warning(facts: Facts, end: NodeEnd) -> str:
    where = (f'its Python stacks are in {end.log}' if end.stacks
             else f'it wrote no Python stacks to {end.log}')
    return (f'{end.name} of run {facts.run} did not exit {facts.stop_timeout_s:g} s after '
            f'SIGINT and was killed (SIGKILL); {where}')


def decide(facts: Facts) -> Verdict:
    """
    Decide what an attempt of a run is (see the module docstring for the rules).

    :param facts: the attempt's facts.
    :return: the verdict.
    """
    errors: list[str] = []
    warnings = [_killed_warning(facts, end) for end in facts.nodes.values() if end.killed]
    sim = facts.nodes.get(ROBOT_SIM)
    recorder = facts.nodes.get(LOGGER)
    for end in facts.nodes.values():
        if end.name == ROBOT_SIM and _stopped_after_its_end(facts, end):
            warnings.append(f'robot_sim of run {facts.run} reported its run complete but had '
                            f'not exited {facts.stop_timeout_s:g} s later: stopped, '
                            f'{describe_status(end.status)}')
        elif end.name == ROBOT_SIM and _interrupted_by_operator(end):
            errors.append(
                f'robot_sim of run {facts.run} was interrupted ({_signal_name(end.status)}, '
                f'not sent by this supervisor){_step_text(facts)}: interrupted by the '
                'operator; an interrupted run is not a result (not repeated)')
        elif end is recorder and end.on_its_own and not end.killed:
            bag = f'; {facts.bag.summary()}' if facts.bag is not None else ''
            errors.append(
                f'the recorder (error_logger) of run {facts.run} {describe_status(end.status)} '
                f'during the run{_step_text(facts)} (see {end.log}): lost recorder; the run'
                f"'s "
                f'numbers are not a result without its bag{bag}')
        else:
            errors += _node_errors(facts, end)
    if sim is not None and sim.killed and facts.sim_outcome != SIM_COMPLETE:
        errors.append(f'robot_sim of run {facts.run} was killed before it reported a complete '
                      f'run (its last state: {facts.sim_outcome or "not reported"})')
    if facts.stop_reason is not None:
        errors.append(facts.stop_reason)
    notes: list[str] = []
    if facts.bag_error is not None:
        errors.append(f'the bag of run {facts.run}: {facts.bag_error}')
    elif facts.bag is not None and not facts.bag.complete:
        notes += facts.bag.lines()
        if not errors and facts.attempt < facts.max_attempts:
            return Verdict(Outcome.REPEAT, (), tuple(warnings), tuple(notes))
        if not errors:
            errors.append(f'run {facts.run}: the bag is incomplete after {facts.attempt} '
                          'attempts')
        else:
            notes.append(f'run {facts.run}: {facts.bag.summary()}: not a result')
    outcome = Outcome.FAILED if errors else Outcome.RESULT
    return Verdict(outcome, tuple(errors), tuple(warnings), tuple(notes))


def exit_code(verdicts: Sequence[Verdict], analysis_ok: bool,
              interrupted_by: Optional[int] = None) -> int:
    """
    Return the exit code of the command.

    :param verdicts: the final verdict of every run.
    :param analysis_ok: whether ``analyze`` succeeded (False also when no bag was written).
    :param interrupted_by: the signal that interrupted the supervisor, or None.
    :return: 128 + the signal when interrupted, 1 when a run failed or the analysis did, else 0.
    """
    if interrupted_by is not None:
        return SIGNAL_EXIT_BASE + interrupted_by
    if not analysis_ok or any(v.outcome is not Outcome.RESULT for v in verdicts):
        return EXIT_FAILED
    return EXIT_OK
