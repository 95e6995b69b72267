"""
trajectory: publish the commanded path once and one setpoint per simulation step, on /clock.

Start-up. The node declares every run setting (so ``experiment_config`` describes the whole
run, not only the keys it uses) and builds the run with
:func:`sr4c_contour.core.experiment.closed_loop.build_setup`, which checks the whole path
(workspace,
joint limits, singularities) before anything moves: an infeasible path or an invalid setting
makes the constructor raise, and ``main()`` exits with code 2 and the reason. It then publishes,
latched: ``path`` (the commanded path sampled for RViz), ``path_definition`` (YAML of the path
definition, from which the controller and the analysis rebuild the curve bit for bit),
``experiment_config`` (YAML: ``name`` and the nested run settings, i.e. one run entry of a
scenario file) and ``trajectory_done`` = false.

Per step. The node subscribes to ``/clock`` itself (the contract's STATE_QOS: reliable, so it
sees every tick; the node clock's own best-effort subscription may skip ticks) and answers each
new clock stamp with one ``setpoint`` stamped with it. The stamp is mapped to its control step
k (integer nanoseconds, :func:`~sr4c_contour.core.experiment.closed_loop.step_index`) and the
setpoint is
sampled at ``t_k = k * period`` (:func:`~sr4c_contour.core.experiment.closed_loop.step_time_s`),
the same
float the offline loop computes as ``np.arange(n) * period``; ``ns * 1e-9`` would differ from
it in the last bit for some k. A stamp off the control grid is sampled at its own time.

A clock message that repeats the last stamp (robot_sim re-publishes step 0 while it waits for
the graph at start-up) is answered with the same setpoint message again, not recomputed: a
setpoint lost to a subscriber that was not matched yet would otherwise stall the lockstep.
Every distinct stamp is computed and published exactly once. After the setpoint of the last
step (``RunSetup.n_steps - 1``) the node publishes ``trajectory_done`` = true; later ticks still
get setpoints (held at the end of the path).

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
from rosgraph_msgs.msg import Clock
from sr4c_contour.core.experiment.closed_loop import (
    build_setup, NS_PER_S, RunSetup, SetpointGenerator, step_index, step_time_s)
from sr4c_contour.core.experiment.scenario import RUN_SCHEMA, RunConfig
from sr4c_contour.ros import qos, topics
from sr4c_contour.ros.conversions import (
    done_msg, experiment_config_msg, MessageError, path_definition_msg, path_msg, setpoint_msg)
from sr4c_contour.ros.node_main import run_node
from sr4c_contour.ros.node_support import (declare_parameters, DiagnosticsTimer, sim_time_kwargs,
                                           Status)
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
        setup = build_setup(config)
        self._config = config
        self._setup_data = setup
        self._generator = SetpointGenerator(setup.commanded_path, setup.time_law)
        self._control_hz = int(config['rates.control_hz'])
        self._period_s = config.control_period_s
        self._last_k = setup.n_steps - 1
        self._end_time_s = setup.end_time_s
        definition = path_definition_msg(setup.definition)

        self._last_ns = -1
        self._published = 0
        self._repeated = 0
        self._off_grid = 0
        self._nonfinite = 0
        self._done = False
        self._setpoint = JointTrajectory()  # refilled by setpoint_msg for every new stamp

        latched = qos.LATCHED_QOS
        self._path_pub = self.create_publisher(Path, topics.PATH, latched)
        self._definition_pub = self.create_publisher(String, topics.PATH_DEFINITION, latched)
        self._config_pub = self.create_publisher(String, topics.EXPERIMENT_CONFIG, latched)
        self._done_pub = self.create_publisher(Bool, topics.TRAJECTORY_DONE, latched)
        self._setpoint_pub = self.create_publisher(JointTrajectory, topics.SETPOINT,
                                                   qos.STATE_QOS)
        curve = setup.commanded_path
        points = curve.derivatives(np.linspace(curve.u_start, curve.u_end, samples), 0)[0]
        self._path_pub.publish(path_msg(points, stamp=self.get_clock().now().to_msg()))
        self._definition_pub.publish(definition)
        self._config_pub.publish(experiment_config_msg(config))
        self._done_pub.publish(done_msg(False))

        self.add_on_set_parameters_callback(self._refuse_run_changes)
        self._clock_sub = self.create_subscription(Clock, topics.CLOCK, self._on_clock,
                                                   qos.STATE_QOS)
        self._diagnostics = DiagnosticsTimer(self, 'setpoints', period_s, self._status)
        law = config['time_law.type']
        self.get_logger().info(
            f'run {config.name!r}: path {config["path.type"]} '
            f'({setup.definition["type"]}, {len(definition.data)} bytes of YAML), time law '
            f'{law} ({setup.time_law.duration_s:.6g} s + settle '
            f'{config["time_law.settle_s"]} s), {setup.n_steps} steps at {self._control_hz} Hz '
            f'(last t = {self._end_time_s:.6g} s), tool pitch {config["tool.pitch_deg"]} deg, '
            f'path checked: max cond(J) {setup.feasibility.max_condition_number:.3g}; '
            f'answering {self._clock_sub.topic_name} with {self._setpoint_pub.topic_name}')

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
        """Return the counts: setpoints published, repeated, off-grid stamps, non-finite."""
        return {'setpoints_published': self._published, 'setpoints_repeated': self._repeated,
                'off_grid_stamps': self._off_grid, 'nonfinite_setpoints': self._nonfinite}

    @property
    def done(self) -> bool:
        """Tell whether the setpoint of the last step was published."""
        return self._done

    def _on_clock(self, msg: Clock) -> None:
        stamp = msg.clock
        ns = stamp.sec * NS_PER_S + stamp.nanosec
        if ns == self._last_ns:
            self._setpoint_pub.publish(self._setpoint)
            self._repeated += 1
            return
        k = step_index(ns, self._control_hz)
        if k is None:
            t_s = ns / NS_PER_S
            self._off_grid += 1
        else:
            t_s = step_time_s(k, self._period_s)
        sample = self._generator.sample(t_s)
        try:
            setpoint_msg(sample.position_m, sample.velocity_m_s, sample.acceleration_m_s2,
                         sample.u, sample.du_dt, sample.d2u_dt2, stamp=stamp,
                         msg=self._setpoint)
        except MessageError as error:
            self._nonfinite += 1
            self.get_logger().error(f'setpoint at t = {t_s!r} s not published: {error}',
                                    throttle_duration_sec=WARN_THROTTLE_S)
            return
        self._setpoint_pub.publish(self._setpoint)
        self._last_ns = ns
        self._published += 1
        if not self._done and (t_s >= self._end_time_s if k is None else k >= self._last_k):
            self._done = True
            self._done_pub.publish(done_msg(True))
            self.get_logger().info(f'trajectory done: setpoint of the last step published '
                                   f'(t = {t_s:.6g} s, {self._published} setpoints)')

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
        level = DiagnosticStatus.WARN if self._nonfinite else DiagnosticStatus.OK
        state = 'done' if self._done else ('running' if self._published else 'waiting for clock')
        values = {**counters, 'trajectory_done': self._done, 'n_steps': self._last_k + 1,
                  'last_stamp_ns': self._last_ns}
        return level, f'{state}: {self._published} setpoints', values


def main(args=None) -> int:
    """
    Run the trajectory node until SIGINT or SIGTERM.

    :param args: command line arguments; None for sys.argv.
    :return: exit code (0, or 2 for a refused configuration such as an infeasible path).
    """
    return run_node(TrajectoryNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
