"""McapBagWriter writes byte for byte what rosbags' own rosbag2 writer writes."""

import filecmp
import pathlib

import numpy as np
import pytest
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.typesys import get_typestore, Stores
from sr4c_contour.nodes.error_logger import rosbag_qos
from sr4c_contour.ros import qos
from sr4c_contour.ros.bag_writer import McapBagWriter

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
TOPICS = (('/clock', 'rosgraph_msgs/msg/Clock', qos.RECORD_QOS),
          ('/joint_states', 'sensor_msgs/msg/JointState', qos.RECORD_QOS),
          ('/path_definition', 'std_msgs/msg/String', qos.RECORD_LATCHED_QOS))


def messages(n: int, seed: int) -> list[tuple[int, int, bytes]]:
    """Return n (topic index, bag time, payload) with sizes from 0 to 4 kB and repeated times."""
    rng = np.random.default_rng(seed)
    times = np.cumsum(rng.integers(0, 3, n)) + 10**18  # equal neighbours: ties as in a bag
    return [(int(rng.integers(len(TOPICS))), int(t), rng.bytes(int(rng.integers(0, 4096))))
            for t in times]


def write(bag: pathlib.Path, writer_cls, data, flush_every: int) -> None:
    """Write data through writer_cls, flushing every flush_every messages."""
    writer = writer_cls(bag) if writer_cls is McapBagWriter else \
        writer_cls(bag, version=9, storage_plugin=StoragePlugin.MCAP)
    writer.open()
    connections = [writer.add_connection(topic, msgtype, typestore=TYPESTORE,
                                         offered_qos_profiles=[rosbag_qos(profile)])
                   for topic, msgtype, profile in TOPICS]
    for k, (index, timestamp, payload) in enumerate(data):
        writer.write(connections[index], timestamp, payload)
        if (k + 1) % flush_every == 0:
            if writer_cls is McapBagWriter:
                writer.flush()
            else:
                writer.storage.close_chunk()  # what flush does, through rosbags itself
    writer.close()


@pytest.mark.parametrize('n, flush_every', [(0, 1), (1, 1), (3000, 100), (3000, 10**9)],
                         ids=['empty', 'one', 'flushed', 'full-chunks'])
def test_files_and_metadata_equal_rosbags_writer(tmp_path, n, flush_every):
    """The same writes give identical MCAP and metadata.yaml bytes; rosbags reads them back."""
    data = messages(n, seed=n)
    ours, theirs = tmp_path / 'ours' / 'bag', tmp_path / 'theirs' / 'bag'
    write(ours, McapBagWriter, data, flush_every)
    write(theirs, Writer, data, flush_every)
    for name in ('bag.mcap', 'metadata.yaml'):
        assert filecmp.cmp(ours / name, theirs / name, shallow=False), name
    if n == 3000 and flush_every > n:  # 6 MB: rosbags' own 1 MiB chunk limit applied
        assert (ours / 'bag.mcap').stat().st_size > 4 * 2**20
    with Reader(ours) as reader:
        back = [(c.topic, t, bytes(raw)) for c, t, raw in reader.messages()]
    assert sorted(back) == sorted((TOPICS[i][0], t, p) for i, t, p in data)
