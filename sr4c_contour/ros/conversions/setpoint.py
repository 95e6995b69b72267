"""trajectory_msgs/JointTrajectory: the one-point setpoint and the setpoint windows."""

from dataclasses import dataclass
import math
from typing import Optional, Sequence

from builtin_interfaces.msg import Duration
import numpy as np
from sr4c_contour.ros.conversions.base import (
    _finite_vector, _stamp, MessageError, ns_from_time, NS_PER_S, Stamp, time_from_ns)
from sr4c_contour.ros.topics import BASE_FRAME, SETPOINT_NAMES
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint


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
