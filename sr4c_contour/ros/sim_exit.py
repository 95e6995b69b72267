"""
robot_sim's exit codes: how a run ended, as the supervisor and a shell read it.

After the last step robot_sim logs a summary and, with ``exit_when_done``, shuts its context
down (:func:`sr4c_contour.ros.node_main.run_node` then cleans up). The process returns 0 for a
completed run, 3 for a run that reached its end in the safe state (not a result), 4 for a run
that had a second commander (not a result), 1 for a plant error or a start-up timeout, 2 for a
refused configuration (also one found running: another run's commander or experiment_config),
and 128 + the signal number (130 for SIGINT, 143 for SIGTERM) for a run interrupted before its
end (not a result).
"""

from typing import Optional

from sr4c_contour.core.sim.protocol_states import RunOutcome
from sr4c_contour.ros.commander import EXIT_CONTESTED
from sr4c_contour.ros.node_main import EXIT_BAD_CONFIGURATION, EXIT_OK

EXIT_RUN_FAILED = 1
EXIT_SAFE_STATE = 3
"""Exit code of a run that reached its last step in the safe state (not a controlled run)."""
EXIT_SIGNAL_BASE = 128
"""An interrupted run exits with this + the signal number (the shell's convention)."""
EXIT_CODES = {RunOutcome.COMPLETE: EXIT_OK, RunOutcome.SAFE_STATE: EXIT_SAFE_STATE,
              RunOutcome.FAILED: EXIT_RUN_FAILED}


def run_exit_code(outcome: Optional[RunOutcome], refused: bool, contested: bool) -> int:
    """
    Return the exit code of a run so far.

    :param outcome: how the run ended, None while it runs.
    :param refused: a configuration was refused during the run (another run's commander or
        experiment_config).
    :param contested: a second commander was seen.
    :return: 0 while it runs or when it completed; else the code of the module docstring.
    """
    if outcome is None:
        return EXIT_OK
    if refused:
        return EXIT_BAD_CONFIGURATION
    if outcome is not RunOutcome.FAILED and contested:
        return EXIT_CONTESTED
    return EXIT_CODES[outcome]


def process_exit_code(done: bool, run_code: int, signum: Optional[int]) -> int:
    """
    Return the exit code of a robot_sim process.

    :param done: whether the run reached its end.
    :param run_code: :func:`run_exit_code` of the run.
    :param signum: the signal that stopped the process, or None when it ended by itself.
    :return: 128 + signum for a run stopped by a signal before its end (interrupted: not a
        result), else ``run_code``.
    """
    if signum is not None and not done:
        return EXIT_SIGNAL_BASE + signum
    return run_code
