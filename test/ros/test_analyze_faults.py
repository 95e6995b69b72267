"""
Issue 25: what analysis makes of bags a user should not trust, or cannot read as they are.

The bags are recorded by a real in-process error_logger from the short offline run, published
by the probe of ``test_analyze`` (its Graph and publish_run), then damaged as a user would find
them: cut short, recorded under a namespace. Every command refuses them with exit code 2 and one
line that names the problem and, where one exists, the way out.
"""

import struct

import pytest
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.typesys import get_typestore, Stores
from sr4c_contour.analysis import cli, identify_cli
from sr4c_contour.analysis.bag_records import record_from_bag
from sr4c_contour.analysis.reindex import reindex

# the probe graph of test_analyze (same directory): the contract topics into a real recorder
from test_analyze import Graph, publish_run

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


@pytest.fixture(scope='module')
def offline(short_offline_run):
    """Run the short offline experiment once (the session caches it), as test_analyze does."""
    return short_offline_run('short_ideal')


def recorded_bag(graph_factory, offline_run, ros_context, name='bag'):
    """Record the whole short run into a closed bag of two chunks; return its directory."""
    _, _, setup, _ = offline_run
    g = graph_factory(name)
    publish_run(g, offline_run, [], latched=True)
    g.start_logger(ros_context)
    half = setup.n_steps // 2
    publish_run(g, offline_run, range(half), latched=False)
    assert g.spin_until(g.executor, lambda: all(
        g.logger.message_counts[topic] >= n for topic, n in g.sent.items()), 10.0)
    g.logger.flush()  # as the recorder's timer does: the first half is one chunk
    publish_run(g, offline_run, range(half, setup.n_steps), latched=False)
    g.close()
    return g.bag


@pytest.fixture
def graph(ros_context, executor, spin_until, tmp_path):
    """Provide ``make(name)`` returning a Graph recording into tmp_path / name."""
    made = []

    def make(name: str = 'bag') -> Graph:
        made.append(Graph(ros_context, executor, spin_until, tmp_path / name))
        return made[-1]

    yield make
    for g in made:
        if g.logger is not None and g.logger.is_open:
            g.logger.destroy_node()


def one_line(capsys) -> str:
    """Return the one line a refusal printed on stderr (fail if it printed more or nothing)."""
    lines = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(lines) == 1, lines
    return lines[0]


@pytest.mark.parametrize('command', ['analyze', 'identify', 'view', 'animate'])
def test_a_truncated_bag_is_refused_naming_reindex(command, offline, graph, ros_context,
                                                   tmp_path, capsys):
    """The MCAP file cut inside its second chunk (metadata.yaml kept): a line naming reindex."""
    bag = recorded_bag(graph, offline, ros_context)
    mcap = bag / f'{bag.name}.mcap'
    data = mcap.read_bytes()
    mcap.write_bytes(data[:len(data) * 3 // 4])
    out = tmp_path / 'out'
    argv = {'analyze': [str(bag), '--out', str(out)],
            'view': [str(bag), '--view', '--out', str(out)],
            'animate': [str(bag), '--animate', '--out', str(out)]}
    capsys.readouterr()
    if command == 'identify':
        code = identify_cli.main(['--bag', str(bag), '--out', str(out / 'friction.yaml')])
    else:
        code = cli.main(argv[command])
    assert code == 2
    line = one_line(capsys)
    assert 'ends without its MCAP footer' in line and '`reindex BAG_DIR`' in line, line
    assert cli.main(['--reindex', str(bag), '--out', str(tmp_path / 'again')]) in (0, 3)
    assert 'rebuilt' in capsys.readouterr().out


def namespaced_copy(bag, target, namespace: str):
    """Copy a bag with every topic but /clock under a namespace (as a graph under it records)."""
    with Reader(bag) as reader, Writer(target, version=9,
                                       storage_plugin=StoragePlugin.MCAP) as writer:
        connections = {
            c.id: writer.add_connection(c.topic if c.topic == '/clock' else namespace + c.topic,
                                        c.msgtype, typestore=TYPESTORE,
                                        offered_qos_profiles=c.ext.offered_qos_profiles)
            for c in reader.connections}
        for connection, timestamp, raw in reader.messages():
            writer.write(connections[connection.id], timestamp, raw)
    return target


@pytest.mark.parametrize('command', ['analyze', 'identify'])
def test_a_bag_of_a_namespaced_graph_names_its_namespace(command, offline, graph, ros_context,
                                                         tmp_path, capsys):
    """Recorded under /arm1, read without --namespace: exit 2 naming /arm1 (was a KeyError)."""
    bag = namespaced_copy(recorded_bag(graph, offline, ros_context), tmp_path / 'arm1_bag',
                          '/arm1')
    out = tmp_path / 'out'
    capsys.readouterr()
    if command == 'identify':
        code = identify_cli.main(['--bag', str(bag), '--out', str(out / 'friction.yaml')])
    else:
        code = cli.main([str(bag), '--out', str(out)])
    assert code == 2
    line = one_line(capsys)
    assert '/arm1/experiment_config' in line and 'give --namespace /arm1' in line, line
    assert cli.main([str(bag), '--namespace', '/arm1', '--out', str(out)]) == 0


def test_eight_changed_bytes_of_a_joint_position_fail_the_chunk_crc(offline, graph, ros_context,
                                                                    tmp_path, capsys):
    """
    Issue 25, item 5b: one recorded true joint position changed on disk is found, not read.

    Before, the recorder wrote no chunk CRC (0 of 20 chunks had one) and analyze took the
    changed value for the truth (a contour maximum of 282 instead of 180.56 um, bag
    'complete'). Now analyze refuses the bag naming the chunk; ``reindex --force`` keeps the
    intact chunk, and the steps of the damaged one are reported missing.
    """
    _, _, setup, q_steps = offline
    bag = recorded_bag(graph, offline, ros_context)
    mcap = bag / f'{bag.name}.mcap'
    raw = bytearray(mcap.read_bytes())
    k = setup.n_steps - 20  # in the second chunk
    value = struct.pack('<d', float(q_steps[k][2]))
    assert raw.count(value) == 1, 'the position must be found once to change that one'
    at = raw.index(value)
    raw[at:at + 8] = struct.pack('<d', float(q_steps[k][2]) + 0.01)  # 10 mrad on joint 3
    mcap.write_bytes(bytes(raw))
    capsys.readouterr()
    assert cli.main([str(bag), '--out', str(tmp_path / 'out')]) == 2
    line = one_line(capsys)
    assert 'is damaged: chunk 2' in line and 'fails its CRC check' in line, line
    assert '`reindex --force BAG_DIR`' in line, line

    result = reindex(bag, force=True)
    assert result.damaged_chunks == 1, result
    _, info = record_from_bag(bag)
    assert not info.complete and k not in info.steps, info.notes
    assert info.steps == tuple(range(len(info.steps)))  # the first chunk's steps, intact
