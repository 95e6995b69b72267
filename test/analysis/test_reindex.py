"""
reindex against a closed reference bag: what a crash leaves is rebuilt to what rosbags writes.

The oracle is a bag written and closed by ``rosbags.rosbag2.Writer`` itself, with a chunk closed
every CHUNK_MESSAGES messages as error_logger's flush timer does. A crash is the same file cut
short: at the start of its summary (the recorder died while closing), inside a chunk (died
while writing one) or inside the first chunk (died before the first flush). The chunk bounds
come from the reference's own MCAP summary, read by the mcap package, so which messages a cut
keeps is known without reindex.
"""

import pathlib
import shutil

from mcap.reader import make_reader
from mcap.records import Footer
from mcap.stream_reader import StreamReader
import numpy as np
import pytest
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.typesys import get_typestore, Stores
from sr4c_contour.analysis import reindex as reindex_module
from sr4c_contour.analysis.bag_reader import BagError, read_bag, read_bag_mcap
from sr4c_contour.analysis.reindex import is_complete, reindex, ReindexError
from sr4c_contour.nodes.error_logger import rosbag_qos
from sr4c_contour.ros import qos
import yaml

CHUNK_MESSAGES = 250
N_STEPS = 1000
TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
JointState = TYPESTORE.types['sensor_msgs/msg/JointState']
Header = TYPESTORE.types['std_msgs/msg/Header']
Time = TYPESTORE.types['builtin_interfaces/msg/Time']
String = TYPESTORE.types['std_msgs/msg/String']


def write_reference(bag: pathlib.Path) -> list[tuple[str, int, bytes]]:
    """Write a closed bag as error_logger does; return [(topic, bag time, raw)] in order."""
    rng = np.random.default_rng(7)
    written = []
    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        latched = writer.add_connection('/path_definition', 'std_msgs/msg/String',
                                        typestore=TYPESTORE,
                                        offered_qos_profiles=[rosbag_qos(qos.RECORD_LATCHED_QOS)])
        states = writer.add_connection('/joint_states', 'sensor_msgs/msg/JointState',
                                       typestore=TYPESTORE,
                                       offered_qos_profiles=[rosbag_qos(qos.RECORD_QOS)])
        messages = [(latched, String(data='kind: nurbs\n'))]
        for k in range(N_STEPS):
            header = Header(stamp=Time(sec=k // 1000, nanosec=(k % 1000) * 1_000_000),
                            frame_id='')
            messages.append((states, JointState(
                header=header, name=[f'joint_{i}' for i in range(1, 7)],
                position=rng.uniform(-3, 3, 6), velocity=np.zeros(0), effort=np.zeros(0))))
        for index, (connection, msg) in enumerate(messages):
            raw = bytes(TYPESTORE.serialize_cdr(msg, connection.msgtype))
            t_ns = 1_000_000_000 + index * 1000
            writer.write(connection, t_ns, raw)
            written.append((connection.topic, t_ns, raw))
            if (index + 1) % CHUNK_MESSAGES == 0:
                writer.storage.close_chunk()  # what error_logger's flush timer does
    return written


def raw_messages(bag: pathlib.Path) -> list[tuple[str, int, bytes]]:
    """Read [(topic, bag time, raw)] with rosbags' rosbag2 Reader, in bag-time order."""
    with Reader(bag) as reader:
        return [(c.topic, t, bytes(raw)) for c, t, raw in reader.messages()]


@pytest.fixture(scope='module')
def reference(tmp_path_factory):
    """Return (bag dir, messages written, chunk end times, summary start offset)."""
    bag = tmp_path_factory.mktemp('reference') / 'run'
    written = write_reference(bag)
    mcap_file = bag / 'run.mcap'
    with open(mcap_file, 'rb') as stream:
        summary = make_reader(stream).get_summary()
    with open(mcap_file, 'rb') as stream:
        footer = [r for r in StreamReader(stream).records if isinstance(r, Footer)][-1]
    chunks = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
    return bag, written, chunks, footer.summary_start


def crashed_copy(reference_bag: pathlib.Path, tmp_path: pathlib.Path, size: int) -> pathlib.Path:
    """Copy the reference's MCAP cut to size bytes into a bag directory without metadata."""
    bag = tmp_path / 'run'
    bag.mkdir()
    data = (reference_bag / 'run.mcap').read_bytes()[:size]
    (bag / 'run.mcap').write_bytes(data)
    return bag


def test_reference_has_the_chunks_the_cuts_assume(reference):
    """The reference holds several chunks of CHUNK_MESSAGES messages (the oracle itself)."""
    _, written, chunks, _ = reference
    assert len(chunks) == -(-len(written) // CHUNK_MESSAGES)
    assert chunks[0].message_end_time == written[CHUNK_MESSAGES - 1][1]


def test_cut_at_the_summary_gives_back_the_reference_metadata(reference, tmp_path):
    """Every chunk complete: metadata.yaml equals rosbags' own, every message comes back."""
    reference_bag, written, _, summary_start = reference
    bag = crashed_copy(reference_bag, tmp_path, summary_start)
    with pytest.raises(BagError, match='no metadata.yaml.*reindex'):
        read_bag(bag)
    result = reindex(bag)
    assert result.rebuilt and result.truncated_files == ('run.mcap',)
    assert result.message_counts == {'/path_definition': 1, '/joint_states': N_STEPS}
    assert yaml.safe_load((bag / 'metadata.yaml').read_text()) == \
        yaml.safe_load((reference_bag / 'metadata.yaml').read_text())
    assert raw_messages(bag) == written
    assert sorted(p.name for p in bag.iterdir()) == ['metadata.yaml', 'run.mcap']


@pytest.mark.parametrize('chunk', [1, 2, 4])
@pytest.mark.parametrize('where', [0.0, 0.5, 1.0])
def test_cut_inside_a_chunk_keeps_every_earlier_chunk(reference, tmp_path, chunk, where):
    """A cut in chunk k recovers exactly the messages of chunks 0..k-1, for both readers."""
    reference_bag, written, chunks, _ = reference
    cut_chunk = chunks[chunk]
    # where = 0 cuts right after the chunk's opcode, 1 one byte before its end
    cut = cut_chunk.chunk_start_offset + 1 + int(where * (cut_chunk.chunk_length - 2))
    bag = crashed_copy(reference_bag, tmp_path, cut)
    result = reindex(bag)
    kept = [m for m in written if m[1] <= chunks[chunk - 1].message_end_time]
    assert len(kept) == chunk * CHUNK_MESSAGES
    assert result.message_count == len(kept)
    assert raw_messages(bag) == kept
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['message_count'] == len(kept)
    assert info['starting_time']['nanoseconds_since_epoch'] == kept[0][1]
    assert info['duration']['nanoseconds'] == kept[-1][1] - kept[0][1]
    for reader in (read_bag, read_bag_mcap):
        data = reader(bag)
        assert len(data['/joint_states']) == len(kept) - 1, reader.__name__
        assert [t for t, _ in data['/joint_states']] == [m[1] for m in kept[1:]]


@pytest.mark.parametrize('chunk', [0, 2])
@pytest.mark.parametrize('where', [1, 13, -1])
def test_cut_inside_the_message_index_after_a_chunk_keeps_that_chunk(
        reference, tmp_path, chunk, where):
    """A cut in the message index records after chunk k keeps chunks 0..k (the file limit)."""
    reference_bag, written, chunks, _ = reference
    index = chunks[chunk]
    assert index.message_index_length > 16  # records follow the chunk: the cut lands in one
    start = index.chunk_start_offset + index.chunk_length
    # 1: just after the first record's opcode; 13: inside an 8-byte field; -1: its last byte
    cut = start + where if where > 0 else start + index.message_index_length + where
    bag = crashed_copy(reference_bag, tmp_path, cut)
    result = reindex(bag)
    kept = [m for m in written if m[1] <= index.message_end_time]
    assert len(kept) == (chunk + 1) * CHUNK_MESSAGES
    assert result.message_count == len(kept)
    assert raw_messages(bag) == kept


def test_nothing_before_the_first_chunk_is_refused(reference, tmp_path):
    """A recorder killed before its first flush leaves nothing to recover: a clear refusal."""
    reference_bag, _, chunks, _ = reference
    bag = crashed_copy(reference_bag, tmp_path, chunks[0].chunk_start_offset + 100)
    with pytest.raises(ReindexError, match='hold no complete chunk'):
        reindex(bag)
    assert sorted(p.name for p in bag.iterdir()) == ['run.mcap']


def test_complete_bag_is_left_alone_unless_forced(reference, tmp_path):
    """A closed bag is not rewritten; --force rebuilds it with the same messages."""
    reference_bag, written, _, _ = reference
    bag = tmp_path / 'run'
    shutil.copytree(reference_bag, bag)
    before = (bag / 'run.mcap').read_bytes()
    assert is_complete(bag)
    result = reindex(bag)
    assert not result.rebuilt and result.message_count == len(written)
    assert (bag / 'run.mcap').read_bytes() == before
    result = reindex(bag, force=True)
    assert result.rebuilt and result.truncated_files == ()
    assert raw_messages(bag) == written


def test_command_line_reports_and_refuses(reference, tmp_path, capsys):
    """``reindex`` exits 0 for a rebuilt bag, 2 with the reason for a directory without MCAP."""
    reference_bag, written, _, summary_start = reference
    bag = crashed_copy(reference_bag, tmp_path, summary_start)
    assert reindex_module.main([str(bag)]) == 0
    assert f'recovered {len(written)} messages' in capsys.readouterr().out
    empty = tmp_path / 'empty'
    empty.mkdir()
    (empty / 'notes.txt').write_text('x')
    assert reindex_module.main([str(empty)]) == 2
    assert 'has no .mcap file (found: notes.txt)' in capsys.readouterr().err


def test_a_recording_that_is_not_ros_2_is_refused_with_one_line(tmp_path, capsys):
    """Issue 25, item 5: an MCAP file of JSON messages (not a ROS 2 bag), was a traceback."""
    from mcap.writer import Writer as McapWriter
    bag = tmp_path / 'json'
    bag.mkdir()
    with open(bag / 'x.mcap', 'wb') as stream:
        writer = McapWriter(stream)
        writer.start()
        schema = writer.register_schema(name='Foo', encoding='jsonschema', data=b'{}')
        channel = writer.register_channel(topic='/foo', message_encoding='json',
                                          schema_id=schema)
        for k in range(3):
            writer.add_message(channel, log_time=k, data=b'{}', publish_time=k)
        writer.finish()
    with pytest.raises(ReindexError, match="not a ROS 2 recording: type 'Foo' has schema "
                                           "encoding 'jsonschema'"):
        reindex(bag)
    assert reindex_module.main([str(bag)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'not a ROS 2 recording' in err[0], err
    assert sorted(p.name for p in bag.iterdir()) == ['x.mcap']  # nothing left behind
