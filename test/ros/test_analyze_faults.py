"""
Issue 25: what analysis makes of bags a user should not trust, or cannot read as they are.

The bags are recorded by a real in-process error_logger from the short offline run, published
by the probe graph of ``analyze_probe.py`` (its fixtures in ``conftest.py``), then damaged as a
user would find them: cut short, recorded under a namespace. Every command refuses them with
exit code 2 and one line that names the problem and, where one exists, the way out.
"""

import struct

from analyze_probe import publish_run
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import numpy as np
import pytest
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.typesys import get_typestore, Stores
from sr4c_contour.analysis import cli, identify_cli
from sr4c_contour.analysis.bag_records import record_from_bag
from sr4c_contour.analysis.reindex import reindex
from sr4c_contour.core.experiment.run_digest import run_digest
from sr4c_contour.ros import qos, topics
from sr4c_contour.ros.conversions import diagnostics_msg, joint_state_msg, origin_text
from sr4c_contour.ros.topics import JOINT_NAMES

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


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


def test_a_malformed_command_of_someone_else_is_skipped_not_a_refusal(
        offline, graph, ros_context, tmp_path, capsys):
    """
    Issue 25, item 5c: a NaN command that robot_sim refused, recorded beside the real ones.

    Before, analyze and identify_friction refused the whole (complete) bag ('effort is not
    finite at joint_3: nan'). Now the message is skipped and counted; the record is the run's.
    """
    _, record, setup, _ = offline
    g = graph()
    publish_run(g, offline, [], latched=True)
    g.start_logger(ros_context)
    publish_run(g, offline, range(setup.n_steps), latched=False)
    bad = joint_state_msg(JOINT_NAMES, effort=record.tau_nm[10], stamp=10 * 1_000_000)
    bad.effort[2] = float('nan')  # after the checks: what a foreign publisher could send
    g.publish(g.command, bad)
    g.close()
    rebuilt, info = record_from_bag(g.bag)
    assert info.complete and info.not_a_result == (), info.not_a_result
    assert any('1 malformed /joint_effort_command messages skipped' in n for n in info.notes)
    np.testing.assert_array_equal(rebuilt.tau_nm, record.tau_nm)
    capsys.readouterr()
    assert cli.main([str(g.bag), '--out', str(tmp_path / 'out')]) == 0
    assert 'malformed /joint_effort_command messages skipped' in capsys.readouterr().out
    # identify_friction --bag: test/analysis/test_identify_bag.py (it needs joint_states)


def publish_commands(g, record, steps, origin: str, offset_nm: float = 0.0) -> None:
    """Publish the run's commands (plus an offset) stamped t_k, stating an origin."""
    for k in steps:
        g.publish(g.command, joint_state_msg(JOINT_NAMES, effort=record.tau_nm[k] + offset_nm,
                                             stamp=k * 1_000_000, frame_id=origin))


def publish_sim_status(g, ros_context, values) -> None:
    """Publish robot_sim's last diagnostics (as robot_sim does) on the recorded topic."""
    publisher = g.probe.create_publisher(DiagnosticArray, topics.DIAGNOSTICS,
                                         qos.DIAGNOSTICS_QOS)
    assert g.spin_until(g.executor, lambda: publisher.get_subscription_count() >= 1, 10.0)
    g.publish(publisher, diagnostics_msg('/robot_sim: simulation', DiagnosticStatus.WARN,
                                         'done', values, stamp=0))


def test_a_run_with_a_second_commander_is_not_a_result(offline, graph, ros_context, tmp_path,
                                                       capsys):
    """
    Issue 25, item 2: the commands of two controllers in one bag (robot_sim obeyed one).

    Before, analyze used both without a note. Now the record keeps the commander's commands,
    and analyze exits 3 naming the second commander (identify_friction --bag:
    test/analysis/test_identify_bag.py).
    """
    config, record, setup, _ = offline
    digest = run_digest(config.values)
    first, second = origin_text('/controller', digest), origin_text('/controller2', digest)
    g = graph()
    publish_run(g, offline, [], latched=True)
    g.start_logger(ros_context)
    steps = range(setup.n_steps)
    publish_run(g, offline, steps, latched=False,
                skip={(topics.JOINT_EFFORT_COMMAND, k) for k in steps})
    publish_commands(g, record, steps, first)
    publish_commands(g, record, steps[50:], second, offset_nm=0.5)
    publish_sim_status(g, ros_context, {'commander': first, 'contested': True,
                                        'run_digest': digest, 'outcome': 'complete'})
    g.close()
    rebuilt, info = record_from_bag(g.bag)
    np.testing.assert_array_equal(rebuilt.tau_nm, record.tau_nm)  # the commander's alone
    assert info.command_origins == {first: setup.n_steps, second: setup.n_steps - 50}
    assert any(f"a second commander: {setup.n_steps - 50} from 'sender=/controller2" in r
               for r in info.not_a_result), info.not_a_result
    capsys.readouterr()
    assert cli.main([str(g.bag), '--out', str(tmp_path / 'out')]) == 3
    err = capsys.readouterr().err
    assert 'is NOT a result: a second commander' in err, err


@pytest.mark.parametrize('case', ['other digest', 'safe state', 'incomplete'])
def test_a_run_of_mixed_configurations_or_not_complete_is_not_a_result(
        case, offline, graph, ros_context, tmp_path, capsys):
    """
    Issues 25 2b and 6: robot_sim ran another configuration, braked, or the bag is partial.

    Before, analyze exited 0 on a bag holding 13 % of its steps (a full disk) and on a bag
    whose robot_sim ran another run than its experiment_config. Now exit 3 with the reason.
    """
    config, record, setup, _ = offline
    g = graph()
    publish_run(g, offline, [], latched=True)
    g.start_logger(ros_context)
    n = setup.n_steps * 13 // 100 if case == 'incomplete' else setup.n_steps
    publish_run(g, offline, range(n), latched=False)
    values = {'run_digest': run_digest(config.values), 'outcome': 'complete'}
    if case == 'other digest':
        values['run_digest'] = run_digest(config.with_values(plant__preset='realistic').values)
    if case == 'safe state':
        values['outcome'] = 'safe_state'
    publish_sim_status(g, ros_context, values)
    g.close()
    capsys.readouterr()
    assert cli.main([str(g.bag), '--out', str(tmp_path / 'out')]) == 3
    err = capsys.readouterr().err
    expected = {'other digest': 'robot_sim ran another configuration',
                'safe state': 'robot_sim ended it in the SAFE STATE',
                'incomplete': f'the bag holds {n} of {setup.n_steps} steps (13 %)'}[case]
    assert 'is NOT a result: ' in err and expected in err, err
    assert (tmp_path / 'out' / 'tables.txt').is_file()  # analysed all the same
