"""geometry_msgs/Vector3Stamped (error vectors) and nav_msgs/Path (the sampled path)."""

from typing import Optional

from geometry_msgs.msg import PoseStamped, Vector3Stamped
from nav_msgs.msg import Path
import numpy as np
from sr4c_contour.core.errors import format_value
from sr4c_contour.ros.conversions.base import (
    _finite_vector, _stamp, MessageError, ns_from_time, Stamp)
from sr4c_contour.ros.topics import BASE_FRAME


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
