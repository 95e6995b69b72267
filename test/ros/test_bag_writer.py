"""McapBagWriter writes byte for byte what rosbags' own rosbag2 writer writes, with chunk CRCs."""

import filecmp
import pathlib
import struct
import zlib

from mcap.reader import make_reader
from mcap.records import Chunk
from mcap.stream_reader import CRCValidationError, StreamReader

import numpy as np
import pytest
from rosbags.rosbag2 import Reader, ReaderError, StoragePlugin, Writer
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
    assert filecmp.cmp(ours / 'metadata.yaml', theirs / 'metadata.yaml', shallow=False)
    # rosbags writes 0 (no CRC) into every chunk; ours differs exactly there, by the CRC-32
    # of the chunk's records as the mcap package decodes them from rosbags' own file
    expected = bytearray((theirs / 'bag.mcap').read_bytes())
    with open(theirs / 'bag.mcap', 'rb') as stream:
        offsets = [c.chunk_start_offset for c in make_reader(stream).get_summary().chunk_indexes]
    with open(theirs / 'bag.mcap', 'rb') as stream:
        chunks = [r for r in StreamReader(stream, emit_chunks=True).records
                  if isinstance(r, Chunk)]
    assert len(chunks) == len(offsets) >= 1
    for offset, chunk in zip(offsets, chunks):
        assert chunk.uncompressed_crc == 0 and chunk.compression == ''
        crc_at = offset + 1 + 8 + 8 + 8 + 8  # opcode, length, start, end, uncompressed size
        expected[crc_at:crc_at + 4] = struct.pack('<I', zlib.crc32(chunk.data))
    assert (ours / 'bag.mcap').read_bytes() == bytes(expected)
    if n == 3000 and flush_every > n:  # 6 MB: rosbags' own 1 MiB chunk limit applied
        assert (ours / 'bag.mcap').stat().st_size > 4 * 2**20
    with Reader(ours) as reader:
        back = [(c.topic, t, bytes(raw)) for c, t, raw in reader.messages()]
    assert sorted(back) == sorted((TOPICS[i][0], t, p) for i, t, p in data)


def test_a_changed_byte_fails_the_chunk_crc_for_both_readers(tmp_path):
    """Flip one byte of a message payload: rosbags and the mcap reader both refuse the chunk."""
    data = messages(200, seed=7)
    bag = tmp_path / 'bag'
    write(bag, McapBagWriter, data, flush_every=50)
    raw = bytearray((bag / 'bag.mcap').read_bytes())
    payload = next(p for _, _, p in data[120:] if len(p) >= 64)  # in the third chunk or later
    at = raw.index(payload) + 32
    assert raw.count(payload) == 1
    raw[at] ^= 0xFF
    (bag / 'bag.mcap').write_bytes(bytes(raw))
    with pytest.raises(ReaderError, match='Chunk checksum mismatch'):
        with Reader(bag) as reader:
            for _ in reader.messages():
                pass
    with open(bag / 'bag.mcap', 'rb') as stream, pytest.raises(CRCValidationError):
        for _ in make_reader(stream, validate_crcs=True).iter_messages():
            pass
