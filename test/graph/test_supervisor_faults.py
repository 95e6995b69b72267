"""
Faults an operator meets, on the real command: ``scripts/run_graph.sh`` runs the real graph.

Each test runs one short run (1.6 s of sim time) through the command, with a probe in this
process (private context, the run's domain) that follows the recorder's counters; once the
recorder has recorded MID_RUN_STEPS local contour errors, the test does what an operator or a
fault would: SIGINT to robot_sim's process group (issue 25, 5d), SIGKILL to the recorder's
(item 1), a file size limit on the recorder, which then fails to write as on a full disk
(item 6: Python ignores SIGXFSZ, so a write past the limit fails with EFBIG). The fourth runs
the trajectory node through a wrapper (first on AMENT_PREFIX_PATH) whose rclpy shutdown never
returns (issue 20 item 3, issue 25 item 8). Processes are found through the pid files the
command writes, never by name; the command stops everything it started, and a test that fails
kills what is left by process group.
"""

import os
import pathlib
import resource
import signal
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray
import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from sr4c_contour.ros import qos, topics

from test_full_graph import COMMON, finish, graph_env, node_logs, SCRIPT, sourced, start

RUN = 'fault'
N_STEPS = 1601
SCENARIO = 'name: faults' + COMMON % {'duration': 0.8, 'settle': 0.8} + f"""
runs:
  - name: {RUN}
    plant: {{preset: ideal}}
"""
COMMAND_TIMEOUT_S = 300.0  # start-up, 1.6 s of lockstep, analyze, on a loaded machine
MID_RUN_STEPS = 200
STOP_TIMEOUT_S = 2.0       # --stop-timeout: how long the hung node is given
HANG = """#!{python}
# the trajectory node, whose rclpy shutdown never returns (a hang after SIGINT)
import time

import rclpy
from sr4c_contour.nodes import trajectory


def hang_in_shutdown(*args, **kwargs):
    while True:
        time.sleep(0.1)


rclpy.try_shutdown = hang_in_shutdown
raise SystemExit(trajectory.main())
"""


class Probe:
    """A node on the run's domain that keeps the recorder's last counters."""

    def __init__(self, domain_id: int) -> None:
        """Create it on a private context."""
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node('fault_probe', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.recorded: dict[str, str] = {}
        self.node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self._on_status,
                                      qos.DIAGNOSTICS_QOS)

    def _on_status(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name.endswith(': recorder'):
                self.recorded = {kv.key: kv.value for kv in status.values}

    def wait_mid_run(self, process, timeout_s: float, flushed: bool) -> bool:
        """
        Spin until the recorder has MID_RUN_STEPS contour errors (or the command ended).

        With ``flushed``, also until it has flushed a chunk holding messages (its diagnostics'
        ``messages_flushed``): a recorder killed before its first flush leaves nothing to
        recover, which is another fault than the one a test of a lost recorder is about.
        """
        deadline = time.monotonic() + timeout_s
        while process.poll() is None and time.monotonic() < deadline:
            recorded = int(self.recorded.get('/contour_error_local', '0'))
            has_chunk = int(self.recorded.get('messages_flushed', '0')) > 0
            if recorded >= MID_RUN_STEPS and (has_chunk or not flushed):
                return True
            self.executor.spin_once(timeout_sec=0.02)
        return False

    def close(self) -> None:
        """Destroy the node and its context."""
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()


@pytest.fixture
def command(install, tmp_path, ros_subprocess_env, ros_domain_id):
    """Provide ``run(act, prefix=None, extra=(), flushed=False) -> (code, output, out)``."""
    scenario = tmp_path / 'scenario.yaml'
    scenario.write_text(SCENARIO)
    out = tmp_path / 'graph'

    def run(act, prefix: pathlib.Path = None, extra=(), flushed: bool = False):
        env = graph_env(ros_subprocess_env)
        args = sourced(install, str(SCRIPT), str(scenario), '--out', str(out), *extra)
        if prefix is not None:  # in front of what sourcing the install space sets
            args = ['bash', '-c', f'source "$1" && export AMENT_PREFIX_PATH="{prefix}:'
                    '$AMENT_PREFIX_PATH" && exec "${@:2}"', 'bash', str(install), str(SCRIPT),
                    str(scenario), '--out', str(out), *extra]
        log = tmp_path / 'command.log'
        process = start(args, env, log)
        probe = Probe(ros_domain_id)
        try:
            if act is not None:
                assert probe.wait_mid_run(process, COMMAND_TIMEOUT_S, flushed), \
                    log.read_text(errors='replace') + node_logs(out, RUN)
                act(out / 'logs' / RUN)
        finally:
            probe.close()
            output = finish(process, COMMAND_TIMEOUT_S, log)
        return process.returncode, output, out
    return run


def pid_of(logs: pathlib.Path, node: str) -> int:
    """Return a node's pid (its process group) from the command's pid file."""
    return int((logs / f'{node}.pid').read_text())


def test_sigint_to_robot_sim_is_an_operators_interrupt_not_a_recorder_loss(command):
    """
    Issue 25, 5d: robot_sim interrupted mid-run exits 130 and the command says so.

    Before: robot_sim exited 0, the command took the incomplete bag for a recorder loss,
    repeated the run and exited 0.
    """
    code, output, out = command(lambda logs: os.killpg(pid_of(logs, 'robot_sim'),
                                                       signal.SIGINT))
    logs = node_logs(out, RUN)
    assert code == 1, output + logs
    assert f'robot_sim of run {RUN} was interrupted (SIGINT, not sent by this supervisor)' \
        in output, output
    assert 'interrupted by the operator' in output and 'not a result' in output
    assert 'running it again' not in output and 'lost recorder' not in output, output
    assert 'interrupted: ' in (out / 'logs' / RUN / 'robot_sim.log').read_text()
    assert f'[run_graph] run {RUN} FAILED' in output


def test_a_killed_recorder_is_reported_as_a_lost_recorder(command):
    """
    Issue 25, 1 (the supervisor's side): SIGKILL to the recorder mid-run.

    The run is not a result (exit 1) and the command says the recorder was lost, whatever the
    lockstep does meanwhile; the bag is rebuilt from the flushed chunks and said to be partial.
    """
    code, output, out = command(lambda logs: os.killpg(pid_of(logs, 'error_logger'),
                                                       signal.SIGKILL), flushed=True)
    assert code == 1, output + node_logs(out, RUN)
    assert (f'the recorder (error_logger) of run {RUN} exited with status 137 (SIGKILL) during '
            'the run') in output, output
    assert 'lost recorder' in output and 'numbers are not a result without its bag' in output
    assert 'the recorder did not close its bag' in output, output
    assert 'interrupted by the operator' not in output and 'running it again' not in output


def test_a_recorder_that_cannot_write_its_bag_is_a_lost_recorder(command):
    """
    Issue 25, 6 (the supervisor's side): the recorder's writes fail as on a full disk.

    The file size limit is set on the running recorder just above its bag's size; its next
    chunk fails (EFBIG, as ENOSPC would) and it dies: exit 3 (the recorder's "recording failed"),
    the command exits 1, the partial bag said to be so.
    """
    def fill_disk(logs: pathlib.Path) -> None:
        pid = pid_of(logs, 'error_logger')
        [mcap] = (logs.parents[1] / 'bags' / RUN).glob('*.mcap')
        limit = mcap.stat().st_size + 4096
        resource.prlimit(pid, resource.RLIMIT_FSIZE, (limit, limit))

    # once a chunk is on disk: a recorder that fails before its first flush leaves no bag
    code, output, out = command(fill_disk, flushed=True)
    logger_log = (out / 'logs' / RUN / 'error_logger.log').read_text()
    assert code == 1, output + node_logs(out, RUN)
    assert 'File too large' in logger_log, logger_log
    assert f'the recorder (error_logger) of run {RUN} exited with status 3 during the run' in \
        output, output
    assert 'lost recorder' in output and 'complete (' in output and 'it ends early' in output


def test_a_node_that_hangs_after_sigint_is_killed_with_its_stacks_and_the_run_counts(
        command, tmp_path):
    """
    Issue 20, 3 / issue 25, 8: trajectory does not exit after SIGINT (its shutdown hangs).

    The command dumps its Python stacks into its log, kills it, says so loudly, and, the bag
    being complete, counts the run: exit 0. Before: exit 1, and no stacks.
    """
    prefix = tmp_path / 'hang_prefix'
    exe = prefix / 'lib' / 'sr4c_contour' / 'trajectory'
    exe.parent.mkdir(parents=True)
    exe.write_text(HANG.format(python=sys.executable))
    exe.chmod(0o755)
    code, output, out = command(None, prefix, ('--stop-timeout', str(STOP_TIMEOUT_S)))
    trajectory_log = (out / 'logs' / RUN / 'trajectory.log').read_text()
    assert code == 0, output + node_logs(out, RUN)
    assert f'trajectory (pid {pid_of(out / "logs" / RUN, "trajectory")}) did not exit ' \
        f'{STOP_TIMEOUT_S:g} s after SIGINT: SIGKILL (its Python stacks are in' in output, output
    assert (f'WARNING: trajectory of run {RUN} did not exit {STOP_TIMEOUT_S:g} s after SIGINT '
            'and was killed (SIGKILL); its Python stacks are in') in output, output
    # faulthandler's dump: the main thread blocked in the hung shutdown, called from run_node
    assert 'Current thread 0x' in trajectory_log, trajectory_log
    dump = trajectory_log[trajectory_log.index('Current thread 0x'):]
    assert 'in hang_in_shutdown' in dump and 'in run_node' in dump, dump
    assert f'{RUN}: {out / "bags" / RUN} -- {N_STEPS} of {N_STEPS} steps (complete)' in output
    assert f'run {RUN} FAILED' not in output
