"""
robot_sim: the simulated SR4C arm, source of ``/clock`` and of the joint states.

The node is the shell of :class:`sr4c_contour.core.sim.protocol.StepProtocol` (the stepping
protocol of ``doc/node_graph.md``, plain code tested on its own) around the plant of
:func:`sr4c_contour.core.experiment.plant_setup.make_plant`: it feeds the protocol the valid
commands, watchdog and tick events with the wall time, and publishes what it returns (the
plant's compiled code loaded at start-up). Event driven on one executor:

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
run (:mod:`sr4c_contour.ros.sim_safe_state`: a brake on the true state, stepping at full speed
in lockstep, at the control rate in real time).

Stamps are the simulated times t_k as integer nanoseconds, exact; the node's own clock never
follows ``/clock``. Other /clock publishers are counted (``clock_publishers`` in the
diagnostics, with a warning), not followed: the clock consumers guard themselves
(:class:`sr4c_contour.core.sim.clock_guard.ClockGuard`). The per-step messages are CDR bytes
on the typed wire: the streams written into templates
(:class:`~sr4c_contour.ros.sim_streams.SimStreams`, the measured state first), the commands
parsed or deserialized (:mod:`sr4c_contour.ros.sim_commands`); parameters, counters and
reports are in :mod:`sr4c_contour.ros.sim_support`. robot_sim needs only q0 and the number of
steps (:func:`~sr4c_contour.core.experiment.run_setup.plan_run`).

Held start. With ``hold_first_step`` the node publishes step 0 (and re-publishes it) but takes
no command until the parameter is set false (``ros2 param set``, or the graph supervisor once
the recorder has recorded the start-up topics); it then publishes step 0 again at once, and
``startup_timeout_s`` counts from that release. A supervisor can so start every node of a run
together, or ahead of its turn, and still have every step in the bag.

Commander and run (:mod:`sr4c_contour.ros.commander`, :mod:`sr4c_contour.ros.run_check`): the
node obeys the origin of the first valid command and refuses any other (a second controller);
a command for another run, or an ``experiment_config`` of another run, ends the run at once
as a refused configuration. Every stream publisher's lost readers are counted
(:mod:`sr4c_contour.ros.reader_watch`).

Exit: after the last step the node logs a summary and, with ``exit_when_done``, shuts its
context down; the exit codes (0 complete; 3 safe state, 4 a second commander, 130/143
interrupted: not a result; 1 plant error or start-up timeout; 2 refused configuration) are
:mod:`sr4c_contour.ros.sim_exit`'s.
"""

import time
from typing import Optional

from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock as RclpyClock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from sr4c_contour.core.experiment.plant_setup import load_plant_code, make_plant
from sr4c_contour.core.experiment.run_config import keys_of
from sr4c_contour.core.experiment.run_digest import run_digest
from sr4c_contour.core.experiment.run_setup import plan_run
from sr4c_contour.core.sim.protocol import StepProtocol
from sr4c_contour.core.sim.protocol_settings import Mode
from sr4c_contour.core.sim.protocol_states import NoticeKind, Outcome, RunOutcome, SimState
from sr4c_contour.ros import qos, topics
from sr4c_contour.ros.commander import Commanders
from sr4c_contour.ros.conversions import robot_description_msg, time_from_ns
from sr4c_contour.ros.node_main import run_node
from sr4c_contour.ros.node_support import (declare_parameters, DiagnosticsTimer,
                                           wait_for_acknowledgements)
from sr4c_contour.ros.reader_watch import ReaderWatch
from sr4c_contour.ros.run_check import config_mismatch
from sr4c_contour.ros.sim_commands import CommandIntake
from sr4c_contour.ros.sim_exit import EXIT_SAFE_STATE, process_exit_code, run_exit_code
from sr4c_contour.ros.sim_safe_state import SafeBrake, SafeStepping
from sr4c_contour.ros.sim_streams import SimStreams, without_event_handlers
from sr4c_contour.ros.sim_support import (
    check_brake, configuration_line, protocol_settings, SimParameters, SimReport,
    watchdog_period_s)
from std_msgs.msg import String

NODE_NAME = 'robot_sim'
RUN_GROUPS = ('path', 'time_law', 'tool', 'robot', 'rates', 'plant')
"""Run-setting groups robot_sim declares: what q0, n_steps and the plant depend on."""
RUN_KEYS = keys_of(*RUN_GROUPS)

ACK_TIMEOUT_S = 1.0
"""How long the end of the run waits for subscribers to acknowledge the last samples, all
publishers together (:func:`~sr4c_contour.ros.node_support.wait_for_acknowledgements`); best
effort: readers acknowledge at the writer's next heartbeat, which may come later."""

HOLD_PARAMETER = 'hold_first_step'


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

    def _setup(self) -> None:
        self._force_wall_clock()
        parameters = declare_parameters(self, NODE_NAME, RUN_KEYS)
        self.config = parameters.run
        self.run_digest = run_digest(self.config.values)
        self._commanders = Commanders(self.run_digest, self.get_logger())
        self._refused: Optional[str] = None  # a configuration refused during the run
        self.parameters = SimParameters(**parameters.node)
        check_brake(self.parameters.brake_time_constant_s, self.config)
        self.setup = plan_run(self.config)

        self.plant = make_plant(self.config, self.setup.q0)
        loaded_s = load_plant_code(self.config, self.setup.q0)  # not at the first command
        self._dt_s = self.config.control_period_s
        self.n_steps = self.setup.n_steps
        self._realtime = self.parameters.mode == Mode.REALTIME

        self._names = self.config.robot.joint_names
        # One message object per stream, refilled every step; the measured state first.
        self._streams = SimStreams(self, self.config.rates.clock_period_steps, self._names)
        # The URDF the plant's model is built from (the SR4C's: config/sr4c.urdf is the same
        # text; else robot.urdf_file's), latched for RViz, Foxglove and robot_state_publisher.
        self._description_pub = self.create_publisher(String, topics.ROBOT_DESCRIPTION,
                                                      qos.LATCHED_QOS)
        self._description_pub.publish(
            robot_description_msg(self.config.robot.description.urdf_xml))
        self._readers = ReaderWatch(self._streams.publishers, self.get_logger())
        self._command_sub = self.create_subscription(
            JointState, topics.JOINT_EFFORT_COMMAND, self._on_command, qos.COMMAND_QOS, raw=True)
        # the trajectory node's run: it must be this one (a latched message, once)
        self._config_sub = self.create_subscription(
            String, topics.EXPERIMENT_CONFIG, self._on_experiment_config, qos.LATCHED_QOS)
        self._wall = RclpyClock(clock_type=ClockType.STEADY_TIME)
        self._safe_stepping: Optional[SafeStepping] = None  # made when the safe state begins
        self._tick_timer = None
        p = self.parameters
        self.get_logger().info(configuration_line(p, self.config, self.setup)
                               + f'; run digest {self.run_digest}')
        self.get_logger().info(f'compiled code of the plant step loaded in {loaded_s:.3f} s')
        watchdog_s = watchdog_period_s(p)
        self._protocol = StepProtocol(
            protocol_settings(p, self.config, self.n_steps), self.plant,
            SafeBrake(self.config.robot.model(), p.brake_time_constant_s), time.monotonic_ns())
        self._report = SimReport(self._protocol, p.mode, self._commanders)
        self._intake = CommandIntake(self._names, self._report.reject, self.get_logger(),
                                     lambda: self._protocol.k)
        self._held = p.hold_first_step
        self.add_on_set_parameters_callback(self._on_set_hold)
        if self._held:
            self.get_logger().info(f'holding step 0 until {HOLD_PARAMETER} is set false')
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
        """Return the exit code of the run so far: 0 until it ends (ros/sim_exit.py)."""
        return run_exit_code(self._protocol.outcome, self._refused is not None,
                             self._commanders.contested)

    def counters(self) -> dict[str, float]:
        """
        Return the counters that the diagnostics publish (:meth:`SimReport.counters`).

        :return: the protocol's counters, ``rejected_commands`` (total and per reason) and
            ``clock_publishers`` (now and the most seen, this node included).
        """
        return self._report.counters(time.monotonic_ns())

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
                self._safe_stepping = SafeStepping(
                    self, self._protocol, self._dt_s,
                    self.parameters.safe_state_real_time_factor, self._handle, self._wall)
        elif notice.kind is NoticeKind.FAILED:
            logger.error(notice.text)

    def _on_set_hold(self, parameters: list[Parameter]) -> SetParametersResult:
        """Release the held step 0 when hold_first_step is set false; refuse setting it."""
        for parameter in parameters:
            if parameter.name != HOLD_PARAMETER:
                continue
            if parameter.value is not False:
                return SetParametersResult(
                    successful=False, reason=f'{HOLD_PARAMETER} can only be set false (a run '
                    'cannot be held again)')
            if self._held:
                self._held = False
                self._protocol.restart_startup(time.monotonic_ns())
                self.get_logger().info('step 0 released: taking commands')
                self._publish_step()
        return SetParametersResult(successful=True)

    def _on_command(self, data: bytes) -> None:
        now = time.monotonic_ns()
        command = self._intake.take(data)  # parsed from its bytes, or deserialized
        if not self._commanders.admit(command.frame_id):  # one commander, of this run
            if self._commanders.refusal is not None:
                self._refuse(self._commanders.refusal, now)
            return
        protocol = self._protocol
        if self._held:
            return  # the controller answers step 0 again once it is re-published
        if not protocol.accepts_commands:
            protocol.ignore_command()
            return
        tau = command.torque()
        if tau is None:
            return
        self._handle(protocol.command(tau, command.stamp_ns(), now))

    def _on_experiment_config(self, msg: String) -> None:
        reason = config_mismatch(msg.data, self.config, self.run_digest, 'this simulator')
        if reason is None:
            self.get_logger().info(f'experiment_config is this run (digest {self.run_digest})')
            return
        self._refuse(reason, time.monotonic_ns())

    def _refuse(self, reason: str, now_ns: int) -> None:
        if self._refused is None:
            self._refused = reason
        self._handle(self._protocol.abort(f'mixed configuration: {reason}', now_ns))

    def _on_watchdog(self) -> None:
        now = time.monotonic_ns()
        if self._held:
            self._protocol.restart_startup(now)  # the start-up timeout counts from the release
        self._handle(self._protocol.watchdog(now))

    def _on_tick(self) -> None:
        self._handle(self._protocol.tick(time.monotonic_ns()))

    def _end_run(self) -> None:
        safe_timer = self._safe_stepping.timer if self._safe_stepping is not None else None
        for timer in (self._tick_timer, self._watchdog, safe_timer):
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
        """Count the /clock and command publishers of the graph; return the diagnostics."""
        topic = self._streams.clock_pub.topic_name
        count = self.count_publishers(topic)
        if self._report.count_clock_publishers(count):
            self.get_logger().warning(
                f'{count - 1} other publisher(s) of {topic}: the clock of this run is '
                'robot_sim alone; the clock consumers ignore ticks that jump')
        topic = self._command_sub.topic_name
        self._commanders.count_publishers(topic, self.count_publishers(topic))
        self._readers.check()
        level, message, values = self._report.status(time.monotonic_ns())
        return level, message, {**values, **self._readers.values()}

    def publish_diagnostics(self) -> None:
        """Publish the counters as one DiagnosticStatus now (the timer does it periodically)."""
        self._diagnostics.publish()

    def on_shutdown(self) -> None:
        """Log the summary if the run was interrupted (called by run_node)."""
        if not self.done:
            self.get_logger().warning('interrupted: ' + self.summary())


def exit_code(node: RobotSim, signum: Optional[int]) -> int:
    """
    Return the exit code of a robot_sim process.

    :param node: the node, after its clean-up.
    :param signum: the signal that stopped it, or None when it ended by itself.
    :return: 128 + signum for a run stopped by a signal before its end (interrupted: not a
        result), else the code of how the run ended (:attr:`RobotSim.exit_code`).
    """
    return process_exit_code(node.done, node.exit_code, signum)


def main(args=None) -> int:
    """
    Run robot_sim until the run ends (or SIGINT/SIGTERM).

    :param args: command line arguments; None for sys.argv.
    :return: exit code: 0 for a completed run, 3 for a run that ended in the safe state, 4
        for a run with a second commander, 1 for a plant error or no controller at start-up,
        2 for a refused configuration, 130 (SIGINT) or 143 (SIGTERM) for a run interrupted
        before its end.
    """
    return run_node(RobotSim, args, exit_code=exit_code)


if __name__ == '__main__':
    raise SystemExit(main())
