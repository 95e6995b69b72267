"""In-process tests of the error_logger node and the two bag readers."""

import pathlib
import shutil

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped
import numpy as np
import pytest
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from sr4c_contour.analysis.bag_reader import (BagError, joint_state_series, last_string,
                                              read_bag, read_bag_mcap, setpoint_series,
                                              stamp_ns, vector3_series)
from sr4c_contour.analysis.reindex import reindex
from sr4c_contour.nodes.error_logger import BagPathError, ErrorLogger, LoggerConfigError
from sr4c_contour.ros import qos, topics
from sr4c_contour.ros.conversions import (arrays_from_joint_state, joint_state_msg,
                                          setpoint_from_msg, setpoint_msg, time_from_ns,
                                          vector3_from_msg, vector3_stamped)
from sr4c_contour.ros.topics import JOINT_NAMES
from std_msgs.msg import Bool, String
from trajectory_msgs.msg import JointTrajectory
import yaml

READERS = [read_bag, read_bag_mcap]
DISCOVERY_TIMEOUT_S = 10.0  # TOOLCHAIN.md: matching usually takes 50 ms, sometimes 2-3 s
DELIVERY_TIMEOUT_S = 10.0
PATH_YAML = 'kind: nurbs\ndegree: 3\nknots: [0, 0, 0, 0, 1, 1, 1, 1]\n'


@pytest.fixture
def make_logger(ros_context):
    """
    Provide ``make(bag, topic_names=None, **params)`` creating ErrorLoggers on the context.

    Loggers still alive at the end of the test are destroyed (which closes their bags), so a
    failing test does not leave an open file behind.
    """
    created = []

    def make(bag: pathlib.Path, topic_names=None, **params) -> ErrorLogger:
        overrides = [Parameter('bag_path', value=str(bag))]
        if topic_names is not None:
            overrides.append(Parameter('topics', value=list(topic_names)))
        overrides += [Parameter(name, value=value) for name, value in params.items()]
        logger = ErrorLogger(context=ros_context, parameter_overrides=overrides)
        created.append(logger)
        return logger

    try:
        yield make
    finally:
        for logger in created:
            logger.destroy_node()  # idempotent in rclpy 7.1; closes the bag if still open


def wait_matched(spin_until, executor, publishers) -> None:
    """Spin until every publisher has a matched subscription."""
    assert spin_until(executor, lambda: all(p.get_subscription_count() >= 1 for p in publishers),
                      DISCOVERY_TIMEOUT_S), 'logger subscriptions did not match'


def test_records_exactly_the_sent_messages_with_both_readers(
        tmp_path, executor, probe, make_logger, spin_until):
    """
    Read back exactly what was sent, in order, with rosbags and with mcap_ros2.

    One latched topic is published before the logger starts (only a transient_local
    subscription gets it), one after; three streams are published after discovery.
    """
    path_pub = probe.create_publisher(String, topics.PATH_DEFINITION, qos.LATCHED_QOS)
    path_pub.publish(String(data=PATH_YAML))  # before the logger exists: needs transient_local

    bag = tmp_path / 'bag'
    recorded = [topics.JOINT_STATES, topics.SETPOINT, topics.TRACKING_ERROR,
                topics.PATH_DEFINITION, topics.TRAJECTORY_DONE]
    logger = make_logger(bag, recorded)
    executor.add_node(logger)
    # deep publishers: a burst deeper than STATE_DEPTH may lose samples at the writer (qos.py)
    js_pub = probe.create_publisher(JointState, topics.JOINT_STATES, qos.RECORD_QOS)
    sp_pub = probe.create_publisher(JointTrajectory, topics.SETPOINT, qos.RECORD_LATCHED_QOS)
    err_pub = probe.create_publisher(Vector3Stamped, topics.TRACKING_ERROR, qos.RECORD_QOS)
    done_pub = probe.create_publisher(Bool, topics.TRAJECTORY_DONE, qos.LATCHED_QOS)
    wait_matched(spin_until, executor, [path_pub, js_pub, sp_pub, err_pub, done_pub])

    n = 40
    rng = np.random.default_rng(7)
    q_sent = rng.uniform(-3.0, 3.0, size=(n, 6))
    p_sent = rng.uniform(-1.0, 1.0, size=(n, 3))
    e_sent = rng.normal(scale=1e-5, size=(n, 3))
    stamps = [1_000_000 * (k + 1) for k in range(n)]
    for k in range(n):
        js_pub.publish(joint_state_msg(JOINT_NAMES, q_sent[k], stamp=stamps[k]))
        sp_pub.publish(setpoint_msg(p_sent[k], -p_sent[k], 2 * p_sent[k], k / n, 1.0 / n, 0.0,
                                    stamp=stamps[k]))
        err_pub.publish(vector3_stamped(e_sent[k], stamp=stamps[k], frame_id='base_link'))
    done_pub.publish(Bool(data=True))

    expected = {'/joint_states': n, '/setpoint': n, '/tracking_error': n,
                '/path_definition': 1, '/trajectory_done': 1}
    assert spin_until(executor, lambda: logger.message_counts == expected, DELIVERY_TIMEOUT_S), \
        logger.message_counts
    hashes = {t: str(probe.get_publishers_info_by_topic(t)[0].topic_type_hash) for t in expected}
    logger.on_shutdown()
    assert not logger.is_open

    for reader in READERS:
        data = reader(bag)
        assert {t: len(m) for t, m in data.items()} == expected, reader.__name__
        for k, (_, msg) in enumerate(data['/joint_states']):
            arrays = arrays_from_joint_state(msg, JOINT_NAMES)
            assert arrays.stamp_ns == stamps[k]
            np.testing.assert_array_equal(arrays.q, q_sent[k])  # CDR float64: bit-exact
            assert arrays.v is None and arrays.effort is None
        for k, (_, msg) in enumerate(data['/setpoint']):
            sp = setpoint_from_msg(msg)
            assert sp.stamp_ns == stamps[k] and sp.u == k / n
            np.testing.assert_array_equal(sp.p, p_sent[k])
            np.testing.assert_array_equal(sp.a, 2 * p_sent[k])
        for k, (_, msg) in enumerate(data['/tracking_error']):
            stamp, vec = vector3_from_msg(msg, expected_frame='base_link')
            assert stamp == stamps[k]
            np.testing.assert_array_equal(vec, e_sent[k])
        assert last_string(data['/path_definition']) == PATH_YAML
        assert bool(data['/trajectory_done'][0][1].data) is True
        # series helpers agree with the per-message conversions
        t, q = joint_state_series(data['/joint_states'], JOINT_NAMES)
        np.testing.assert_array_equal(q, q_sent)
        np.testing.assert_array_equal(np.round(t * 1e9).astype(int), stamps)
        t, pos, vel = setpoint_series(data['/setpoint'])
        np.testing.assert_array_equal(pos[:, :3], p_sent)
        np.testing.assert_array_equal(vel[:, 3], np.full(n, 1.0 / n))
        _, xyz = vector3_series(data['/tracking_error'])
        np.testing.assert_array_equal(xyz, e_sent)
        # bag times are strictly increasing over the whole bag: one total order
        times = sorted(t for messages in data.values() for t, _ in messages)
        assert len(set(times)) == len(times)

    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['version'] == 9 and info['storage_identifier'] == 'mcap'
    for entry in info['topics_with_message_count']:
        meta = entry['topic_metadata']
        assert meta['type_description_hash'] == hashes[meta['name']], meta['name']
        latched = meta['name'] in ('/path_definition', '/trajectory_done', '/setpoint')
        [offered] = meta['offered_qos_profiles']
        assert offered['durability'] == ('transient_local' if latched else 'volatile')
        assert offered['reliability'] == 'reliable'


def test_backlog_burst_is_recorded_completely_and_in_order(
        tmp_path, executor, probe, make_logger, spin_until):
    """
    A burst queued while the logger is not spinning is recorded whole, in order.

    3000 samples is well above one executor cycle per sample and below the 5000-sample
    reader cap of Fast DDS (qos.py), so every sample must arrive.
    """
    n = 3000
    logger = make_logger(tmp_path / 'bag', [topics.TRUE_JOINT_STATES])
    executor.add_node(logger)
    pub = probe.create_publisher(JointState, topics.TRUE_JOINT_STATES, qos.RECORD_QOS)
    wait_matched(spin_until, executor, [pub])
    for k in range(n):
        pub.publish(joint_state_msg(JOINT_NAMES, np.full(6, float(k)), stamp=k))
    assert spin_until(executor, lambda: logger.message_counts['/sim/true_joint_states'] == n,
                      DELIVERY_TIMEOUT_S), logger.message_counts
    logger.on_shutdown()
    _, q = joint_state_series(read_bag(tmp_path / 'bag')['/sim/true_joint_states'])
    np.testing.assert_array_equal(q[:, 0], np.arange(n))


def test_what_a_crash_leaves_holds_exactly_the_flushed_messages(
        tmp_path, executor, probe, make_logger, spin_until):
    """
    A copy of the open bag (what SIGKILL leaves on disk) reindexes to the flushed messages.

    flush() closes the pending chunk; messages after it stay in memory until the next flush
    (their ~10 kB are far below rosbags' 1 MiB chunk), so a copy taken then holds exactly
    ``messages_flushed`` of them, whether or not the 1 s timer fired in between.
    """
    n = 200
    logger = make_logger(tmp_path / 'bag', [topics.JOINT_STATES])
    executor.add_node(logger)
    pub = probe.create_publisher(JointState, topics.JOINT_STATES, qos.RECORD_QOS)
    wait_matched(spin_until, executor, [pub])
    copies = []
    for batch in range(2):
        for k in range(batch * n, (batch + 1) * n):
            pub.publish(joint_state_msg(JOINT_NAMES, np.full(6, float(k)), stamp=k))
        want = (batch + 1) * n
        assert spin_until(executor, lambda: logger.message_counts['/joint_states'] == want,
                          DELIVERY_TIMEOUT_S), logger.message_counts
        if batch == 0:
            logger.flush()
            assert logger.messages_flushed == n
        copy = tmp_path / f'crash{batch}'
        shutil.copytree(tmp_path / 'bag', copy)
        copies.append((copy, logger.messages_flushed))
    logger.on_shutdown()
    for copy, flushed in copies:
        assert not (copy / 'metadata.yaml').exists()
        assert reindex(copy).message_counts == {'/joint_states': flushed}
        for reader in READERS:
            _, q = joint_state_series(reader(copy)['/joint_states'])
            np.testing.assert_array_equal(q[:, 0], np.arange(flushed))
    assert n <= copies[1][1] <= 2 * n


def test_sim_time_bag_stamps_are_receive_times_made_strictly_increasing(
        tmp_path, executor, probe, make_logger, spin_until):
    """Under a constant sim time each further message is stamped 1 ns later."""
    bag = tmp_path / 'bag'
    logger = make_logger(bag, [topics.JOINT_STATES], use_sim_time=True)
    executor.add_node(logger)
    clock_pub = probe.create_publisher(Clock, topics.CLOCK, qos.STATE_QOS)
    js_pub = probe.create_publisher(JointState, topics.JOINT_STATES, qos.STATE_QOS)
    wait_matched(spin_until, executor, [clock_pub, js_pub])

    def set_clock(ns):
        clock_pub.publish(Clock(clock=time_from_ns(ns)))
        assert spin_until(executor, lambda: logger.get_clock().now().nanoseconds == ns,
                          DELIVERY_TIMEOUT_S)

    set_clock(5_000_000_000)
    for k in range(3):
        js_pub.publish(joint_state_msg(JOINT_NAMES, np.full(6, k), stamp=k))
    assert spin_until(executor, lambda: logger.message_counts['/joint_states'] == 3,
                      DELIVERY_TIMEOUT_S)
    set_clock(6_000_000_000)
    js_pub.publish(joint_state_msg(JOINT_NAMES, np.full(6, 3.0), stamp=3))
    assert spin_until(executor, lambda: logger.message_counts['/joint_states'] == 4,
                      DELIVERY_TIMEOUT_S)
    logger.on_shutdown()
    for reader in READERS:
        messages = reader(bag)['/joint_states']
        assert [t for t, _ in messages] == [5_000_000_000, 5_000_000_001, 5_000_000_002,
                                            6_000_000_000]
        assert [stamp_ns(m) for _, m in messages] == [0, 1, 2, 3]


def test_diagnostics_report_the_message_counts(tmp_path, executor, probe, make_logger,
                                               spin_until):
    """The diagnostics status carries one counter per recorded topic."""
    logger = make_logger(tmp_path / 'bag', [topics.JOINT_STATES],
                         diagnostics_period_s=0.05)
    executor.add_node(logger)
    received = []
    probe.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, received.append,
                              qos.DIAGNOSTICS_QOS)
    js_pub = probe.create_publisher(JointState, topics.JOINT_STATES, qos.STATE_QOS)
    wait_matched(spin_until, executor, [js_pub])
    for k in range(5):
        js_pub.publish(joint_state_msg(JOINT_NAMES, np.zeros(6), stamp=k))

    def reported():
        for array in received:
            values = {kv.key: kv.value for kv in array.status[0].values}
            if values.get('/joint_states') == '5':
                return values
        return None

    assert spin_until(executor, lambda: reported() is not None, DELIVERY_TIMEOUT_S)
    assert reported()['messages_lost'] == '0'
    executor.remove_node(logger)
    logger.destroy_node()
    # destroy_node without on_shutdown still finishes the bag
    assert [len(m) for m in read_bag(tmp_path / 'bag').values()] == [5]


def test_default_topics_are_the_whole_contract_and_parameters_read_only(tmp_path, make_logger):
    """Without a topics parameter every contract topic, /clock included, is recorded."""
    bag = tmp_path / 'bag'
    logger = make_logger(bag)
    try:
        assert set(logger.message_counts) == {
            n if n.startswith('/') else '/' + n for n in topics.TOPIC_NAMES}
        result = logger.set_parameters([Parameter('bag_path', value=str(tmp_path / 'other'))])
        assert not result[0].successful
    finally:
        logger.destroy_node()
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    types = {e['topic_metadata']['name']: e['topic_metadata']['type']
             for e in info['topics_with_message_count']}
    assert types['/clock'] == 'rosgraph_msgs/msg/Clock'
    assert types['/contour_error_local'] == 'geometry_msgs/msg/Vector3Stamped'
    assert len(types) == len(topics.TOPICS)


def test_existing_non_empty_bag_path_is_refused(tmp_path, make_logger):
    """A directory holding anything is never written into, and stays as it was."""
    bag = tmp_path / 'bag'
    bag.mkdir()
    (bag / 'old.mcap').write_bytes(b'precious')
    with pytest.raises(BagPathError, match=r'exists and is not empty \(old\.mcap\)'):
        make_logger(bag)
    assert sorted(p.name for p in bag.iterdir()) == ['old.mcap']
    assert (bag / 'old.mcap').read_bytes() == b'precious'


def test_bag_path_that_is_a_file_is_refused(tmp_path, make_logger):
    """A regular file at bag_path is refused."""
    target = tmp_path / 'file'
    target.write_text('x')
    with pytest.raises(BagPathError, match='is not a directory'):
        make_logger(target)


def test_existing_empty_directory_is_used(tmp_path, make_logger):
    """An empty directory (e.g. made by a launcher) is accepted and becomes the bag."""
    bag = tmp_path / 'bag'
    bag.mkdir()
    make_logger(bag, [topics.JOINT_STATES]).destroy_node()
    assert (bag / 'metadata.yaml').is_file()


@pytest.mark.parametrize('names, error, match', [
    (['joint_states', 'odom'], topics.UnknownTopicError, "'odom' is not in the"),
    (['joint_states', 'joint_states'], LoggerConfigError, 'more than once'),
])
def test_invalid_topics_are_refused_without_leaving_a_bag(tmp_path, make_logger, names, error,
                                                          match):
    """Unknown or duplicate topic names are refused before anything is created."""
    with pytest.raises(error, match=match):
        make_logger(tmp_path / 'bag', names)
    assert not (tmp_path / 'bag').exists()


def test_readers_reject_missing_and_unfinished_bags(tmp_path):
    """A missing directory, and one without metadata.yaml (never closed), are BagErrors."""
    for reader in READERS:
        with pytest.raises(BagError, match='does not exist'):
            reader(tmp_path / 'nothing')
    partial = tmp_path / 'partial'
    partial.mkdir()
    (partial / 'partial.mcap').write_bytes(b'\x89MCAP0\r\n')
    for reader in READERS:
        with pytest.raises(BagError, match=r'no metadata\.yaml \(found: partial\.mcap\)'):
            reader(partial)
