"""
controller: answer each joint state with a torque command, in lockstep with robot_sim.

The node wraps :class:`sr4c_contour.core.experiment.controller_stack.ControllerStack` (velocity
estimate, local frame, control law), the object the offline experiment steps, and feeds it
exactly what the offline loop does: for the same inputs, bit for bit the offline commands.

Inputs. The controller's model is built from robot_sim's latched ``robot_description`` (as ROS
controllers take their robot; :func:`~sr4c_contour.core.robot.description.latched_description`
refuses other joints than the run's, by name); joint states before it are not answered.
``path_definition`` (latched YAML) gives the curve, tool orientation and plane normal
(:func:`~sr4c_contour.core.experiment.run_setup.reference_geometry`); when it arrives the node
loads the compiled code of a control step
(:func:`~sr4c_contour.core.experiment.controller_stack.load_compiled_code`), so that the first
joint state is answered in one step's time, not after numba loaded its kernels; ``setpoint``
brings windows of setpoints ahead (many points, each for header.stamp + time_from_start), kept
in a :class:`~sr4c_contour.core.experiment.setpoint_window.SetpointBuffer`; ``joint_states``
arrive once per step. The stack is created on the first valid, fresh joint state after the
path definition arrived, with q0 = that measurement (the offline loop starts from its first
measurement too). A changed path definition after that is refused (the stack's frame and
integral belong to the first one).

Pairing (doc/node_graph.md). The lockstep pairing is plain code in the core,
:class:`~sr4c_contour.core.experiment.controller_pairing.ControllerPairing` (tested alone):
this node converts each message, hands it over with the guarded sim time, publishes what the
pairing answers and logs its notices. The pairing samples its setpoint buffer at the stamp of
each new joint state (the point of that stamp, bit for bit what the trajectory node computed;
between points the quintic through both). When it has the setpoint and the stamp was not
answered yet, it steps the stack once and the node publishes ``joint_effort_command``
(stamped like the joint state it answers, effort only), ``tracking_error`` (e = X - X_d,
base_link; every step, or every ``tracking_error_every_steps``-th, or never) and
``contour_error_local`` (eps_b, eps_n, eps_t in local_task_frame). A joint state repeating
the answered stamp (robot_sim re-publishes step 0 at start-up, or a command was lost) is
answered with the cached command, without stepping the stack again. Older stamps are
ignored. A joint state beyond the last buffered point is held until a window covering it
arrives (before the first window, at start-up, or when the trajectory node is behind), and
answered then; after the first window such a wait is counted (``waited_for_setpoint``),
logged as a warning and makes the diagnostics WARN. The simulator bounds it (lockstep:
``command_timeout_s`` of wall time; real time: ``max_command_age_s``) and goes to its safe
state after it; the node never holds the last setpoint. A stamp before the first buffered
point (time went back past the buffer) is counted and not answered.

Safety. No torque before a path definition, a setpoint and a joint state. A joint state whose
stamp is more than ``stale_state_s`` behind the sim clock is not answered (counted, throttled
warning). That clock is the node's one ``/clock`` subscription, through a
:class:`~sr4c_contour.core.sim.clock_guard.ClockGuard`
(:class:`~sr4c_contour.ros.sim_clock.GuardedSimClock`, which also drives the node clock): a
tick that jumps (a stray message from a second publisher, forward or back) is counted
(``clock_jumps``) and never followed, so it cannot make real states look old. With ``/clock``
every ``rates.clock_period_steps`` steps the sim clock moves in ticks of that period, so a
stale state is seen up to one period later.
``joint_states`` is read with ``qos.LATEST_QOS`` (keep-last 1): a controller that falls
behind answers the newest state, not a queue of old ones (in lockstep one state is in flight
at a time: nothing is dropped). A malformed joint state or
setpoint (NaN/inf, wrong length, unknown, missing or duplicate names:
:class:`~sr4c_contour.ros.conversions.MessageError`) is rejected and counted. A controller
error or a non-finite torque sends no command (robot_sim then times out into its safe state)
and is logged. Gains (``controller.*`` keys that are not read-only)
can change at run time: the schema validates them and the controller rebuilds its gains; a
refused change returns the reason and the old value stays. The effect is visible from the next
command on. Counters (:mod:`sr4c_contour.ros.controller_status`) go out on ``diagnostics``
about once a second (wall time).

Run. The command's ``header.frame_id`` states its origin, ``sender=<this node> run=<digest of
the start-up configuration>`` (robot_sim obeys one commander, of its own run); an
``experiment_config`` of another run than this node's makes it refuse to command and exit 2.

Inputs of a step without the executor (``critical_inputs``, default ``thread``): the
joint states, ``/clock`` and the setpoint windows are taken by a thread of the node through a
wait set (:class:`~sr4c_contour.ros.critical_inputs.CriticalInputs`), setpoints first, then
the state, then the tick; every other callback (latched topics, parameters, diagnostics) runs on
the executor and holds the node's lock (:attr:`ControllerNode.lock`), as the thread does for
each take, so the pairing sees one message at a time: the same commands as with
``critical_inputs: executor``, where the executor takes everything.

Messages are parsed and built by :mod:`sr4c_contour.ros.conversions`. The per-step ones go as
CDR bytes (:mod:`~sr4c_contour.ros.conversions.cdr`; the wire is the typed one): a raw
``joint_states`` of robot_sim's layout is parsed from its bytes, any other is deserialized and
typed-checked (same result or refusal); the command is written into this run's template. The
error vectors too (fixed frames). Nothing is logged per step.
"""

import functools
import math
import threading
import time
from typing import Optional

from geometry_msgs.msg import Vector3Stamped
import numpy as np
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from sr4c_contour.core.errors import Sr4cError
from sr4c_contour.core.experiment.controller_pairing import (
    Answer, ControllerPairing, Kind, Level)
from sr4c_contour.core.experiment.controller_stack import ControllerStack, load_compiled_code
from sr4c_contour.core.experiment.run_config import keys_of, RunConfig
from sr4c_contour.core.experiment.run_digest import run_digest
from sr4c_contour.core.experiment.run_setup import reference_geometry
from sr4c_contour.core.experiment.setpoint_window import SetpointBuffer
from sr4c_contour.core.robot.description import latched_description
from sr4c_contour.core.sim.clock_guard import REFUSED, Tick
from sr4c_contour.ros import qos, topics
from sr4c_contour.ros.controller_status import controller_status, state_text
from sr4c_contour.ros.conversions import (
    arrays_from_joint_state, JointStateCdrReader, JointStateCdrWriter, MessageError,
    ns_from_time, origin_text, parse_path_definition, Vector3StampedCdrWriter, window_from_msg)
from sr4c_contour.ros.critical_inputs import CriticalInputs
from sr4c_contour.ros.node_main import EXIT_BAD_CONFIGURATION, EXIT_OK, run_node
from sr4c_contour.ros.node_support import (declare_parameters, DiagnosticsTimer, sim_time_kwargs,
                                           Status, wait_for_acknowledgements)
from sr4c_contour.ros.parameters import gain_update_callback
from sr4c_contour.ros.reader_watch import ReaderWatch
from sr4c_contour.ros.run_check import config_mismatch
from sr4c_contour.ros.sim_clock import GuardedSimClock
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

NODE_NAME = 'controller'
CONTROLLER_GROUPS = ('path', 'controller', 'robot', 'rates', 'tool')
"""Run-setting groups the controller declares (ControllerStack and reference_geometry: the
tool orientation is fixed relative to the path's plane, path.normal and path.x_axis)."""
CONTROLLER_KEYS = keys_of(*CONTROLLER_GROUPS)
WARN_THROTTLE_S = 1.0
ACK_TIMEOUT_S = 1.0  # at shutdown, for the last commands' readers to acknowledge (best effort)


def _locked(method):
    """Run a callback of the node under its lock (the critical-inputs thread holds it too)."""
    @functools.wraps(method)
    def locked(self, *args):
        with self._lock:
            return method(self, *args)
    return locked


class ControllerNode(Node):
    """Lockstep torque controller: the shell of ControllerPairing (see the module docstring)."""

    def __init__(self, **kwargs) -> None:
        """
        Declare parameters, create publishers and subscriptions; the stack comes later.

        :param kwargs: forwarded to Node (tests pass context= and parameter_overrides=).
        :raises Sr4cError: for a refused parameter (ParameterError: unknown key or invalid node
            parameter; ScenarioError: invalid run setting).
        """
        super().__init__(NODE_NAME, **sim_time_kwargs(kwargs))
        self._lock = threading.Lock()
        self._inputs: Optional[CriticalInputs] = None
        try:
            self._setup()
        except Exception:
            self.destroy_node()
            raise

    def _setup(self) -> None:
        parameters = declare_parameters(self, NODE_NAME, CONTROLLER_KEYS)
        config = self._config_at_start = parameters.run
        stale_s = parameters['stale_state_s']
        self._min_error_subscribers = parameters['min_error_subscribers']
        self._tracking_every = parameters['tracking_error_every_steps']
        self._control_hz = config.rates.control_hz
        gate = self._subscribers_ready if self._min_error_subscribers else None
        self._pairing = ControllerPairing(config, stale_s, self._tracking_every, gate)
        self._logged: dict[str, float] = {}  # when each kind of notice was last logged (wall)
        self.run_digest = run_digest(config.values)  # of the start-up configuration
        self._origin = origin_text(self.get_fully_qualified_name(), self.run_digest)
        self.refusal: Optional[str] = None

        # the per-step messages as CDR bytes; the command's template: names, origin, efforts
        self._state_reader = JointStateCdrReader(config.robot.joint_names)
        self._command_writer = JointStateCdrWriter(config.robot.joint_names, self._origin,
                                                   ('effort',))
        self._command = b''
        self._tracking = Vector3StampedCdrWriter(topics.BASE_FRAME)
        self._contour = Vector3StampedCdrWriter(topics.LOCAL_TASK_FRAME)

        self._command_pub = self.create_publisher(JointState, topics.JOINT_EFFORT_COMMAND,
                                                  qos.COMMAND_QOS)
        self._tracking_pub = self.create_publisher(Vector3Stamped, topics.TRACKING_ERROR,
                                                   qos.STATE_QOS)
        self._contour_pub = self.create_publisher(Vector3Stamped, topics.CONTOUR_ERROR_LOCAL,
                                                  qos.STATE_QOS)

        self._readers = ReaderWatch((self._command_pub, self._tracking_pub, self._contour_pub),
                                    self.get_logger())
        self.add_on_set_parameters_callback(
            gain_update_callback(self, lambda: self._pairing.config, self._apply_config))
        if parameters['critical_inputs'] == 'thread':
            self._inputs = CriticalInputs(self, self._lock)

        self._description_sub = self.create_subscription(
            String, topics.ROBOT_DESCRIPTION, self._on_robot_description, qos.LATCHED_QOS)
        self._definition_sub = self.create_subscription(
            String, topics.PATH_DEFINITION, self._on_path_definition, qos.LATCHED_QOS)
        self._config_sub = self.create_subscription(
            String, topics.EXPERIMENT_CONFIG, self._on_experiment_config, qos.LATCHED_QOS)
        if self._inputs is None:
            self._setpoint_sub = self.create_subscription(
                JointTrajectory, topics.SETPOINT, self._on_setpoint, qos.WINDOW_QOS)
            self._state_sub = self.create_subscription(
                JointState, topics.JOINT_STATES, self._on_joint_state_cdr, qos.LATEST_QOS,
                raw=True)
        else:
            # What the pairing steps on, taken in this order at each wake-up: the setpoints
            # (a window sent right before its state is in before the state), the state, then
            # /clock (robot_sim publishes the state before the tick of the same step).
            self._setpoint_sub = self._inputs.subscribe(
                JointTrajectory, topics.SETPOINT, qos.WINDOW_QOS,
                lambda data: self._on_setpoint(deserialize_message(data, JointTrajectory)))
            self._state_sub = self._inputs.subscribe(JointState, topics.JOINT_STATES,
                                                     qos.LATEST_QOS, self._on_joint_state_cdr)
        # The one /clock subscription (the guard sees every tick; it drives the node clock).
        self._sim_clock = GuardedSimClock(
            self, self._control_hz, config.rates.clock_period_steps, self._on_clock,
            self._inputs)
        self._diagnostics = DiagnosticsTimer(self, 'controller',
                                             parameters['diagnostics_period_s'], self._status)
        settings = ', '.join(f'{key}={value}' for key, value in config.values.items()
                             if key in CONTROLLER_KEYS)
        self.get_logger().info(
            f'controller {config.controller.type} at {self._control_hz} Hz, '
            f'stale_state_s={stale_s} (sim time), use_sim_time='
            f'{self.get_parameter("use_sim_time").value}; settings: {settings}; waiting for '
            f'{self._definition_sub.topic_name}, {self._setpoint_sub.topic_name} and '
            f'{self._state_sub.topic_name} (taken by '
            f'{"a thread of the node" if self._inputs else "the executor"}); commanding '
            f'{self._command_pub.topic_name} as {self._origin!r}')
        if self._inputs is not None:
            self._inputs.start()

    @property
    def lock(self) -> threading.Lock:
        """Return the lock of the node's logic (held by every callback and by each take)."""
        return self._lock

    @property
    def pairing(self) -> ControllerPairing:
        """Return the lockstep pairing this node is the shell of."""
        return self._pairing

    @property
    def config(self) -> RunConfig:
        """Return the run settings in use (with the current gains)."""
        return self._pairing.config

    @property
    def stack(self) -> Optional[ControllerStack]:
        """Return the controller stack, or None before the first joint state after the path."""
        return self._pairing.stack

    @property
    def has_path(self) -> bool:
        """Tell whether a valid path definition arrived."""
        return self._pairing.geometry is not None

    @property
    def counters(self) -> dict[str, int]:
        """Return a copy of the counts named in COUNTERS."""
        return dict(self._pairing.counts)

    @property
    def buffer(self) -> SetpointBuffer:
        """Return the setpoint buffer: the windows received, sampled at each joint state."""
        return self._pairing.buffer

    @property
    def sim_time_ns(self) -> Optional[int]:
        """Return the guarded sim time (last accepted /clock tick, ns), None before one."""
        return self._sim_clock.time_ns

    @property
    def fault(self) -> Optional[str]:
        """Return why the node stopped commanding (a refused run configuration), or None."""
        return self._pairing.fault

    @property
    def answered_stamp_ns(self) -> int:
        """Return the stamp of the last joint state answered by a computed command (-1: none)."""
        return self._pairing.answered_ns

    # ------------------------------------------------------------------------- inputs

    @_locked
    def _on_path_definition(self, msg: String) -> None:
        pairing = self._pairing
        accepted = pairing.path_definition(
            msg.data, lambda text: reference_geometry(pairing.config, parse_path_definition(text)))
        self._log_notices()
        if not accepted:
            return
        curve, rotation, normal = pairing.geometry
        plane = 'not planar' if normal is None else f'plane normal {np.round(normal, 9).tolist()}'
        self.get_logger().info(f'path definition received: {type(curve).__name__}, u in '
                               f'[{curve.u_start}, {curve.u_end}], {plane}')
        try:
            loaded_s = load_compiled_code(pairing.config, curve, rotation, normal)
        except Sr4cError as error:  # the stack made at the first joint state will say so
            self.get_logger().warning(f'compiled code not loaded ahead: {error}')
            return
        self.get_logger().info(f'compiled code of the control step loaded in {loaded_s:.3f} s '
                               '(before the first joint state, not at it)')

    @_locked
    def _on_experiment_config(self, msg: String) -> None:
        reason = config_mismatch(msg.data, self._config_at_start, self.run_digest,
                                 'this controller')
        if reason is None:
            self.get_logger().info(f'experiment_config is this run (digest {self.run_digest})')
            return
        # not the run of the path and setpoints it would follow: never command it
        self.refusal = f'mixed configuration: {reason}'
        self._pairing.refuse(self.refusal)
        self._log_notices()
        self.get_logger().fatal(f'refusing to command: {reason}')
        self.context.try_shutdown()

    def _on_setpoint(self, msg: JointTrajectory) -> None:
        try:
            window = window_from_msg(msg)
        except MessageError as error:
            self._pairing.reject('rejected_setpoints', f'setpoint window rejected: {error}')
            self._log_notices()
            return
        self._answer(self._pairing.setpoint_window(window.stamps_ns, window.rows,
                                                   self._sim_clock.time_ns))

    @_locked
    def _on_robot_description(self, msg: String) -> None:
        if self._pairing.description is None:  # the first one is taken (latched), for good
            try:
                self._pairing.description = latched_description(
                    msg.data, self._pairing.config.robot.description)
            except Sr4cError as error:
                self.refusal = f'robot_description refused: {error}'
                self._pairing.refuse(self.refusal)
            self._log_notices()

    def _on_joint_state_cdr(self, data: bytes) -> None:
        """Take a serialized joint state: robot_sim's layout as bytes, anything else typed."""
        if self._pairing.description is None:
            self._pairing.counts['skipped_no_description'] += 1
            return
        parsed = self._state_reader.parse(data)
        if parsed is None or parsed[0].q is None:
            self._on_joint_state(deserialize_message(data, JointState))
            return
        arrays = parsed[0]
        self._answer(self._pairing.joint_state(arrays.stamp_ns, arrays.q, arrays.stamp_ns,
                                               self._sim_clock.time_ns))

    def _on_joint_state(self, msg: JointState) -> None:
        if self._pairing.description is None:
            self._pairing.counts['skipped_no_description'] += 1
            return
        try:
            arrays = arrays_from_joint_state(msg, self._pairing.description.joint_names)
        except MessageError as error:
            self._pairing.reject('rejected_joint_states', f'joint_states rejected: {error}')
            self._log_notices()
            return
        self._answer(self._pairing.joint_state(arrays.stamp_ns, arrays.q, msg.header.stamp,
                                               self._sim_clock.time_ns))

    def _on_clock(self, ns: int, tick: Tick) -> None:
        self._pairing.clock_tick(followed=tick not in REFUSED)
        if tick in REFUSED:
            now = self._sim_clock.time_ns
            self.get_logger().warning(
                f'/clock tick at {ns * 1e-9:.6f} s not followed ({tick}; the sim clock is at '
                f'{"none" if now is None else f"{now * 1e-9:.6f} s"}): a second /clock '
                'publisher or a jump of the clock', throttle_duration_sec=WARN_THROTTLE_S)

    # ------------------------------------------------------------------------- outputs

    def _subscribers_ready(self) -> bool:
        """Tell whether the recorder has matched the error topics and the command (+1)."""
        need = self._min_error_subscribers
        return ((self._tracking_every == 0
                 or self._tracking_pub.get_subscription_count() >= need)
                and self._contour_pub.get_subscription_count() >= need
                and self._command_pub.get_subscription_count() >= need + 1)

    def _answer(self, answer: Answer) -> None:
        """Publish what the pairing answered (the command first), then log its notices."""
        if answer.kind is Kind.REPEAT:
            if self._command:  # always: a repeat follows a command
                self._command_pub.publish(self._command)
        elif answer.kind is Kind.COMMAND:
            output, stamp = answer.output, answer.stamp
            stamp_ns = stamp if isinstance(stamp, int) else ns_from_time(stamp)
            self._command = self._command_writer.write(stamp_ns, effort=output.tau_nm)
            self._command_pub.publish(self._command)
            if answer.errors:
                if answer.tracking:
                    self._tracking_pub.publish(
                        self._tracking.write(stamp_ns, output.tracking_error_m))
                self._contour_pub.publish(
                    self._contour.write(stamp_ns, output.contour_components_m))
        self._log_notices()

    def _log_notices(self) -> None:
        """Log the pairing's notices; each kind of repeated one at most once a second."""
        logger = self.get_logger()
        for notice in self._pairing.take_notices():
            if notice.kind is not None:
                now = time.monotonic()
                if now - self._logged.get(notice.kind, -math.inf) < WARN_THROTTLE_S:
                    continue
                self._logged[notice.kind] = now
            # one call site per severity: rclpy's logger refuses a site whose severity changes
            if notice.level is Level.ERROR:
                logger.error(notice.text)
            elif notice.level is Level.WARNING:
                logger.warning(notice.text)
            else:
                logger.info(notice.text)

    @_locked
    def _status(self) -> Status:
        pairing = self._pairing
        text = state_text(pairing.fault, pairing.geometry is not None,
                          pairing.stack is not None, pairing.answered_ns, pairing.waiting_ns)
        self._readers.check()
        level, message, values = controller_status(
            pairing.counts, text, pairing.fault, pairing.buffer, pairing.answered_ns,
            self._sim_clock.time_ns, self._sim_clock.publishers_max,
            pairing.config.controller.type, self.run_digest)
        # path_ready: the robot, the path and its compiled step are in (the supervisor's gate)
        ready = pairing.geometry is not None and pairing.description is not None
        return level, message, {**values, **self._readers.values(), 'path_ready': ready}

    @_locked
    def _apply_config(self, config: RunConfig) -> None:
        self._pairing.apply_config(config)

    def destroy_node(self) -> None:
        """Stop the critical-inputs thread, then destroy the node."""
        if self._inputs is not None:
            self._inputs.stop()
            self._inputs = None
        super().destroy_node()

    def on_shutdown(self) -> None:
        """Give the readers of the last commands and errors a bounded time to have them."""
        if self._pairing.answered_ns >= 0 and self.context.ok():
            wait_for_acknowledgements(
                (self._command_pub, self._tracking_pub, self._contour_pub), ACK_TIMEOUT_S)


def main(args=None) -> int:
    """
    Run the controller node until SIGINT or SIGTERM.

    :param args: command line arguments; None for sys.argv.
    :return: exit code (0, or 2 for a refused configuration, also one found running: the
        trajectory node's experiment_config describes another run).
    """
    created: list[ControllerNode] = []

    def controller() -> ControllerNode:
        created.append(ControllerNode())
        return created[0]

    code = run_node(controller, args)
    if code == EXIT_OK and created and created[0].refusal is not None:
        return EXIT_BAD_CONFIGURATION
    return code


if __name__ == '__main__':
    raise SystemExit(main())
