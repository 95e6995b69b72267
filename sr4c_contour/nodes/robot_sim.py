"""
robot_sim: the simulated SR4C arm, source of ``/clock`` and of the joint states.

The node is the shell of :class:`sr4c_contour.core.sim.protocol.StepProtocol` (the stepping
protocol of ``doc/node_graph.md``, plain code tested on its own) around the plant of
:func:`sr4c_contour.core.experiment.plant_setup.make_plant`: it feeds the protocol the valid
commands, watchdog and tick events with the wall time, and publishes what it returns. The
plant's compiled code is loaded at start-up
(:func:`~sr4c_contour.core.experiment.plant_setup.load_plant_code`), not at the first command.
Event driven on one executor:

- *lockstep* (default): step k is published (``/clock``, ``sim/true_joint_states``,
  ``joint_states``, all stamped t_k; ``/clock`` only at the steps that are multiples of the run
  setting ``rates.clock_period_steps``, default every step); the command stamped t_k
  integrates one control period and publishes step k + 1. Nothing else advances the
  simulation: the run is deterministic and equal to the offline closed loop.
- *realtime*: a wall-clock timer at the control rate integrates the current step with the
  newest valid command (zero-order hold), then publishes the next step, so the controller has
  one whole period to answer each state.

A wall-clock watchdog re-publishes step 0 during start-up (bounded by ``startup_timeout_s``)
and detects the command timeout, after which the node is in the SAFE STATE to the end of the
run: gravity compensation plus joint damping on the true state
(:func:`sr4c_contour.core.sim.brake.safe_torque`, as a drive-level brake), stepping at full
speed in lockstep (in chunks of ``SAFE_CHUNK_S`` wall time, so diagnostics still go out), at
the control rate in real time.

Stamps are the simulated times t_k as integer nanoseconds, exact; the node's own clock is
not used for them and never follows ``/clock``. Other /clock publishers are counted from the
graph (``clock_publishers`` in the diagnostics, with a warning), not followed: the clock
consumers guard themselves (:class:`sr4c_contour.core.sim.clock_guard.ClockGuard`). Messages
are built by :mod:`sr4c_contour.ros.conversions` (one object per stream, refilled each step:
:class:`~sr4c_contour.ros.sim_streams.SimStreams`, the measured state first);
parameters, counters beside the protocol's and reports are in :mod:`sr4c_contour.ros.sim_support`.
The trajectory node checks the whole path; robot_sim needs only q0 and the number of steps
(:func:`~sr4c_contour.core.experiment.run_setup.plan_run`).

Exit: after the last step the node logs a summary and, with ``exit_when_done``, shuts its
context down (:func:`sr4c_contour.ros.node_main.run_node` then cleans up). :func:`main` returns
0 for a completed run, 3 for a run that reached its end in the safe state (not a result), 1 for
a plant error or a start-up timeout, 2 for a refused configuration.
"""

import time
from typing import Optional

import numpy as np
from rclpy.clock import Clock as RclpyClock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from sr4c_contour.core.experiment.plant_setup import load_plant_code, make_plant
from sr4c_contour.core.experiment.run_config import keys_of
from sr4c_contour.core.experiment.run_setup import plan_run
from sr4c_contour.core.robot.model import RobotModel
from sr4c_contour.core.robot.urdf import generate_urdf
from sr4c_contour.core.sim.brake import brake_damping, safe_torque
from sr4c_contour.core.sim.protocol import StepProtocol
from sr4c_contour.core.sim.protocol_settings import Mode
from sr4c_contour.core.sim.protocol_states import NoticeKind, Outcome, RunOutcome, SimState
from sr4c_contour.core.sim.step_time import NS_PER_S
from sr4c_contour.ros import qos, topics
from sr4c_contour.ros.conversions import (
    command_rejection, effort_from_command, MessageError, ns_from_time, robot_description_msg,
    time_from_ns)
from sr4c_contour.ros.node_main import EXIT_OK, run_node
from sr4c_contour.ros.node_support import (declare_parameters, DiagnosticsTimer,
                                           wait_for_acknowledgements)
from sr4c_contour.ros.sim_streams import SimStreams, without_event_handlers
from sr4c_contour.ros.sim_support import (
    check_brake, configuration_line, protocol_settings, SimParameters, SimReport,
    watchdog_period_s)
from std_msgs.msg import String

NODE_NAME = 'robot_sim'
RUN_GROUPS = ('path', 'time_law', 'tool', 'robot', 'rates', 'plant')
"""Run-setting groups robot_sim declares: what q0, n_steps and the plant depend on."""
RUN_KEYS = keys_of(*RUN_GROUPS)

SAFE_CHUNK_S = 0.005
"""Wall time of safe-state stepping per callback before the executor runs other callbacks."""
SAFE_TRIGGER_S = 1e-4
"""Period of the safe-state timer when it is not paced (safe_state_real_time_factor 0) [s,
wall]: the next chunk starts right after diagnostics and signals got through."""
ACK_TIMEOUT_S = 1.0
"""How long the end of the run waits for subscribers to acknowledge the last samples, all
publishers together (:func:`~sr4c_contour.ros.node_support.wait_for_acknowledgements`); best
effort: readers acknowledge at the writer's next heartbeat, which may come later."""

EXIT_RUN_FAILED = 1
EXIT_SAFE_STATE = 3
"""Exit code of a run that reached its last step in the safe state (not a controlled run)."""
EXIT_CODES = {RunOutcome.COMPLETE: EXIT_OK, RunOutcome.SAFE_STATE: EXIT_SAFE_STATE,
              RunOutcome.FAILED: EXIT_RUN_FAILED}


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
        check_brake(self.parameters.brake_time_constant_s, self.config)
        self.setup = plan_run(self.config)

        self.plant = make_plant(self.config, self.setup.q0)
        loaded_s = load_plant_code(self.config, self.setup.q0)  # not at the first command
        self._brake_model = RobotModel(armature_kg_m2=self.config.robot.armature_kg_m2)
        self._brake_damping: Optional[np.ndarray] = None
        self._dt_s = self.config.control_period_s
        self.n_steps = self.setup.n_steps
        self._realtime = self.parameters.mode == Mode.REALTIME

        self._names = topics.JOINT_NAMES
        self._rejection_logged = False
        # One message object per stream, refilled every step; the measured state first.
        self._streams = SimStreams(self, self.config.rates.clock_period_steps)
        # The URDF the plant's model is built from (config/sr4c.urdf is the same text), latched
        # for RViz, Foxglove and robot_state_publisher users.
        self._description_pub = self.create_publisher(String, topics.ROBOT_DESCRIPTION,
                                                      qos.LATCHED_QOS)
        self._description_pub.publish(robot_description_msg(generate_urdf()))
        self._command_sub = self.create_subscription(
            JointState, topics.JOINT_EFFORT_COMMAND, self._on_command, qos.COMMAND_QOS)
        self._wall = RclpyClock(clock_type=ClockType.STEADY_TIME)
        # The lockstep safe state steps on a timer made when it begins (a timer, not a guard
        # condition: rclpy's EventsExecutor refuses guard conditions, and this node then could
        # not run on it), paced from its first step and wall time.
        self._safe_timer = None
        self._safe_start = (0, 0)
        self._tick_timer = None
        p = self.parameters
        self.get_logger().info(configuration_line(p, self.config, self.setup))
        self.get_logger().info(f'compiled code of the plant step loaded in {loaded_s:.3f} s')
        watchdog_s = watchdog_period_s(p)
        self._protocol = StepProtocol(protocol_settings(p, self.config, self.n_steps),
                                      self.plant, self._brake_torque, time.monotonic_ns())
        self._report = SimReport(self._protocol, p.mode)
        self._publish_new_step()
        self._watchdog = self.create_timer(watchdog_s, self._on_watchdog, clock=self._wall)
        self._diagnostics = DiagnosticsTimer(
            self, 'simulation', p.diagnostics_period_s, self._status,
            stamp=lambda: time_from_ns(self._protocol.stamp_ns),
            publisher_options={'event_callbacks': without_event_handlers()})

    def _force_wall_clock(self) -> None:
        # robot_sim *is* the clock: following its own /clock would also cost a subscription
        # that receives every step.
        if self.get_parameter('use_sim_time').value:
            self.get_logger().warning('use_sim_time is true, but robot_sim publishes /clock '
                                      'and runs on wall time: setting it to false')
            self.set_parameters([Parameter('use_sim_time', Parameter.Type.BOOL, False)])

    # ------------------------------------------------------------------------- properties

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
        Return the counters that the diagnostics publish (:meth:`SimReport.counters`).

        :return: the protocol's counters, ``rejected_commands`` (total and per reason) and
            ``clock_publishers`` (now and the most seen, this node included).
        """
        return self._report.counters(time.monotonic_ns())

    # ------------------------------------------------------------------------- publishing

    def _publish_new_step(self) -> None:
        """Publish the step the protocol prepared (the measured state first, SimStreams)."""
        self._streams.publish_new(self._protocol.sample, self._mark_published)

    def _publish_step(self) -> None:
        """Publish the current step's three messages again (state first)."""
        self._streams.republish(self._mark_published)

    def _mark_published(self) -> None:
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
            logger.warning(self._report.safe_state_text(
                notice.step, self.parameters.brake_time_constant_s, EXIT_SAFE_STATE,
                self.parameters.safe_state_real_time_factor))
            if not self._realtime:
                self._start_safe_stepping()
        elif notice.kind is NoticeKind.FAILED:
            logger.error(notice.text)

    # ------------------------------------------------------------------------- commands

    def _command_torque(self, msg: JointState) -> Optional[np.ndarray]:
        """Return the validated torques of a command, or None after counting a rejection."""
        try:
            tau = effort_from_command(msg, self._names)
        except MessageError as error:
            reason = command_rejection(msg, self._names)
            self._report.reject(reason)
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
        self._handle(protocol.command(tau, ns_from_time(msg.header.stamp), now))

    # ------------------------------------------------------------------------- stepping

    def _brake_torque(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        # The damping is fixed at the configuration where braking starts (brake_damping).
        if self._brake_damping is None:
            self._brake_damping = brake_damping(self._brake_model, q,
                                                self.parameters.brake_time_constant_s)
        return safe_torque(self._brake_model, q, v, self._brake_damping)

    def _start_safe_stepping(self) -> None:
        # Paced: one wake-up per step at the paced rate, a late one catches up. Unpaced: the
        # next chunk right after diagnostics and signals got through.
        factor = self.parameters.safe_state_real_time_factor
        period_s = self._dt_s / factor if factor > 0.0 else SAFE_TRIGGER_S
        self._safe_start = (self._protocol.k, time.monotonic_ns())
        self._safe_timer = self.create_timer(period_s, self._on_safe_timer, clock=self._wall)

    def _on_safe_timer(self) -> None:
        """Step the lockstep safe state up to its pace, for at most SAFE_CHUNK_S per call."""
        factor = self.parameters.safe_state_real_time_factor
        step0, wall0_ns = self._safe_start
        step_ns = self._dt_s * NS_PER_S
        deadline = time.monotonic_ns() + int(SAFE_CHUNK_S * NS_PER_S)
        protocol = self._protocol
        while True:
            now = time.monotonic_ns()
            if factor > 0.0 and (protocol.k - step0) * step_ns >= (now - wall0_ns) * factor:
                return  # on schedule
            outcome = protocol.safe_step(now)
            self._handle(outcome)
            if outcome is not Outcome.NEW_STEP:
                self._safe_timer.cancel()
                return
            if now >= deadline:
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
            pending = wait_for_acknowledgements(
                (*self._streams.publishers, self._diagnostics.publisher), ACK_TIMEOUT_S)
            if pending:
                self.get_logger().info(
                    f'not acknowledged within {ACK_TIMEOUT_S} s (readers acknowledge at the '
                    f'writer\'s next heartbeat): {", ".join(pending)}')
            self.request_exit()

    def request_exit(self) -> None:
        """
        End the process: shut this node's context down (run_node then cleans up and returns).

        In-process tests that share the context use ``exit_when_done: false``.
        """
        self.context.try_shutdown()

    def summary(self) -> str:
        """
        Return the one-line run summary that is logged at the end (:meth:`SimReport.summary`).

        :return: the text.
        """
        return self._report.summary(time.monotonic_ns())

    def _status(self):
        """Count the /clock publishers of the graph; return the diagnostics status."""
        topic = self._streams.clock_pub.topic_name
        count = self.count_publishers(topic)
        if self._report.count_clock_publishers(count):
            self.get_logger().warning(
                f'{count - 1} other publisher(s) of {topic}: the clock of this run is '
                'robot_sim alone; the clock consumers ignore ticks that jump')
        return self._report.status(time.monotonic_ns())

    def publish_diagnostics(self) -> None:
        """Publish the counters as one DiagnosticStatus now (the timer does it periodically)."""
        self._diagnostics.publish()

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
