"""
What the end of a run means (supervisor.verdict): each rule, and the command's exit code.

The facts are those the supervisor records of a real attempt (exit statuses as a shell reports
them, whether a node exited before it was asked to); the bag's completeness is computed by
``bag_check.completeness`` from step sets written here, so every expected verdict follows from
the facts by the rules of the module docstring.
"""

import pathlib

import pytest
from sr4c_contour.supervisor.bag_check import completeness
from sr4c_contour.supervisor.verdict import (
    decide, exit_code, Facts, NodeEnd, Outcome, Verdict)

N = 100
LOGS = pathlib.Path('/logs/run')
COMPLETE = completeness({'setpoint': range(N), 'contour_error_local': range(N)}, N)
FIRST_STEPS_MISSING = completeness({'setpoint': range(N), 'contour_error_local': range(5, N)},
                                   N)
TRUNCATED = completeness({'setpoint': range(N), 'contour_error_local': range(13)}, N)


def ends(**overrides) -> dict[str, NodeEnd]:
    """Return four clean node ends, some replaced by ``name=NodeEnd(...)`` overrides."""
    nodes = {name: NodeEnd(name, 0, LOGS / f'{name}.log')
             for name in ('error_logger', 'trajectory', 'robot_sim', 'controller')}
    nodes.update(overrides)
    return nodes


def facts(**overrides) -> Facts:
    """Return the facts of a clean attempt, with overrides."""
    values = dict(run='r', nodes=ends(), sim_outcome='complete', sim_step=N - 1, n_steps=N,
                  bag=COMPLETE, attempt=1, max_attempts=3, stop_timeout_s=15.0)
    values.update(overrides)
    return Facts(**values)


def test_a_clean_run_is_a_result():
    """Every node exited 0 after it was asked to, the bag is complete: a result."""
    verdict = decide(facts())
    assert verdict == Verdict(Outcome.RESULT)


def test_an_operators_interrupt_of_robot_sim_is_not_a_result_and_not_repeated():
    """robot_sim exited 130 before the supervisor asked it to: interrupted, no repeat."""
    nodes = ends(robot_sim=NodeEnd('robot_sim', 130, LOGS / 'robot_sim.log', on_its_own=True))
    verdict = decide(facts(nodes=nodes, sim_outcome='', sim_step=40, bag=TRUNCATED))
    assert verdict.outcome is Outcome.FAILED
    [error] = verdict.errors
    assert 'robot_sim of run r was interrupted (SIGINT, not sent by this supervisor) at step ' \
        '40 of 100: interrupted by the operator' in error
    assert 'lacks' not in error and 'recorder' not in error
    assert any('holds 13 of the 100 steps' in note for note in verdict.notes)


def test_sigterm_to_robot_sim_is_an_interrupt_too():
    """Exit 143 (SIGTERM) on its own is the operator's interrupt as well."""
    nodes = ends(robot_sim=NodeEnd('robot_sim', 143, LOGS / 'robot_sim.log', on_its_own=True))
    verdict = decide(facts(nodes=nodes))
    assert verdict.outcome is Outcome.FAILED and 'SIGTERM' in verdict.errors[0]


def test_robot_sim_stopped_by_the_supervisor_is_not_an_interrupt():
    """The supervisor stopped robot_sim after the recorder died: the recorder is the cause."""
    nodes = ends(error_logger=NodeEnd('error_logger', 137, LOGS / 'error_logger.log',
                                      on_its_own=True),
                 robot_sim=NodeEnd('robot_sim', 130, LOGS / 'robot_sim.log',
                                   stopped_early=True),
                 trajectory=NodeEnd('trajectory', 0, LOGS / 'trajectory.log',
                                    stopped_early=True))
    verdict = decide(facts(nodes=nodes, sim_step=50, bag=TRUNCATED))
    assert verdict.outcome is Outcome.FAILED
    [error] = verdict.errors
    assert error.startswith('the recorder (error_logger) of run r exited with status 137 '
                            '(SIGKILL) during the run at step 50 of 100')
    assert 'lost recorder' in error and 'not a result without its bag' in error
    assert 'holds 13 of the 100 steps complete (13 %, it ends early)' in error
    assert 'interrupted' not in error


def test_a_recorder_that_died_on_a_full_disk_is_a_lost_recorder():
    """The logger exited 1 by itself (ENOSPC): lost recorder, not repeated."""
    nodes = ends(error_logger=NodeEnd('error_logger', 1, LOGS / 'error_logger.log',
                                      on_its_own=True))
    verdict = decide(facts(nodes=nodes, bag=TRUNCATED, attempt=1))
    assert verdict.outcome is Outcome.FAILED
    assert 'lost recorder' in verdict.errors[0] and 'exited with status 1 ' in verdict.errors[0]


def test_a_node_killed_after_sigint_does_not_fail_a_complete_run():
    """The trajectory node had to be killed: warned, with where its stacks are; a result."""
    nodes = ends(trajectory=NodeEnd('trajectory', 137, LOGS / 'trajectory.log', killed=True,
                                    stacks=True))
    verdict = decide(facts(nodes=nodes))
    assert verdict.outcome is Outcome.RESULT and not verdict.errors
    [warning] = verdict.warnings
    assert warning == ('trajectory of run r did not exit 15 s after SIGINT and was killed '
                       f'(SIGKILL); its Python stacks are in {LOGS / "trajectory.log"}')


def test_a_killed_node_and_an_incomplete_bag_repeat_the_run():
    """A hung recorder lost its last second: the run is repeated, the kill still reported."""
    nodes = ends(error_logger=NodeEnd('error_logger', 137, LOGS / 'error_logger.log',
                                      killed=True, stacks=False))
    verdict = decide(facts(nodes=nodes, bag=TRUNCATED))
    assert verdict.outcome is Outcome.REPEAT
    assert 'wrote no Python stacks' in verdict.warnings[0]


def test_robot_sim_killed_before_a_complete_run_is_a_failure():
    """robot_sim itself hung before it reported its run complete: not a result."""
    nodes = ends(robot_sim=NodeEnd('robot_sim', 137, LOGS / 'robot_sim.log', killed=True,
                                   stacks=True))
    assert decide(facts(nodes=nodes)).outcome is Outcome.RESULT  # it had reported 'complete'
    verdict = decide(facts(nodes=nodes, sim_outcome=''))
    assert verdict.outcome is Outcome.FAILED and 'killed before it reported' in verdict.errors[0]


def test_robot_sim_stopped_after_a_complete_run_is_a_warning():
    """robot_sim reported 'complete' but did not exit: the supervisor's SIGINT, 130; a result."""
    nodes = ends(robot_sim=NodeEnd('robot_sim', 130, LOGS / 'robot_sim.log'))
    verdict = decide(facts(nodes=nodes))
    assert verdict.outcome is Outcome.RESULT
    assert verdict.warnings == ('robot_sim of run r reported its run complete but had not '
                                'exited 15 s later: stopped, exited with status 130 (SIGINT)',)
    assert decide(facts(nodes=nodes, sim_outcome='safe_state')).outcome is Outcome.FAILED


def test_missed_samples_repeat_the_run_until_the_attempts_are_used_up():
    """A clean attempt whose bag lacks its first steps: repeat, and at the last, fail."""
    first = decide(facts(bag=FIRST_STEPS_MISSING, attempt=1))
    assert first.outcome is Outcome.REPEAT and not first.errors
    assert first.notes == ('the bag lacks 5 of 100 steps of /contour_error_local (steps 0..4)',)
    last = decide(facts(bag=FIRST_STEPS_MISSING, attempt=3))
    assert last.outcome is Outcome.FAILED
    assert last.errors == ('run r: the bag is incomplete after 3 attempts',)


def test_a_killed_controller_and_the_safe_state_are_reported_as_before():
    """The controller died (SIGKILL): it exited during the run, robot_sim exited 3."""
    nodes = ends(controller=NodeEnd('controller', 137, LOGS / 'controller.log',
                                    on_its_own=True),
                 robot_sim=NodeEnd('robot_sim', 3, LOGS / 'robot_sim.log', on_its_own=True))
    verdict = decide(facts(nodes=nodes, sim_outcome='safe_state', bag=FIRST_STEPS_MISSING))
    assert verdict.outcome is Outcome.FAILED
    assert f'controller exited during run r (see {LOGS / "controller.log"})' in verdict.errors
    assert any(e.startswith('controller of run r exited with status 137 (SIGKILL)')
               for e in verdict.errors)
    assert any(e.startswith('robot_sim of run r exited with status 3 ') for e in verdict.errors)


def test_a_timeout_and_an_unreadable_bag_are_failures():
    """The supervisor's stop reason and a bag that cannot be read are reported as errors."""
    nodes = ends(robot_sim=NodeEnd('robot_sim', 130, LOGS / 'robot_sim.log',
                                   stopped_early=True))
    verdict = decide(facts(nodes=nodes, stop_reason='run r did not finish within 40 s',
                           bag=None, bag_error='no bag was written'))
    assert verdict.errors == ('run r did not finish within 40 s',
                              'the bag of run r: no bag was written')


def test_a_non_zero_exit_at_shutdown_fails_the_run():
    """The logger exited 1 after SIGINT (its close failed): not a result."""
    nodes = ends(error_logger=NodeEnd('error_logger', 1, LOGS / 'error_logger.log'))
    verdict = decide(facts(nodes=nodes))
    assert verdict.outcome is Outcome.FAILED
    assert verdict.errors[0].startswith('error_logger of run r exited with status 1 ')


@pytest.mark.parametrize('outcomes, analysis_ok, interrupted, code', [
    ([Outcome.RESULT, Outcome.RESULT], True, None, 0),
    ([Outcome.RESULT, Outcome.FAILED], True, None, 1),
    ([Outcome.RESULT], False, None, 1),
    ([Outcome.RESULT], True, 2, 130),
    ([Outcome.RESULT], True, 15, 143),
])
def test_exit_code(outcomes, analysis_ok, interrupted, code):
    """0 only when every run is a result and analyze succeeded; 128 + N when interrupted."""
    verdicts = [Verdict(outcome) for outcome in outcomes]
    assert exit_code(verdicts, analysis_ok, interrupted) == code
