"""
trajectory: publish the commanded path once and the setpoints ahead, as windows, on /clock.

Start-up. The node declares every run setting (so ``experiment_config`` describes the whole
run, not only the keys it uses) and builds the run with
:func:`sr4c_contour.core.experiment.run_setup.build_setup`, which checks the whole path
(workspace,
joint limits, singularities) before anything moves: an infeasible path or an invalid setting
makes the constructor raise, and ``main()`` exits with code 2 and the reason. It then publishes,
latched: ``path`` (the commanded path sampled for RViz), ``path_definition`` (YAML of the path
definition, from which the controller and the analysis rebuild the curve bit for bit),
``experiment_config`` (YAML: ``name`` and the nested run settings, i.e. one run entry of a
scenario file) and ``trajectory_done`` = false.

Setpoints ahead. The node publishes the setpoints of the coming control steps as windows
(``setpoint``: a trajectory_msgs/JointTrajectory of ``setpoint_refill_steps`` points, like a
joint trajectory controller receives a trajectory; QoS WINDOW_QOS, transient_local so that a
controller starting later gets the windows ahead). Point i is the setpoint of step k at
header.stamp + time_from_start = t_k in integer ns
(:func:`~sr4c_contour.core.sim.step_time.step_stamp_ns`), computed with
``SetpointGenerator.sample(t_k)`` at the same float t_k the offline loop uses
(:func:`~sr4c_contour.core.sim.step_time.step_time_s`), so the controller samples
exactly the offline setpoints. The controller buffers the windows and samples them at each
joint state's stamp: the node is off the critical path of a step.

Clock jumps. Each tick goes through a :class:`~sr4c_contour.core.sim.clock_guard.ClockGuard`:
only the run's own sequence is followed (the next step, or the same stamp again). A tick that
jumps forward or back, or is off the control grid (a stray ``ros2 topic pub --once /clock
...``, a second simulator), is counted (``clock_jumps_forward``, ``clock_jumps_back``,
``off_grid_stamps``), logged (throttled) and turns the diagnostics to WARN; no window is
published for it and ``trajectory_done`` cannot latch on it. Two consecutive steps after a
jump are followed (``clock_resyncs``; windows start again there after a jump back). The
/clock publishers matched to the node's subscription are counted (``clock_publishers_max``).

The first windows (``setpoint_horizon_steps`` steps from t = 0) go out at start-up. The node
then follows ``/clock`` (its one reliable subscription,
:class:`~sr4c_contour.ros.sim_clock.GuardedSimClock`, which also sets the node clock, used for
stamps only, to each accepted tick) and computes one step ahead per tick, publishing a
window whenever ``setpoint_refill_steps`` points are ready, so its windows always reach more than
``setpoint_horizon_steps - setpoint_refill_steps`` steps beyond the clock
(:class:`~sr4c_contour.core.experiment.setpoint_window.WindowSource`). With ``/clock`` every
``rates.clock_period_steps`` steps a tick moves the windows that many steps on, and that margin
must be at least the period (checked at start-up). A tick that repeats the
last stamp (robot_sim re-publishes step 0 while it waits for the graph) needs nothing: the
windows are latched. A stamp off the control grid is counted and needs nothing either (the
controller interpolates between points). A clock that goes back starts the windows again at
its step (the new windows replace the controller's points from there on). No point is made
beyond the last step of the run (``RunSetup.n_steps - 1``); ``trajectory_done`` = true once the
clock has reached that step (its last tick before it, with ``rates.clock_period_steps`` > 1).
A setpoint that is not finite stops the windows before it (logged,
counted): the controller's buffer then runs out, which is its fault to report.

The run settings cannot change while the node runs (the path and experiment_config are
published once): every change is refused with the reason.
"""

from dataclasses import replace

from diagnostic_msgs.msg import DiagnosticStatus
from nav_msgs.msg import Path
import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from sr4c_contour.core.experiment.run_config import RUN_SCHEMA, RunConfig
from sr4c_contour.core.experiment.run_setup import build_setup, RunSetup
from sr4c_contour.core.experiment.setpoint_window import WindowSource
from sr4c_contour.core.experiment.setpoints import SetpointGenerator
from sr4c_contour.core.sim.clock_guard import REFUSED, Tick
from sr4c_contour.ros import qos, topics
from sr4c_contour.ros.conversions import (
    done_msg, experiment_config_msg, path_definition_msg, path_msg, SetpointWindowWriter)
from sr4c_contour.ros.errors import WindowParameterError
from sr4c_contour.ros.node_main import run_node
from sr4c_contour.ros.node_support import (declare_parameters, DiagnosticsTimer, sim_time_kwargs,
                                           Status)
from sr4c_contour.ros.sim_clock import GuardedSimClock
from std_msgs.msg import Bool, String
from trajectory_msgs.msg import JointTrajectory

NODE_NAME = 'trajectory'
WARN_THROTTLE_S = 1.0


class TrajectoryNode(Node):
    """The setpoint generator: latched path data at start-up, one setpoint per /clock tick."""

    def __init__(self, **kwargs) -> None:
        """
        Declare parameters, build and check the run, publish the latched topics, subscribe.

        :param kwargs: forwarded to Node (tests pass context= and parameter_overrides=).
        :raises Sr4cError: for a refused parameter (ParameterError: unknown key or invalid node
            parameter; ScenarioError: invalid run setting), an infeasible path
            (PathInfeasibleError, the reason says where) or an unreadable path file.
        """
        super().__init__(NODE_NAME, **sim_time_kwargs(kwargs))
        try:
            self._setup()
        except Exception:
            self.destroy_node()
            raise

    def _setup(self) -> None:
        parameters = declare_parameters(self, NODE_NAME, RUN_SCHEMA)
        config = parameters.run
        if parameters['run_name']:
            config = replace(config, name=parameters['run_name'])
        samples = parameters['path_samples']
        period_s = parameters['diagnostics_period_s']
        self.spin_batch_period_s = parameters['spin_batch_period_s']  # run_node reads it
        horizon = parameters['setpoint_horizon_steps']
        refill = parameters['setpoint_refill_steps']
        if refill > horizon or -(-horizon // refill) > qos.WINDOW_DEPTH:
            raise WindowParameterError(
                f'setpoint_refill_steps = {refill} with setpoint_horizon_steps = {horizon}: '
                f'expected refill <= horizon and a horizon of at most {qos.WINDOW_DEPTH} windows '
                f'(refill >= {-(-horizon // qos.WINDOW_DEPTH)} for this horizon)')
        clock_period = config.rates.clock_period_steps
        if horizon - refill < clock_period:
            # Between two ticks the run goes on for clock_period steps the windows must cover.
            raise WindowParameterError(
                f'setpoint_horizon_steps - setpoint_refill_steps = {horizon} - {refill} must be '
                f'at least rates.clock_period_steps = {clock_period}: the windows reach that '
                'far beyond the last /clock tick, and the run goes on that long between ticks')
        setup = build_setup(config)
        self._config = config
        self._setup_data = setup
        self._generator = SetpointGenerator(setup.commanded_path, setup.time_law)
        self._control_hz = config.rates.control_hz
        self._last_k = setup.n_steps - 1
        # The last /clock tick of the run: the last step that is a multiple of the period.
        self._last_tick_k = self._last_k - self._last_k % clock_period
        self._end_time_s = setup.end_time_s
        definition = path_definition_msg(setup.definition)

        self._last_ns = -1
        self._windows = 0
        self._points = 0
        self._repeated = 0
        self._done = False
        self._done_ns = -1
        self._source = WindowSource(self._generator, self._control_hz, setup.n_steps, horizon,
                                    refill)
        self._writer = SetpointWindowWriter(topics.BASE_FRAME)
        self._horizon, self._refill = horizon, refill

        latched = qos.LATCHED_QOS
        self._path_pub = self.create_publisher(Path, topics.PATH, latched)
        self._definition_pub = self.create_publisher(String, topics.PATH_DEFINITION, latched)
        self._config_pub = self.create_publisher(String, topics.EXPERIMENT_CONFIG, latched)
        self._done_pub = self.create_publisher(Bool, topics.TRAJECTORY_DONE, latched)
        self._setpoint_pub = self.create_publisher(JointTrajectory, topics.SETPOINT,
                                                   qos.WINDOW_QOS)
        curve = setup.commanded_path
        points = curve.derivatives(np.linspace(curve.u_start, curve.u_end, samples), 0)[0]
        self._path_pub.publish(path_msg(points, stamp=self.get_clock().now().to_msg()))
        self._definition_pub.publish(definition)
        self._config_pub.publish(experiment_config_msg(config))
        self._done_pub.publish(done_msg(False))

        self._publish_windows(0)

        self.add_on_set_parameters_callback(self._refuse_run_changes)
        # The one /clock subscription (the guard sees every tick; it drives the node clock).
        self._sim_clock = GuardedSimClock(self, self._control_hz, clock_period, self._on_clock)
        self._clock_guard = self._sim_clock.guard
        self._diagnostics = DiagnosticsTimer(self, 'setpoints', period_s, self._status)
        law = config.time_law.type
        self.get_logger().info(
            f'run {config.name!r}: path {config.path.type} '
            f'({setup.definition["type"]}, {len(definition.data)} bytes of YAML), time law '
            f'{law} ({setup.time_law.duration_s:.6g} s + settle '
            f'{config.time_law.settle_s} s), {setup.n_steps} steps at {self._control_hz} Hz '
            f'(last t = {self._end_time_s:.6g} s), tool pitch {config.tool.pitch_deg} deg, '
            f'path checked: max cond(J) {setup.feasibility.max_condition_number:.3g}; '
            f'setpoint windows of {refill} steps on {self._setpoint_pub.topic_name}, {horizon} '
            f'steps ahead of {self._sim_clock.subscription.topic_name}')

    @property
    def config(self) -> RunConfig:
        """Return the run this node publishes."""
        return self._config

    @property
    def setup(self) -> RunSetup:
        """Return the checked run: path, time law, number of steps."""
        return self._setup_data

    @property
    def generator(self) -> SetpointGenerator:
        """Return the setpoint generator that answers the clock."""
        return self._generator

    @property
    def counters(self) -> dict[str, int]:
        """Return the counts: windows and points published, repeated, off-grid, jumps back."""
        failed = self._source.failed_step
        ticks = self._clock_guard.counts
        return {'windows_published': self._windows, 'points_published': self._points,
                'repeated_ticks': self._repeated, 'off_grid_stamps': ticks[Tick.OFF_GRID],
                'clock_jumps_back': ticks[Tick.JUMP_BACK],
                'clock_jumps_forward': ticks[Tick.JUMP_FORWARD],
                'clock_resyncs': ticks[Tick.RESYNC],
                'clock_publishers_max': self._sim_clock.publishers_max,
                'nonfinite_setpoints': 0 if failed is None else 1}

    @property
    def last_stamp_ns(self) -> int:
        """Return the stamp of the last /clock tick taken (-1: none yet)."""
        return self._last_ns

    @property
    def done(self) -> bool:
        """Tell whether the clock reached its last tick (all setpoints were published)."""
        return self._done

    def _publish_windows(self, k: int) -> None:
        failed = self._source.failed_step
        for stamps, rows in self._source.advance(k):
            self._setpoint_pub.publish(self._writer.fill(stamps, rows))
            self._windows += 1
            self._points += len(stamps)
        if failed is None and self._source.failed_step is not None:
            self.get_logger().error(
                f'the setpoint of step {self._source.failed_step} is not finite: no window from '
                'it on (the controller stops when its buffer runs out there)')

    def _on_clock(self, ns: int, tick: Tick) -> None:
        guard = self._clock_guard
        if tick in REFUSED:
            at = guard.time_ns
            self.get_logger().warning(
                f'/clock tick at {ns * 1e-9:.9f} s ignored ({tick}; the run is at '
                f'{"no tick yet" if at is None else f"{at * 1e-9:.9f} s"}): a second /clock '
                'publisher or a jump of the clock', throttle_duration_sec=WARN_THROTTLE_S)
            return
        if ns == self._last_ns:
            self._repeated += 1
            return
        k = guard.step
        if tick is Tick.RESYNC and ns < self._last_ns:
            self.get_logger().warning(
                f'/clock went back from {self._last_ns} ns to {ns} ns (two consecutive ticks): '
                f'setpoint windows start again at step {k}')
            self._source.restart(k)
        self._last_ns = ns
        self._publish_windows(k)
        if not self._done and k >= self._last_tick_k:
            self._done = True
            self._done_ns = ns
            self._done_pub.publish(done_msg(True))
            self.get_logger().info(f'trajectory done: the clock reached its last tick (step {k}); '
                                   f'{self._points} setpoints in {self._windows} windows')

    def _refuse_run_changes(self, parameters: list[Parameter]) -> SetParametersResult:
        keys = [p.name for p in parameters if p.name in RUN_SCHEMA]
        if not keys:
            return SetParametersResult(successful=True)
        reason = (f'{", ".join(keys)}: the trajectory node fixes the run settings at start-up '
                  '(path, time law and experiment_config are published once); change gains '
                  'on the controller')
        self.get_logger().warning(f'parameter change refused: {reason}')
        return SetParametersResult(successful=False, reason=reason)

    def _status(self) -> Status:
        counters = self.counters
        bad = (counters['nonfinite_setpoints'] or self._clock_guard.refused
               or self._sim_clock.publishers_max > 1)
        level = DiagnosticStatus.WARN if bad else DiagnosticStatus.OK
        state = 'done' if self._done else (
            'running' if self._last_ns >= 0 else 'waiting for clock')
        end = self._source.published_end_step
        values = {**counters, 'trajectory_done': self._done, 'n_steps': self._last_k + 1,
                  'last_stamp_ns': self._last_ns, 'done_stamp_ns': self._done_ns,
                  'published_end_step': end,
                  'horizon_steps': self._horizon, 'refill_steps': self._refill}
        return level, f'{state}: {self._points} setpoints published, up to step {end - 1}', values


def main(args=None) -> int:
    """
    Run the trajectory node until SIGINT or SIGTERM.

    :param args: command line arguments; None for sys.argv.
    :return: exit code (0, or 2 for a refused configuration such as an infeasible path).
    """
    return run_node(TrajectoryNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
