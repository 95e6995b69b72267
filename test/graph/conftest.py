"""
What the multi-process tests share: which executable to start, and a process started from it.

:func:`node_command` chooses how a node starts: the executable of an install space whose
Python sources equal this checkout's (a sourced workspace first, then this repository's
``.colcon/install``), else ``python -m sr4c_contour.nodes.<name>`` from the checkout, so a
test never runs stale code (the ``install`` fixture builds a private install space for the
tests that run the graph command). :class:`NodeProcess` runs it in its own process group with the
session's ROS_DOMAIN_ID, its output in a file; the ``start_node`` fixture reaps every process
it started (SIGKILL to the process group of one still running, never by name).
"""

from dataclasses import dataclass
import filecmp
import os
import pathlib
import signal
import subprocess
import sys
from typing import Callable, Optional

import pytest
import rclpy
import yaml

REPO = pathlib.Path(__file__).resolve().parents[2]
COLCON_INSTALL = REPO / '.colcon' / 'install' / 'sr4c_contour'
REAP_TIMEOUT_S = 15.0
BUILD_TIMEOUT_S = 120.0
SITE_PACKAGES = pathlib.Path('lib') / f'python{sys.version_info[0]}.{sys.version_info[1]}' / \
    'site-packages'


def installed_copy_is_current(site_packages: pathlib.Path) -> bool:
    """
    Tell whether an installed sr4c_contour has the same Python sources as this checkout.

    :param site_packages: the install space's site-packages directory.
    :return: True when every source file of the checkout is installed with the same content.
    """
    source = REPO / 'sr4c_contour'
    for path in source.rglob('*.py'):
        installed = site_packages / 'sr4c_contour' / path.relative_to(source)
        if not installed.is_file() or not filecmp.cmp(path, installed, shallow=False):
            return False
    return True


def _install_prefixes() -> list[pathlib.Path]:
    """Return the package prefixes to try: a sourced workspace's, then .colcon/install."""
    prefixes = []
    try:
        from ament_index_python.packages import get_package_prefix
        prefixes.append(pathlib.Path(get_package_prefix('sr4c_contour')))
    except (ImportError, LookupError, OSError, ValueError):
        pass  # not in a sourced workspace
    if COLCON_INSTALL not in prefixes:
        prefixes.append(COLCON_INSTALL)
    return prefixes


@dataclass(frozen=True)
class NodeCommand:
    """How to start one executable: the command, PYTHONPATH entries, and a description."""

    command: list[str]
    pythonpath: list[str]
    description: str


def node_command(name: str) -> NodeCommand:
    """
    Choose how to start an executable of the package.

    :param name: the executable (and the module in ``sr4c_contour.nodes``).
    :return: the installed executable of the first install space whose sources are the
        checkout's (its site-packages in front of PYTHONPATH), else ``python -m`` with the
        repository on PYTHONPATH.
    """
    for prefix in _install_prefixes():
        exe = prefix / 'lib' / 'sr4c_contour' / name
        site = prefix / SITE_PACKAGES
        if exe.is_file() and installed_copy_is_current(site):
            return NodeCommand([str(exe)], [str(site)], f'installed executable {exe}')
    return NodeCommand([sys.executable, '-m', f'sr4c_contour.nodes.{name}'], [str(REPO)],
                       f'python -m sr4c_contour.nodes.{name} from the checkout')


class NodeProcess:
    """
    An executable of the package started in its own process group, output to a file.

    :param env_for: ``env_for(pythonpath) -> environment`` (the ``ros_subprocess_env`` fixture).
    :param name: the executable.
    :param args: its arguments (``--ros-args ...``).
    :param log: the file that receives stdout and stderr.
    :param cwd: the working directory; None for this process's.
    """

    def __init__(self, env_for: Callable[[list[str]], dict], name: str, args: list[str],
                 log: pathlib.Path, cwd: Optional[pathlib.Path] = None,
                 prefix: tuple[str, ...] = ()) -> None:
        """Start the process (after ``prefix``, e.g. a limit); see node_command for which."""
        how = node_command(name)
        self.name = name
        self.description = how.description
        self.log = log
        self._log_file = open(log, 'wb')
        self.process = subprocess.Popen(
            [*prefix, *how.command, *args], env=env_for(how.pythonpath), cwd=cwd,
            stdout=self._log_file,
            stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, start_new_session=True)

    def output(self) -> str:
        """Return everything the process printed so far, after which executable it was."""
        self._log_file.flush()
        return f'[{self.description}]\n' + self.log.read_text(errors='replace')

    def alive(self) -> bool:
        """Tell whether the process is still running."""
        return self.process.poll() is None

    def signal(self, signum: int) -> None:
        """Send a signal to the process group (this process only: its own group)."""
        os.killpg(self.process.pid, signum)

    def wait(self, timeout_s: float) -> int:
        """Wait for the exit code; fail the test with the output on a timeout."""
        try:
            return self.process.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            pytest.fail(f'{self.name} did not exit within {timeout_s} s:\n{self.output()}')

    def close(self) -> None:
        """Kill the process group if still running, and reap it."""
        try:
            if self.alive():
                os.killpg(self.process.pid, signal.SIGKILL)
            self.process.wait(timeout=REAP_TIMEOUT_S)
        finally:
            self._log_file.close()


@pytest.fixture
def start_node(ros_subprocess_env, tmp_path):
    """
    Provide ``start(name, args, cwd=None, prefix=()) -> NodeProcess``; all are reaped after.

    Logs go to ``tmp_path/<name><n>.log``.
    """
    started: list[NodeProcess] = []

    def start(name: str, args: list[str], cwd: Optional[pathlib.Path] = None,
              prefix: tuple[str, ...] = ()) -> NodeProcess:
        proc = NodeProcess(ros_subprocess_env, name, args,
                           tmp_path / f'{name}{len(started)}.log', cwd, prefix)
        started.append(proc)
        return proc

    try:
        yield start
    finally:
        for proc in started:
            proc.close()


@pytest.fixture(scope='session')
def install(tmp_path_factory) -> pathlib.Path:
    """
    Build the checkout with colcon into a private install space; return its setup.bash.

    The graph commands run exactly the checkout's code, whatever another build left in
    .colcon/install; one build serves every test of the session that runs the commands.
    """
    base = tmp_path_factory.mktemp('colcon')
    command = [sys.executable, '-m', 'colcon', '--log-base', str(base / 'log'), 'build',
               '--base-paths', str(REPO), '--build-base', str(base / 'build'),
               '--install-base', str(base / 'install'),
               '--event-handlers', 'console_cohesion-', 'summary-']
    done = subprocess.run(command, cwd=base, capture_output=True, text=True,
                          timeout=BUILD_TIMEOUT_S, stdin=subprocess.DEVNULL)
    assert done.returncode == 0, done.stdout + done.stderr
    setup = base / 'install' / 'setup.bash'
    assert setup.is_file()
    return setup


# ------------------------------------------------------------------------------------------
# A short run of the real graph, and a probe that watches it (the fault tests of issue 25)

SCENARIO = REPO / 'config' / 'paper_experiment.yaml'
GRAPH_START_TIMEOUT_S = 60.0  # interpreter re-exec, imports, path check and discovery
GRAPH_RUN_TIMEOUT_S = 120.0   # a few thousand lockstep steps on a loaded machine


def write_run_params(path: pathlib.Path, run: str = 'nurbs_ideal', duration_s: float = 0.3,
                     nodes: Optional[dict] = None, **settings) -> pathlib.Path:
    """
    Write the parameter file ``experiment --emit-ros-params`` gives for a run, shortened.

    :param path: the file to write.
    :param run: the run of config/paper_experiment.yaml.
    :param duration_s: the linear time law's duration (plus 0.1 s of settling).
    :param nodes: node name -> its own parameters.
    :param settings: further run settings (dotted keys, ``__`` for the dot).
    :return: the path.
    """
    from sr4c_contour.analysis.experiment_cli import main as experiment_main
    emitted = path.with_suffix('.emitted.yaml')
    assert experiment_main([str(SCENARIO), '--emit-ros-params', run, str(emitted)]) == 0
    data = yaml.safe_load(emitted.read_text())
    parameters = data['/**']['ros__parameters']
    # the 100 mm lemniscate in 0.3 s is beyond the arm under control: a 5 mm one is not
    parameters.update({'time_law.duration_s': duration_s, 'time_law.type': 'linear',
                       'time_law.settle_s': 0.1, 'path.a_mm': 5.0 * duration_s / 0.3})
    parameters.update({k.replace('__', '.'): v for k, v in settings.items()})
    for node, values in (nodes or {}).items():
        data[node] = {'ros__parameters': dict(values)}
    path.write_text(yaml.safe_dump(data))
    return path


class GraphWatch:
    """
    A node of the test process that sees the graph run: the last diagnostics of every node.

    The controllers of these tests run with ``min_error_subscribers: 2``: their first command
    waits until tracking_error and contour_error_local have two subscribers and
    joint_effort_command three (the recorder, this probe, robot_sim). :meth:`open_gate`
    subscribes to them once this probe sees what it must see, so the run cannot start before.
    """

    def __init__(self, context) -> None:
        """Create the node and its diagnostics subscription."""
        from diagnostic_msgs.msg import DiagnosticArray
        from sr4c_contour.ros import qos, topics
        self.node = rclpy.create_node('graph_watch', context=context)
        self.status: dict[str, dict[str, str]] = {}
        self.node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self._on_diagnostics,
                                      qos.DIAGNOSTICS_QOS)
        self.gate: list = []

    def _on_diagnostics(self, msg) -> None:
        for status in msg.status:
            self.status[status.name.split(':')[0]] = {kv.key: kv.value for kv in status.values}

    def value(self, node: str, key: str, default: str = '') -> str:
        """Return the last diagnostics value of a node (e.g. '/robot_sim', 'steps')."""
        return self.status.get(node, {}).get(key, default)

    def open_gate(self) -> None:
        """Subscribe to what the controllers wait for (the errors and the commands)."""
        from geometry_msgs.msg import Vector3Stamped
        from sensor_msgs.msg import JointState
        from sr4c_contour.ros import qos, topics
        ignore = lambda msg: None  # noqa: E731
        self.gate = [self.node.create_subscription(Vector3Stamped, topic, ignore, qos.RECORD_QOS)
                     for topic in (topics.TRACKING_ERROR, topics.CONTOUR_ERROR_LOCAL)]
        self.gate.append(self.node.create_subscription(
            JointState, topics.JOINT_EFFORT_COMMAND, ignore, qos.RECORD_QOS))


@pytest.fixture
def graph_watch(ros_context):
    """Yield a :class:`GraphWatch` and an executor spinning it; destroyed afterwards."""
    from rclpy.executors import SingleThreadedExecutor
    watch = GraphWatch(ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(watch.node)
    try:
        yield watch, executor
    finally:
        executor.shutdown()
        watch.node.destroy_node()


@pytest.fixture
def run_params(tmp_path):
    """Provide ``write(name='params.yaml', **kwargs)``: :func:`write_run_params` in tmp_path."""
    def write(name: str = 'params.yaml', **kwargs) -> pathlib.Path:
        return write_run_params(tmp_path / name, **kwargs)
    return write


#: Until the four nodes of a recorded graph are up: interpreter re-exec, imports, path check and
#: discovery (a hang guard on a loaded machine, not a speed requirement).
RECORDED_GRAPH_START_TIMEOUT_S = 60.0


@dataclass
class RecordedGraph:
    """The four nodes of a recorded lockstep run, started: robot_sim waits at step 0."""

    logger: NodeProcess
    sim: NodeProcess
    nodes: list[NodeProcess]
    bag: pathlib.Path

    def logs(self) -> str:
        """Return the output of every node, for an assertion's message."""
        return '\n'.join(node.output() for node in self.nodes)


@pytest.fixture
def recorded_graph(start_node, graph_watch, spin_until, run_params, tmp_path):
    """
    Provide ``start(duration_s, logger_prefix=(), logger=None, sim=None) -> RecordedGraph``.

    error_logger (recording into ``tmp_path / 'bag'``, its command line after
    ``logger_prefix``, its own parameters ``logger`` on top), trajectory, controller and
    robot_sim (its own parameters ``sim`` on top) as processes, up, every node's
    diagnostics at 10 Hz, the controller waiting for the :class:`GraphWatch` gate
    (``min_error_subscribers: 2``); returns once robot_sim waits at its start-up and the
    recorder has recorded the start-up topics (or robot_sim exited: the test's next assertions
    say why). The test opens the gate.
    """
    from sr4c_contour.supervisor.watch import missing_startup_topics
    watch, executor = graph_watch

    def start(duration_s: float, logger_prefix: tuple[str, ...] = (),
              logger: Optional[dict] = None, sim: Optional[dict] = None) -> RecordedGraph:
        diagnostics = {'diagnostics_period_s': 0.1}
        params = run_params(duration_s=duration_s, nodes={
            'robot_sim': {**diagnostics, **(sim or {})}, 'trajectory': diagnostics,
            'error_logger': {**diagnostics, **(logger or {})},
            'controller': {**diagnostics, 'min_error_subscribers': 2}})
        args = ['--ros-args', '--params-file', str(params), '-p', 'use_sim_time:=true']
        bag = tmp_path / 'bag'
        logger = start_node('error_logger', [*args, '-p', f'bag_path:={bag}'],
                            prefix=logger_prefix)
        nodes = [logger] + [start_node(name, args) for name in ('trajectory', 'controller')]
        sim = start_node('robot_sim', ['--ros-args', '--params-file', str(params)])
        graph = RecordedGraph(logger, sim, [*nodes, sim], bag)
        # as the supervisor's gate: the recorder has recorded the start-up topics (the latched
        # run record among them), so they are in its first chunk, before any step
        assert spin_until(executor, lambda: not sim.alive() or (
            watch.value('/robot_sim', 'state') == 'startup' and '/error_logger' in watch.status
            and not missing_startup_topics(watch.status['/error_logger'])),
            RECORDED_GRAPH_START_TIMEOUT_S), graph.logs()
        return graph

    return start
