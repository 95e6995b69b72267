#!/usr/bin/env python3
"""
Node-graph benchmark: lockstep cycle against its floor, real-time sweep, logger memory.

A script, not a test (see bench/README.md). It starts the four installed executables the way
``scripts/run_graph.sh`` does (each in its own process group; error_logger first, trajectory and
robot_sim, the controller once the logger's diagnostics show it has recorded the start-up topics;
robot_sim ends the run; then SIGINT to the others), with the parameter file that
``experiment --emit-ros-params RUN FILE`` writes. ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and
its own ROS_DOMAIN_ID (``--domain-id``, default 88) for every process. A probe node in this
process listens to ``/diagnostics`` and reads CPU times and RSS from ``/proc``.

One difference to run_graph.sh: the controller answers step 0 about 0.1 s after it starts, and
the logger only records what arrives after it has discovered the controller, which took longer
in more than half of the runs on this machine (the bag then lacks the first commands). So
robot_sim is paused (SIGSTOP to its process group) while the controller starts, until the
controller's first diagnostics arrive here and ``DISCOVERY_SETTLE_S`` more have passed, and then
continued (SIGCONT); robot_sim re-publishes step 0 and the run starts. A run whose bag still
lacks its first steps although every node exited 0 is repeated, at most ``MAX_ATTEMPTS`` times.

Sections (``--sections``; numbers are medians over ``--repeat`` runs, variants alternating):

- ``lockstep``: the paper's run (``nurbs_realistic``, 1 kHz control) through the four processes.
  Simulated seconds per wall second are robot_sim's own ``real_time_factor`` (from its first
  command to its last step, so start-up is excluded); the bag is checked with the code
  ``analyze`` uses (:func:`record_from_bag`: no step missing on any per-step topic) and the
  logger's ``messages_lost`` counter. Next to it, the ping-pong round trip of
  ``bench/pingpong.py`` measured in the same invocation (just before each graph run, same
  executor), and the ratio wall time per lockstep cycle / median round trip. The floor of one
  cycle, measured in the same invocation right before each graph run (``bench/graph_floor.py``):
  that round trip + one ``ControllerStack.step`` + one ``SimulatedPlant.step`` (medians, timed
  in this process in a closed loop on the same run), and the cycle / floor ratio (target
  <= 1.5). Next to the graph's RTF, the offline loop's (``run_closed_loop`` on the same run, in
  this process, before each graph run) and the ratio graph / offline (target >= 0.7). CPU time
  per step of each node process (``/proc``, between robot_sim's first and last diagnostics of
  the run) shows where the cycle goes.
- ``realtime``: the same run with robot_sim ``mode: realtime`` (wall timer at the control
  rate): missed deadlines per step, skipped periods, steps without a fresh command, command
  latency p50/p99 (robot_sim's diagnostics: the last ``LATENCY_WINDOW`` = 10000 commands), and
  how the run ended (a plant error ends it early when commands come too late). Steps the
  controller did not answer show as missing commands in the bag; that is not a recording loss.
  ``--control-hz`` changes the rate of both sections (default: the run's 1000 Hz).
- ``sweep``: the real-time mode at each rate of ``--sweep-hz`` (default 250, 500, 1000, 2000;
  ``rates.plant_hz`` stays 5000 where the rate divides it, else the next multiple of the rate,
  6000 for 2000 Hz): per rate, missed deadlines, command latency p50/p99, CPU per node, and
  whether the bound holds (<= 0.1 % missed deadlines and latency p99 <= 2 periods); the highest
  rate that meets it. ``--realtime-sim-s`` stretches the run (linear time law) to that many
  simulated seconds (the issue's 60 s; default: the run's own duration).
- ``memory``: RSS of the error_logger process against the number of control steps it has
  recorded. First the real graph for ``--memory-graph-s`` s of simulated time (the paper's run
  with a linear time law stretched to that duration), sampled about once per second; then the
  logger alone, fed by a synthetic publisher in this process with the same per-step message mix
  (the raw CDR bytes of that bag's messages, /clock generated) up to ``--memory-steps`` steps,
  as fast as the logger records them (flow control from its diagnostics: at most
  ``FEED_WINDOW`` steps in flight, well below every queue depth, so nothing can be dropped;
  checked against the closed bag's message counts and ``messages_lost``).

Variants (``--variants``, default ``events``): ``single`` and ``events`` set ``SR4C_EXECUTOR``
for every node (robot_sim has no guard condition any more, so ``events`` runs every node on the
EventsExecutor; the former ``events-timer`` variant is what robot_sim now does). Trees
(``--tree LABEL=DIR``, repeatable): the nodes of another checkout's built install space, so
that one invocation alternates two versions (``--tree base=/tmp/base --tree new=.``: variants
``events@base``, ``events@new``; the references are measured in this process, as before).

Usage: ``bench/benchmark_graph.py [--sections lockstep realtime sweep memory] [--variants ...]
[--repeat N] [--json FILE] [--keep DIR]``. The package must be built (``colcon build``
into ``.colcon/install``, or a sourced workspace).
"""

import argparse
from dataclasses import dataclass, field
import json
import math
import os
import pathlib
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from typing import Any, Callable, Optional, Sequence

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'

REPO = pathlib.Path(__file__).resolve().parents[1]
for _path in (REPO, REPO / 'bench'):
    if str(_path) not in sys.path:
        sys.path.insert(0, str(_path))

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
import numpy as np  # noqa: E402
import rclpy  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from rclpy.signals import SignalHandlerOptions  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sr4c_contour.ros import node_main, qos, topics  # noqa: E402
from sr4c_contour.ros.conversions import time_from_ns  # noqa: E402
import yaml  # noqa: E402

DEFAULT_DOMAIN_ID = 88
DEFAULT_RUN = 'nurbs_realistic'
VARIANTS = ('single', 'events')
SECTIONS = ('lockstep', 'realtime', 'sweep', 'memory')
PINGPONG_EXECUTOR = {'single': 'single', 'events': 'events'}
SWEEP_HZ = (250, 500, 1000, 2000)
MAX_MISSED_FRACTION = 0.001
"""Real-time bound (issue 10): at most 0.1 % missed deadlines ..."""
MAX_P99_PERIODS = 2.0
"""... and a command latency p99 of at most two control periods."""
MAX_ATTEMPTS = 3
GATE_TIMEOUT_S = 30.0
STARTUP_TIMEOUT_S = 60.0
STOP_TIMEOUT_S = 15.0
GATE_TOPICS = ('/clock', '/' + topics.TRUE_JOINT_STATES, '/' + topics.SETPOINT,
               '/' + topics.PATH_DEFINITION, '/' + topics.EXPERIMENT_CONFIG)
DISCOVERY_SETTLE_S = 3.0
"""Time robot_sim stays paused after the controller is up: Fast DDS re-sends endpoint discovery
data with its heartbeat (about every 3 s), so one lost exchange is covered."""
FEED_WINDOW = 2000
"""Most steps the synthetic feed runs ahead of what the logger reported as recorded; each topic
then has at most this many samples in flight, below the feed's publisher depth and the logger's
subscription depth (qos.RECORD_DEPTH = 10000)."""
FEED_SOURCE_STEPS = 10000
"""Recorded steps the synthetic feed cycles through."""
RSS_MILESTONES = (60_000, 1_800_000)
"""Steps at which RSS is reported: 1 min and 30 min of simulated time at 1 kHz."""


class BenchError(RuntimeError):
    """The benchmark could not run (no install, a node failed to start, a timeout)."""


# ---------------------------------------------------------------------------- environment

def _exe_dir(env: dict) -> Optional[pathlib.Path]:
    for prefix in filter(None, env.get('AMENT_PREFIX_PATH', '').split(os.pathsep)):
        candidate = pathlib.Path(prefix) / 'lib' / 'sr4c_contour'
        if (candidate / 'robot_sim').is_file():
            return candidate
    return None


def graph_env(domain_id: int, log_dir: pathlib.Path,
              tree: Optional[pathlib.Path] = None) -> tuple[dict, pathlib.Path]:
    """
    Return the environment of the node processes and the directory of the executables.

    :param domain_id: ROS_DOMAIN_ID for every process.
    :param log_dir: ROS_LOG_DIR.
    :param tree: a checkout whose ``.colcon/install`` to use (``--tree``); None: this one.
    :return: (environment, lib/sr4c_contour directory). Without ``tree`` a sourced workspace
        is used as is; otherwise ``.colcon/install/setup.bash`` is sourced in a bash (on top
        of this environment: its prefix comes first) and its environment taken.
    :raises BenchError: when no built sr4c_contour can be found.
    """
    env = dict(os.environ)
    if tree is not None or _exe_dir(env) is None:
        setup = (tree or REPO) / '.colcon' / 'install' / 'setup.bash'
        if not setup.is_file():
            raise BenchError(f'no sourced sr4c_contour workspace and no {setup}: build the '
                             'package first (scripts/bootstrap.sh or colcon build)')
        done = subprocess.run(['bash', '-c', 'source "$0" >/dev/null 2>&1 && env -0',
                               str(setup)], capture_output=True, check=True, env=env)
        env = dict(item.split('=', 1) for item in done.stdout.decode().split('\0')
                   if '=' in item)
    exe_dir = _exe_dir(env)
    if exe_dir is None:
        raise BenchError('sourcing the workspace did not put sr4c_contour on AMENT_PREFIX_PATH')
    env.update(ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', ROS_DOMAIN_ID=str(domain_id),
               ROS_LOG_DIR=str(log_dir), PYTHONUNBUFFERED='1')
    env.pop('SR4C_EXECUTOR', None)
    return env, exe_dir


def emit_params(env: dict, exe_dir: pathlib.Path, run: str, path: pathlib.Path,
                scenario: Optional[str] = None, overrides: Optional[dict] = None) -> dict:
    """
    Write the run's parameter file (experiment --emit-ros-params), optionally changed.

    :param env: environment of the executables.
    :param exe_dir: their directory.
    :param run: run name in the scenario.
    :param path: file to write.
    :param scenario: scenario file; None for the installed paper experiment.
    :param overrides: dotted run keys to replace in the file.
    :return: the run parameters.
    """
    cmd = [str(exe_dir / 'experiment')] + ([scenario] if scenario else []) + [
        '--emit-ros-params', run, str(path)]
    subprocess.run(cmd, env=env, check=True, stdout=subprocess.DEVNULL)
    document = yaml.safe_load(path.read_text())
    params = document['/**']['ros__parameters']
    if overrides:
        params.update(overrides)
        path.write_text(yaml.safe_dump(document, sort_keys=False))
    return params


def run_steps(params: dict) -> tuple[int, float]:
    """
    Return the number of steps and the simulated duration of a run.

    :param params: the run parameters (dotted keys).
    :return: (n_steps, seconds).
    """
    from sr4c_contour.core.experiment.run_setup import build_setup
    from sr4c_contour.core.experiment.scenario import make_run_config
    flat = {key: value for key, value in params.items() if '.' in key}
    setup = build_setup(make_run_config(str(params.get('run_name', 'run')), flat))
    return setup.n_steps, setup.end_time_s


# ---------------------------------------------------------------------------- processes

def cpu_s(pid: int) -> float:
    """
    Return user + system CPU time of a process (s), NaN when it is gone.

    :param pid: process id.
    :return: seconds.
    """
    try:
        with open(f'/proc/{pid}/stat') as stat:
            fields = stat.read().rsplit(')', 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')
    except (OSError, IndexError, ValueError):
        return math.nan


def rss_mib(pid: int) -> tuple[float, float]:
    """
    Return (VmRSS, VmHWM) of a process in MiB, NaN when it is gone.

    :param pid: process id.
    :return: current and peak resident set size.
    """
    values = {'VmRSS:': math.nan, 'VmHWM:': math.nan}
    try:
        with open(f'/proc/{pid}/status') as status:
            for line in status:
                key = line.split(None, 1)[0]
                if key in values:
                    values[key] = int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return values['VmRSS:'], values['VmHWM:']


class NodeProcess:
    """One node process in its own process group (session), output to a log file."""

    def __init__(self, name: str, cmd: Sequence[str], env: dict, log: pathlib.Path) -> None:
        """Start it."""
        self.name = name
        self.log = log
        self._file = open(log, 'wb')
        self.process = subprocess.Popen(list(cmd), env=env, stdout=self._file,
                                        stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                        start_new_session=True)
        self.pid = self.process.pid
        self._interrupted = False
        self.paused = False

    def alive(self) -> bool:
        """Tell whether it still runs."""
        return self.process.poll() is None

    def interrupt(self) -> None:
        """
        Send SIGINT to its process group, once.

        A second SIGINT could arrive during the interpreter's teardown, where SIGINT is back
        at SIG_DFL, and kill the process instead of letting it exit with its code.
        """
        if self.alive() and not self._interrupted:
            self._interrupted = True
            if self.paused:
                self.resume()
            os.killpg(self.pid, signal.SIGINT)

    def pause(self) -> None:
        """SIGSTOP its process group (every thread, DDS included, stops)."""
        os.killpg(self.pid, signal.SIGSTOP)
        self.paused = True

    def resume(self) -> None:
        """SIGCONT its process group."""
        os.killpg(self.pid, signal.SIGCONT)
        self.paused = False

    def stop(self, timeout_s: float = STOP_TIMEOUT_S) -> int:
        """
        SIGINT to its process group (unless sent already), bounded wait, then SIGKILL.

        :param timeout_s: how long to wait after SIGINT.
        :return: its exit code (negative for a signal).
        """
        try:
            self.interrupt()
            return self.process.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            os.killpg(self.pid, signal.SIGKILL)
            return self.process.wait()
        finally:
            self._file.close()

    def text(self) -> str:
        """Return what it printed so far."""
        self._file.flush()
        return self.log.read_text(errors='replace')


class Probe:
    """A node in a private context of this process that keeps the last diagnostics per source."""

    def __init__(self) -> None:
        """Create it (the domain is this process' ROS_DOMAIN_ID)."""
        self.context = Context()
        rclpy.init(context=self.context, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node('sr4c_bench_probe', context=self.context)
        self.status: dict[str, dict[str, str]] = {}
        self.received = 0
        self.on_status: Optional[Callable[[str, dict], None]] = None
        self.node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self._on_diagnostics,
                                      qos.DIAGNOSTICS_QOS)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            values['_message'] = status.message
            self.status[status.name] = values
            self.received += 1
            if self.on_status is not None:
                self.on_status(status.name, values)

    def find(self, suffix: str) -> dict[str, str]:
        """
        Return the last status whose name ends with suffix.

        :param suffix: e.g. ': recorder' or ': simulation'.
        :return: its key/values ({} if none).
        """
        for name, values in self.status.items():
            if name.endswith(suffix):
                return values
        return {}

    def forget(self) -> None:
        """Drop every status received so far."""
        self.status.clear()

    def spin(self, timeout_s: float) -> None:
        """
        Handle what arrived, waiting up to timeout_s.

        :param timeout_s: s.
        """
        node_main.spin_slice(self.executor, timeout_s)

    def spin_for(self, duration_s: float) -> None:
        """
        Spin for a wall-clock duration.

        :param duration_s: s.
        """
        end = time.monotonic() + duration_s
        while (left := end - time.monotonic()) > 0.0:
            self.spin(min(left, 0.05))

    def close(self) -> None:
        """Destroy the node and the context."""
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()


def _count(values: dict, key: str) -> int:
    try:
        return int(values.get(key, '0'))
    except ValueError:
        return 0


def _float(values: dict, key: str) -> float:
    try:
        return float(values[key])
    except (KeyError, ValueError):
        return math.nan


# ---------------------------------------------------------------------------- one graph run

@dataclass
class GraphRun:
    """What one run of the graph gave."""

    variant: str
    mode: str
    attempts: int = 0
    exit_codes: dict = field(default_factory=dict)
    sim: dict = field(default_factory=dict)
    logger: dict = field(default_factory=dict)
    bag: dict = field(default_factory=dict)
    cpu_us_per_step: dict = field(default_factory=dict)
    rss: list = field(default_factory=list)
    wall_s: float = math.nan
    bench_error: str = ''
    error: str = ''

    @property
    def ok(self) -> bool:
        """Tell whether every node exited 0 and the run completed."""
        return (not self.bench_error and all(c == 0 for c in self.exit_codes.values())
                and self.sim.get('state') == 'done')

    @property
    def ran(self) -> bool:
        """Tell whether robot_sim ran steps and reported them (completed or not)."""
        return not self.bench_error and _count(self.sim, 'steps') > 0


class Bench:
    """Shared state: environment, probe, output directory, started processes."""

    def __init__(self, args: argparse.Namespace) -> None:
        """Prepare the environment and the probe."""
        self.args = args
        self.out = pathlib.Path(tempfile.mkdtemp(prefix='sr4c_bench_graph_', dir=args.tmp))
        log_dir = pathlib.Path(os.environ.get('ROS_LOG_DIR', '/tmp/sr4c_bench_log'))
        log_dir.mkdir(parents=True, exist_ok=True)
        os.environ['ROS_DOMAIN_ID'] = str(args.domain_id)
        os.environ['ROS_LOG_DIR'] = str(log_dir)
        self.env, self.exe_dir = graph_env(args.domain_id, log_dir)
        # --tree LABEL=DIR: variant 'events@LABEL' runs the nodes of DIR's install space
        self.trees = {label: graph_env(args.domain_id, log_dir, root)
                      for label, root in args.tree or ()}
        self.probe = Probe()
        self.started: list[NodeProcess] = []
        self.counter = 0

    def close(self) -> None:
        """Stop whatever still runs, close the probe, remove the scratch directory."""
        for proc in self.started:
            if proc.alive():
                proc.stop(5.0)
        self.probe.close()
        if self.args.keep:
            self.args.keep.mkdir(parents=True, exist_ok=True)
            target = self.args.keep / self.out.name
            shutil.move(str(self.out), str(target))
            print(f'kept logs and bags in {target}')
        else:
            shutil.rmtree(self.out, ignore_errors=True)

    def start(self, name: str, cmd: Sequence[str], extra_env: Optional[dict],
              log: pathlib.Path) -> NodeProcess:
        """
        Start a node process.

        :param name: node name (for messages).
        :param cmd: command line.
        :param extra_env: variables added to the graph environment.
        :param log: output file.
        :return: the process.
        """
        env = dict(self._tree(extra_env.get('SR4C_TREE', '') if extra_env else '')[0],
                   **(extra_env or {}))
        cmd = list(cmd) + [arg for node, setting in self.args.node_param or ()
                           if node == name for arg in ('-p', setting)]
        proc = NodeProcess(name, cmd, env, log)
        self.started.append(proc)
        return proc

    def node_cmd(self, name: str, variant: str) -> list[str]:
        """
        Return the command line of a node executable for a variant.

        :param name: executable name.
        :param variant: one of VARIANTS.
        :return: the command (ROS arguments still to be appended).
        """
        exe = self._tree(variant.partition('@')[2])[1] / name
        if name == 'error_logger' and self.args.logger_nice:
            return ['nice', '-n', str(self.args.logger_nice), str(exe)]
        return [str(exe)]

    def _tree(self, label: str) -> tuple[dict, pathlib.Path]:
        """Return the environment and executables of a ``--tree`` label ('' : this tree)."""
        return self.trees[label] if label else (self.env, self.exe_dir)

    def graph_run(self, variant: str, params_file: pathlib.Path, n_steps: int, sim_s: float,
                  mode: str = 'lockstep', sample_rss_s: float = 0.0) -> GraphRun:
        """
        Run the graph once (repeating an attempt whose bag lacks steps, see the docstring).

        :param variant: one of VARIANTS.
        :param params_file: the parameter file every node loads.
        :param n_steps: steps of the run.
        :param sim_s: simulated duration (s), for the timeout.
        :param mode: robot_sim mode.
        :param sample_rss_s: sample the logger's RSS this often (s); 0 disables it.
        :return: the result of the last attempt.
        """
        result = GraphRun(variant, mode)
        for attempt in range(1, MAX_ATTEMPTS + 1):
            result = self._attempt(variant, params_file, n_steps, sim_s, mode, sample_rss_s)
            result.attempts = attempt
            late_start = (result.ok and not result.bag.get('complete', False)
                          and result.bag.get('first_complete_step', 0) > 0)
            if not late_start:
                break
            print(f'    bag of attempt {attempt} lacks the first '
                  f'{result.bag["first_complete_step"]} steps (late discovery): repeating')
        return result

    def _attempt(self, variant: str, params_file: pathlib.Path, n_steps: int, sim_s: float,
                 mode: str, sample_rss_s: float) -> GraphRun:
        self.counter += 1
        run_dir = self.out / f'{self.counter:02d}_{mode}_{variant}'
        run_dir.mkdir()
        bag = run_dir / 'bag'
        result = GraphRun(variant, mode)
        executor, _, tree = variant.partition('@')
        extra = {'SR4C_EXECUTOR': 'single' if executor == 'single' else 'events',
                 'SR4C_TREE': tree}
        common = ['--ros-args', '--params-file', str(params_file)]
        probe = self.probe
        probe.forget()
        procs: dict[str, NodeProcess] = {}
        start = time.monotonic()
        try:
            procs['error_logger'] = self.start('error_logger', self.node_cmd(
                'error_logger', variant) + common + [
                '-p', 'use_sim_time:=true', '-p', f'bag_path:={bag}',
                '-p', 'diagnostics_period_s:=0.1'], extra, run_dir / 'error_logger.log')
            procs['trajectory'] = self.start('trajectory', self.node_cmd(
                'trajectory', variant) + common + ['-p', 'use_sim_time:=true'], extra,
                run_dir / 'trajectory.log')
            procs['robot_sim'] = self.start('robot_sim', self.node_cmd(
                'robot_sim', variant) + common + [
                '-p', 'use_sim_time:=false', '-p', f'startup_timeout_s:={STARTUP_TIMEOUT_S}',
                '-p', f'mode:={mode}'], extra, run_dir / 'robot_sim.log')
            self._gate(procs)
            procs['robot_sim'].pause()
            procs['controller'] = self.start('controller', self.node_cmd(
                'controller', variant) + common + ['-p', 'use_sim_time:=true'], extra,
                run_dir / 'controller.log')
            self._wait_for_controller(procs)
            procs['robot_sim'].resume()
            self._wait_for_sim(procs, result, sim_s, sample_rss_s)
        except BenchError as error:
            result.bench_error = str(error)
        finally:
            order = ['robot_sim', 'error_logger', 'trajectory', 'controller']
            for name in order:
                if name in procs and name != 'robot_sim':
                    procs[name].interrupt()
            for name in order:
                if name in procs:
                    result.exit_codes[name] = procs[name].stop()
            self.started = [p for p in self.started if p.alive()]
        result.wall_s = time.monotonic() - start
        result.sim = dict(probe.find(': simulation'))
        if not result.sim.get('state') or result.sim.get('state') == 'running':
            result.sim.update(_summary_from_log(run_dir / 'robot_sim.log'))
        result.logger = _logger_from_log(run_dir / 'error_logger.log')
        lost = probe.find(': recorder').get('messages_lost')
        result.logger['messages_lost_reported'] = int(lost) if lost is not None else None
        if (bag / 'metadata.yaml').is_file():
            result.bag = check_bag(bag, n_steps)
        else:
            result.bag = {'complete': False, 'error': 'no closed bag'}
        if not result.ok:
            why = [result.bench_error] if result.bench_error else []
            why += [f'{n} exited {c}' for n, c in result.exit_codes.items() if c != 0]
            if result.sim.get('state') != 'done':
                why.append(f'robot_sim {result.sim.get("state")}: '
                           f'{result.sim.get("_message", "")}')
            result.error = '; '.join(why)
        return result

    def _gate(self, procs: dict) -> None:
        """Wait until the logger has recorded the start-up topics (as run_graph.sh does)."""
        deadline = time.monotonic() + GATE_TIMEOUT_S
        while time.monotonic() < deadline:
            for proc in procs.values():
                if not proc.alive():
                    raise BenchError(f'{proc.name} exited during start-up with '
                                     f'{proc.process.returncode}:\n{proc.text()[-2000:]}')
            self.probe.spin(0.05)
            counts = self.probe.find(': recorder')
            if all(_count(counts, topic) >= 1 for topic in GATE_TOPICS):
                return
        raise BenchError(f'the logger had not recorded {GATE_TOPICS} after {GATE_TIMEOUT_S} s')

    def _wait_for_controller(self, procs: dict) -> None:
        """
        Wait until the controller's diagnostics arrive, then DISCOVERY_SETTLE_S more.

        robot_sim is paused meanwhile, so the lockstep cannot start before the logger has had
        the time to discover the controller (see the module docstring).
        """
        deadline = time.monotonic() + GATE_TIMEOUT_S
        while not self.probe.find(': controller'):
            if not procs['controller'].alive():
                raise BenchError(f'the controller exited during start-up with '
                                 f'{procs["controller"].process.returncode}:\n'
                                 f'{procs["controller"].text()[-2000:]}')
            if time.monotonic() > deadline:
                raise BenchError(f'no diagnostics from the controller after {GATE_TIMEOUT_S} s')
            self.probe.spin(0.05)
        self.probe.spin_for(DISCOVERY_SETTLE_S)

    def _wait_for_sim(self, procs: dict, result: GraphRun, sim_s: float,
                      sample_rss_s: float) -> None:
        """Spin the probe until robot_sim exits; sample CPU times (and RSS) on the way."""
        timeout_s = STARTUP_TIMEOUT_S + 30.0 + 20.0 * sim_s
        deadline = time.monotonic() + timeout_s
        pids = {name: proc.pid for name, proc in procs.items()}
        cpu_samples: list[tuple[int, dict]] = []

        def on_status(name: str, values: dict) -> None:
            if name.endswith(': simulation') and values.get('state') == 'running':
                cpu_samples.append((_count(values, 'steps'),
                                    {n: cpu_s(p) for n, p in pids.items()}))

        self.probe.on_status = on_status
        next_rss = time.monotonic()
        logger_pid = procs['error_logger'].pid
        try:
            while procs['robot_sim'].alive():
                for name in ('error_logger', 'trajectory'):
                    if not procs[name].alive():
                        raise BenchError(f'{name} exited during the run')
                if time.monotonic() > deadline:
                    raise BenchError(f'the run did not finish within {timeout_s:.0f} s')
                self.probe.spin(0.05)
                if sample_rss_s > 0.0 and time.monotonic() >= next_rss:
                    next_rss += sample_rss_s
                    steps = _count(self.probe.find(': recorder'), '/clock')
                    result.rss.append((steps, *rss_mib(logger_pid)))
            # the logger records the last steps after robot_sim exits; one more RSS sample
            if sample_rss_s > 0.0:
                self.probe.spin_for(0.5)
                steps = _count(self.probe.find(': recorder'), '/clock')
                result.rss.append((steps, *rss_mib(logger_pid)))
        finally:
            self.probe.on_status = None
        if len(cpu_samples) >= 2:
            (k0, c0), (k1, c1) = cpu_samples[0], cpu_samples[-1]
            if k1 > k0:
                result.cpu_us_per_step = {n: (c1[n] - c0[n]) / (k1 - k0) * 1e6 for n in c0
                                          if not math.isnan(c1[n] - c0[n])}


def _summary_from_log(log: pathlib.Path) -> dict:
    """Fallback: robot_sim's summary line (when its last diagnostics did not arrive)."""
    text = log.read_text(errors='replace') if log.is_file() else ''
    for line in reversed(text.splitlines()):
        ended = ('run complete', 'run NOT complete')
        if any(e in line for e in ended) or 'run FAILED' in line or 'interrupted:' in line:
            out = {'state': 'done' if any(e in line for e in ended) else 'failed',
                   '_summary': line}
            marker = 'real-time factor '
            if marker in line:
                out['real_time_factor'] = line.rsplit(marker, 1)[1].split()[0].rstrip(',')
            return out
    return {}


def _logger_from_log(log: pathlib.Path) -> dict:
    text = log.read_text(errors='replace') if log.is_file() else ''
    closed = [line for line in text.splitlines() if 'closed bag' in line]
    lost_lines = sum(1 for line in text.splitlines() if 'lost messages' in line)
    return {'closed': bool(closed), 'lost_warnings': lost_lines}


def check_bag(bag: pathlib.Path, n_steps: int) -> dict:
    """
    Check a bag the way ``analyze`` reads it: is every step on every per-step topic.

    :param bag: the bag directory.
    :param n_steps: steps the run has.
    :return: ``complete``, steps found, missing steps per topic, first complete step.
    """
    from sr4c_contour.analysis.bag_records import record_from_bag
    try:
        _, info = record_from_bag(bag)
    except ValueError as error:
        return {'complete': False, 'error': str(error)}
    return {'complete': info.complete and info.n_steps_expected == n_steps,
            'steps': len(info.steps), 'n_steps': info.n_steps_expected,
            'first_complete_step': info.steps[0] if info.steps else -1,
            'missing': {t: len(s) for t, s in info.missing_steps.items()},
            'notes': list(info.notes)}


# ---------------------------------------------------------------------------- synthetic feed

def _spec(resolved: str) -> topics.TopicSpec:
    try:
        return topics.topic_spec(resolved)
    except ValueError:
        return topics.topic_spec(resolved.lstrip('/'))


class Feed:
    """Per-step raw messages of a recorded bag, replayed with a generated /clock."""

    def __init__(self, bag: pathlib.Path, max_steps: int = FEED_SOURCE_STEPS) -> None:
        """Read the bag: per-step topics, sparse topics (their rate per step), latched ones."""
        from rosbags.rosbag2 import Reader
        raw: dict[str, list[bytes]] = {}
        truth = '/' + topics.TRUE_JOINT_STATES
        with Reader(bag) as reader:
            for connection, _, data in reader.messages():
                raw.setdefault(connection.topic, []).append(bytes(data))
                if len(raw.get(truth, ())) > max_steps + 100:
                    break  # enough to cycle through
        steps = len(raw.get(truth, []))
        if steps < 100:
            raise BenchError(f'bag {bag} has {steps} steps; the feed needs a recorded run')
        self.n_recorded_steps = steps
        self.per_step: dict[str, list[bytes]] = {}
        self.sparse: dict[str, tuple[int, list[bytes]]] = {}
        self.latched: dict[str, bytes] = {}
        for name, messages in raw.items():
            spec = _spec(name)
            if name == topics.CLOCK:
                continue
            if spec.latched:
                self.latched[name] = messages[-1]
            elif len(messages) >= 0.9 * steps:
                self.per_step[name] = messages[-steps:][:max_steps]
            else:
                self.sparse[name] = (max(1, round(steps / len(messages))), messages)
        self.specs = {name: _spec(name)
                      for name in [topics.CLOCK, *self.per_step, *self.sparse, *self.latched]}

    def mix(self) -> dict[str, float]:
        """
        Return messages per step of every topic the feed publishes (latched: once).

        :return: topic -> messages per step.
        """
        out = {topics.CLOCK: 1.0}
        out.update({name: 1.0 for name in self.per_step})
        out.update({name: 1.0 / every for name, (every, _) in self.sparse.items()})
        out.update({name: 0.0 for name in self.latched})
        return out


def run_feed(bench: Bench, feed: Feed, n_steps: int, rss_every: int) -> dict:
    """
    Start a logger and feed it n_steps synthetic steps as fast as it records them.

    :param bench: shared state.
    :param feed: the messages.
    :param n_steps: steps to publish.
    :param rss_every: sample the logger's RSS every this many recorded steps.
    :return: rate, RSS samples, counts published and in the bag, messages lost.
    """
    from sr4c_contour.ros.topics import message_class
    run_dir = bench.out / 'feed'
    run_dir.mkdir()
    bag = run_dir / 'bag'
    node = bench.probe.node
    pubs = {}
    for name, spec in feed.specs.items():
        profile = qos.LATCHED_QOS if spec.latched else qos.RECORD_QOS
        pubs[name] = node.create_publisher(message_class(spec.msgtype), name, profile)
    probe = bench.probe
    probe.forget()
    logger = bench.start('error_logger', [str(bench.exe_dir / 'error_logger'), '--ros-args',
                                          '-p', 'use_sim_time:=true', '-p', f'bag_path:={bag}',
                                          '-p', 'diagnostics_period_s:=0.1'],
                         {}, run_dir / 'error_logger.log')
    published = {name: 0 for name in pubs}
    samples: list[tuple[int, float, float]] = []
    result: dict[str, Any] = {}
    try:
        deadline = time.monotonic() + GATE_TIMEOUT_S
        while not all(p.get_subscription_count() >= 1 for p in pubs.values()):
            if not logger.alive() or time.monotonic() > deadline:
                raise BenchError(f'the logger did not match the feed:\n{logger.text()[-2000:]}')
            probe.spin(0.05)
        probe.spin_for(0.3)
        samples.append((0, *rss_mib(logger.pid)))
        for name, data in feed.latched.items():
            pubs[name].publish(data)
            published[name] += 1
        clock_msg = Clock()
        period_ns = 1_000_000
        per_step = [(pubs[name], messages) for name, messages in feed.per_step.items()]
        n_source = min(len(m) for _, m in per_step)
        sparse = [(name, every, messages) for name, (every, messages) in feed.sparse.items()]
        clock_pub = pubs[topics.CLOCK]
        recorded = 0
        next_rss = rss_every
        start = time.monotonic()
        blocked_s = 0.0
        k = 0
        while k < n_steps:
            if k - recorded >= FEED_WINDOW or k % 200 == 0:
                blocked_from = time.monotonic() if k - recorded >= FEED_WINDOW else None
                while True:
                    probe.spin(0.0 if k - recorded < FEED_WINDOW else 0.02)
                    counts = probe.find(': recorder')
                    recorded = min(_count(counts, name) for name in
                                   [topics.CLOCK, *feed.per_step])
                    if recorded >= next_rss:
                        samples.append((recorded, *rss_mib(logger.pid)))
                        while next_rss <= recorded:
                            next_rss += rss_every
                    if k - recorded < FEED_WINDOW:
                        break
                    if not logger.alive():
                        raise BenchError(f'the logger exited:\n{logger.text()[-2000:]}')
                if blocked_from is not None:
                    blocked_s += time.monotonic() - blocked_from
            clock_msg.clock = time_from_ns(k * period_ns)
            clock_pub.publish(serialize_message(clock_msg))
            j = k % n_source
            for pub, messages in per_step:
                pub.publish(messages[j])
            for name, every, messages in sparse:
                if k % every == 0:
                    pubs[name].publish(messages[(k // every) % len(messages)])
                    published[name] += 1
            k += 1
        feed_s = time.monotonic() - start
        published[topics.CLOCK] += n_steps
        for name in feed.per_step:
            published[name] += n_steps
        # wait until the logger reports everything, then close the bag
        deadline = time.monotonic() + 120.0
        while time.monotonic() < deadline:
            probe.spin(0.05)
            counts = probe.find(': recorder')
            if all(_count(counts, name) >= published[name] for name in published):
                break
        recorded = min(_count(probe.find(': recorder'), name) for name in
                       [topics.CLOCK, *feed.per_step])
        samples.append((recorded, *rss_mib(logger.pid)))
        result['messages_lost_reported'] = _count(probe.find(': recorder'), 'messages_lost')
        result['feed_s'] = feed_s
        result['steps_per_s'] = n_steps / feed_s
        result['feed_blocked_fraction'] = blocked_s / feed_s
    finally:
        code = logger.stop(60.0)
        bench.started = [p for p in bench.started if p.alive()]
        for pub in pubs.values():
            node.destroy_publisher(pub)
    in_bag = {}
    metadata = bag / 'metadata.yaml'
    if metadata.is_file():
        info = yaml.safe_load(metadata.read_text())['rosbag2_bagfile_information']
        in_bag = {t['topic_metadata']['name']: t['message_count']
                  for t in info['topics_with_message_count']}
    result.update(exit_code=code, steps=n_steps, rss=samples, published=published,
                  in_bag=in_bag, bag_mib=sum(f.stat().st_size for f in bag.glob('*')) / 2**20
                  if bag.is_dir() else math.nan,
                  # the logger also records its own diagnostics on /diagnostics
                  lossless=all(in_bag.get(name, 0) >= count if name == '/' + topics.DIAGNOSTICS
                               else in_bag.get(name) == count
                               for name, count in published.items())
                  and code == 0 and result.get('messages_lost_reported') == 0,
                  mix=feed.mix())
    shutil.rmtree(bag, ignore_errors=True)
    return result


# ---------------------------------------------------------------------------- sections

def _median(values) -> float:
    values = [v for v in values if v is not None and not math.isnan(v)]
    return float(np.median(values)) if values else math.nan


def _pingpong(executor: str, bench: Bench) -> Any:
    import pingpong
    return pingpong.run_pingpong(executor, n=bench.args.pingpong_n, warmup=200)


def section_lockstep(bench: Bench, params_file: pathlib.Path, n_steps: int, sim_s: float,
                     mode: str, control_hz: int, config: Any = None) -> dict:
    """
    Run the graph --repeat times per variant (alternating), with its references before each run.

    In lockstep the references are a ping-pong, the step floor and the offline loop's RTF
    (``config`` given); in real-time mode there are none.

    :param bench: shared state.
    :param params_file: parameter file of the run.
    :param n_steps: steps.
    :param sim_s: simulated seconds.
    :param mode: 'lockstep' or 'realtime'.
    :param control_hz: control rate of the run.
    :param config: the run configuration (for the floor and the offline RTF; lockstep only).
    :return: per variant: the runs and their medians.
    """
    import graph_floor
    args = bench.args
    runs: dict[str, list] = {v: [] for v in args.variants}
    for repeat in range(args.repeat):
        for variant in args.variants:
            rtt = (_pingpong(PINGPONG_EXECUTOR[variant.partition('@')[0]], bench)
                   if mode == 'lockstep' else None)
            floor = offline = None
            if rtt and config is not None:
                floor = graph_floor.step_floor(config, args.floor_steps)
                offline = graph_floor.offline_rtf(config)
            print(f'  {mode} {variant} run {repeat + 1}/{args.repeat} ...', flush=True)
            run = bench.graph_run(variant, params_file, n_steps, sim_s, mode)
            entry = {'run': run.__dict__, 'pingpong': rtt.__dict__ if rtt else None,
                     'floor': floor, 'offline': offline,
                     'usable': run.ok if mode == 'lockstep' else run.ran}
            rtf = _float(run.sim, 'real_time_factor')
            steps = _count(run.sim, 'steps') or n_steps
            complete = 'complete' if run.bag.get('complete') else 'INCOMPLETE'
            summary = f'    RTF {rtf:.3f}, bag {complete}'
            if rtt:
                cycle_us = 1e6 / (control_hz * rtf) if rtf > 0 else math.nan
                entry.update(cycle_us=cycle_us, ratio=cycle_us / rtt.median_us)
                summary += (f', cycle {cycle_us:.0f} us, ping-pong median {rtt.median_us:.0f} '
                            f'us, ratio {entry["ratio"]:.1f}')
            if floor and offline:
                floor_us = (rtt.median_us + floor['controller_stack_step_us']
                            + floor['plant_step_us'])
                entry.update(floor_us=floor_us, floor_ratio=cycle_us / floor_us,
                             offline_rtf=offline['rtf'], rtf_ratio=rtf / offline['rtf'])
                summary += (f'; floor {floor_us:.0f} us (RTT {rtt.median_us:.0f} + controller '
                            f'{floor["controller_stack_step_us"]:.0f} + plant '
                            f'{floor["plant_step_us"]:.0f}), cycle / floor '
                            f'{entry["floor_ratio"]:.2f}; offline RTF {offline["rtf"]:.3f}, '
                            f'graph / offline {entry["rtf_ratio"]:.2f}')
            if mode == 'realtime':
                entry['missed_fraction'] = _count(run.sim, 'missed_deadlines') / steps
                summary += (f', missed deadlines {_count(run.sim, "missed_deadlines")} / '
                            f'{steps}, latency p50 {_float(run.sim, "latency_p50_ms"):.3f} ms '
                            f'p99 {_float(run.sim, "latency_p99_ms"):.3f} ms')
            if run.error:
                summary += f', ERROR {run.error}'
            print(summary, flush=True)
            runs[variant].append(entry)
    out = {}
    for variant, entries in runs.items():
        good = [e for e in entries if e['usable']]
        sims = [e['run']['sim'] for e in good]
        med = {'runs_ok': sum(1 for e in entries if e['run']['error'] == ''),
               'runs_usable': len(good), 'runs': len(entries),
               'bags_complete': sum(1 for e in good if e['run']['bag'].get('complete')),
               'attempts': [e['run']['attempts'] for e in entries],
               'real_time_factor': _median(_float(s, 'real_time_factor') for s in sims),
               'latency_p50_ms': _median(_float(s, 'latency_p50_ms') for s in sims),
               'latency_p99_ms': _median(_float(s, 'latency_p99_ms') for s in sims),
               'command_timeouts': sum(_count(s, 'command_timeouts') for s in sims),
               'messages_lost': sum((e['run']['logger'].get('messages_lost_reported') or 0)
                                    for e in good)}
        cpu_names = {n for e in good for n in e['run']['cpu_us_per_step']}
        med['cpu_us_per_step'] = {n: _median(e['run']['cpu_us_per_step'].get(n, math.nan)
                                             for e in good) for n in sorted(cpu_names)}
        if mode == 'lockstep':
            med['cycle_us'] = _median(e.get('cycle_us') for e in good)
            med['pingpong_median_us'] = _median(e['pingpong']['median_us'] for e in good)
            med['pingpong_p99_us'] = _median(e['pingpong']['p99_us'] for e in good)
            med['ratio'] = _median(e.get('ratio') for e in good)
            for key in ('floor_us', 'floor_ratio', 'offline_rtf', 'rtf_ratio'):
                med[key] = _median(e.get(key, math.nan) for e in good)
            for key in ('controller_stack_step_us', 'plant_step_us'):
                med[key] = _median((e['floor'] or {}).get(key, math.nan) for e in good)
        else:
            med['missed_fraction'] = _median(e.get('missed_fraction') for e in good)
            for key in ('missed_deadlines', 'skipped_periods', 'steps_without_fresh_command',
                        'steps', 'safe_state_steps', 'latency_samples'):
                med[key] = _median(float(_count(s, key)) for s in sims)
            med['outcomes'] = [e['run']['sim'].get('_message', '') if e['run']['sim'].get(
                'state') == 'failed' else e['run']['sim'].get('state', '?') for e in entries]
        out[variant] = {'median': med, 'runs': entries}
    return out


def section_sweep(bench: Bench, base_params: dict) -> dict:
    """
    Real-time mode at every rate of --sweep-hz: deadlines, latency, CPU, the bound.

    :param bench: shared state.
    :param base_params: the run's parameters (the rates are replaced per point).
    :return: per rate: the section_lockstep result of the real-time runs, the bound check;
        and the highest rate that meets the bound.
    """
    args = bench.args
    out: dict[str, Any] = {'rates': {}}
    plant_hz = int(base_params['rates.plant_hz'])
    for hz in args.sweep_hz:
        rate_plant = plant_hz if plant_hz % hz == 0 else hz * -(-plant_hz // hz)
        overrides = {'rates.control_hz': hz, 'rates.plant_hz': rate_plant}
        if args.realtime_sim_s:
            overrides.update({'time_law.type': 'linear',
                              'time_law.duration_s': float(args.realtime_sim_s)})
        params_file = bench.out / f'sweep_{hz}.yaml'
        params = emit_params(bench.env, bench.exe_dir, args.run, params_file, args.scenario,
                             overrides)
        n_steps, sim_s = run_steps(params)
        print(f'  sweep: real time at {hz} Hz (plant {rate_plant} Hz), {n_steps} steps',
              flush=True)
        result = section_lockstep(bench, params_file, n_steps, sim_s, 'realtime', hz)
        for variant, data in result.items():
            med = data['median']
            bound_ms = MAX_P99_PERIODS * 1e3 / hz
            med['p99_bound_ms'] = bound_ms
            med['meets_bound'] = bool(med['missed_fraction'] <= MAX_MISSED_FRACTION
                                      and med['latency_p99_ms'] <= bound_ms
                                      and med['safe_state_steps'] == 0)
        out['rates'][hz] = {'plant_hz': rate_plant, 'n_steps': n_steps, 'variants': result}
    for variant in args.variants:
        met = [hz for hz, data in out['rates'].items()
               if data['variants'][variant]['median']['meets_bound']]
        out.setdefault('highest_rate_meeting_bound', {})[variant] = max(met) if met else None
    return out


def section_memory(bench: Bench, scenario: Optional[str]) -> dict:
    """
    Logger RSS: the real graph for --memory-graph-s of sim time, then the synthetic feed.

    :param bench: shared state.
    :param scenario: scenario file or None.
    :return: both parts.
    """
    args = bench.args
    params_file = bench.out / 'memory_params.yaml'
    params = emit_params(bench.env, bench.exe_dir, args.run, params_file, scenario, {
        'time_law.type': 'linear', 'time_law.duration_s': float(args.memory_graph_s)})
    n_steps, sim_s = run_steps(params)
    print(f'  memory: real graph, {n_steps} steps ({sim_s:.1f} s of sim time, linear time law)',
          flush=True)
    keep_bag = bench.out / 'memory_bag'
    run = bench.graph_run('events', params_file, n_steps, sim_s, 'lockstep', sample_rss_s=1.0)
    graph = {'n_steps': n_steps, 'run': run.__dict__}
    print(f'    RTF {_float(run.sim, "real_time_factor"):.3f}, bag '
          f'{"complete" if run.bag.get("complete") else "INCOMPLETE"}, logger RSS '
          + ', '.join(f'{s} steps {r:.1f} MiB' for s, r, _ in run.rss[::max(1, len(run.rss) // 6)]
                      + run.rss[-1:]), flush=True)
    last = sorted(bench.out.glob('*_lockstep_events'))[-1] / 'bag'
    shutil.move(str(last), str(keep_bag))
    out: dict[str, Any] = {'graph': graph}
    if args.memory_steps > 0:
        feed = Feed(keep_bag)
        print(f'  memory: synthetic feed of {args.memory_steps} steps '
              f'({", ".join(f"{t} {r:.3g}" for t, r in feed.mix().items())} per step)',
              flush=True)
        result = run_feed(bench, feed, args.memory_steps, args.rss_every)
        result['rss_slope_mib_per_million_steps'] = rss_slope(result['rss'], 100_000)
        out['feed'] = result
        print(f'    {result.get("steps_per_s", math.nan):.0f} steps/s (feed waited for the '
              f'logger {result.get("feed_blocked_fraction", math.nan):.0%} of the time), lossless '
              f'{result["lossless"]}, logger RSS '
              + ', '.join(f'{s} steps {r:.1f} MiB'
                          for s, r, _ in result['rss'][::max(1, len(result['rss']) // 8)]
                          + result['rss'][-1:]), flush=True)
    shutil.rmtree(keep_bag, ignore_errors=True)
    return out


def rss_slope(samples: Sequence, from_steps: int) -> float:
    """
    Return the least-squares slope of RSS against steps, from a step count on.

    :param samples: (steps, rss, hwm) tuples.
    :param from_steps: ignore the samples before this (the start-up rise).
    :return: MiB per million steps (NaN with fewer than 3 samples).
    """
    points = np.array([s[:2] for s in samples if s[0] >= from_steps], dtype=float)
    if len(points) < 3 or np.ptp(points[:, 0]) == 0.0:
        return math.nan
    return float(np.polyfit(points[:, 0] * 1e-6, points[:, 1], 1)[0])


def rss_at(samples: Sequence, steps: int) -> Optional[tuple[int, float]]:
    """
    Return the first RSS sample at or after a step count.

    :param samples: (steps, rss, hwm) tuples, ascending in steps.
    :param steps: the step count.
    :return: (steps of the sample, rss MiB), or None if no sample got that far.
    """
    for sample in samples:
        if sample[0] >= steps:
            return sample[0], sample[1]
    return None


# ---------------------------------------------------------------------------- report

def print_tables(results: dict) -> None:
    """
    Print the summary tables.

    :param results: what main collected.
    """
    print()
    print(f'nproc {results["nproc"]}, load average at start '
          f'{" ".join(f"{x:.2f}" for x in results["load_average_start"])}, at end '
          f'{" ".join(f"{x:.2f}" for x in results["load_average_end"])}; '
          f'ROS_DOMAIN_ID {results["domain_id"]}; medians of {results["repeat"]} runs')
    for mode in ('lockstep', 'realtime'):
        if mode not in results:
            continue
        print(f'\n{mode} at {results["control_hz"]} Hz ({results["run"]}, {results["n_steps"]} '
              'steps)')
        if mode == 'lockstep':
            print(f'{"variant":<8} {"RTF":>6} {"offline":>7} {"g/off":>6} {"cycle us":>9} '
                  f'{"RTT us":>7} {"ctrl us":>7} {"plant us":>8} {"floor us":>8} '
                  f'{"cyc/flr":>7} {"cyc/RTT":>7} {"bags ok":>8} {"lost":>5}  '
                  'CPU us/step per node')
        else:
            print(f'{"variant":<13} {"RTF":>6} {"steps":>6} {"missed":>8} {"skipped":>8} '
                  f'{"no cmd":>7} {"safe":>6} {"lat p50 ms":>10} {"lat p99 ms":>10} '
                  f'{"lat n":>6}  outcome')
        for variant, data in results[mode].items():
            m = data['median']
            bags = f'{m["bags_complete"]}/{m["runs"]}'
            cpu = ' '.join(f'{n[:5]} {v:.0f}' for n, v in m['cpu_us_per_step'].items())
            if mode == 'lockstep':
                print(f'{variant:<8} {m["real_time_factor"]:>6.3f} {m["offline_rtf"]:>7.3f} '
                      f'{m["rtf_ratio"]:>6.2f} {m["cycle_us"]:>9.0f} '
                      f'{m["pingpong_median_us"]:>7.0f} {m["controller_stack_step_us"]:>7.0f} '
                      f'{m["plant_step_us"]:>8.0f} {m["floor_us"]:>8.0f} '
                      f'{m["floor_ratio"]:>7.2f} {m["ratio"]:>7.1f} {bags:>8} '
                      f'{m["messages_lost"]:>5}  {cpu}')
            else:
                outcomes = sorted(set(m['outcomes']))
                print(f'{variant:<13} {m["real_time_factor"]:>6.3f} {m["steps"]:>6.0f} '
                      f'{m["missed_fraction"]:>8.2%} {m["skipped_periods"]:>8.0f} '
                      f'{m["steps_without_fresh_command"]:>7.0f} {m["safe_state_steps"]:>6.0f} '
                      f'{m["latency_p50_ms"]:>10.3f} {m["latency_p99_ms"]:>10.3f} '
                      f'{m["latency_samples"]:>6.0f}  {"; ".join(outcomes)[:100]}')
    if 'sweep' in results:
        sweep = results['sweep']
        print('\nreal-time sweep (bound: missed <= 0.1 %, latency p99 <= 2 periods, no safe '
              'state)')
        print(f'{"Hz":>5} {"variant":<8} {"RTF":>6} {"missed":>8} {"lat p50 ms":>10} '
              f'{"lat p99 ms":>10} {"bound ms":>8} {"safe":>6} {"lost":>5} {"meets":>5}  '
              'CPU us/step per node')
        for hz, data in sweep['rates'].items():
            for variant, vdata in data['variants'].items():
                m = vdata['median']
                cpu = ' '.join(f'{n[:5]} {v:.0f}' for n, v in m['cpu_us_per_step'].items())
                print(f'{hz:>5} {variant:<8} {m["real_time_factor"]:>6.3f} '
                      f'{m["missed_fraction"]:>8.2%} {m["latency_p50_ms"]:>10.3f} '
                      f'{m["latency_p99_ms"]:>10.3f} {m["p99_bound_ms"]:>8.2f} '
                      f'{m["safe_state_steps"]:>6.0f} {m["messages_lost"]:>5} '
                      f'{"yes" if m["meets_bound"] else "no":>5}  {cpu}')
        for variant, hz in sweep.get('highest_rate_meeting_bound', {}).items():
            print(f'highest rate meeting the bound ({variant}): {hz if hz else "none"} Hz')
    if 'memory' in results:
        mem = results['memory']
        print('\nerror_logger RSS (MiB) against recorded steps')
        graph_rss = mem['graph']['run']['rss']
        feed_rss = mem.get('feed', {}).get('rss', [])
        if graph_rss:
            first = graph_rss[0]
            at = rss_at(graph_rss, RSS_MILESTONES[0]) or graph_rss[-1][:2]
            print(f'  real graph:     {first[1]:.1f} at {first[0]} steps, {at[1]:.1f} at {at[0]} '
                  f'steps (peak {max(s[2] for s in graph_rss):.1f})')
        if feed_rss:
            parts = [f'{feed_rss[0][1]:.1f} at 0']
            for milestone in RSS_MILESTONES:
                at = rss_at(feed_rss, milestone)
                parts.append(f'{at[1]:.1f} at {at[0]}' if at else
                             f'not reached ({feed_rss[-1][0]} steps: {feed_rss[-1][1]:.1f})')
            feed = mem['feed']
            print(f'  synthetic feed: {", ".join(parts)} steps (peak '
                  f'{max(s[2] for s in feed_rss):.1f}; slope from 100000 steps on '
                  f'{feed["rss_slope_mib_per_million_steps"]:.2f} MiB per million steps); '
                  f'{feed.get("steps_per_s", math.nan):.0f} steps/s, lossless '
                  f'{feed["lossless"]}, bag {feed["bag_mib"]:.0f} MiB')


def _parse(argv: Optional[Sequence[str]]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--sections', nargs='+', choices=SECTIONS, default=list(SECTIONS))
    parser.add_argument('--variants', nargs='+', choices=VARIANTS, default=['events'])
    parser.add_argument('--tree', type=_tree_arg, action='append',
                        help='LABEL=DIR: also run the nodes of the checkout DIR (its '
                        '.colcon/install, built); each variant V becomes V@LABEL for every '
                        'tree, alternating in each round')
    parser.add_argument('--repeat', type=int, default=3, help='runs per variant and section')
    parser.add_argument('--run', default=DEFAULT_RUN, help='run of the scenario')
    parser.add_argument('--scenario', help='scenario file (default: the paper experiment)')
    parser.add_argument('--control-hz', type=int, default=0,
                        help='override rates.control_hz of the lockstep/realtime run (a divisor '
                        'of rates.plant_hz; default: that of the run, 1000)')
    parser.add_argument('--sweep-hz', type=int, nargs='+', default=list(SWEEP_HZ),
                        help='control rates of the real-time sweep')
    parser.add_argument('--realtime-sim-s', type=float, default=0.0,
                        help='stretch the real-time runs (sweep) to this many simulated seconds '
                        'with a linear time law (0: the run as it is)')
    parser.add_argument('--floor-steps', type=int, default=2000,
                        help='closed-loop steps timed for the floor (controller and plant step)')
    parser.add_argument('--logger-nice', type=int, default=0,
                        help='start error_logger under nice -n N (graph runs)')
    parser.add_argument('--node-param', type=_node_param, action='append',
                        metavar='NODE:KEY:=VALUE',
                        help='a -p argument for one node of every run, e.g. '
                        'controller:tracking_error_every_steps:=0 (repeatable)')
    parser.add_argument('--domain-id', type=int, default=DEFAULT_DOMAIN_ID)
    parser.add_argument('--pingpong-n', type=int, default=2000, help='round trips per ping-pong')
    parser.add_argument('--memory-graph-s', type=float, default=60.0,
                        help='simulated seconds of the real-graph memory run')
    parser.add_argument('--memory-steps', type=int, default=RSS_MILESTONES[-1],
                        help='steps of the synthetic feed (0: skip it)')
    parser.add_argument('--rss-every', type=int, default=20000,
                        help='RSS sample every this many recorded steps (synthetic feed)')
    parser.add_argument('--tmp', default=None, help='scratch directory parent')
    parser.add_argument('--keep', type=pathlib.Path, help='move logs and bags here at the end')
    parser.add_argument('--json', type=pathlib.Path, help='write the results here')
    args = parser.parse_args(argv)
    if args.tree:  # alternate the trees within each round: events@base, events@new, ...
        args.variants = [f'{v}@{label}' for v in args.variants for label, _ in args.tree]
    return args


def _tree_arg(text: str) -> tuple[str, pathlib.Path]:
    label, sep, root = text.partition('=')
    if not sep or not label or '@' in label or not root:
        raise argparse.ArgumentTypeError(f'--tree {text!r}: expected LABEL=DIR')
    return label, pathlib.Path(root).resolve()


NODE_NAMES = ('error_logger', 'trajectory', 'robot_sim', 'controller')


def _node_param(text: str) -> tuple[str, str]:
    node, sep, setting = text.partition(':')
    if not sep or ':=' not in setting or node not in NODE_NAMES:
        raise argparse.ArgumentTypeError(
            f'{text!r}: expected NODE:KEY:=VALUE with NODE one of {", ".join(NODE_NAMES)}')
    return node, setting


def main(argv: Optional[Sequence[str]] = None) -> int:
    """
    Run the selected sections, print the tables, write the JSON.

    :param argv: command line arguments; None for sys.argv.
    :return: exit code: 0, 1 when a run failed, 2 when the benchmark could not start.
    """
    import graph_floor
    args = _parse(argv)
    results: dict[str, Any] = {'nproc': os.cpu_count(), 'load_average_start': os.getloadavg(),
                               'domain_id': args.domain_id, 'repeat': args.repeat,
                               'run': args.run,
                               'node_params': [':'.join(p) for p in args.node_param or ()]}
    print(f'nproc {os.cpu_count()}, load average {" ".join(f"{x:.2f}" for x in os.getloadavg())}'
          f', ROS_DOMAIN_ID {args.domain_id}'
          + ''.join(f', -p {s} for {n}' for n, s in args.node_param or ()), flush=True)
    try:
        bench = Bench(args)
    except (BenchError, subprocess.CalledProcessError) as error:
        print(f'benchmark_graph: {error}', file=sys.stderr)
        return 2
    failed = False
    try:
        params_file = bench.out / 'params.yaml'
        overrides = {}
        if args.control_hz:
            overrides['rates.control_hz'] = args.control_hz
        params = emit_params(bench.env, bench.exe_dir, args.run, params_file, args.scenario,
                             overrides)
        n_steps, sim_s = run_steps(params)
        control_hz = int(params['rates.control_hz'])
        results.update(n_steps=n_steps, sim_s=sim_s, control_hz=control_hz)
        for mode in ('lockstep', 'realtime'):
            if mode in args.sections:
                print(f'{mode}: {args.run} at {control_hz} Hz, {n_steps} steps ({sim_s:.3f} s '
                      'of sim time)', flush=True)
                config = graph_floor.run_config(params) if mode == 'lockstep' else None
                results[mode] = section_lockstep(bench, params_file, n_steps, sim_s, mode,
                                                 control_hz, config)
                failed |= any(d['median']['runs_usable'] < d['median']['runs']
                              for d in results[mode].values())
        if 'sweep' in args.sections:
            results['sweep'] = section_sweep(bench, params)
        if 'memory' in args.sections:
            results['memory'] = section_memory(bench, args.scenario)
    finally:
        results['load_average_end'] = os.getloadavg()
        bench.close()
    print_tables(results)
    if args.json:
        args.json.write_text(json.dumps(results, indent=1, default=str) + '\n')
        print(f'\nwrote {args.json}')
    return 1 if failed else 0


if __name__ == '__main__':
    raise SystemExit(main())
