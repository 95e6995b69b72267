"""
The controller's side of the lockstep protocol (doc/node_graph.md) as plain code: no rclpy.

:class:`ControllerPairing` pairs each joint state with the setpoint of its stamp and answers
it at most once; the controller node feeds it what arrives (the path definition, setpoint
windows, joint states, each with the guarded sim time) and publishes what it returns
(:class:`Answer`), logging its :class:`Notice` entries. It is the robot_sim protocol's
(:class:`~sr4c_contour.core.sim.protocol.StepProtocol`) counterpart, and what it does with
every input is counted (:data:`COUNTERS`).

The rules:

- no command before a path definition, a setpoint and a joint state. The controller stack is
  created at the first fresh joint state after the path definition, with q0 = that
  measurement; a changed path definition after that is refused (the stack's frame and
  integral belong to the first).
- a joint state is sampled in the setpoint buffer at its stamp and answered once: the stack
  steps, and the command is :attr:`Answer.COMMAND`. A joint state that repeats the answered
  stamp (robot_sim re-publishes step 0 at start-up, or a command was lost) gets the cached
  command again (:attr:`Answer.REPEAT`), without stepping the stack; older stamps are ignored.
- a joint state more than ``stale_state_ns`` behind the sim clock is not answered.
- a joint state whose stamp is beyond the last buffered setpoint (before the first window, at
  start-up, or when the trajectory node is behind) is held until a window covering it arrives,
  and answered then; a later joint state replaces it. A wait after the first window is counted
  (``waited_for_setpoint``, once per state) and makes the diagnostics WARN. The simulator
  bounds the wait: in lockstep a descheduled trajectory node only pauses the run (the step
  waits, as every lockstep step waits for its command), up to robot_sim's
  ``command_timeout_s`` of wall time; in real time the command held gets older than
  ``max_command_age_s`` first. Either ends in robot_sim's safe state; the last setpoint is
  never held. A stamp before the first buffered point is counted and not answered.
- with a subscriber gate (``subscribers_ready``), the first command waits until the recorder
  has matched (the simulator re-publishes step 0 meanwhile), so the bag has every step.
- a controller error, a non-finite torque: no command (the simulator times out into its safe
  state); non-finite errors after a finite torque: the command goes out, the errors do not.
"""

from dataclasses import dataclass
import enum
from fractions import Fraction
from typing import Any, Callable, Optional

import numpy as np

from sr4c_contour.core.checks import all_finite, labelled_non_finite
from sr4c_contour.core.control.references import ControlOutput
from sr4c_contour.core.errors import Sr4cError
from sr4c_contour.core.experiment.controller_stack import ControllerStack
from sr4c_contour.core.experiment.run_config import RunConfig
from sr4c_contour.core.experiment.setpoint_window import (
    BeforeWindowError, SetpointBuffer, SetpointWindowError, WindowRanOutError)
from sr4c_contour.core.robot.description import RobotDescription
from sr4c_contour.core.sim.step_time import NS_PER_S, step_index

COUNTERS = (
    'commands_sent',            # stack stepped, command published
    'duplicates_answered',      # cached command re-sent for a repeated joint-state stamp
    'stale_states',             # joint state older than stale_state_s on the sim clock
    'skipped_no_path',          # fresh joint state before any path definition
    'skipped_no_setpoint',      # joint state superseded before the first setpoint window came
    'old_inputs',               # joint state or setpoint older than the one held / answered
    'rejected_joint_states',    # a joint state that breaks the contract
    'rejected_setpoints',       # a setpoint window that breaks the contract
    'setpoint_windows',         # setpoint windows buffered
    'waited_for_setpoint',      # a joint state beyond the last buffered setpoint, held
    'before_window',            # a joint state before the first buffered setpoint
    'rejected_path_definitions',  # invalid YAML/path, or a changed path while controlling
    'controller_errors',        # the stack raised, or returned a non-finite torque
    'waiting_for_subscribers',  # first command held back until a recorder has matched
    'clock_jumps',              # /clock ticks not followed (jump forward/back, off the grid)
    'clock_ticks',              # /clock ticks taken, of every kind
    'skipped_no_description',   # joint state before the robot_description (the node's)
)
"""What the pairing counts, in the order of the diagnostics."""

Geometry = tuple[Any, np.ndarray, Optional[np.ndarray]]
"""What the controller needs of the path: (curve, tool rotation, plane normal or None)."""


class Level(enum.Enum):
    """How loud a notice is."""

    INFO = 'info'
    WARNING = 'warning'
    ERROR = 'error'


@dataclass(frozen=True)
class Notice:
    """
    Something the node logs.

    :param level: how loud.
    :param text: the message.
    :param kind: what it is about when repeats are expected (the node rate-limits each kind
        on its own); None for a notice that is logged every time.
    """

    level: Level
    text: str
    kind: Optional[str] = None


class Kind(enum.Enum):
    """What the node publishes for an input."""

    NOTHING = 'nothing'
    COMMAND = 'command'    # a new command (and, when finite, the errors)
    REPEAT = 'repeat'      # the cached command of the answered stamp, again


@dataclass(frozen=True)
class Answer:
    """
    What to publish for an input.

    :param kind: nothing, a new command, or the cached one again.
    :param stamp: the joint state's own stamp object (for the messages), with COMMAND.
    :param output: the stack's output, with COMMAND.
    :param errors: publish the errors (finite), with COMMAND.
    :param tracking: publish the tracking error of this step (``tracking_error_every_steps``).
    """

    kind: Kind
    stamp: Any = None
    output: Optional[ControlOutput] = None
    errors: bool = False
    tracking: bool = False


NOTHING = Answer(Kind.NOTHING)
REPEAT = Answer(Kind.REPEAT)


@dataclass(frozen=True)
class HeldState:
    """A joint state waiting for its setpoint: stamp (ns), q, the message's stamp object."""

    ns: int
    q: np.ndarray
    stamp: Any


class ControllerPairing:
    """
    The controller's lockstep pairing (see the module docstring).

    :param config: the run (the stack's configuration; its control rate).
    :param stale_state_s: a joint state this far behind the sim clock is not answered, s.
    :param tracking_every: tracking errors for the steps k with k % N == 0 (1: every step,
        0: never).
    :param subscribers_ready: None, or tells whether the recorder has matched (checked until
        the first command).
    """

    def __init__(self, config: RunConfig, stale_state_s: float, tracking_every: int = 1,
                 subscribers_ready: Optional[Callable[[], bool]] = None) -> None:
        """Start without a path, a setpoint or a joint state."""
        self.config = config
        self._control_hz = config.rates.control_hz
        self._stale_s = stale_state_s
        # the nearest integer ns, without intermediate float error
        self._stale_ns = round(Fraction(float(stale_state_s)) * NS_PER_S)
        self._tracking_every = int(tracking_every)
        self._subscribers_ready = subscribers_ready
        self.buffer = SetpointBuffer(self._control_hz)
        self.counts = dict.fromkeys(COUNTERS, 0)
        self.geometry: Optional[Geometry] = None
        self.stack: Optional[ControllerStack] = None
        #: The arm of the controller's model (the node's latched robot_description); None:
        #: the run's.
        self.description: Optional[RobotDescription] = None
        self.fault: Optional[str] = None
        self.answered_ns = -1
        self.held: Optional[HeldState] = None
        self._waited_ns: Optional[int] = None  # the last stamp counted as waited_for_setpoint
        self._definition_text: Optional[str] = None
        self._notices: list[Notice] = []

    @property
    def waiting_ns(self) -> Optional[int]:
        """Return the stamp of the held joint state that waits beyond the buffer, or None."""
        held = self.held
        return held.ns if held is not None and held.ns == self._waited_ns else None

    def take_notices(self) -> list[Notice]:
        """
        Return the notices since the last call, and forget them.

        :return: the notices, oldest first.
        """
        notices, self._notices = self._notices, []
        return notices

    def _notice(self, level: Level, text: str, kind: Optional[str] = None) -> None:
        self._notices.append(Notice(level, text, kind))

    # ------------------------------------------------------------------------- settings

    def apply_config(self, config: RunConfig) -> None:
        """
        Take a configuration with new gains; the stack (if any) rebuilds its gains first.

        :param config: the run with the new gains.
        :raises Sr4cError: when the law refuses them (nothing changes).
        """
        if self.stack is not None:
            self.stack.update_gains(config)
        self.config = config

    # ------------------------------------------------------------------------- inputs

    def path_definition(self, text: str, geometry_of: Callable[[str], Geometry]) -> bool:
        """
        Take a path definition (the text of the latched message).

        :param text: the definition's YAML.
        :param geometry_of: turns it into (curve, rotation, normal); raises Sr4cError.
        :return: True when it is a new, accepted definition (the first).
        """
        if text == self._definition_text:
            return False
        if self.stack is not None:
            self.counts['rejected_path_definitions'] += 1
            self._notice(Level.ERROR, 'path_definition changed while controlling: ignored (the '
                         'controller keeps the first path; restart it for a new one)')
            return False
        try:
            geometry = geometry_of(text)
        except Sr4cError as error:
            self.counts['rejected_path_definitions'] += 1
            self._notice(Level.ERROR, f'path_definition rejected: {error}')
            return False
        self.geometry, self._definition_text = geometry, text
        return True

    def reject(self, counter: str, text: str) -> None:
        """
        Count an input the message layer refused (``rejected_joint_states``, ...).

        :param counter: the counter, one of :data:`COUNTERS`.
        :param text: why, for the log (throttled).
        """
        self.counts[counter] += 1
        self._notice(Level.WARNING, text, counter)

    def setpoint_window(self, stamps_ns: Any, rows: Any, now_ns: Optional[int]) -> Answer:
        """
        Buffer a window of setpoints; answer a joint state that waited for the first one.

        :param stamps_ns: the points' stamps, ns.
        :param rows: the points (the buffer's row layout).
        :param now_ns: the guarded sim time, ns (None before a tick).
        :return: what to publish.
        """
        try:
            self.buffer.insert(stamps_ns, rows)
        except SetpointWindowError as error:
            self.reject('rejected_setpoints', f'setpoint window rejected: {error}')
            return NOTHING
        self.counts['setpoint_windows'] += 1
        held = self.held
        if held is not None and held.ns != self.answered_ns and not self._is_stale(held.ns,
                                                                                   now_ns):
            return self._step()  # a joint state that waited for the first window (start-up)
        return NOTHING

    def joint_state(self, stamp_ns: int, q: np.ndarray, stamp: Any,
                    now_ns: Optional[int]) -> Answer:
        """
        Take a measured joint state: answer it, repeat the answer, hold it or drop it.

        :param stamp_ns: its stamp, ns.
        :param q: the measured joint positions (finite: the message layer checked them).
        :param stamp: the message's stamp object, handed back with the answer.
        :param now_ns: the guarded sim time, ns (None before a tick).
        :return: what to publish.
        """
        if self.fault is not None:
            return NOTHING  # no command after a fault (diagnostics report it)
        if stamp_ns == self.answered_ns:
            self.counts['duplicates_answered'] += 1
            return REPEAT
        held = self.held
        if stamp_ns < self.answered_ns or (held is not None and stamp_ns < held.ns):
            self.counts['old_inputs'] += 1
            return NOTHING
        if self._is_stale(stamp_ns, now_ns):
            return NOTHING
        if self.geometry is None:
            self.counts['skipped_no_path'] += 1
            return NOTHING
        if held is not None and held.ns != stamp_ns:
            self.counts['skipped_no_setpoint'] += 1
        if self.stack is None:
            self._create_stack(q, stamp_ns)
        self.held = HeldState(stamp_ns, q, stamp)
        return self._step()

    def clock_tick(self, followed: bool) -> None:
        """
        Count a /clock tick, and a tick that was not followed.

        :param followed: whether the clock guard followed it.
        """
        self.counts['clock_ticks'] += 1
        if not followed:
            self.counts['clock_jumps'] += 1

    def refuse(self, reason: str) -> None:
        """
        Stop commanding for good: the run is not the one this controller was configured for.

        :param reason: why (the fault the diagnostics report).
        """
        self.held = None
        self.fault = reason
        self._notice(Level.ERROR, f'refusing to command: {reason}')

    # ------------------------------------------------------------------------- the step

    def _is_stale(self, ns: int, now_ns: Optional[int]) -> bool:
        """Tell (and count, and drop a held state) when stamp ns is too old for a command."""
        if now_ns is None or now_ns - ns <= self._stale_ns:
            return False
        self.counts['stale_states'] += 1
        if self.held is not None and self.held.ns == ns:
            self.held = None
        self._notice(Level.WARNING,
                     f'joint state stamped {ns * 1e-9:.6f} s is {(now_ns - ns) * 1e-9:.6f} s '
                     f'behind the clock (> stale_state_s = {self._stale_s} s): not '
                     'commanding', 'stale_states')
        return True

    def _create_stack(self, q0: np.ndarray, ns: int) -> None:
        curve, rotation, normal = self.geometry
        self.stack = ControllerStack(self.config, curve, rotation, normal, q0,
                                     self.description)
        self._notice(Level.INFO, f'controller stack created at t = {ns * 1e-9:.6f} s from the '
                     f'first joint state, q0 = {np.round(q0, 6).tolist()} rad')

    def _subscribers_missing(self) -> bool:
        """Tell whether the first command must wait for a recorder to match (counted)."""
        if self._subscribers_ready is None or self.answered_ns >= 0:
            return False
        if self._subscribers_ready():
            return False
        self.counts['waiting_for_subscribers'] += 1
        self.held = None  # the simulator re-publishes step 0 until it is answered
        self._notice(Level.INFO, 'first command held back until the recorder has matched',
                     'waiting_for_subscribers')
        return True

    def _step(self) -> Answer:
        """Step the stack on the held joint state and the buffer's setpoint at its stamp."""
        if self.fault is not None or self._subscribers_missing():
            return NOTHING
        held = self.held
        try:
            sample = self.buffer.sample(held.ns)
        except WindowRanOutError as error:
            # the state waits for the window that covers it (at start-up for the first one)
            if self.counts['setpoint_windows'] > 0 and self._waited_ns != held.ns:
                self._waited_ns = held.ns
                self.counts['waited_for_setpoint'] += 1
                self._notice(Level.WARNING, f'joint state t = {held.ns * 1e-9:.6f} s waits for '
                             f'its setpoint ({error}): the trajectory node is behind',
                             'waited_for_setpoint')
            return NOTHING
        except BeforeWindowError as error:
            self.counts['before_window'] += 1
            self.held = None
            self._notice(Level.WARNING, f'no command for t = {held.ns * 1e-9:.6f} s: {error}',
                         'before_window')
            return NOTHING
        try:
            output = self.stack.step(held.q, sample)
        except Sr4cError as error:
            return self._fail(held.ns, f'the controller raised: {error}')
        if not all_finite(output.tau_nm):
            names = self.config.robot.joint_names
            return self._fail(held.ns, 'non-finite torque: effort is not finite at '
                              f'{labelled_non_finite(output.tau_nm, names)}')
        self.answered_ns = held.ns
        self.held = None
        self.counts['commands_sent'] += 1
        errors = all_finite(output.tracking_error_m) and all_finite(output.contour_components_m)
        if not errors:
            self._fail(held.ns, 'the command went out, but the errors are not finite: '
                       f'{output.tracking_error_m.tolist()}, '
                       f'{output.contour_components_m.tolist()}')
        return Answer(Kind.COMMAND, held.stamp, output, errors, self._tracking(held.ns))

    def _tracking(self, ns: int) -> bool:
        """Tell whether the step stamped ns gets a tracking_error (tracking_error_every_steps)."""
        every = self._tracking_every
        if every <= 1:
            return every == 1
        k = step_index(ns, self._control_hz)
        return k is not None and k % every == 0

    def _fail(self, ns: int, reason: str) -> Answer:
        self.counts['controller_errors'] += 1
        self.held = None
        self._notice(Level.ERROR, f'no command for t = {ns * 1e-9:.6f} s: {reason}',
                     'controller_errors')
        return NOTHING
