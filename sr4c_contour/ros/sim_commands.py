"""
robot_sim's torque commands: taken as CDR bytes, checked, counted when refused.

The controller's layout (the arm's joint names in order, efforts, every value finite) is
parsed from its bytes (:class:`~sr4c_contour.ros.conversions.JointStateCdrReader`); anything
else is deserialized and checked by
:func:`~sr4c_contour.ros.conversions.effort_from_command`, which accepts it or refuses it
exactly as before (the reason counted by
:func:`~sr4c_contour.ros.conversions.command_rejection`, the first refusal logged).
"""

from typing import Callable, NamedTuple, Optional

import numpy as np
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from sr4c_contour.ros.conversions import (
    command_rejection, effort_from_command, JointStateCdrReader, MessageError, ns_from_time)


class Command(NamedTuple):
    """
    A received command: who sent it, and how to get its torques and stamp once admitted.

    :param frame_id: its origin (``header.frame_id``).
    :param torque: returns the checked torques, or None after counting a refusal.
    :param stamp_ns: returns its stamp in ns.
    """

    frame_id: str
    torque: Callable[[], Optional[np.ndarray]]
    stamp_ns: Callable[[], int]


class CommandIntake:
    """
    Turn serialized commands into :class:`Command` (module docstring).

    :param names: the arm's joints, in the order of the torque vector.
    :param reject: counts a refusal (its CommandRejection).
    :param logger: the node's logger.
    :param step: returns the index of the current step (for the log line).
    """

    def __init__(self, names, reject: Callable, logger, step: Callable[[], int]) -> None:
        """Prepare the reader of the controller's layout."""
        self._names = list(names)
        self._reader = JointStateCdrReader(names)
        self._reject = reject
        self._logger = logger
        self._step = step
        self._rejection_logged = False

    def take(self, data: bytes) -> Command:
        """Return the command in these bytes (parsed from them, or deserialized)."""
        parsed = self._reader.parse(data)
        if parsed is not None and parsed[0].effort is not None:
            arrays, frame_id = parsed
            return Command(frame_id, lambda: self._accepted(arrays.effort),
                           lambda: arrays.stamp_ns)
        msg = deserialize_message(data, JointState)
        return Command(msg.header.frame_id, lambda: self._checked(msg),
                       lambda: ns_from_time(msg.header.stamp))

    def _accepted(self, tau: np.ndarray) -> np.ndarray:
        self._rejection_logged = False
        return tau

    def _checked(self, msg: JointState) -> Optional[np.ndarray]:
        """Return the validated torques of a command, or None after counting a rejection."""
        try:
            tau = effort_from_command(msg, self._names)
        except MessageError as error:
            reason = command_rejection(msg, self._names)
            self._reject(reason)
            if not self._rejection_logged:
                self._rejection_logged = True
                self._logger.warning(
                    f'rejected joint_effort_command at step {self._step()} ({reason}): '
                    f'{error}; further rejections until the next valid command are only '
                    'counted')
            return None
        return self._accepted(tau)
