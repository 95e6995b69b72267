"""
robot_sim: the simulated SR4C arm, source of ``/clock`` and of the joint states.

The node wraps :func:`sr4c_contour.core.experiment.closed_loop.make_plant` and runs the protocol of
``doc/node_graph.md``, event driven on one executor:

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
damping (:func:`sr4c_contour.core.sim.plant.safe_torque` with
:func:`sr4c_contour.core.sim.plant.brake_damping`, both on the simulator's true state, as a drive
level brake would act), stepping at full speed in lockstep (in chunks of ``SAFE_CHUNK_S`` wall
time, so diagnostics still go out), at the control rate in real-time mode.

Stamps are the simulated times t_k as integer nanoseconds (never float seconds times k), so
they are exact; the node's own clock is not used for them and never follows ``/clock``.

Exit: after the last step the node logs a summary and, with ``exit_when_done``, shuts its
context down, which :func:`sr4c_contour.ros.node_main.run_node` treats as an external shutdown
(clean-up, exit). :func:`main` returns 0 for a completed run (also one that ended in the safe
state), 1 for a plant error or a start-up timeout, 2 for a refused configuration.
"""

from array import array
from dataclasses import dataclass
import math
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
from sr4c_contour.core.experiment.closed_loop import build_setup, make_plant, step_stamp_ns
from sr4c_contour.core.experiment.scenario import RUN_SCHEMA
from sr4c_contour.core.robot.model import RobotModel
from sr4c_contour.core.robot.urdf import generate_urdf
from sr4c_contour.core.sim.plant import brake_damping, PlantError, safe_torque
from sr4c_contour.ros import qos, topics
from sr4c_contour.ros.conversions import (
    arrays_from_joint_state, diagnostics_msg, MessageError, NS_PER_S, time_from_ns)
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
LATENCY_WINDOW = 10000
"""Command latencies kept for the p50/p99 in the diagnostics (the most recent ones)."""
PUBLISH_TIMES = 1024
"""Publication times kept in real-time mode to match late commands to their step."""
ACK_TIMEOUT_S = 1.0
"""How long the end of the run waits for subscribers to acknowledge the last samples."""

EXIT_RUN_FAILED = 1

STARTUP, RUNNING, SAFE, DONE, FAILED = 'startup', 'running', 'safe_state', 'done', 'failed'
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
        :raises PathInfeasibleError: when the path cannot be followed (the message says where).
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
        self.setup = build_setup(self.config)

        self.plant = make_plant(self.config, self.setup.q0)
        self._brake_model = RobotModel(armature_kg_m2=self.config['robot.armature_kg_m2'])
        self._brake_damping: Optional[np.ndarray] = None
        self._dt_s = self.config.control_period_s
        self._hz = int(self.config['rates.control_hz'])
        self.n_steps = self.setup.n_steps
        self._realtime = self.parameters.mode == 'realtime'
        self._period_ns = NS_PER_S // self._hz
        self._timeout_ns = int(self.parameters.command_timeout_s * NS_PER_S)

        self._names = list(topics.JOINT_NAMES)
        self._k = 0
        self._stamp_ns = 0
        self._last_applied_ns = -1
        self._state = STARTUP
        self.exit_code = EXIT_OK
        self.failure: Optional[str] = None
        self._counters = {key: 0 for key in (
            'steps', 'command_timeouts', 'stale_commands', 'duplicate_commands',
            'ignored_commands', 'safe_state_steps', 'missed_deadlines', 'skipped_periods',
            'steps_without_fresh_command', 'republished_step_0')}
        self._rejected = {reason: 0 for reason in REJECTION_REASONS}
        self._rejection_logged = False
        self._latency_ns = np.zeros(LATENCY_WINDOW, dtype=np.int64)
        self._latency_count = 0
        self._publish_ns = np.zeros(PUBLISH_TIMES, dtype=np.int64)
        self._held_tau: Optional[np.ndarray] = None
        self._held_step = -1
        self._last_command_ns = 0
        self._run_start_ns = 0
        self._run_end_ns = 0
        self._due_ns = 0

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
            JointState, topics.JOINT_EFFORT_COMMAND,
            self._on_command_realtime if self._realtime else self._on_command_lockstep,
            qos.COMMAND_QOS)
        self._wall = RclpyClock(clock_type=ClockType.STEADY_TIME)
        # A one-shot timer, not a guard condition: rclpy's EventsExecutor refuses guard
        # conditions, and this node then could not run on it (node_main falls back).
        self._safe_timer = self.create_timer(SAFE_TRIGGER_S, self._on_safe_timer,
                                             clock=self._wall, autostart=False)
        self._tick_timer = None
        self._log_configuration()
        self._start_ns = time.monotonic_ns()
        self._prepare_step()
        self._publish_step()
        watchdog_s = min(WATCHDOG_MAX_PERIOD_S, self.parameters.command_timeout_s / 10.0)
        # re-publish on the watchdog tick closest to REPUBLISH_PERIOD_S, not the one after it
        self._republish_ns = int((REPUBLISH_PERIOD_S - 0.5 * watchdog_s) * NS_PER_S)
        self._watchdog = self.create_timer(watchdog_s, self._on_watchdog, clock=self._wall)
        self._diagnostics_timer = self.create_timer(
            self.parameters.diagnostics_period_s, self.publish_diagnostics, clock=self._wall)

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
    def state(self) -> str:
        """Return 'startup', 'running', 'safe_state', 'done' or 'failed'."""
        return self._state

    @property
    def step_index(self) -> int:
        """Return k, the index of the last published step."""
        return self._k

    @property
    def done(self) -> bool:
        """Tell whether the run has ended (completed or failed)."""
        return self._state in (DONE, FAILED)

    def counters(self) -> dict[str, float]:
        """
        Return the counters that the diagnostics publish.

        :return: counts, ``rejected_commands`` (total) and ``rejected_commands.<reason>``,
            latency p50/p99 in ms (NaN before the first command), wall time and real-time
            factor since the first command.
        """
        out: dict[str, float] = dict(self._counters)
        out['rejected_commands'] = sum(self._rejected.values())
        out.update({f'rejected_commands.{r}': n for r, n in self._rejected.items()})
        n = min(self._latency_count, LATENCY_WINDOW)
        if n:
            p50, p99 = np.percentile(self._latency_ns[:n], (50.0, 99.0)) * 1e-6
        else:
            p50 = p99 = math.nan
        out['latency_samples'] = self._latency_count
        out['latency_p50_ms'], out['latency_p99_ms'] = float(p50), float(p99)
        wall_s = self._wall_time_s()
        out['wall_time_s'] = wall_s
        sim_s = self._counters['steps'] * self._dt_s
        out['real_time_factor'] = sim_s / wall_s if wall_s > 0.0 else math.nan
        out['saturated_steps'] = self.plant.saturated_steps
        return out

    def _wall_time_s(self) -> float:
        if not self._run_start_ns:
            return 0.0
        end = self._run_end_ns or time.monotonic_ns()
        return (end - self._run_start_ns) * 1e-9

    # ------------------------------------------------------------------------- publishing

    def _prepare_step(self) -> None:
        """Fill the three messages of step k; measure() is called here, once per step."""
        plant = self.plant
        stamp = time_from_ns(self._stamp_ns)
        self._clock_msg.clock = stamp
        true_msg, state_msg = self._true_msg, self._state_msg
        true_msg.header.stamp = stamp
        true_msg.position = array('d', plant.q.tobytes())
        true_msg.velocity = array('d', plant.v.tobytes())
        true_msg.effort = array('d', plant.applied_torque.tobytes())
        state_msg.header.stamp = stamp
        state_msg.position = array('d', plant.measure().tobytes())

    def _publish_step(self) -> None:
        self._clock_pub.publish(self._clock_msg)
        self._true_pub.publish(self._true_msg)
        self._state_pub.publish(self._state_msg)
        now = time.monotonic_ns()
        self._publish_ns[self._k % PUBLISH_TIMES] = now
        self._wait_start_ns = now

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
                    f'rejected joint_effort_command at step {self._k} ({reason}): {error}; '
                    'further rejections until the next valid command are only counted')
            return None
        self._rejection_logged = False
        return tau

    def _valid_command(self, msg: JointState) -> Optional[tuple[np.ndarray, int]]:
        """Return (torque, stamp in ns) of a command the run can use, or None (counted)."""
        if self._state not in (STARTUP, RUNNING):
            self._counters['ignored_commands'] += 1
            return None
        tau = self._command_torque(msg)
        if tau is None:
            return None
        stamp = msg.header.stamp
        return tau, stamp.sec * NS_PER_S + stamp.nanosec

    def _on_command_lockstep(self, msg: JointState) -> None:
        command = self._valid_command(msg)
        if command is None:
            return
        tau, stamp_ns = command
        if stamp_ns != self._stamp_ns:
            key = 'duplicate_commands' if stamp_ns == self._last_applied_ns else 'stale_commands'
            self._counters[key] += 1
            return
        now = time.monotonic_ns()
        self._record_latency(now - self._wait_start_ns)
        if self._state == STARTUP:
            self._begin_run(now)
        self._last_applied_ns = stamp_ns
        if self._advance(tau):
            self._publish_step()

    def _on_command_realtime(self, msg: JointState) -> None:
        command = self._valid_command(msg)
        if command is None:
            return
        tau, stamp_ns = command
        j = (stamp_ns * self._hz + NS_PER_S // 2) // NS_PER_S
        if j <= self._held_step or j > self._k or step_stamp_ns(j, self._hz) != stamp_ns:
            key = 'duplicate_commands' if j == self._held_step else 'stale_commands'
            self._counters[key] += 1
            return
        now = time.monotonic_ns()
        if j > self._k - PUBLISH_TIMES:
            self._record_latency(now - int(self._publish_ns[j % PUBLISH_TIMES]))
        self._held_tau, self._held_step = tau.copy(), j
        self._last_command_ns = now
        if self._state == STARTUP:
            self._begin_run(now)
            self._due_ns = now + self._period_ns
            self._tick_timer = self.create_timer(self._dt_s, self._on_tick, clock=self._wall)

    def _record_latency(self, latency_ns: int) -> None:
        self._latency_ns[self._latency_count % LATENCY_WINDOW] = latency_ns
        self._latency_count += 1

    def _begin_run(self, now_ns: int) -> None:
        self._state = RUNNING
        self._run_start_ns = now_ns
        self._last_command_ns = now_ns
        self.get_logger().info(
            f'first command after {(now_ns - self._start_ns) * 1e-9:.3f} s: running')

    # ------------------------------------------------------------------------- stepping

    def _advance(self, tau: np.ndarray) -> bool:
        """
        Integrate step k with tau and prepare step k + 1.

        :return: True when step k + 1 is ready to publish, False when the run ended.
        """
        try:
            self.plant.step(tau, self._dt_s)
        except PlantError as error:
            self._fail(f'plant error at step {self._k} (t = {self._stamp_ns * 1e-9:.6f} s): '
                       f'{error}')
            return False
        self._counters['steps'] += 1
        if self._k + 1 >= self.n_steps:
            self._finish()
            return False
        self._k += 1
        self._stamp_ns = step_stamp_ns(self._k, self._hz)
        self._prepare_step()
        return True

    def _safe_tau(self) -> np.ndarray:
        self._counters['safe_state_steps'] += 1
        return safe_torque(self._brake_model, self.plant.q, self.plant.v, self._brake_damping)

    def _enter_safe_state(self, reason: str) -> None:
        self._counters['command_timeouts'] += 1
        self._state = SAFE
        self._brake_damping = brake_damping(self._brake_model, self.plant.q,
                                            self.parameters.brake_time_constant_s)
        self.get_logger().error(f'command timeout: {reason}')
        how = ('stepping at full speed' if not self._realtime
               else 'stepping at the control rate')
        self.get_logger().warning(
            f'entering the SAFE STATE at step {self._k} (t = {self._stamp_ns * 1e-9:.6f} s): '
            'gravity compensation plus joint damping (time constant '
            f'{self.parameters.brake_time_constant_s} s), {how} without waiting for commands '
            'until the end of the run')
        if not self._realtime:
            self._safe_timer.reset()

    def _on_safe_timer(self) -> None:
        self._safe_timer.cancel()
        self._run_safe_chunk()

    def _run_safe_chunk(self) -> None:
        if self._state != SAFE:
            return
        deadline = time.monotonic_ns() + int(SAFE_CHUNK_S * NS_PER_S)
        while self._advance(self._safe_tau()):
            self._publish_step()
            if time.monotonic_ns() >= deadline:
                self._safe_timer.reset()  # let diagnostics and signals through, then go on
                return

    def _on_watchdog(self) -> None:
        now = time.monotonic_ns()
        if self._state == STARTUP:
            if now - self._start_ns > self.parameters.startup_timeout_s * NS_PER_S:
                self._fail(f'no valid command for step 0 within startup_timeout_s = '
                           f'{self.parameters.startup_timeout_s} s (is the controller running '
                           'on this ROS_DOMAIN_ID?)')
            elif now - self._wait_start_ns >= self._republish_ns:
                self._counters['republished_step_0'] += 1
                self._publish_step()
            return
        if self._state != RUNNING:
            return
        if self._realtime:
            waited = now - self._last_command_ns
            what = 'no valid command'
        else:
            waited = now - self._wait_start_ns
            what = f'no valid command for step {self._k}'
        if waited > self._timeout_ns:
            self._enter_safe_state(f'{what} for {waited * 1e-9:.3f} s (command_timeout_s = '
                                   f'{self.parameters.command_timeout_s} s)')

    def _on_tick(self) -> None:
        now = time.monotonic_ns()
        late = now - self._due_ns
        if late > self._period_ns:
            # rcl skips the timer periods that passed; follow its grid.
            periods = late // self._period_ns
            self._counters['missed_deadlines'] += 1
            self._counters['skipped_periods'] += periods
            self._due_ns += periods * self._period_ns
        self._due_ns += self._period_ns
        if self._state == SAFE:
            tau = self._safe_tau()
        elif self._state == RUNNING:
            if self._held_step != self._k:
                self._counters['steps_without_fresh_command'] += 1
            age_s = (self._k - self._held_step) * self._dt_s
            if age_s > self.parameters.max_command_age_s:
                # A late controller destabilises the loop as surely as a dead one.
                self._enter_safe_state(
                    f'the command held is {age_s * 1e3:.1f} ms old at step {self._k} '
                    f'(max_command_age_s = {self.parameters.max_command_age_s} s)')
                tau = self._safe_tau()
            else:
                tau = self._held_tau
        else:
            return
        if self._advance(tau):
            self._publish_step()

    # ------------------------------------------------------------------------- the end

    def _fail(self, message: str) -> None:
        self.failure = message
        self.exit_code = EXIT_RUN_FAILED
        self._state = FAILED
        self.get_logger().error(message)
        self._end_run()

    def _finish(self) -> None:
        self._state = DONE
        self._end_run()

    def _end_run(self) -> None:
        self._run_end_ns = time.monotonic_ns()
        for timer in (self._tick_timer, self._watchdog):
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
        outcome = {DONE: 'run complete', FAILED: 'run FAILED'}.get(
            self._state, f'run {self._state}')
        return (f'{outcome}: {c["steps"]}/{self.n_steps} steps, {c["command_timeouts"]} command '
                f'timeouts, {c["rejected_commands"]} rejected commands'
                + (f' ({rejected})' if rejected else '')
                + f', {c["stale_commands"]} stale, {c["safe_state_steps"]} safe-state steps, '
                f'{c["missed_deadlines"]} missed deadlines, '
                f'{c["steps_without_fresh_command"]} steps without a fresh command, '
                f'latency p50 {c["latency_p50_ms"]:.3f} ms p99 {c["latency_p99_ms"]:.3f} ms, '
                f'wall time {c["wall_time_s"]:.3f} s, real-time factor '
                f'{c["real_time_factor"]:.3f}')

    def publish_diagnostics(self) -> None:
        """Publish the counters as one DiagnosticStatus (also called at the end of the run)."""
        if self._state == FAILED:
            level, message = DiagnosticStatus.ERROR, self.failure or 'failed'
        else:
            warn = self._state == SAFE or self._counters['command_timeouts'] > 0
            level = DiagnosticStatus.WARN if warn else DiagnosticStatus.OK
            message = f'{self._state}, step {self._k} of {self.n_steps}'
        values = {'mode': self.parameters.mode, 'state': self._state, 'step': self._k,
                  'n_steps': self.n_steps, 'sim_time_s': f'{self._stamp_ns * 1e-9:.9f}',
                  **self.counters()}
        self._diagnostics_pub.publish(diagnostics_msg(
            f'{self.get_fully_qualified_name()}: simulation', level, message, values,
            stamp=self._stamp_ns))

    def on_shutdown(self) -> None:
        """Log the summary if the run was interrupted (called by run_node)."""
        if not self.done:
            self.get_logger().warning('interrupted: ' + self.summary())


def main(args=None) -> int:
    """
    Run robot_sim until the run ends (or SIGINT/SIGTERM).

    :param args: command line arguments; None for sys.argv.
    :return: exit code: 0 for a completed run, 1 for a plant error or no controller at
        start-up, 2 for a refused configuration.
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
