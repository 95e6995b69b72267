"""
robot_sim: the simulated SR4C arm, source of ``/clock`` and of the joint states.

The node is the shell of :class:`sr4c_contour.core.sim.protocol.StepProtocol` (the stepping
protocol of ``doc/node_graph.md``, plain code tested on its own) around the plant of
:func:`sr4c_contour.core.experiment.closed_loop.make_plant`: it feeds the protocol the valid
commands, watchdog and tick events with the wall time, and publishes what it returns. Event
driven on one executor:

- *lockstep* (default): step k is published (``/clock``, ``sim/true_joint_states``,
  ``joint_states``, all stamped t_k); the command subscription callback applies the command
  stamped t_k, integrates one control period and publishes step k + 1. Nothing else advances
  the simulation, so the run is deterministic and equal to the offline closed loop.
- *realtime*: a wall-clock timer at the control rate. A tick integrates the current step with
  the newest valid command received so far (zero-order hold), then publishes the next step.
  Integrating *before* publishing gives the controller one whole period to answer each state:
  with a controller that always answers in time the run equals the lockstep run.

A wall-clock watchdog timer re-publishes step 0 every ``REPUBLISH_PERIOD_S`` during start-up,
bounds the start-up by ``startup_timeout_s`` and detects the command timeout. After a timeout
the node enters the SAFE STATE until the end of the run: gravity compensation plus joint
damping (:func:`sr4c_contour.core.sim.brake.safe_torque` with
:func:`sr4c_contour.core.sim.brake.brake_damping`, both on the simulator's true state, as a drive
level brake would act), stepping at full speed in lockstep (in chunks of ``SAFE_CHUNK_S`` wall
time, so diagnostics still go out), at the control rate in real-time mode.

Stamps are the simulated times t_k as integer nanoseconds (never float seconds times k), so
they are exact; the node's own clock is not used for them and never follows ``/clock``.

The path is not checked here: the trajectory node checks the whole path once
(:func:`~sr4c_contour.core.experiment.closed_loop.build_setup`) and refuses to start on an
infeasible one; robot_sim needs only q0 and the number of steps
(:func:`~sr4c_contour.core.experiment.closed_loop.plan_run`).

Other /clock publishers are not followed (robot_sim runs on wall time) but counted from the
graph (``clock_publishers`` in the diagnostics, with a warning): the clock consumers guard
themselves (:class:`sr4c_contour.core.sim.clock_guard.ClockGuard`).

Exit: after the last step the node logs a summary and, with ``exit_when_done``, shuts its
context down, which :func:`sr4c_contour.ros.node_main.run_node` treats as an external shutdown
(clean-up, exit). :func:`main` returns 0 for a completed run, 3 for a run that reached its end
in the safe state (it was not controlled to the end: not a result), 1 for a plant error or a
start-up timeout, 2 for a refused configuration.
"""

from array import array
from dataclasses import dataclass
import time
from typing import Optional

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import numpy as np
from rclpy.clock import Clock as RclpyClock, ClockType
from rclpy.duration import Duration
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from sr4c_contour.core.experiment.closed_loop import make_plant, plan_run
from sr4c_contour.core.experiment.scenario import RUN_SCHEMA
from sr4c_contour.core.robot.model import RobotModel
from sr4c_contour.core.robot.urdf import generate_urdf
from sr4c_contour.core.sim.brake import brake_damping, safe_torque
from sr4c_contour.core.sim.protocol import StepProtocol
from sr4c_contour.core.sim.protocol_settings import Mode, ProtocolSettings
from sr4c_contour.core.sim.protocol_states import NoticeKind, Outcome, RunOutcome, SimState
from sr4c_contour.core.sim.step_time import NS_PER_S
from sr4c_contour.ros import qos, topics
from sr4c_contour.ros.conversions import (
    arrays_from_joint_state, diagnostics_msg, MessageError, time_from_ns)
from sr4c_contour.ros.node_main import EXIT_OK, run_node
from sr4c_contour.ros.node_support import declare_parameters, MIN_BRAKE_PERIODS
from sr4c_contour.ros.parameters import ParameterError
from std_msgs.msg import String

NODE_NAME = 'robot_sim'
RUN_GROUPS = ('path', 'time_law', 'tool', 'robot', 'rates', 'plant')
"""Run-setting groups robot_sim declares: what q0, n_steps and the plant depend on."""
RUN_KEYS = tuple(key for key in RUN_SCHEMA if key.split('.')[0] in RUN_GROUPS)

REPUBLISH_PERIOD_S = 0.1
"""Wall time between re-publications of step 0 while waiting for the first command."""
SAFE_CHUNK_S = 0.005
"""Wall time of safe-state stepping per callback before the executor runs other callbacks."""
SAFE_TRIGGER_S = 1e-4
"""Delay of the one-shot timer that starts or continues safe-state stepping [s, wall]."""
WATCHDOG_MAX_PERIOD_S = 0.05
"""Longest period of the watchdog timer (it is at most a tenth of command_timeout_s): how late
a timeout may be detected. Every wake-up costs the lockstep a wait-set rebuild (~0.1 ms)."""
ACK_TIMEOUT_S = 1.0
"""How long the end of the run waits for subscribers to acknowledge the last samples."""

EXIT_RUN_FAILED = 1
EXIT_SAFE_STATE = 3
"""Exit code of a run that reached its last step in the safe state (not a controlled run)."""
EXIT_CODES = {RunOutcome.COMPLETE: EXIT_OK, RunOutcome.SAFE_STATE: EXIT_SAFE_STATE,
              RunOutcome.FAILED: EXIT_RUN_FAILED}
REJECTION_REASONS = ('duplicate_names', 'unknown_names', 'missing_names', 'wrong_length',
                     'non_finite', 'malformed')


class SimConfigError(ParameterError):
    """robot_sim's parameters do not fit together; the message names them and the rule."""


@dataclass(frozen=True)
class SimParameters:
    """The robot_sim node parameters (the run settings are in the RunConfig)."""

    mode: str
    command_timeout_s: float
    startup_timeout_s: float
    brake_time_constant_s: float
    exit_when_done: bool
    diagnostics_period_s: float
    max_command_age_s: float


def rejection_reason(msg: JointState, expected_names=topics.JOINT_NAMES) -> str:
    """
    Classify why a command fails :func:`arrays_from_joint_state` (for the diagnostics).

    :param msg: the rejected command.
    :param expected_names: the joints a command must name.
    :return: one of :data:`REJECTION_REASONS`.
    """
    names = [str(n) for n in msg.name]
    expected = set(expected_names)
    if len(set(names)) != len(names):
        return 'duplicate_names'
    if set(names) - expected:
        return 'unknown_names'
    if expected - set(names):
        return 'missing_names'
    try:
        fields = [np.asarray(getattr(msg, f), dtype=np.float64)
                  for f in ('position', 'velocity', 'effort')]
    except (TypeError, ValueError):
        return 'malformed'
    if any(a.ndim != 1 for a in fields):
        return 'malformed'
    if len(fields[2]) != len(names) or any(0 < len(a) != len(names) for a in fields[:2]):
        return 'wrong_length'
    if not all(np.isfinite(a).all() for a in fields):
        return 'non_finite'
    return 'malformed'


class RobotSim(Node):
    """The simulated arm: publishes /clock and joint states, applies joint_effort_command."""

    def __init__(self, **kwargs) -> None:
        """
        Declare parameters, build the run and the plant, create the topics, publish step 0.

        :param kwargs: forwarded to Node (tests pass context= and parameter_overrides=).
        :raises ParameterError: for an unknown override or an invalid robot_sim parameter
            (SimConfigError: parameters that do not fit together).
        :raises ScenarioError: for an invalid run setting (the message names the key).
        :raises PathInfeasibleError: when the start point of the path has no joint solution.
        """
        super().__init__(NODE_NAME, **kwargs)
        try:
            self._setup()
        except Exception:
            self.destroy_node()
            raise

    # ------------------------------------------------------------------------- set-up

    def _setup(self) -> None:
        self._force_wall_clock()
        parameters = declare_parameters(self, NODE_NAME, RUN_KEYS)
        self.config = parameters.run
        self.parameters = SimParameters(**parameters.node)
        self._check_brake(self.parameters.brake_time_constant_s)
        self.setup = plan_run(self.config)

        self.plant = make_plant(self.config, self.setup.q0)
        self._brake_model = RobotModel(armature_kg_m2=self.config['robot.armature_kg_m2'])
        self._brake_damping: Optional[np.ndarray] = None
        self._dt_s = self.config.control_period_s
        self.n_steps = self.setup.n_steps
        self._realtime = self.parameters.mode == Mode.REALTIME

        self._names = list(topics.JOINT_NAMES)
        self._rejected = {reason: 0 for reason in REJECTION_REASONS}
        self._rejection_logged = False
        self._clock_publishers = 1
        self._clock_publishers_max = 1

        self._clock_msg = Clock()
        self._state_msg = JointState(name=list(self._names))
        self._true_msg = JointState(name=list(self._names))
        self._clock_pub = self._publisher(Clock, topics.CLOCK, qos.STATE_QOS)
        self._true_pub = self._publisher(JointState, topics.TRUE_JOINT_STATES, qos.STATE_QOS)
        self._state_pub = self._publisher(JointState, topics.JOINT_STATES, qos.STATE_QOS)
        self._diagnostics_pub = self._publisher(DiagnosticArray, topics.DIAGNOSTICS,
                                                qos.DIAGNOSTICS_QOS)
        # The URDF the plant's model is built from (config/sr4c.urdf is the same text), latched
        # for RViz, Foxglove and robot_state_publisher users.
        self._description_pub = self.create_publisher(String, topics.ROBOT_DESCRIPTION,
                                                      qos.LATCHED_QOS)
        self._description_pub.publish(String(data=generate_urdf()))
        self._command_sub = self.create_subscription(
            JointState, topics.JOINT_EFFORT_COMMAND, self._on_command, qos.COMMAND_QOS)
        self._wall = RclpyClock(clock_type=ClockType.STEADY_TIME)
        # A one-shot timer, not a guard condition: rclpy's EventsExecutor refuses guard
        # conditions, and this node then could not run on it (node_main falls back).
        self._safe_timer = self.create_timer(SAFE_TRIGGER_S, self._on_safe_timer,
                                             clock=self._wall, autostart=False)
        self._tick_timer = None
        self._log_configuration()
        p = self.parameters
        watchdog_s = min(WATCHDOG_MAX_PERIOD_S, p.command_timeout_s / 10.0)
        settings = ProtocolSettings(
            mode=Mode(p.mode), control_hz=int(self.config['rates.control_hz']),
            n_steps=self.n_steps, command_timeout_ns=int(p.command_timeout_s * NS_PER_S),
            startup_timeout_ns=int(p.startup_timeout_s * NS_PER_S),
            # re-publish on the watchdog tick closest to REPUBLISH_PERIOD_S, not the one after
            republish_ns=int((REPUBLISH_PERIOD_S - 0.5 * watchdog_s) * NS_PER_S),
            max_command_age_s=p.max_command_age_s)
        self._protocol = StepProtocol(settings, self.plant, self._brake_torque,
                                      time.monotonic_ns())
        self._publish_new_step()
        self._watchdog = self.create_timer(watchdog_s, self._on_watchdog, clock=self._wall)
        self._diagnostics_timer = self.create_timer(
            p.diagnostics_period_s, self.publish_diagnostics, clock=self._wall)

    def _publisher(self, msg_type: type, topic: str, profile):
        # The default QoS-event handlers (incompatible QoS / type warnings) are two waitables
        # per publisher that the executor rebuilds into its wait set on every wake-up; on the
        # per-step path that costs more than the publishing. The command subscription keeps
        # them: that is where a mismatched controller would show.
        return self.create_publisher(
            msg_type, topic, profile,
            event_callbacks=PublisherEventCallbacks(use_default_callbacks=False))

    def _force_wall_clock(self) -> None:
        # robot_sim *is* the clock: following its own /clock would also cost a subscription
        # that receives every step.
        if self.get_parameter('use_sim_time').value:
            self.get_logger().warning('use_sim_time is true, but robot_sim publishes /clock '
                                      'and runs on wall time: setting it to false')
            self.set_parameters([Parameter('use_sim_time', Parameter.Type.BOOL, False)])

    def _check_brake(self, time_constant_s: float) -> None:
        minimum = MIN_BRAKE_PERIODS * self.config.control_period_s
        if time_constant_s < minimum:
            raise SimConfigError(
                f"parameter 'brake_time_constant_s' = {time_constant_s} s is shorter than "
                f'{MIN_BRAKE_PERIODS} control periods ({minimum} s at rates.control_hz = '
                f"{self.config['rates.control_hz']}): the held damping torque would be "
                'badly discretised (see core.plant.brake_damping)')

    def _log_configuration(self) -> None:
        p, c = self.parameters, self.config
        q0 = ', '.join(f'{x:.6f}' for x in self.setup.q0)
        self.get_logger().info(
            f'mode {p.mode}; {self.n_steps} steps of {c.control_period_s * 1e3:g} ms '
            f'(rates.control_hz {c["rates.control_hz"]}, plant {c["rates.plant_hz"]} Hz), '
            f'end time {self.setup.end_time_s:.6f} s; path {c["path.type"]}, time law '
            f'{c["time_law.type"]} ({self.setup.time_law.duration_s:.6f} s + settle '
            f'{c["time_law.settle_s"]} s); plant {c["plant.preset"]} (seed {c["plant.seed"]}); '
            f'q0 [{q0}] rad; command_timeout_s {p.command_timeout_s}, startup_timeout_s '
            f'{p.startup_timeout_s}, brake_time_constant_s {p.brake_time_constant_s}, '
            f'exit_when_done {p.exit_when_done}, diagnostics every {p.diagnostics_period_s} s')

    # ------------------------------------------------------------------------- properties

    @property
    def protocol(self) -> StepProtocol:
        """Return the stepping protocol this node wraps."""
        return self._protocol

    @property
    def state(self) -> SimState:
        """Return where the run is: a string enum ('startup', 'running', ...)."""
        return self._protocol.state

    @property
    def outcome(self) -> Optional[RunOutcome]:
        """Return how the run ended (None while it runs)."""
        return self._protocol.outcome

    @property
    def step_index(self) -> int:
        """Return k, the index of the last published step."""
        return self._protocol.k

    @property
    def done(self) -> bool:
        """Tell whether the run has ended (completed, in the safe state, or failed)."""
        return self._protocol.done

    @property
    def failure(self) -> Optional[str]:
        """Return why the run failed, or None."""
        return self._protocol.failure

    @property
    def exit_code(self) -> int:
        """Return the exit code of the run so far: 0 until it ends (see main)."""
        outcome = self._protocol.outcome
        return EXIT_OK if outcome is None else EXIT_CODES[outcome]

    def counters(self) -> dict[str, float]:
        """
        Return the counters that the diagnostics publish.

        :return: the protocol's counters (:meth:`StepProtocol.counters`), ``rejected_commands``
            (total) and ``rejected_commands.<reason>``, and ``clock_publishers`` (now and the
            most seen, this node included).
        """
        out = self._protocol.counters(time.monotonic_ns())
        out['rejected_commands'] = sum(self._rejected.values())
        out.update({f'rejected_commands.{r}': n for r, n in self._rejected.items()})
        out['clock_publishers'] = self._clock_publishers
        out['clock_publishers_max'] = self._clock_publishers_max
        return out

    # ------------------------------------------------------------------------- publishing

    def _publish_new_step(self) -> None:
        """Fill the three messages of the step the protocol prepared, and publish them."""
        sample = self._protocol.sample
        stamp = time_from_ns(sample.stamp_ns)
        self._clock_msg.clock = stamp
        true_msg, state_msg = self._true_msg, self._state_msg
        true_msg.header.stamp = stamp
        true_msg.position = array('d', sample.q.tobytes())
        true_msg.velocity = array('d', sample.v.tobytes())
        true_msg.effort = array('d', sample.applied_torque_nm.tobytes())
        state_msg.header.stamp = stamp
        state_msg.position = array('d', sample.q_measured.tobytes())
        self._publish_step()

    def _publish_step(self) -> None:
        self._clock_pub.publish(self._clock_msg)
        self._true_pub.publish(self._true_msg)
        self._state_pub.publish(self._state_msg)
        self._protocol.mark_published(time.monotonic_ns())

    def _handle(self, outcome: Outcome) -> None:
        """React to the protocol's notices, then do what the outcome says."""
        for notice in self._protocol.take_notices():
            self._on_notice(notice)
        if outcome is Outcome.NEW_STEP:
            self._publish_new_step()
        elif outcome is Outcome.REPUBLISH:
            self._publish_step()
        elif outcome is Outcome.ENDED:
            self._end_run()

    def _on_notice(self, notice) -> None:
        logger = self.get_logger()
        if notice.kind is NoticeKind.RUN_STARTED:
            logger.info(notice.text)
            if self._realtime:
                self._tick_timer = self.create_timer(self._dt_s, self._on_tick,
                                                     clock=self._wall)
        elif notice.kind is NoticeKind.SAFE_STATE:
            logger.error(notice.text)
            how = ('stepping at the control rate' if self._realtime
                   else 'stepping at full speed')
            logger.warning(
                f'entering the SAFE STATE at step {notice.step} (t = '
                f'{self._protocol.stamp_ns * 1e-9:.6f} s): gravity compensation plus joint '
                f'damping (time constant {self.parameters.brake_time_constant_s} s), {how} '
                'without waiting for commands until the end of the run, which then does not '
                f'count as complete (exit code {EXIT_SAFE_STATE})')
            if not self._realtime:
                self._safe_timer.reset()
        elif notice.kind is NoticeKind.FAILED:
            logger.error(notice.text)

    # ------------------------------------------------------------------------- commands

    def _command_torque(self, msg: JointState) -> Optional[np.ndarray]:
        """Return the validated torques of a command, or None after counting a rejection."""
        effort = msg.effort
        # Fast path for the controller's exact layout; anything else takes the full check.
        if (len(effort) == 6 and msg.name == self._names and not msg.position
                and not msg.velocity):
            tau = np.frombuffer(effort, dtype=np.float64)
            if np.isfinite(tau).all():
                self._rejection_logged = False
                return tau
        try:
            tau = arrays_from_joint_state(msg, self._names, require=('effort',)).effort
        except MessageError as error:
            reason = rejection_reason(msg, self._names)
            self._rejected[reason] += 1
            if not self._rejection_logged:
                self._rejection_logged = True
                self.get_logger().warning(
                    f'rejected joint_effort_command at step {self._protocol.k} ({reason}): '
                    f'{error}; further rejections until the next valid command are only '
                    'counted')
            return None
        self._rejection_logged = False
        return tau

    def _on_command(self, msg: JointState) -> None:
        now = time.monotonic_ns()
        protocol = self._protocol
        if not protocol.accepts_commands:
            protocol.ignore_command()
            return
        tau = self._command_torque(msg)
        if tau is None:
            return
        stamp = msg.header.stamp
        self._handle(protocol.command(tau, stamp.sec * NS_PER_S + stamp.nanosec, now))

    # ------------------------------------------------------------------------- stepping

    def _brake_torque(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        # The damping is fixed at the configuration where braking starts (brake_damping).
        if self._brake_damping is None:
            self._brake_damping = brake_damping(self._brake_model, q,
                                                self.parameters.brake_time_constant_s)
        return safe_torque(self._brake_model, q, v, self._brake_damping)

    def _on_safe_timer(self) -> None:
        self._safe_timer.cancel()
        deadline = time.monotonic_ns() + int(SAFE_CHUNK_S * NS_PER_S)
        protocol = self._protocol
        while True:
            now = time.monotonic_ns()
            outcome = protocol.safe_step(now)
            self._handle(outcome)
            if outcome is not Outcome.NEW_STEP:
                return
            if now >= deadline:
                self._safe_timer.reset()  # let diagnostics and signals through, then go on
                return

    def _on_watchdog(self) -> None:
        self._handle(self._protocol.watchdog(time.monotonic_ns()))

    def _on_tick(self) -> None:
        self._handle(self._protocol.tick(time.monotonic_ns()))

    # ------------------------------------------------------------------------- the end

    def _end_run(self) -> None:
        for timer in (self._tick_timer, self._watchdog, self._safe_timer):
            if timer is not None:
                timer.cancel()
        self.publish_diagnostics()
        self.get_logger().info(self.summary())
        if self.parameters.exit_when_done:
            timeout = Duration(nanoseconds=int(ACK_TIMEOUT_S * NS_PER_S))
            for publisher in (self._clock_pub, self._true_pub, self._state_pub,
                              self._diagnostics_pub):
                publisher.wait_for_all_acked(timeout)
            self.request_exit()

    def request_exit(self) -> None:
        """
        End the process: shut this node's context down (run_node then cleans up and returns).

        In-process tests that share the context use ``exit_when_done: false``.
        """
        self.context.try_shutdown()

    def summary(self) -> str:
        """
        Return the one-line run summary that is logged at the end.

        :return: the text.
        """
        c = self.counters()
        rejected = ', '.join(f'{r} {n}' for r, n in self._rejected.items() if n)
        outcome = {RunOutcome.COMPLETE: 'run complete',
                   RunOutcome.SAFE_STATE: 'run NOT complete, it ended in the SAFE STATE',
                   RunOutcome.FAILED: 'run FAILED'}.get(self.outcome, f'run {self.state}')
        return (f'{outcome}: {c["steps"]}/{self.n_steps} steps, {c["command_timeouts"]} command '
                f'timeouts, {c["rejected_commands"]} rejected commands'
                + (f' ({rejected})' if rejected else '')
                + f', {c["stale_commands"]} stale, {c["safe_state_steps"]} safe-state steps, '
                f'{c["missed_deadlines"]} missed deadlines, '
                f'{c["steps_without_fresh_command"]} steps without a fresh command, '
                f'latency p50 {c["latency_p50_ms"]:.3f} ms p99 {c["latency_p99_ms"]:.3f} ms, '
                f'wall time {c["wall_time_s"]:.3f} s, real-time factor '
                f'{c["real_time_factor"]:.3f}')

    def _count_clock_publishers(self) -> None:
        count = self.count_publishers(self._clock_pub.topic_name)
        self._clock_publishers = count
        if count > self._clock_publishers_max:
            self._clock_publishers_max = count
            self.get_logger().warning(
                f'{count - 1} other publisher(s) of {self._clock_pub.topic_name}: the clock of '
                'this run is robot_sim alone; the clock consumers ignore ticks that jump')

    def publish_diagnostics(self) -> None:
        """Publish the counters as one DiagnosticStatus (also called at the end of the run)."""
        self._count_clock_publishers()
        protocol = self._protocol
        state, outcome = protocol.state, protocol.outcome
        counters = self.counters()
        if state is SimState.FAILED:
            level, message = DiagnosticStatus.ERROR, protocol.failure or 'failed'
        else:
            warn = (state is SimState.SAFE_STATE or counters['command_timeouts'] > 0
                    or self._clock_publishers_max > 1)
            level = DiagnosticStatus.WARN if warn else DiagnosticStatus.OK
            message = f'{state}, step {protocol.k} of {self.n_steps}'
            if outcome is RunOutcome.SAFE_STATE:
                message += ': ended in the safe state, not complete'
        values = {'mode': self.parameters.mode, 'state': state, 'outcome': outcome or '',
                  'step': protocol.k, 'n_steps': self.n_steps,
                  'sim_time_s': f'{protocol.stamp_ns * 1e-9:.9f}', **counters}
        self._diagnostics_pub.publish(diagnostics_msg(
            f'{self.get_fully_qualified_name()}: simulation', level, message, values,
            stamp=protocol.stamp_ns))

    def on_shutdown(self) -> None:
        """Log the summary if the run was interrupted (called by run_node)."""
        if not self.done:
            self.get_logger().warning('interrupted: ' + self.summary())


def main(args=None) -> int:
    """
    Run robot_sim until the run ends (or SIGINT/SIGTERM).

    :param args: command line arguments; None for sys.argv.
    :return: exit code: 0 for a completed run, 3 for a run that ended in the safe state, 1
        for a plant error or no controller at start-up, 2 for a refused configuration.
    """
    created: list[RobotSim] = []

    def robot_sim() -> RobotSim:
        node = RobotSim()
        created.append(node)
        return node

    code = run_node(robot_sim, args)
    if code == EXIT_OK and created:
        return created[0].exit_code
    return code


if __name__ == '__main__':
    raise SystemExit(main())
