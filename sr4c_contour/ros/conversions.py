"""
Numpy <-> ROS message helpers for the topic contract, with strict validation of what comes in.

Everything here is SI (m, rad, s, N m). Incoming messages are checked for the contract's names,
lengths and finite values; a violation raises :class:`MessageError` naming the field, the joint
and what was expected. Times are exact integers of nanoseconds (float seconds from a parameter
are rounded to the nearest one by :func:`ns_from_sec`).

This module is the only place where the package builds or parses a message: nodes, analysis
and tests use its builders (which can refill one message object per cycle) and parsers.
"""

from array import array
from dataclasses import dataclass
from fractions import Fraction
import math
from typing import Any, Mapping, Optional, Sequence, Union

from builtin_interfaces.msg import Duration, Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, Vector3Stamped
from nav_msgs.msg import Path
import numpy as np
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from sr4c_contour.core.errors import format_value, Sr4cError
from sr4c_contour.core.experiment.scenario import make_run_config, RunConfig, ScenarioError
from sr4c_contour.ros.topics import BASE_FRAME, SETPOINT_NAMES
from std_msgs.msg import Bool, String
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
import yaml

NS_PER_S = 1_000_000_000
_MAX_TIME_NS = (2**31 - 1) * NS_PER_S + NS_PER_S - 1  # builtin_interfaces/Time.sec is int32

Stamp = Union[Time, int]
"""A stamp argument: a builtin_interfaces/Time or an integer number of nanoseconds."""


class MessageError(Sr4cError):
    """A message, or an array meant for one, that does not satisfy the topic contract."""


# ---------------------------------------------------------------------------------------------
# time
# ---------------------------------------------------------------------------------------------

def time_from_ns(ns: int) -> Time:
    """
    Convert integer nanoseconds to builtin_interfaces/Time, exactly.

    :param ns: nanoseconds since the clock's epoch, 0 <= ns < 2**31 s.
    :return: the Time message.
    :raises MessageError: if ns is not an integer or out of range.
    """
    if isinstance(ns, bool) or not isinstance(ns, (int, np.integer)):
        raise MessageError(f'time in ns must be an integer, got {format_value(ns)} '
                           f'({type(ns).__name__})')
    ns = int(ns)
    if not 0 <= ns <= _MAX_TIME_NS:
        raise MessageError(f'time {ns} ns is outside builtin_interfaces/Time, expected '
                           f'0 <= ns <= {_MAX_TIME_NS}')
    sec, nanosec = divmod(ns, NS_PER_S)
    return Time(sec=sec, nanosec=nanosec)


def ns_from_time(stamp: Time) -> int:
    """
    Convert builtin_interfaces/Time (or anything with sec and nanosec) to integer nanoseconds.

    :param stamp: the Time; also accepts the equivalent classes of rosbags and mcap_ros2.
    :return: nanoseconds.
    :raises MessageError: if nanosec is not in [0, 1e9).
    """
    sec, nanosec = int(stamp.sec), int(stamp.nanosec)
    if not 0 <= nanosec < NS_PER_S:
        raise MessageError(f'Time.nanosec = {nanosec} is not in [0, {NS_PER_S})')
    return sec * NS_PER_S + nanosec


def ns_from_sec(seconds: float) -> int:
    """
    Round float seconds to the nearest integer nanosecond, without intermediate float error.

    :param seconds: finite time in seconds.
    :return: nanoseconds (ties round to even).
    :raises MessageError: if seconds is not finite.
    """
    if not np.isfinite(seconds):
        raise MessageError(f'time {format_value(seconds)} s is not finite')
    return round(Fraction(float(seconds)) * NS_PER_S)


def _stamp(stamp: Stamp) -> Time:
    if isinstance(stamp, Time):
        return stamp
    return time_from_ns(stamp)


def clock_msg(stamp: Stamp, *, msg: Optional[Clock] = None) -> Clock:
    """
    Build a rosgraph_msgs/Clock (or refill ``msg``).

    :param stamp: the simulation time, Time or integer ns.
    :param msg: a message to refill instead of creating one (untouched if the call fails).
    :return: the Clock message.
    :raises MessageError: if the stamp is invalid.
    """
    time = _stamp(stamp)
    msg = Clock() if msg is None else msg
    msg.clock = time
    return msg


# ---------------------------------------------------------------------------------------------
# arrays
# ---------------------------------------------------------------------------------------------

def _finite_vector(what: str, values, length: Optional[int] = None,
                   labels: Optional[Sequence[str]] = None) -> np.ndarray:
    """Return values as a float64 1-D array after checking its length and finiteness."""
    try:
        array = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise MessageError(f'{what} is not numeric: {error}') from None
    if array.ndim != 1:
        raise MessageError(f'{what} must be 1-D, got shape {array.shape}')
    if length is not None and array.shape[0] != length:
        raise MessageError(f'{what} has {array.shape[0]} values, expected {length}')
    bad = np.flatnonzero(~np.isfinite(array))
    if bad.size:
        i = int(bad[0])
        label = labels[i] if labels is not None and i < len(labels) else f'index {i}'
        raise MessageError(f'{what} is not finite at {label}: {format_value(array[i])}')
    return array


def _check_names(what: str, names: Sequence[str]) -> tuple[str, ...]:
    names = tuple(str(n) for n in names)
    seen: set[str] = set()
    for name in names:
        if name in seen:
            raise MessageError(f'{what} has the duplicate name {name!r}')
        seen.add(name)
    return names


# ---------------------------------------------------------------------------------------------
# sensor_msgs/JointState
# ---------------------------------------------------------------------------------------------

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


# ---------------------------------------------------------------------------------------------
# trajectory_msgs/JointTrajectory setpoint
# ---------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class SetpointArrays:
    """
    A task-space setpoint: desired TCP position and path parameter with their derivatives.

    :param stamp_ns: sim time the setpoint is for, ns.
    :param p: desired TCP position in base_link (m), shape (3,).
    :param v: its velocity (m/s), shape (3,).
    :param a: its acceleration (m/s^2), shape (3,).
    :param u: path parameter.
    :param du: du/dt (1/s).
    :param ddu: d2u/dt2 (1/s^2).
    """

    stamp_ns: int
    p: np.ndarray
    v: np.ndarray
    a: np.ndarray
    u: float
    du: float
    ddu: float


def _setpoint_row(what: str, xyz, scalar: float) -> list[float]:
    """Return [x, y, z, scalar] after checking there are 3 + 1 finite values."""
    try:
        row = [float(x) for x in xyz] + [float(scalar)]
    except (TypeError, ValueError):
        row = []
    if len(row) == 4 and all(map(math.isfinite, row)):
        return row
    xyz = _finite_vector(f'setpoint {what}', xyz, 3, SETPOINT_NAMES[:3])
    return _finite_vector(f'setpoint {what}', [*xyz, scalar], 4, SETPOINT_NAMES).tolist()


def setpoint_msg(p, v, a, u: float, du: float, ddu: float, *, stamp: Stamp,
                 frame_id: str = BASE_FRAME, msg: Optional[JointTrajectory] = None
                 ) -> JointTrajectory:
    """
    Build the one-point JointTrajectory of the ``setpoint`` topic (or refill ``msg``).

    Everything is checked before ``msg`` is touched, so a refused call leaves it as it was.

    :param p: desired TCP position (m), 3 values.
    :param v: desired TCP velocity (m/s), 3 values.
    :param a: desired TCP acceleration (m/s^2), 3 values.
    :param u: path parameter.
    :param du: du/dt (1/s).
    :param ddu: d2u/dt2 (1/s^2).
    :param stamp: sim time the setpoint is for, Time or integer ns.
    :param frame_id: frame of p, v, a.
    :param msg: a message to refill instead of creating one.
    :return: the message; joint_names tcp_x, tcp_y, tcp_z, path_u; time_from_start 0.
    :raises MessageError: on a wrong length or a non-finite value.
    """
    rows = (_setpoint_row('position', p, u), _setpoint_row('velocity', v, du),
            _setpoint_row('acceleration', a, ddu))
    time = _stamp(stamp)
    msg = JointTrajectory() if msg is None else msg
    if len(msg.points) != 1:
        msg.points = [JointTrajectoryPoint()]
    point = msg.points[0]
    point.positions, point.velocities, point.accelerations = rows
    point.time_from_start = Duration(sec=0, nanosec=0)
    msg.header.stamp = time
    msg.header.frame_id = frame_id
    msg.joint_names = list(SETPOINT_NAMES)
    return msg


def setpoint_from_msg(msg: JointTrajectory, *,
                      expected_frame: Optional[str] = BASE_FRAME) -> SetpointArrays:
    """
    Validate a ``setpoint`` message and return its arrays.

    :param msg: the JointTrajectory (or a rosbags / mcap_ros2 equivalent).
    :param expected_frame: required header.frame_id, or None to accept any.
    :return: the setpoint.
    :raises MessageError: for a wrong number of points, wrong joint names, wrong lengths,
        a wrong frame, or non-finite values.
    """
    if expected_frame is not None and msg.header.frame_id != expected_frame:
        raise MessageError(f'setpoint frame_id is {msg.header.frame_id!r}, expected '
                           f'{expected_frame!r}')
    if tuple(msg.joint_names) != SETPOINT_NAMES:
        raise MessageError(f'setpoint joint_names are {list(msg.joint_names)}, expected '
                           f'{list(SETPOINT_NAMES)}')
    if len(msg.points) != 1:
        raise MessageError(f'setpoint has {len(msg.points)} points, expected exactly 1')
    point = msg.points[0]
    pos = _finite_vector('setpoint positions', point.positions, 4, SETPOINT_NAMES)
    vel = _finite_vector('setpoint velocities', point.velocities, 4, SETPOINT_NAMES)
    acc = _finite_vector('setpoint accelerations', point.accelerations, 4, SETPOINT_NAMES)
    return SetpointArrays(stamp_ns=ns_from_time(msg.header.stamp), p=pos[:3], v=vel[:3],
                          a=acc[:3], u=float(pos[3]), du=float(vel[3]), ddu=float(acc[3]))


# ---------------------------------------------------------------------------------------------
# trajectory_msgs/JointTrajectory setpoint window (many points, published ahead)
# ---------------------------------------------------------------------------------------------

WINDOW_ROW_SIZE = 3 * len(SETPOINT_NAMES)
"""Floats per window point: positions, velocities, accelerations of tcp_x..path_u."""


@dataclass(frozen=True)
class SetpointWindowArrays:
    """
    The points of a ``setpoint`` message: their sim times and values.

    :param stamps_ns: sim time of each point, header.stamp + time_from_start, integer ns,
        strictly increasing.
    :param rows: shape (n, 12): positions (tcp_x, tcp_y, tcp_z, path_u), velocities,
        accelerations of each point (the layout of
        :mod:`sr4c_contour.core.experiment.setpoint_window`).
    """

    stamps_ns: list[int]
    rows: np.ndarray


class SetpointWindowWriter:
    """
    Build ``setpoint`` windows into one preallocated message (reused for every window).

    Publishing serialises the message at once, so filling the same object again for the next
    window is safe; only the point count changes (the last window of a run may be shorter).
    """

    def __init__(self, frame_id: str = BASE_FRAME) -> None:
        """
        Create the message with its constant fields.

        :param frame_id: frame of the TCP positions.
        """
        self.msg = JointTrajectory()
        self.msg.header.frame_id = frame_id
        self.msg.joint_names = list(SETPOINT_NAMES)
        self._points: list[JointTrajectoryPoint] = []

    def fill(self, stamps_ns: Sequence[int], rows: Sequence[Sequence[float]]) -> JointTrajectory:
        """
        Fill the message with a window.

        :param stamps_ns: sim time of each point, integer ns, strictly increasing.
        :param rows: per point 12 floats: x, y, z, u, vx, vy, vz, du, ax, ay, az, ddu.
        :return: the message: header.stamp = the first point's time, time_from_start of each
            point relative to it (exact integers of ns).
        :raises MessageError: for no point, a count mismatch, unordered stamps, a row of
            another length or a non-finite value.
        """
        n = len(stamps_ns)
        if n == 0 or len(rows) != n:
            raise MessageError(f'a setpoint window needs as many rows as stamps (at least one), '
                               f'got {len(rows)} rows for {n} stamps')
        points = self._points
        while len(points) < n:
            points.append(JointTrajectoryPoint())
        first = int(stamps_ns[0])
        self.msg.header.stamp = time_from_ns(first)
        previous = None
        for i in range(n):
            t, row = int(stamps_ns[i]), rows[i]
            if previous is not None and t <= previous:
                raise MessageError(f'setpoint window stamps must increase strictly: point {i} '
                                   f'at {t} ns after {previous} ns')
            values = [float(x) for x in row]
            if len(values) != WINDOW_ROW_SIZE or not all(map(math.isfinite, values)):
                raise MessageError(f'setpoint window point {i} (at {t} ns) must be '
                                   f'{WINDOW_ROW_SIZE} finite values, got {values}')
            point = points[i]
            point.positions = values[0:4]
            point.velocities = values[4:8]
            point.accelerations = values[8:12]
            sec, nanosec = divmod(t - first, NS_PER_S)
            point.time_from_start.sec = sec
            point.time_from_start.nanosec = nanosec
            previous = t
        self.msg.points = points[:n]
        return self.msg


def setpoint_window_msg(stamps_ns: Sequence[int], rows: Sequence[Sequence[float]], *,
                        frame_id: str = BASE_FRAME) -> JointTrajectory:
    """
    Build one ``setpoint`` window message (a fresh one; nodes reuse a SetpointWindowWriter).

    :param stamps_ns: sim time of each point, integer ns, strictly increasing.
    :param rows: per point 12 floats: x, y, z, u, vx, vy, vz, du, ax, ay, az, ddu.
    :param frame_id: frame of the TCP positions.
    :return: the message.
    :raises MessageError: as :meth:`SetpointWindowWriter.fill`.
    """
    return SetpointWindowWriter(frame_id).fill(stamps_ns, rows)


def window_from_msg(msg: JointTrajectory, *,
                    expected_frame: Optional[str] = BASE_FRAME) -> SetpointWindowArrays:
    """
    Validate a ``setpoint`` message of one or more points and return its times and rows.

    A one-point message stamped t_k (what the trajectory node published before windows) is a
    window of one point.

    :param msg: the JointTrajectory (or a rosbags / mcap_ros2 equivalent).
    :param expected_frame: required header.frame_id, or None to accept any.
    :return: the points.
    :raises MessageError: for no point, wrong joint names or frame, a point without 4
        positions, velocities and accelerations, non-finite values, or times that do not
        increase strictly.
    """
    if expected_frame is not None and msg.header.frame_id != expected_frame:
        raise MessageError(f'setpoint frame_id is {msg.header.frame_id!r}, expected '
                           f'{expected_frame!r}')
    if tuple(msg.joint_names) != SETPOINT_NAMES:
        raise MessageError(f'setpoint joint_names are {list(msg.joint_names)}, expected '
                           f'{list(SETPOINT_NAMES)}')
    points = msg.points
    n = len(points)
    if n == 0:
        raise MessageError('setpoint has no points, expected at least 1')
    start = ns_from_time(msg.header.stamp)
    rows = np.empty((n, WINDOW_ROW_SIZE))
    stamps = []
    previous = None
    for i, point in enumerate(points):
        pos, vel, acc = point.positions, point.velocities, point.accelerations
        if not len(pos) == len(vel) == len(acc) == 4:
            raise MessageError(f'setpoint point {i} has {len(pos)} positions, {len(vel)} '
                               f'velocities and {len(acc)} accelerations, expected 4 each '
                               f'({", ".join(SETPOINT_NAMES)})')
        rows[i, 0:4] = pos
        rows[i, 4:8] = vel
        rows[i, 8:12] = acc
        offset = point.time_from_start
        sec, nanosec = int(offset.sec), int(offset.nanosec)
        if not 0 <= nanosec < NS_PER_S:
            raise MessageError(f'setpoint point {i}: time_from_start.nanosec = {nanosec} is not '
                               f'in [0, {NS_PER_S})')
        t = start + sec * NS_PER_S + nanosec
        if t < 0 or (previous is not None and t <= previous):
            raise MessageError(f'setpoint point {i} is at {t} ns (time_from_start {sec} s '
                               f'{nanosec} ns); point times must be >= 0 and increase strictly')
        stamps.append(t)
        previous = t
    finite = np.isfinite(rows)
    if not finite.all():
        i, j = (int(x) for x in np.argwhere(~finite)[0])
        field = ('positions', 'velocities', 'accelerations')[j // 4]
        raise MessageError(f'setpoint point {i} {field} is not finite at '
                           f'{SETPOINT_NAMES[j % 4]}: {rows[i, j]!r}')
    return SetpointWindowArrays(stamps_ns=stamps, rows=rows)


# ---------------------------------------------------------------------------------------------
# geometry_msgs/Vector3Stamped, nav_msgs/Path
# ---------------------------------------------------------------------------------------------

def vector3_stamped(vector, *, stamp: Stamp, frame_id: str,
                    msg: Optional[Vector3Stamped] = None) -> Vector3Stamped:
    """
    Build a geometry_msgs/Vector3Stamped (or refill ``msg``).

    :param vector: 3 values (for the error topics: m).
    :param stamp: header.stamp, Time or integer ns.
    :param frame_id: frame of the vector, e.g. 'base_link' or 'local_task_frame'.
    :param msg: a message to refill instead of creating one (untouched if the call fails).
    :return: the message.
    :raises MessageError: on a wrong length or a non-finite value.
    """
    x, y, z = _finite_vector('vector', vector, 3, ('x', 'y', 'z')).tolist()
    time = _stamp(stamp)
    msg = Vector3Stamped() if msg is None else msg
    msg.header.stamp = time
    msg.header.frame_id = frame_id
    msg.vector.x, msg.vector.y, msg.vector.z = x, y, z
    return msg


def vector3_from_msg(msg: Vector3Stamped, *,
                     expected_frame: Optional[str] = None) -> tuple[int, np.ndarray]:
    """
    Validate a Vector3Stamped and return its stamp and vector.

    :param msg: the message (or a rosbags / mcap_ros2 equivalent).
    :param expected_frame: required header.frame_id, or None to accept any.
    :return: (stamp in ns, array of shape (3,)).
    :raises MessageError: for a wrong frame or a non-finite component.
    """
    if expected_frame is not None and msg.header.frame_id != expected_frame:
        raise MessageError(f'Vector3Stamped frame_id is {msg.header.frame_id!r}, expected '
                           f'{expected_frame!r}')
    vector = _finite_vector('Vector3Stamped.vector',
                            (msg.vector.x, msg.vector.y, msg.vector.z), 3, ('x', 'y', 'z'))
    return ns_from_time(msg.header.stamp), vector


def path_msg(points, *, stamp: Stamp, frame_id: str = BASE_FRAME) -> Path:
    """
    Build a nav_msgs/Path from sampled positions, orientations identity.

    :param points: array of shape (N, 3) in metres, N >= 1.
    :param stamp: stamp of the path and of every pose.
    :param frame_id: frame of the points.
    :return: the message.
    :raises MessageError: if points is not (N, 3) or has a non-finite value.
    """
    array = np.asarray(points, dtype=np.float64)
    if array.ndim != 2 or array.shape[1] != 3 or array.shape[0] == 0:
        raise MessageError(f'path points must have shape (N, 3) with N >= 1, got {array.shape}')
    bad = np.argwhere(~np.isfinite(array))
    if bad.size:
        raise MessageError(f'path point {int(bad[0][0])} is not finite: '
                           f'{format_value(array[bad[0][0]])}')
    time = _stamp(stamp)
    msg = Path()
    msg.header.stamp = time
    msg.header.frame_id = frame_id
    poses = []
    for x, y, z in array.tolist():
        pose = PoseStamped()
        pose.header.stamp = time
        pose.header.frame_id = frame_id
        pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = x, y, z
        pose.pose.orientation.w = 1.0
        poses.append(pose)
    msg.poses = poses
    return msg


def points_from_path(msg: Path) -> np.ndarray:
    """
    Return the positions of a nav_msgs/Path.

    :param msg: the message (or a rosbags / mcap_ros2 equivalent).
    :return: array of shape (N, 3) in the path's frame.
    """
    return np.array([(p.pose.position.x, p.pose.position.y, p.pose.position.z)
                     for p in msg.poses], dtype=np.float64).reshape(-1, 3)


# ---------------------------------------------------------------------------------------------
# diagnostic_msgs/DiagnosticArray
# ---------------------------------------------------------------------------------------------

HARDWARE_ID = 'sr4c_contour'


def diagnostics_msg(name: str, level: bytes, message: str, values: Mapping[str, Any], *,
                    stamp: Stamp) -> DiagnosticArray:
    """
    Build a one-status diagnostic_msgs/DiagnosticArray.

    :param name: status name, ``<node>: <role>``.
    :param level: DiagnosticStatus.OK, WARN or ERROR.
    :param message: summary.
    :param values: counters and other values; strings as they are, numbers written plainly
        (``nan``, not ``np.float64(nan)``).
    :param stamp: header.stamp, Time or integer ns.
    :return: the message.
    """
    status = DiagnosticStatus()
    status.level = level
    status.name = name
    status.hardware_id = HARDWARE_ID
    status.message = message
    status.values = [KeyValue(key=str(key), value=value if isinstance(value, str)
                              else format_value(value)) for key, value in values.items()]
    msg = DiagnosticArray()
    msg.header.stamp = _stamp(stamp)
    msg.status = [status]
    return msg


def diagnostics_values(msg: DiagnosticArray) -> dict[str, dict[str, Any]]:
    """
    Return the statuses of a DiagnosticArray by name.

    :param msg: the message (or a rosbags / mcap_ros2 equivalent, whose level is an int).
    :return: status name -> ``{'level': int, 'message': str, 'values': {key: value}}``.
    """
    statuses = {}
    for status in msg.status:
        level = status.level
        level = int.from_bytes(level, 'little') if isinstance(level, bytes) else int(level)
        statuses[str(status.name)] = {
            'level': level, 'message': str(status.message),
            'values': {str(kv.key): str(kv.value) for kv in status.values}}
    return statuses


# ---------------------------------------------------------------------------------------------
# std_msgs/String and Bool: path_definition, experiment_config, trajectory_done
# ---------------------------------------------------------------------------------------------

_YAML_LOADER = getattr(yaml, 'CSafeLoader', yaml.SafeLoader)  # same float constructor


class DefinitionRoundTripError(MessageError):
    """The YAML of a path definition does not read back to exactly the same values."""


def path_definition_yaml(definition: Mapping[str, Any]) -> str:
    """
    Write a path definition as YAML and check that it reads back to exactly the same values.

    PyYAML writes floats with ``repr`` (shortest round-tripping form, '.0' inserted before an
    exponent so the reader still sees a float), so the check is an equality, not a tolerance.

    :param definition: the mapping of
        :func:`sr4c_contour.core.experiment.closed_loop.path_definition`.
    :return: the YAML text.
    :raises DefinitionRoundTripError: if the text does not read back equal (e.g. a type that
        YAML cannot represent exactly).
    """
    try:
        text = yaml.safe_dump(dict(definition), sort_keys=False)
    except yaml.YAMLError as error:
        raise DefinitionRoundTripError(f'path definition cannot be written as YAML: '
                                       f'{error}') from error
    if parse_path_definition(text) != dict(definition):
        raise DefinitionRoundTripError('the YAML of the path definition does not read back to '
                                       'the same values; refusing to publish an inexact path')
    return text


def path_definition_msg(definition: Mapping[str, Any]) -> String:
    """
    Build the ``path_definition`` message (YAML that reads back exactly).

    :param definition: the path definition mapping.
    :return: the message.
    :raises DefinitionRoundTripError: see :func:`path_definition_yaml`.
    """
    return String(data=path_definition_yaml(definition))


def parse_path_definition(text: str) -> dict[str, Any]:
    """
    Read the YAML of a ``path_definition`` message.

    :param text: the message data.
    :return: the definition mapping (for :func:`~sr4c_contour.core.experiment.closed_loop.
        reference_geometry`).
    :raises MessageError: if the text is not YAML or not a mapping with a 'type'.
    """
    try:
        definition = yaml.load(text, Loader=_YAML_LOADER)
    except yaml.YAMLError as error:
        raise MessageError(f'path_definition is not valid YAML: {error}') from None
    if not isinstance(definition, dict) or 'type' not in definition:
        raise MessageError(f"path_definition must be a YAML mapping with a 'type', got "
                           f'{type(definition).__name__}')
    return definition


def experiment_config_yaml(config: RunConfig) -> str:
    """
    Write a run as YAML: its name and nested settings, i.e. one run entry of a scenario file.

    :param config: the run.
    :return: the YAML text of the ``experiment_config`` message.
    """
    return yaml.safe_dump({'name': config.name, **config.nested()}, sort_keys=False)


def experiment_config_msg(config: RunConfig) -> String:
    """
    Build the ``experiment_config`` message of a run.

    :param config: the run.
    :return: the message (see :func:`experiment_config_yaml`).
    """
    return String(data=experiment_config_yaml(config))


def parse_experiment_config(text: str) -> RunConfig:
    """
    Rebuild the run configuration from an ``experiment_config`` message.

    :param text: YAML of one run entry of a scenario file (``name`` and the nested or dotted
        run settings); the settings may also sit under a ``config`` key.
    :return: the validated configuration.
    :raises MessageError: if the text is not such a mapping or a setting is invalid.
    """
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as error:
        raise MessageError(f'experiment_config is not valid YAML: {error}') from None
    if not isinstance(data, Mapping):
        raise MessageError(f'experiment_config must be a mapping with a run name and its '
                           f'settings, got {type(data).__name__}: {str(text)[:80]!r}')
    name = data.get('name')
    if not isinstance(name, str) or not name:
        raise MessageError("experiment_config must hold the run name under 'name'; got keys "
                           f'{sorted(str(k) for k in data)}')
    settings = {k: v for k, v in data.items() if k != 'name'}
    if set(settings) == {'config'} and isinstance(settings['config'], Mapping):
        settings = settings['config']
    try:
        return make_run_config(name, settings, where=f'experiment_config of run {name!r}')
    except ScenarioError as error:
        raise MessageError(str(error)) from None


def done_msg(done: bool) -> Bool:
    """
    Build the ``trajectory_done`` message.

    :param done: whether the setpoint of the last step was published.
    :return: the message.
    """
    return Bool(data=bool(done))
