"""
A trajectory node that falls behind pauses a lockstep run; it does not end it.

error_logger, trajectory, controller and robot_sim run as processes (lockstep, 1.5 s run,
1601 steps). The trajectory node publishes the first 1000 steps of setpoints at start-up and
the rest as the clock goes on. Here it is stopped (SIGSTOP, as a loaded machine deschedules
it) before the run starts: the run goes on to the end of its windows, where the controller's
joint state waits for its setpoint (``waited_for_setpoint``, WARN). Once the node goes on
(SIGCONT) the run completes, and its bag equals the offline run of the same configuration bit
for bit: the wait changed when the steps ran, not what they computed. Before 2026-12-25 the
controller treated the state beyond its windows as a fault and robot_sim went to its safe
state (seen once on a loaded machine, where the trajectory node was descheduled for 0.9 s).
"""

import signal

import numpy as np
from sr4c_contour.analysis.bag_records import record_from_bag
from sr4c_contour.core.experiment.closed_loop import run_closed_loop

GRAPH_RUN_TIMEOUT_S = 240.0   # 1601 lockstep steps on a loaded machine
EXIT_TIMEOUT_S = 15.0
N_STEPS = 1601
HORIZON_STEPS = 1000  # the trajectory node's setpoint_horizon_steps (its default)
# robot_sim waits this long for a command: far beyond the wait this test makes (it resumes the
# trajectory node as soon as the controller reports the wait), so a loaded machine cannot
# turn the pause into the safe state
COMMAND_TIMEOUT_S = 120.0


def test_a_stopped_trajectory_node_pauses_the_run_which_then_equals_offline(
        recorded_graph, graph_watch, spin_until):
    """SIGSTOP the trajectory node: the controller waits at step 1000; SIGCONT: run complete."""
    watch, executor = graph_watch
    graph = recorded_graph(duration_s=1.5, sim={'command_timeout_s': COMMAND_TIMEOUT_S})
    sim, logs, bag = graph.sim, graph.logs, graph.bag
    trajectory = graph.nodes[1]
    assert trajectory.name == 'trajectory' and trajectory.alive(), logs()
    trajectory.signal(signal.SIGSTOP)
    try:
        watch.open_gate()
        assert spin_until(executor, lambda: not sim.alive() or int(
            watch.value('/controller', 'waited_for_setpoint', '0')) >= 1,
            GRAPH_RUN_TIMEOUT_S), logs()
        assert sim.alive(), logs()
        status = watch.status['/controller']
        assert int(status['answered_stamp_ns']) == (HORIZON_STEPS - 1) * 1_000_000, status
        assert int(watch.value('/robot_sim', 'steps', '0')) <= HORIZON_STEPS, logs()
    finally:
        trajectory.signal(signal.SIGCONT)
    assert spin_until(executor, lambda: not sim.alive(), GRAPH_RUN_TIMEOUT_S), logs()
    assert sim.wait(EXIT_TIMEOUT_S) == 0, logs()
    assert f'run complete: {N_STEPS}/{N_STEPS} steps, 0 command timeouts' in sim.output(), logs()
    # the recorder has every step (the per-step topics), then it is stopped as the supervisor
    # stops it: SIGINT closes the bag
    per_step = ('/sim/true_joint_states', '/joint_effort_command', '/contour_error_local')
    assert spin_until(executor, lambda: all(
        int(watch.value('/error_logger', topic, '0')) >= N_STEPS for topic in per_step),
        GRAPH_RUN_TIMEOUT_S), logs()
    graph.logger.signal(signal.SIGINT)
    assert graph.logger.wait(EXIT_TIMEOUT_S) == 0, logs()

    record, info = record_from_bag(bag)
    assert info.complete, info.notes
    offline = run_closed_loop(info.config, setup=info.setup)
    for name in ('t_s', 'tau_nm', 'x_actual_m', 'eps_local_m'):
        np.testing.assert_array_equal(getattr(record, name), getattr(offline, name), name)
