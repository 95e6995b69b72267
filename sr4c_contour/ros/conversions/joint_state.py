"""sensor_msgs/JointState: joint states and torque commands, ordered by joint name."""

from array import array
from dataclasses import dataclass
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
    fields = [array('d') if values is None else _double_array(field, values, names)
              for field, values in zip(_JOINT_FIELDS, (q, v, effort))]
    time = _stamp(stamp)
    msg = JointState() if msg is None else msg
    msg.header.stamp = time
    msg.header.frame_id = frame_id
    msg.name = list(names)
    msg.position, msg.velocity, msg.effort = fields
    return msg


def _double_array(what: str, values, labels: Sequence[str]) -> array:
    """Return values as array('d') after checking length and finiteness (fast for ndarrays)."""
    if isinstance(values, np.ndarray) and values.dtype == np.float64 and values.ndim == 1 \
            and values.shape[0] == len(labels) and np.isfinite(values).all():
        return array('d', values.tobytes())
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
