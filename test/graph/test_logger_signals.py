"""
Multi-process: the real error_logger closes its bag on SIGINT and SIGTERM; SIGKILL is reindexed.

The logger runs in its own process group with ROS_DOMAIN_ID set explicitly in its environment;
this process publishes through a private context on the same domain, waits for discovery by
counting matched subscriptions and for delivery by reading the logger's diagnostics counters,
then signals the process group and checks the bag with both readers. A process still running
at the end is killed through its process group, never by name (``start_node`` in conftest.py).
"""

import pathlib
import signal

from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import JointState
from sr4c_contour.analysis.bag_reader import BagError, read_bag, read_bag_mcap
from sr4c_contour.analysis.reindex import reindex
from sr4c_contour.ros import qos, topics
from sr4c_contour.ros.conversions import arrays_from_joint_state, joint_state_msg
from sr4c_contour.ros.topics import JOINT_NAMES
from std_msgs.msg import String

START_TIMEOUT_S = 30.0  # interpreter re-exec, rclpy, rosbags imports and discovery
DELIVERY_TIMEOUT_S = 15.0
EXIT_TIMEOUT_S = 15.0
UNMATCH_TIMEOUT_S = 60.0  # a killed participant's lease: 20 s by default
N_MESSAGES = 100
PATH_YAML = 'kind: nurbs\ndegree: 3\n'


@pytest.fixture
def start_logger(start_node):
    """Provide ``start(bag, topic_names) -> NodeProcess``: error_logger recording them."""
    def start(bag: pathlib.Path, topic_names):
        return start_node('error_logger', [
            '--ros-args', '-p', f'bag_path:={bag}', '-p', f'topics:=[{", ".join(topic_names)}]',
            '-p', 'diagnostics_period_s:=0.1'])
    return start


class Recording:
    """
    A probe that publishes joint_states to a started error_logger and reads its counters.

    The path definition is latched before the logger starts; :meth:`start` starts the logger
    on both topics and waits until both publishers matched its subscriptions.
    """

    def __init__(self, context, start_logger, bag: pathlib.Path) -> None:
        """Create the probe, its publishers and its diagnostics subscription."""
        self.node = rclpy.create_node('recording_probe', context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.bag = bag
        self._start_logger = start_logger
        self.path_pub = self.node.create_publisher(String, topics.PATH_DEFINITION,
                                                   qos.LATCHED_QOS)
        self.path_pub.publish(String(data=PATH_YAML))  # before the logger starts
        # a burst of N > STATE_DEPTH can overwrite unacknowledged samples in the writer's
        # keep-last history (see qos.py); these tests are about the logger, so publish deep
        self.js_pub = self.node.create_publisher(JointState, topics.JOINT_STATES,
                                                 qos.RECORD_QOS)
        self.counters: dict[str, str] = {}
        self.node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS,
                                      self._on_diagnostics, qos.DIAGNOSTICS_QOS)
        self.logger = None

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            self.counters.update({kv.key: kv.value for kv in status.values})

    def start(self, spin_until):
        """Start the logger and wait for discovery; return the logger process."""
        self.logger = logger = self._start_logger(
            self.bag, [topics.JOINT_STATES, topics.PATH_DEFINITION])
        matched = spin_until(
            self.executor, lambda: not logger.alive() or (
                self.js_pub.get_subscription_count() >= 1
                and self.path_pub.get_subscription_count() >= 1), START_TIMEOUT_S)
        assert matched and logger.alive(), logger.output()
        return logger

    def publish(self, q: np.ndarray, stamp_ns: int) -> None:
        """Publish one joint state."""
        self.js_pub.publish(joint_state_msg(JOINT_NAMES, q, stamp=stamp_ns))

    def wait_until_unmatched(self, spin_until) -> bool:
        """
        Spin until the probe's publishers match no subscription any more; tell whether they do.

        After a SIGKILL the logger's endpoints stay matched until its participant's lease
        runs out (Fast DDS's default, 20 s): destroying the probe before that crashed the test
        process once, in ``Node.destroy_node`` (see :meth:`close`).
        """
        return spin_until(self.executor, lambda: self.js_pub.get_subscription_count() == 0
                          and self.path_pub.get_subscription_count() == 0, UNMATCH_TIMEOUT_S)

    def close(self) -> None:
        """
        Stop the executor and destroy the probe (the logger is reaped by its fixture).

        A test that kills the logger waits first (:meth:`wait_until_unmatched`): one full run
        of the suite crashed with a segmentation fault in rclpy's ``Node.destroy_node``
        (``destroy_when_not_in_use`` of the node itself) in the teardown right after the
        SIGKILL test, while the killed logger was still matched (the known class of rclpy/rmw
        races on destruction, ros2/rclpy#663, ros2/rmw_fastrtps#717).
        """
        self.executor.shutdown()
        self.node.destroy_node()


@pytest.fixture
def recording(ros_context, start_logger, tmp_path):
    """Provide a :class:`Recording` into ``tmp_path/bag``; closed after the test."""
    recording = Recording(ros_context, start_logger, tmp_path / 'bag')
    try:
        yield recording
    finally:
        recording.close()


def check_bag(bag: pathlib.Path, q_sent: np.ndarray, count: int) -> None:
    """
    Check a bag with both readers: the path definition and the first ``count`` joint states.

    :param bag: the bag directory.
    :param q_sent: the positions published, in order; message k was stamped k + 1 ns.
    :param count: how many joint states the bag must hold (a prefix of what was sent).
    """
    for reader in (read_bag, read_bag_mcap):
        data = reader(bag)
        assert {t: len(m) for t, m in data.items()} == {
            '/joint_states': count, '/path_definition': 1}, reader.__name__
        for k, (_, msg) in enumerate(data['/joint_states']):
            arrays = arrays_from_joint_state(msg, JOINT_NAMES)
            assert arrays.stamp_ns == k + 1
            np.testing.assert_array_equal(arrays.q, q_sent[k])
        assert data['/path_definition'][0][1].data == PATH_YAML


@pytest.mark.parametrize('signum', [signal.SIGINT, signal.SIGTERM],
                         ids=['SIGINT', 'SIGTERM'])
def test_signal_closes_bag_with_every_acknowledged_message(signum, recording, spin_until):
    """All N messages the logger acknowledged before the signal are in the closed bag."""
    logger = recording.start(spin_until)
    counters, bag = recording.counters, recording.bag
    q_sent = np.random.default_rng(3).uniform(-3.0, 3.0, size=(N_MESSAGES, 6))
    for k in range(N_MESSAGES):
        recording.publish(q_sent[k], k + 1)
    acknowledged = spin_until(
        recording.executor, lambda: counters.get('/joint_states') == str(N_MESSAGES)
        and counters.get('/path_definition') == '1', DELIVERY_TIMEOUT_S)
    assert acknowledged, f'diagnostics {counters}\n{logger.output()}'

    logger.signal(signum)
    assert logger.wait(EXIT_TIMEOUT_S) == 0, logger.output()
    output = logger.output()
    assert f'{signum.name} received' in output and 'closed bag' in output, output

    check_bag(bag, q_sent, N_MESSAGES)


def test_existing_bag_path_makes_the_executable_exit_with_the_reason(tmp_path, start_logger):
    """A refused configuration ends the process with code 2 and the reason, no traceback."""
    bag = tmp_path / 'bag'
    bag.mkdir()
    (bag / 'keep.txt').write_text('x')
    logger = start_logger(bag, [topics.JOINT_STATES])
    code = logger.wait(START_TIMEOUT_S)
    output = logger.output()
    assert code == 2, output
    assert 'exists and is not empty (keep.txt)' in output, output
    assert 'Traceback' not in output, output
    assert sorted(p.name for p in bag.iterdir()) == ['keep.txt']


def test_sigkill_mid_run_loses_only_the_unflushed_chunk(recording, spin_until):
    """
    SIGKILL while messages stream in: reindex recovers every message up to the last flush.

    The first N_MESSAGES are published and the test waits until the logger's diagnostics say
    they are flushed (its 1 s flush timer, not a 1 MiB chunk: they are ~25 kB). Then a second
    stream is published and the logger is killed while it arrives. The rebuilt bag must hold a
    prefix of what was published, in order and unchanged, at least as long as the last flushed
    count the logger reported, read alike by rosbags and by the mcap ROS 2 reader.
    """
    logger = recording.start(spin_until)
    counters, bag, executor = recording.counters, recording.bag, recording.executor
    n_total = 3 * N_MESSAGES
    q_sent = np.random.default_rng(5).uniform(-3.0, 3.0, size=(n_total, 6))
    for k in range(N_MESSAGES):
        recording.publish(q_sent[k], k + 1)
    flushed = spin_until(
        executor, lambda: int(counters.get('messages_flushed', '0')) >= N_MESSAGES + 1,
        DELIVERY_TIMEOUT_S)
    assert flushed, f'diagnostics {counters}\n{logger.output()}'
    for k in range(N_MESSAGES, n_total):
        recording.publish(q_sent[k], k + 1)
        executor.spin_once(timeout_sec=0.0)  # keep the last diagnostics current
    last_flushed = int(counters['messages_flushed'])
    logger.signal(signal.SIGKILL)
    assert logger.wait(EXIT_TIMEOUT_S) == -signal.SIGKILL
    # before the probe is destroyed (Recording.close), its publishers forget the dead logger
    assert recording.wait_until_unmatched(spin_until), 'the killed logger is still matched'

    assert not (bag / 'metadata.yaml').exists()
    with pytest.raises(BagError, match='no metadata.yaml'):
        read_bag(bag)
    result = reindex(bag)
    assert result.rebuilt and result.truncated_files == (f'{bag.name}.mcap',)
    recovered = result.message_counts[f'/{topics.JOINT_STATES}']
    assert result.message_counts[f'/{topics.PATH_DEFINITION}'] == 1
    assert last_flushed - 1 <= recovered <= n_total, (last_flushed, recovered)
    check_bag(bag, q_sent, recovered)
