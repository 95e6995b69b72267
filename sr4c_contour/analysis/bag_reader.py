"""
Read a bag written by error_logger: two independent readers, and messages-to-arrays helpers.

:func:`read_bag` uses rosbags (``AnyReader``, Jazzy typestore); :func:`read_bag_mcap` uses the
``mcap`` + ``mcap_ros2`` packages. Both return ``{topic: [(t_ns, msg), ...]}`` with topics as
recorded (resolved names such as ``/joint_states``), each list in bag-time order, and messages
decoded to objects with the ROS field names (``msg.header.stamp.sec``, ``msg.position`` ...), so
the helpers below accept either. ``t_ns`` is the bag (receive) time; the time a sample is *for*
is its header stamp, which the series helpers use.
"""

from pathlib import Path
from typing import Iterable, Optional, Sequence, Union

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import numpy as np
from rosbags.highlevel import AnyReader
from rosbags.typesys import get_typestore, Stores
from sr4c_contour.analysis.errors import BagError
import yaml

NS_PER_S = 1_000_000_000
Messages = list[tuple[int, object]]
BagPath = Union[str, Path]


def _metadata(path: BagPath) -> tuple[Path, dict]:
    """Check the bag directory and return it with its rosbag2_bagfile_information."""
    path = Path(path)
    if not path.exists():
        raise BagError(f'bag {str(path)!r} does not exist')
    if not path.is_dir():
        raise BagError(f'bag {str(path)!r} is not a directory; expected a rosbag2 bag '
                       'directory (metadata.yaml + storage files)')
    meta_path = path / 'metadata.yaml'
    if not meta_path.is_file():
        found = ', '.join(sorted(p.name for p in path.iterdir())) or 'nothing'
        raise BagError(f'bag {str(path)!r} has no metadata.yaml (found: {found}): the '
                       'recording was not closed (logger killed before SIGINT/SIGTERM '
                       'handling?) or this is not a rosbag2 directory; `reindex BAG_DIR` (or '
                       '`analyze --reindex`) rebuilds it from its MCAP file')
    try:
        info = yaml.safe_load(meta_path.read_text())['rosbag2_bagfile_information']
    except (yaml.YAMLError, KeyError, TypeError) as error:
        raise BagError(f'{str(meta_path)!r} is not rosbag2 metadata: {error}') from None
    missing = [f for f in info.get('relative_file_paths', []) if not (path / f).is_file()]
    if missing:
        raise BagError(f'bag {str(path)!r} lists storage files that are missing: {missing}')
    return path, info


def bag_message_counts(path: BagPath) -> dict[str, int]:
    """
    Return the message count per topic that a bag's metadata.yaml states.

    :param path: the bag directory.
    :return: {topic: count}, in the order of the metadata.
    :raises BagError: for a missing or unfinished bag directory.
    """
    _, info = _metadata(path)
    return {entry['topic_metadata']['name']: int(entry['message_count'])
            for entry in info.get('topics_with_message_count', [])}


def _select(topics: Optional[Iterable[str]]) -> Optional[set[str]]:
    return None if topics is None else set(topics)


def read_bag(path: BagPath, topics: Optional[Iterable[str]] = None) -> dict[str, Messages]:
    """
    Read a rosbag2 bag with rosbags.

    :param path: the bag directory.
    :param topics: only these topics (resolved names); None for all.
    :return: {topic: [(bag time in ns, message), ...]} in bag-time order; every topic of the
        bag is a key, with an empty list when it has no messages.
    :raises BagError: for a missing or unfinished bag directory.
    """
    path, _ = _metadata(path)
    wanted = _select(topics)
    out: dict[str, Messages] = {}
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        connections = [c for c in reader.connections if wanted is None or c.topic in wanted]
        for connection in connections:
            out.setdefault(connection.topic, [])
        for connection, timestamp, raw in reader.messages(connections=connections):
            out[connection.topic].append(
                (timestamp, reader.deserialize(raw, connection.msgtype)))
    return out


def read_bag_mcap(path: BagPath, topics: Optional[Iterable[str]] = None) -> dict[str, Messages]:
    """
    Read a rosbag2 bag with MCAP storage with the mcap and mcap_ros2 packages.

    :param path: the bag directory.
    :param topics: only these topics (resolved names); None for all.
    :return: the same structure as :func:`read_bag`, with mcap_ros2 decoded messages.
    :raises BagError: for a missing or unfinished bag, or one whose storage is not MCAP.
    """
    path, info = _metadata(path)
    if info.get('storage_identifier') != 'mcap':
        raise BagError(f'bag {str(path)!r} uses storage {info.get("storage_identifier")!r}; '
                       'read_bag_mcap reads only mcap')
    wanted = _select(topics)
    out: dict[str, Messages] = {}
    for entry in info.get('topics_with_message_count', []):
        name = entry['topic_metadata']['name']
        if wanted is None or name in wanted:
            out.setdefault(name, [])
    for relative in info['relative_file_paths']:
        with open(path / relative, 'rb') as stream:
            reader = make_reader(stream, decoder_factories=[DecoderFactory()])
            for _, channel, message, decoded in reader.iter_decoded_messages(
                    topics=None if wanted is None else sorted(wanted), log_time_order=True):
                out.setdefault(channel.topic, []).append((message.log_time, decoded))
    for messages in out.values():
        messages.sort(key=lambda item: item[0])  # stable: across files only
    return out


# ---------------------------------------------------------------------------------------------
# messages -> arrays
# ---------------------------------------------------------------------------------------------

def stamp_ns(msg) -> int:
    """
    Return the header stamp of a message in ns.

    :param msg: a message with a std_msgs/Header (from either reader).
    :return: header.stamp as integer ns.
    """
    return int(msg.header.stamp.sec) * NS_PER_S + int(msg.header.stamp.nanosec)


def _seconds(ns: Sequence[int]) -> np.ndarray:
    return np.asarray(ns, dtype=np.int64) / NS_PER_S


def joint_state_series(messages: Messages, names: Optional[Sequence[str]] = None,
                       field: str = 'position') -> tuple[np.ndarray, np.ndarray]:
    """
    Stack one field of JointState messages into arrays.

    :param messages: [(t_ns, JointState), ...] from either reader.
    :param names: joint order of the columns; None for the order of the first message.
    :param field: 'position', 'velocity' or 'effort'.
    :return: (t in s from the header stamps, shape (N,); values, shape (N, len(names))).
    :raises BagError: if a message lacks one of the names or has a field of another length.
    """
    if not messages:
        width = 0 if names is None else len(names)
        return np.zeros(0), np.zeros((0, width))
    if names is None:
        names = list(messages[0][1].name)
    times, rows = [], []
    for t_bag, msg in messages:
        msg_names = list(msg.name)
        values = np.asarray(getattr(msg, field), dtype=np.float64)
        if values.shape != (len(msg_names),):
            raise BagError(f'JointState at bag time {t_bag} ns has {values.size} {field} '
                           f'values for {len(msg_names)} names')
        try:
            order = [msg_names.index(n) for n in names]
        except ValueError:
            raise BagError(f'JointState at bag time {t_bag} ns has names {msg_names}, '
                           f'expected {list(names)}') from None
        times.append(stamp_ns(msg))
        rows.append(values[order])
    return _seconds(times), np.vstack(rows)


def vector3_series(messages: Messages) -> tuple[np.ndarray, np.ndarray]:
    """
    Stack Vector3Stamped messages (tracking_error, contour_error_local) into arrays.

    :param messages: [(t_ns, Vector3Stamped), ...] from either reader.
    :return: (t in s from the header stamps, shape (N,); xyz, shape (N, 3)).
    """
    times = [stamp_ns(m) for _, m in messages]
    xyz = [(m.vector.x, m.vector.y, m.vector.z) for _, m in messages]
    return _seconds(times), np.asarray(xyz, dtype=np.float64).reshape(-1, 3)


def setpoint_series(messages: Messages) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    Stack the points of setpoint windows (JointTrajectory, one or more points) into arrays.

    :param messages: [(t_ns, JointTrajectory), ...] from either reader.
    :return: (t in s of each point, header.stamp + time_from_start, shape (N,); positions
        tcp_x, tcp_y, tcp_z, path_u, shape (N, 4); velocities, shape (N, 4)), in bag order.
    :raises BagError: if a point does not have 4 positions and 4 velocities.
    """
    times, pos, vel = [], [], []
    for t_bag, msg in messages:
        start = stamp_ns(msg)
        for i, point in enumerate(msg.points):
            if len(point.positions) != 4 or len(point.velocities) != 4:
                raise BagError(f'setpoint at bag time {t_bag} ns: point {i} does not have 4 '
                               'positions and 4 velocities')
            offset = point.time_from_start
            times.append(start + int(offset.sec) * NS_PER_S + int(offset.nanosec))
            pos.append(np.asarray(point.positions, dtype=np.float64))
            vel.append(np.asarray(point.velocities, dtype=np.float64))
    if not times:
        return np.zeros(0), np.zeros((0, 4)), np.zeros((0, 4))
    return _seconds(times), np.vstack(pos), np.vstack(vel)


def last_string(messages: Messages) -> Optional[str]:
    """
    Return the data of the last std_msgs/String (latched YAML such as path_definition).

    :param messages: [(t_ns, String), ...] from either reader.
    :return: its text, or None when there is no message.
    """
    return str(messages[-1][1].data) if messages else None
