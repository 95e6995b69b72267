"""
Issue 25, item 1: a recorder killed mid-run costs the recording, never the run.

error_logger, trajectory, robot_sim and controller run as processes (lockstep, 1.1 s run). The
recorder must be reached by UDP alone: it opens no shared-memory port (no ``dds.shm.<port>``
listener thread), the one way a SIGKILLed reader could block its writers
(:mod:`sr4c_contour.ros.transport`); before the fix every recorder had two, and a SIGKILL that
hit the window while its listener held a port's mutex stopped the loop (2 of 27 kills: the
controller blocked in ``try_push`` for up to the 20 s lease, robot_sim's command timeout, the
safe state, exit 3). Then the recorder is killed with SIGKILL at step 200 of 1101 or later,
once it has flushed some steps to disk (chunks every 0.1 s): robot_sim must complete the run
under control (exit 0, no command timeout), and the bag must be reindexable and incomplete.
"""

import pathlib
import signal

from sr4c_contour.analysis.bag_records import record_from_bag
from sr4c_contour.analysis.reindex import reindex

GRAPH_RUN_TIMEOUT_S = 180.0   # 1101 lockstep steps on a loaded machine
EXIT_TIMEOUT_S = 15.0
N_STEPS = 1101  # (1.0 + 0.1) s at 1 kHz, plus step 0
KILL_AT_STEP = 200
FLUSHED = 600  # messages on disk before the kill: about 100 steps of the six per-step topics
FLUSH_PERIOD_S = 0.1


def shared_memory_listeners(pid: int) -> list[str]:
    """Return the Fast DDS shared-memory listener threads of a process (``dds.shm.<port>``)."""
    names = [p.read_text().strip() for p in pathlib.Path(f'/proc/{pid}/task').glob('*/comm')]
    return sorted(n for n in names if n.startswith('dds.shm.') and n[8:].isdigit())


def test_a_recorder_killed_mid_run_leaves_the_run_complete(
        recorded_graph, graph_watch, spin_until):
    """No shared-memory port in the recorder; SIGKILL at step 200: exit 0, bag incomplete."""
    watch, executor = graph_watch
    # chunks every 0.1 s: the first one is on disk long before mid-run on a fast machine too
    # (with the default 1 s the lockstep can be past half the run at the first flush)
    graph = recorded_graph(duration_s=1.0, logger={'flush_period_s': FLUSH_PERIOD_S})
    logger, sim, logs, bag = graph.logger, graph.sim, graph.logs, graph.bag
    assert logger.alive() and 'reached by UDP on 127.0.0.1 only' in logger.output(), logs()
    assert shared_memory_listeners(logger.process.pid) == [], logs()
    watch.open_gate()
    # mid-run, once a chunk with steps is on disk (the recorder flushes every second)
    assert spin_until(executor, lambda: not sim.alive() or (
        int(watch.value('/robot_sim', 'steps', '0')) >= KILL_AT_STEP
        and int(watch.value('/error_logger', 'messages_flushed', '0')) >= FLUSHED),
        GRAPH_RUN_TIMEOUT_S), logs()
    assert sim.alive() and int(watch.value('/robot_sim', 'steps')) < N_STEPS // 2, logs()
    logger.signal(signal.SIGKILL)
    assert logger.wait(EXIT_TIMEOUT_S) == -signal.SIGKILL
    assert spin_until(executor, lambda: not sim.alive(), GRAPH_RUN_TIMEOUT_S), logs()
    assert sim.wait(EXIT_TIMEOUT_S) == 0, logs()
    output = sim.output()
    assert f'run complete: {N_STEPS}/{N_STEPS} steps, 0 command timeouts' in output, logs()

    result = reindex(bag)
    assert result.rebuilt and result.truncated_files, result
    _, info = record_from_bag(bag)
    assert not info.complete and info.truncated, info.notes
    assert 2 <= len(info.steps) and info.last_step < N_STEPS - 1, info.last_step
