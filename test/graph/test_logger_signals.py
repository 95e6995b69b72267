"""
Multi-process: the real error_logger closes its bag on SIGINT and SIGTERM; SIGKILL is reindexed.

The logger runs in its own process group with ROS_DOMAIN_ID set explicitly in its environment;
this process publishes through a private context on the same domain, waits for discovery by
counting matched subscriptions and for delivery by reading the logger's diagnostics counters,
then signals the process group and checks the bag with both readers. A process still running
at the end is killed through its process group, never by name.
"""

import filecmp
import os
import pathlib
import signal
import subprocess
import sys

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

REPO = pathlib.Path(__file__).resolve().parents[2]
COLCON_INSTALL = REPO / '.colcon' / 'install' / 'sr4c_contour'
START_TIMEOUT_S = 30.0  # interpreter re-exec, rclpy, rosbags imports and discovery
DELIVERY_TIMEOUT_S = 15.0
EXIT_TIMEOUT_S = 15.0
N_MESSAGES = 100
PATH_YAML = 'kind: nurbs\ndegree: 3\n'


def _installed_copy_is_current(site_packages: pathlib.Path) -> bool:
    """Tell whether an installed sr4c_contour has the same Python sources as this checkout."""
    source = REPO / 'sr4c_contour'
    for path in source.rglob('*.py'):
        installed = site_packages / 'sr4c_contour' / path.relative_to(source)
        if not installed.is_file() or not filecmp.cmp(path, installed, shallow=False):
            return False
    return True


def logger_command() -> tuple[list[str], list[str], str]:
    """
    Choose how to start error_logger: installed executable if there is a current one.

    :return: (command, PYTHONPATH entries to prepend, description). In order of preference:
        the executable of a sourced workspace (ament index, environment as inherited), the
        executable in this repository's .colcon/install when its sources match the checkout,
        else ``python -m sr4c_contour.nodes.error_logger`` with the repository on PYTHONPATH.
    """
    try:
        from ament_index_python.packages import get_package_prefix
        prefix = pathlib.Path(get_package_prefix('sr4c_contour'))
        exe = prefix / 'lib' / 'sr4c_contour' / 'error_logger'
        if exe.is_file():
            return [str(exe)], [], f'installed executable {exe}'
    except (LookupError, OSError, ValueError):
        pass  # not in a sourced workspace
    exe = COLCON_INSTALL / 'lib' / 'sr4c_contour' / 'error_logger'
    site = COLCON_INSTALL / 'lib' / f'python{sys.version_info[0]}.{sys.version_info[1]}' / \
        'site-packages'
    if exe.is_file() and _installed_copy_is_current(site):
        return [str(exe)], [str(site)], f'colcon install {exe}'
    return ([sys.executable, '-m', 'sr4c_contour.nodes.error_logger'], [str(REPO)],
            'python -m sr4c_contour.nodes.error_logger from the checkout')


class LoggerProcess:
    """The error_logger started in its own process group, output to a file."""

    def __init__(self, env: dict, bag: pathlib.Path, log: pathlib.Path, topic_names) -> None:
        """Start the process; see logger_command for which executable."""
        command, self.pythonpath, self.description = logger_command()
        args = ['--ros-args', '-p', f'bag_path:={bag}',
                '-p', f'topics:=[{", ".join(topic_names)}]',
                '-p', 'diagnostics_period_s:=0.1']
        self.log = log
        self._log_file = open(log, 'wb')
        self.process = subprocess.Popen(command + args, env=env(self.pythonpath),
                                        stdout=self._log_file, stderr=subprocess.STDOUT,
                                        stdin=subprocess.DEVNULL, start_new_session=True)

    def output(self) -> str:
        """Return everything the process printed so far."""
        self._log_file.flush()
        return f'[{self.description}]\n' + self.log.read_text(errors='replace')

    def alive(self) -> bool:
        """Tell whether the process is still running."""
        return self.process.poll() is None

    def signal(self, signum: int) -> None:
        """Send a signal to the process group (the logger only)."""
        os.killpg(self.process.pid, signum)

    def close(self) -> None:
        """Kill the process group if still running, and reap it."""
        try:
            if self.alive():
                os.killpg(self.process.pid, signal.SIGKILL)
            self.process.wait(timeout=EXIT_TIMEOUT_S)
        finally:
            self._log_file.close()


@pytest.fixture
def start_logger(ros_subprocess_env, tmp_path):
    """Provide ``start(bag, topic_names)``; every process started is reaped afterwards."""
    started = []

    def start(bag: pathlib.Path, topic_names) -> LoggerProcess:
        proc = LoggerProcess(ros_subprocess_env, bag, tmp_path / f'logger{len(started)}.log',
                             topic_names)
        started.append(proc)
        return proc

    try:
        yield start
    finally:
        for proc in started:
            proc.close()


@pytest.mark.parametrize('signum', [signal.SIGINT, signal.SIGTERM],
                         ids=['SIGINT', 'SIGTERM'])
def test_signal_closes_bag_with_every_acknowledged_message(signum, tmp_path, ros_context,
                                                           start_logger, spin_until):
    """All N messages the logger acknowledged before the signal are in the closed bag."""
    probe = rclpy.create_node('signal_probe', context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(probe)
    try:
        path_pub = probe.create_publisher(String, topics.PATH_DEFINITION, qos.LATCHED_QOS)
        path_pub.publish(String(data=PATH_YAML))  # before the logger starts
        # a burst of N > STATE_DEPTH can overwrite unacknowledged samples in the writer's
        # keep-last history (see qos.py); this test is about the logger, so publish deep
        js_pub = probe.create_publisher(JointState, topics.JOINT_STATES, qos.RECORD_QOS)
        counters = {}

        def on_diagnostics(msg: DiagnosticArray) -> None:
            for status in msg.status:
                counters.update({kv.key: kv.value for kv in status.values})

        probe.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, on_diagnostics,
                                  qos.DIAGNOSTICS_QOS)

        bag = tmp_path / 'bag'
        logger = start_logger(bag, [topics.JOINT_STATES, topics.PATH_DEFINITION])
        matched = spin_until(
            executor, lambda: not logger.alive() or (js_pub.get_subscription_count() >= 1
                                                     and path_pub.get_subscription_count() >= 1),
            START_TIMEOUT_S)
        assert matched and logger.alive(), logger.output()

        q_sent = np.random.default_rng(3).uniform(-3.0, 3.0, size=(N_MESSAGES, 6))
        for k in range(N_MESSAGES):
            js_pub.publish(joint_state_msg(JOINT_NAMES, q_sent[k], stamp=k + 1))
        acknowledged = spin_until(
            executor, lambda: counters.get('/joint_states') == str(N_MESSAGES)
            and counters.get('/path_definition') == '1', DELIVERY_TIMEOUT_S)
        assert acknowledged, f'diagnostics {counters}\n{logger.output()}'

        logger.signal(signum)
        try:
            code = logger.process.wait(timeout=EXIT_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            pytest.fail(f'logger ignored {signum.name}:\n{logger.output()}')
        assert code == 0, logger.output()
        output = logger.output()
        assert f'{signum.name} received' in output and 'closed bag' in output, output
    finally:
        executor.shutdown()
        probe.destroy_node()

    for reader in (read_bag, read_bag_mcap):
        data = reader(bag)
        assert {t: len(m) for t, m in data.items()} == {
            '/joint_states': N_MESSAGES, '/path_definition': 1}, reader.__name__
        for k, (_, msg) in enumerate(data['/joint_states']):
            arrays = arrays_from_joint_state(msg, JOINT_NAMES)
            assert arrays.stamp_ns == k + 1
            np.testing.assert_array_equal(arrays.q, q_sent[k])
        assert data['/path_definition'][0][1].data == PATH_YAML


def test_existing_bag_path_makes_the_executable_exit_with_the_reason(tmp_path, start_logger):
    """A refused configuration ends the process with code 2 and the reason, no traceback."""
    bag = tmp_path / 'bag'
    bag.mkdir()
    (bag / 'keep.txt').write_text('x')
    logger = start_logger(bag, [topics.JOINT_STATES])
    try:
        code = logger.process.wait(timeout=START_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        pytest.fail(f'logger did not refuse the bag path:\n{logger.output()}')
    output = logger.output()
    assert code == 2, output
    assert 'exists and is not empty (keep.txt)' in output, output
    assert 'Traceback' not in output, output
    assert sorted(p.name for p in bag.iterdir()) == ['keep.txt']


def test_sigkill_mid_run_loses_only_the_unflushed_chunk(tmp_path, ros_context, start_logger,
                                                        spin_until):
    """
    SIGKILL while messages stream in: reindex recovers every message up to the last flush.

    The first N_MESSAGES are published and the test waits until the logger's diagnostics say
    they are flushed (its 1 s flush timer, not a 1 MiB chunk: they are ~25 kB). Then a second
    stream is published and the logger is killed while it arrives. The rebuilt bag must hold a
    prefix of what was published, in order and unchanged, at least as long as the last flushed
    count the logger reported, read alike by rosbags and by the mcap ROS 2 reader.
    """
    probe = rclpy.create_node('kill_probe', context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(probe)
    try:
        path_pub = probe.create_publisher(String, topics.PATH_DEFINITION, qos.LATCHED_QOS)
        path_pub.publish(String(data=PATH_YAML))
        js_pub = probe.create_publisher(JointState, topics.JOINT_STATES, qos.RECORD_QOS)
        counters = {}

        def on_diagnostics(msg: DiagnosticArray) -> None:
            for status in msg.status:
                counters.update({kv.key: kv.value for kv in status.values})

        probe.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, on_diagnostics,
                                  qos.DIAGNOSTICS_QOS)
        bag = tmp_path / 'bag'
        logger = start_logger(bag, [topics.JOINT_STATES, topics.PATH_DEFINITION])
        matched = spin_until(
            executor, lambda: not logger.alive() or (js_pub.get_subscription_count() >= 1
                                                     and path_pub.get_subscription_count() >= 1),
            START_TIMEOUT_S)
        assert matched and logger.alive(), logger.output()

        n_total = 3 * N_MESSAGES
        q_sent = np.random.default_rng(5).uniform(-3.0, 3.0, size=(n_total, 6))
        for k in range(N_MESSAGES):
            js_pub.publish(joint_state_msg(JOINT_NAMES, q_sent[k], stamp=k + 1))
        flushed = spin_until(
            executor, lambda: int(counters.get('messages_flushed', '0')) >= N_MESSAGES + 1,
            DELIVERY_TIMEOUT_S)
        assert flushed, f'diagnostics {counters}\n{logger.output()}'
        for k in range(N_MESSAGES, n_total):
            js_pub.publish(joint_state_msg(JOINT_NAMES, q_sent[k], stamp=k + 1))
            executor.spin_once(timeout_sec=0.0)  # keep the last diagnostics current
        last_flushed = int(counters['messages_flushed'])
        logger.signal(signal.SIGKILL)
        assert logger.process.wait(timeout=EXIT_TIMEOUT_S) == -signal.SIGKILL
    finally:
        executor.shutdown()
        probe.destroy_node()

    assert not (bag / 'metadata.yaml').exists()
    with pytest.raises(BagError, match='no metadata.yaml'):
        read_bag(bag)
    result = reindex(bag)
    assert result.rebuilt and result.truncated_files == (f'{bag.name}.mcap',)
    recovered = result.message_counts[f'/{topics.JOINT_STATES}']
    assert result.message_counts[f'/{topics.PATH_DEFINITION}'] == 1
    assert last_flushed - 1 <= recovered <= n_total, (last_flushed, recovered)
    for reader in (read_bag, read_bag_mcap):
        data = reader(bag)
        assert len(data['/joint_states']) == recovered, reader.__name__
        for k, (_, msg) in enumerate(data['/joint_states']):
            arrays = arrays_from_joint_state(msg, JOINT_NAMES)
            assert arrays.stamp_ns == k + 1
            np.testing.assert_array_equal(arrays.q, q_sent[k])
        assert data['/path_definition'][0][1].data == PATH_YAML
