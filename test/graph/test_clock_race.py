"""
Issue 25, item 3: a stray /clock present when the controller starts cannot block the run.

trajectory, robot_sim and controller run as processes (lockstep, 0.4 s run); this process
publishes /clock at 1000 s, about 100 times a second, from before the graph starts ('stray
first': the controller's first tick is a stray one, robot_sim re-publishes step 0 only every
0.1 s) or from after the controller has taken robot_sim's step 0 ('run first'). Before the fix
the first tick anchored the controller's clock: with the stray first it took 1000 s for the
run's time, called every state 1000 s old and never commanded; robot_sim gave up at its
start-up time-out (exit 1). Now both orders give a complete, controlled run (exit 0), the
strays counted and refused by both clock consumers.
"""

import threading

import pytest
from rosgraph_msgs.msg import Clock
from sr4c_contour.core.sim.step_time import NS_PER_S
from sr4c_contour.ros import qos, topics
from sr4c_contour.ros.conversions import clock_msg

GRAPH_START_TIMEOUT_S = 60.0  # interpreter re-exec, imports, path check and discovery
GRAPH_RUN_TIMEOUT_S = 120.0   # 401 lockstep steps (and 100 strays a second) when loaded
N_STEPS = 401  # (0.3 + 0.1) s at 1 kHz, plus step 0
STRAY_NS = 1000 * NS_PER_S
STRAY_PERIOD_S = 0.01  # 100 a second: ten for each re-publication of step 0
EXIT_TIMEOUT_S = 15.0


class StrayClock:
    """A publisher of /clock at 1000 s on its own thread and node, while started."""

    def __init__(self, context) -> None:
        """Create the node and publisher; nothing is sent before :meth:`start`."""
        import rclpy
        self.node = rclpy.create_node('stray_clock', context=context)
        self.publisher = self.node.create_publisher(Clock, topics.CLOCK, qos.STATE_QOS)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self.sent = 0

    def _run(self) -> None:
        msg = clock_msg(STRAY_NS)
        while not self._stop.wait(STRAY_PERIOD_S):
            self.publisher.publish(msg)
            self.sent += 1

    def start(self) -> None:
        """Start publishing."""
        self._thread.start()

    def stop(self) -> None:
        """Stop publishing and destroy the node."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join()
        self.node.destroy_node()


@pytest.mark.parametrize('stray_first', [True, False], ids=['stray first', 'run first'])
def test_a_stray_clock_at_start_up_does_not_block_the_run(
        stray_first, ros_context, start_node, graph_watch, spin_until, run_params):
    """Whatever the controller hears first, the run completes under control with exit 0."""
    watch, executor = graph_watch
    diagnostics = {'diagnostics_period_s': 0.1}
    params = run_params(nodes={
        'robot_sim': {**diagnostics, 'startup_timeout_s': 20.0},
        'trajectory': diagnostics,
        'controller': {**diagnostics, 'min_error_subscribers': 1}})
    stray = StrayClock(ros_context)
    try:
        if stray_first:
            stray.start()
        args = ['--ros-args', '--params-file', str(params)]
        nodes = [start_node(name, args) for name in ('trajectory', 'robot_sim', 'controller')]
        sim = nodes[1]
        logs = lambda: '\n'.join(n.output() for n in nodes)  # noqa: E731
        # the controller took a tick (robot_sim's step 0 is re-published every 0.1 s) and
        # sees the second /clock publisher; robot_sim waits for it at step 0 (gate closed)
        assert spin_until(executor, lambda: not sim.alive() or (
            int(watch.value('/controller', 'clock_ticks', '0')) >= 1
            and int(watch.value('/controller', 'clock_publishers_max', '0')) >= 2
            and watch.value('/robot_sim', 'state') == 'startup'), GRAPH_START_TIMEOUT_S), (
            watch.status, logs())
        assert watch.value('/robot_sim', 'steps') == '0', logs()
        if not stray_first:
            stray.start()  # after robot_sim's step 0: the strays come between it and step 1
            ticks = int(watch.value('/controller', 'clock_ticks'))
            assert spin_until(executor, lambda: int(watch.value(
                '/controller', 'clock_ticks')) >= ticks + 10, GRAPH_START_TIMEOUT_S), logs()
        watch.open_gate()
        assert spin_until(executor, lambda: not sim.alive(), GRAPH_RUN_TIMEOUT_S), logs()
        assert spin_until(executor, lambda: watch.value('/controller', 'commands_sent')
                          == str(N_STEPS) and watch.value('/trajectory', 'trajectory_done')
                          == 'True', GRAPH_START_TIMEOUT_S), (watch.status, logs())
    finally:
        stray.stop()
    assert sim.wait(EXIT_TIMEOUT_S) == 0, logs()
    logs_now = logs()
    assert f'run complete: {N_STEPS}/{N_STEPS} steps' in sim.output(), logs()
    controller = watch.status['/controller']
    assert controller['stale_states'] == '0', controller
    assert int(controller['clock_jumps']) >= 1, controller  # the strays, refused
    trajectory = watch.status['/trajectory']
    assert trajectory['done_stamp_ns'] == str((N_STEPS - 1) * 1_000_000), (trajectory,
                                                                           logs_now)
    assert int(trajectory['clock_jumps_forward']) >= 1, trajectory
