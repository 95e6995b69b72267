"""sensor_msgs/JointState: joint states and torque commands, ordered by joint name."""

from array import array
from dataclasses import dataclass
import enum
import math
from typing import Optional, Sequence

import numpy as np
from sensor_msgs.msg import JointState
from sr4c_contour.ros.conversions.base import (
    _check_names, _finite_vector, _stamp, MessageError, ns_from_time, Stamp)


@dataclass(frozen=True)
class JointStateArrays:
    """
    The content of a JointState, ordered as the expected names.

    :param stamp_ns: header.stamp in ns.
    :param q: positions (rad), or None when the message has none.
    :param v: velocities (rad/s), or None when the message has none.
    :param effort: efforts (N m), or None when the message has none.
    """

    stamp_ns: int
    q: Optional[np.ndarray]
    v: Optional[np.ndarray]
    effort: Optional[np.ndarray]


_JOINT_FIELDS = ('position', 'velocity', 'effort')


def joint_state_msg(names: Sequence[str], q=None, v=None, effort=None, *, stamp: Stamp,
                    frame_id: str = '', msg: Optional[JointState] = None) -> JointState:
    """
    Build a sensor_msgs/JointState (or refill ``msg``); fields given as None stay empty.

    Everything is checked before ``msg`` is touched, so a refused call leaves it as it was.
    Publishing serialises at once, so a node may refill one message object every cycle.

    :param names: joint names, unique.
    :param q: positions (rad), one per name, or None.
    :param v: velocities (rad/s), one per name, or None.
    :param effort: efforts (N m), one per name, or None.
    :param stamp: header.stamp, Time or integer ns.
    :param frame_id: header.frame_id.
    :param msg: a message to refill instead of creating one.
    :return: the message.
    :raises MessageError: on duplicate names, a wrong length, or a non-finite value.
    """
    names = _check_names('joint names', names)
    position = array('d') if q is None else _double_array('position', q, names)
    velocity = array('d') if v is None else _double_array('velocity', v, names)
    efforts = array('d') if effort is None else _double_array('effort', effort, names)
    time = _stamp(stamp)
    msg = JointState() if msg is None else msg
    msg.header.stamp = time
    msg.header.frame_id = frame_id
    if msg.name != list(names):  # a refill keeps its names
        msg.name = list(names)
    msg.position, msg.velocity, msg.effort = position, velocity, efforts
    return msg


def _double_array(what: str, values, labels: Sequence[str]) -> array:
    """Return values as array('d') after checking length and finiteness (fast for ndarrays)."""
    if type(values) is np.ndarray and values.dtype == np.float64 and values.ndim == 1 \
            and values.shape[0] == len(labels):
        out = array('d', values.tobytes())
        # math.isfinite over a handful of floats costs a tenth of np.isfinite's call overhead
        if all(map(math.isfinite, out)):
            return out
    return array('d', _finite_vector(what, values, len(labels), labels).tobytes())


def arrays_from_joint_state(msg: JointState, expected_names: Sequence[str], *,
                            require: Sequence[str] = ('position',)) -> JointStateArrays:
    """
    Validate a JointState against the expected joints and return its arrays in that order.

    The message may list the joints in any order; each non-empty field must have one value per
    name. Fields named in ``require`` must be present.

    :param msg: the message (or a rosbags / mcap_ros2 equivalent).
    :param expected_names: the joints wanted, in the order of the returned arrays.
    :param require: which of 'position', 'velocity', 'effort' must be non-empty.
    :return: the arrays and the stamp.
    :raises MessageError: for duplicate, unknown or missing names, a field of the wrong
        length, a missing required field, or a NaN/inf value.
    """
    expected = _check_names('expected joint names', expected_names)
    if require == ('position',):
        arrays = _measured_positions(msg, expected)
        if arrays is not None:
            return arrays
    names = _check_names('JointState.name', msg.name)
    unknown = [n for n in names if n not in expected]
    if unknown:
        raise MessageError(f'JointState has unknown joint names {unknown}, expected '
                           f'{list(expected)}')
    missing = [n for n in expected if n not in names]
    if missing:
        raise MessageError(f'JointState lacks joints {missing}, expected {list(expected)}')
    for field in require:
        if field not in _JOINT_FIELDS:
            raise MessageError(f'cannot require field {field!r}, expected one of '
                               f'{_JOINT_FIELDS}')
    order = [names.index(n) for n in expected]
    out = {}
    for field in _JOINT_FIELDS:
        values = getattr(msg, field)
        if len(values) == 0 and field not in require:
            out[field] = None
            continue
        array = _finite_vector(f'JointState.{field}', values, len(names), names)
        out[field] = array[order]
    return JointStateArrays(stamp_ns=ns_from_time(msg.header.stamp), q=out['position'],
                            v=out['velocity'], effort=out['effort'])


def _measured_positions(msg: JointState, expected: tuple[str, ...]):
    """
    Return the arrays of a joint state laid out as robot_sim sends it, else None.

    The layout: the expected names (checked, unique) in their order, positions only (rclpy's
    array('d')), all finite. It costs a tenth of the general path, which checks everything
    else and returns the same arrays (tested); None hands the message to it.
    """
    position = msg.position
    if (type(position) is not array or len(position) != len(expected) or msg.velocity
            or msg.effort or not all(map(math.isfinite, position))
            or tuple(msg.name) != expected):
        return None
    return JointStateArrays(stamp_ns=ns_from_time(msg.header.stamp),
                            q=np.array(position, dtype=np.float64), v=None, effort=None)


def effort_from_command(msg: JointState, expected_names: Sequence[str]) -> np.ndarray:
    """
    Return the validated efforts of a torque command, in the order of the expected names.

    The layout the controller sends (the expected names in order, efforts only, all finite)
    takes a fast path without copies; anything else is checked by
    :func:`arrays_from_joint_state` (``require=('effort',)``).

    :param msg: the command.
    :param expected_names: the joints wanted (a list is compared as it is on the fast path).
    :return: the efforts (N m); on the fast path a read-only view of the message's buffer.
    :raises MessageError: as :func:`arrays_from_joint_state`.
    """
    names = expected_names if isinstance(expected_names, list) else list(expected_names)
    effort = msg.effort
    if (len(effort) == len(names) and not msg.position and not msg.velocity
            and msg.name == names):
        tau = np.frombuffer(effort, dtype=np.float64)
        if np.isfinite(tau).all():
            return tau
    return arrays_from_joint_state(msg, names, require=('effort',)).effort


class CommandRejection(enum.StrEnum):
    """Why a torque command fails :func:`arrays_from_joint_state` (a closed set, for counters)."""

    DUPLICATE_NAMES = 'duplicate_names'
    UNKNOWN_NAMES = 'unknown_names'
    MISSING_NAMES = 'missing_names'
    WRONG_LENGTH = 'wrong_length'
    NON_FINITE = 'non_finite'
    MALFORMED = 'malformed'


def command_rejection(msg: JointState, expected_names: Sequence[str]) -> CommandRejection:
    """
    Classify why a command that :func:`arrays_from_joint_state` refused was refused.

    :param msg: the refused command (``require=('effort',)``).
    :param expected_names: the joints a command must name.
    :return: the first defect found, in the order of the members of :class:`CommandRejection`;
        MALFORMED when the defect is none of the others.
    """
    names = [str(n) for n in msg.name]
    expected = set(expected_names)
    if len(set(names)) != len(names):
        return CommandRejection.DUPLICATE_NAMES
    if set(names) - expected:
        return CommandRejection.UNKNOWN_NAMES
    if expected - set(names):
        return CommandRejection.MISSING_NAMES
    try:
        fields = [np.asarray(getattr(msg, f), dtype=np.float64) for f in _JOINT_FIELDS]
    except (TypeError, ValueError):
        return CommandRejection.MALFORMED
    if any(a.ndim != 1 for a in fields):
        return CommandRejection.MALFORMED
    if len(fields[2]) != len(names) or any(0 < len(a) != len(names) for a in fields[:2]):
        return CommandRejection.WRONG_LENGTH
    if not all(np.isfinite(a).all() for a in fields):
        return CommandRejection.NON_FINITE
    return CommandRejection.MALFORMED
