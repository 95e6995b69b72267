"""
The per-step messages of a bag, by control step: one table per topic, messages converted.

Each per-step topic of the contract (:data:`STEP_TOPICS`) is read into a :class:`StepTable`
keyed by the control step k of each message's stamp t_k = k / rates.control_hz (a setpoint
window: every point's); repeats are counted and compared, off-grid stamps and malformed
messages counted and skipped. :mod:`sr4c_contour.analysis.bag_records` assembles the run's
record from these tables, :mod:`sr4c_contour.analysis.bag_lap` a lap's, and
:mod:`sr4c_contour.supervisor.bag_check` counts the steps of a bag with
:func:`message_stamps_ns`.
"""

import numpy as np

from sr4c_contour.analysis.errors import BagRecordError
from sr4c_contour.core.sim.step_time import NS_PER_S, step_index
from sr4c_contour.ros.conversions import (
    arrays_from_joint_state, MessageError, vector3_from_msg, window_from_msg)
from sr4c_contour.ros.topics import (
    CONTOUR_ERROR_LOCAL, JOINT_EFFORT_COMMAND, JOINT_NAMES, LOCAL_TASK_FRAME, SETPOINT,
    TRUE_JOINT_STATES)

STEP_TOPICS: tuple[str, ...] = (TRUE_JOINT_STATES, SETPOINT, CONTOUR_ERROR_LOCAL,
                                JOINT_EFFORT_COMMAND)
"""The per-step topics a complete step needs, in the contract's (unresolved) names."""


class StepTable:
    """Per-topic messages by step index: first message kept, repeats counted and compared."""

    def __init__(self, topic: str, control_hz: int) -> None:
        self.topic = topic
        self.control_hz = control_hz
        self.values: dict[int, tuple] = {}
        self.duplicates = 0
        self.conflicts: set[int] = set()
        self.off_grid = 0
        self.malformed = 0
        self.first_malformed = ''

    def add(self, stamp_ns: int, value: tuple) -> None:
        k = step_index(stamp_ns, self.control_hz)
        if k is None:
            self.off_grid += 1
            return
        if k in self.values:
            self.duplicates += 1
            if any(not np.array_equal(a, b) for a, b in zip(self.values[k], value)):
                self.conflicts.add(k)
            return
        self.values[k] = value


def convert_messages(table: StepTable, messages: list, convert) -> None:
    """
    Add every message of a topic to its table, converted; a malformed one is counted, skipped.

    A malformed command is one robot_sim refused (it never reached the arm), published by
    someone else: it must not make the run unanalysable (issue 25, item 5c).
    """
    for t_bag, msg in messages:
        try:
            entries = convert(msg)
        except MessageError as error:
            table.malformed += 1
            table.first_malformed = table.first_malformed or f'at bag time {t_bag} ns: {error}'
            continue
        for stamp, value in entries:
            table.add(stamp, value)


def position_entries(msg, names: tuple[str, ...] = JOINT_NAMES) -> list[tuple[int, tuple]]:
    """Return [(stamp, (q,))] of a JointState that must carry positions (of these joints)."""
    arrays = arrays_from_joint_state(msg, names, require=('position',))
    return [(arrays.stamp_ns, (arrays.q,))]


def _setpoint(msg) -> list[tuple[int, tuple]]:
    window = window_from_msg(msg)
    return [(stamp, (row[0:3], np.float64(row[3])))
            for stamp, row in zip(window.stamps_ns, window.rows)]


def _contour(msg) -> list[tuple[int, tuple]]:
    stamp, eps = vector3_from_msg(msg, expected_frame=LOCAL_TASK_FRAME)
    return [(stamp, (eps,))]


def effort_entries(msg, names: tuple[str, ...] = JOINT_NAMES) -> list[tuple[int, tuple]]:
    """Return [(stamp, (effort,))] of a JointState that must carry efforts (of these joints)."""
    arrays = arrays_from_joint_state(msg, names, require=('effort',))
    return [(arrays.stamp_ns, (arrays.effort,))]


STEP_CONVERTERS = {TRUE_JOINT_STATES: position_entries, SETPOINT: _setpoint,
                   CONTOUR_ERROR_LOCAL: _contour, JOINT_EFFORT_COMMAND: effort_entries}
"""Per-step topic -> the converter of its messages to [(stamp_ns, values)]."""


def message_stamps_ns(topic: str, msg) -> list[int]:
    """
    Return the sim times a per-step message is for (a setpoint window: every point's).

    :param topic: the contract name of the topic (unresolved, e.g. 'setpoint').
    :param msg: the message, from either bag reader.
    :return: integer ns stamps.
    :raises BagRecordError: for a malformed setpoint window.
    """
    if topic != SETPOINT:
        return [int(msg.header.stamp.sec) * NS_PER_S + int(msg.header.stamp.nanosec)]
    try:
        return window_from_msg(msg).stamps_ns
    except MessageError as error:
        raise BagRecordError(f'{topic}: {error}') from None
