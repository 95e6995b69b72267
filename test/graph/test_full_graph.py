"""
Multi-process: scripts/run_graph.sh runs the real executables; the bags give the offline numbers.

The package is built with colcon into a private install space (so the executables are exactly
the checkout's code, whatever another build left in .colcon/install), the environment is set up
as scripts/run_experiment.sh does (``source install/setup.bash``), and scripts/run_graph.sh of
the checkout is called on a small scenario written into tmp_path. The offline reference is the
installed ``experiment`` executable on the same scenario: the same code, in one process.

Every process the script starts is in its own process group; the script kills them by process
group on exit. The one process this file kills itself (the controller, for the safe-state test)
is found through the pid file the script writes, never by name.
"""

import json
import math
import os
import pathlib
import re
import signal
import subprocess
import sys
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rosgraph_msgs.msg import Clock
from sr4c_contour.analysis.bag_reader import read_bag, read_bag_mcap
from sr4c_contour.analysis.bag_records import record_from_bag
from sr4c_contour.core.experiment.run_record import RunRecord
from sr4c_contour.ros import qos, topics
from sr4c_contour.ros.conversions import arrays_from_joint_state
from sr4c_contour.ros.topics import JOINT_NAMES

REPO = pathlib.Path(__file__).resolve().parents[2]
SCRIPT = REPO / 'scripts' / 'run_graph.sh'
GRAPH_TIMEOUT_S = 840.0   # seven runs: start-up of four interpreters each, on a loaded machine
KILL_AT_SIM_S = 0.25      # sim time at which the controller is killed
MIN_RECORDED_STEPS = 50   # ... once the bag has this many of its steps
KILL_DOMAIN_OFFSET = 100  # the concurrent safe-state run: domain 105..195 (sessions: 5..95)
FORGET_TIMEOUT_S = 60.0   # a killed participant leaves the graph when its lease ends (20 s)
# The graph and the offline loop run the same code on the same float64 inputs (CDR carries
# the 8 bytes unchanged, stamps map to the same t_k), so the series agree bit for bit; 1 pm
# only allows for a library that sums in another order. It is not to be loosened.
TOLERANCE_M = 1e-12
RUNS = ('graph_ideal', 'graph_realistic', 'graph_learning', 'graph_gcode', 'graph_adaptive',
        'graph_kalman', 'graph_stribeck')
#: rates.clock_period_steps of the runs of SCENARIO (1 where it does not say)
CLOCK_PERIODS = {'graph_realistic': 7}
SERIES = ('x_desired_m', 'x_actual_m', 'u_desired', 'contour_error_commanded_m',
          'contour_error_exact_m', 'contour_estimate_m', 'eps_local_m')

COMMON = """
defaults:
  path: {a_mm: 5.0}           # 0.4 s for the 100 mm lemniscate is beyond the arm
  robot: {armature_kg_m2: [0.01, 0.01, 0.006, 0.0025, 0.0025, 0.0025]}
  time_law: {type: linear, duration_s: %(duration)s, settle_s: %(settle)s}
"""
SCENARIO = 'name: graph_small' + COMMON % {'duration': 0.4, 'settle': 0.1} + """
runs:
  - name: graph_ideal
    plant: {preset: ideal}
  # /clock every 7th step only (the run's last step, 499, is no multiple of 7)
  - name: graph_realistic
    plant: {preset: realistic}
    rates: {clock_period_steps: 7}
    controller: {velocity_source: observer, disturbance_compensation: true,
                 friction_feedforward: true}
  # two laps with learning over laps (the learned feed-forward is updated between the laps)
  - name: graph_learning
    plant: {preset: realistic}
    time_law: {type: constant_feed, laps: 2, settle_s: 0.0}
    controller: {velocity_source: observer, disturbance_compensation: true,
                 friction_feedforward: true, learning: {gain: 0.5, cutoff_hz: 40.0}}
  # a G-code program beside the scenario file (a line at F 1200, an arc at F 600), which
  # every node reads from the same typed configuration, placed in a tilted plane with the
  # tool turned about its normal (the controller's orientation comes from these keys too):
  # 0.56 s + settle
  - name: graph_gcode
    plant: {preset: realistic}
    path: {type: gcode, file: short.nc, center_m: [0.45, 0.02, 0.7], normal: [-2.0, 0.0, 1.0],
           x_axis: [0.0, -1.0, 0.0]}
    tool: {yaw_deg: 15.0}
    time_law: {type: constant_feed, settle_s: 0.05}
    controller: {velocity_source: observer, disturbance_compensation: true,
                 friction_feedforward: true}
  # the three controllers of issue 22 (nurbs_realistic_adaptive, nurbs_realistic_kalman,
  # nurbs_stribeck_adaptive), short: adaptation whose estimates settle within the run (the
  # DOB slowed to 100 Hz mid-run), the Kalman gains with the identified model beside the
  # scenario, and adaptation on a plant with Stribeck friction; one lap at constant feed
  # (0.68 s + settle)
  - name: graph_adaptive
    time_law: {type: constant_feed, settle_s: 0.05}
    plant: {preset: realistic}
    controller: {velocity_source: observer, disturbance_compensation: true,
                 friction_feedforward: true, friction_adaptation: true,
                 adaptation: {settled_observer_hz: 100.0, memory_s: 0.05,
                              reversal_guard_s: 0.02}}
  - name: graph_kalman
    time_law: {type: constant_feed, settle_s: 0.05}
    plant: {preset: realistic}
    controller: {velocity_source: kalman, disturbance_compensation: true,
                 friction_feedforward: true, kalman: {disturbance_noise_nm: 0.001},
                 friction_model: {file: identified_friction.yaml,
                                  smoothing_velocity_rad_s: 1.0e-5}}
  - name: graph_stribeck
    time_law: {type: constant_feed, settle_s: 0.05}
    plant: {preset: realistic, stribeck_nm: [0.2, 0.2, 0.12, 0.04, 0.04, 0.02],
            stribeck_velocity_rad_s: [0.01, 0.01, 0.01, 0.01, 0.01, 0.01]}
    controller: {velocity_source: observer, disturbance_compensation: true,
                 friction_feedforward: true, friction_adaptation: true}
"""
#: the program of graph_gcode, written beside the scenario file
SHORT_GCODE = 'G21 G17 G90\nG0 X0 Y0\nG1 X3 F1200\nG3 X5 Y2 I0 J2 F600\nM30\n'
# long enough that the controller dies mid-run (sim time does not advance during robot_sim's
# 1 s wall command timeout) and the arm has a second of sim time to come to rest
KILL_SCENARIO = 'name: graph_kill' + COMMON % {'duration': 0.8, 'settle': 0.8} + """
runs:
  - name: graph_kill
    plant: {preset: ideal}
"""


def write_scenario(directory: pathlib.Path) -> pathlib.Path:
    """Write SCENARIO with the files its runs name beside it; return its path."""
    scenario = directory / 'scenario.yaml'
    scenario.write_text(SCENARIO)
    (directory / 'short.nc').write_text(SHORT_GCODE)  # the G-code run's program
    # graph_kalman's friction model (that of nurbs_realistic_kalman)
    (directory / 'identified_friction.yaml').write_text(
        (REPO / 'config' / 'identified_friction.yaml').read_text())
    return scenario


def graph_env(ros_subprocess_env) -> dict:
    """Return the environment of the script: session domain, the venv's python on PATH."""
    env = ros_subprocess_env([])  # nothing from the checkout: the install space provides it
    env['PATH'] = os.pathsep.join([str(pathlib.Path(sys.executable).parent), env['PATH']])
    env.pop('AMENT_PREFIX_PATH', None)
    return env


def sourced(setup: pathlib.Path, *command: str) -> list[str]:
    """Return a command run in bash after sourcing the install space (as run_experiment.sh)."""
    return ['bash', '-c', 'source "$1" && exec "${@:2}"', 'bash', str(setup), *command]


def start(command: list[str], env: dict, log: pathlib.Path) -> subprocess.Popen:
    """Start a command in its own process group, output to a file."""
    with open(log, 'wb') as stream:
        return subprocess.Popen(command, env=env, stdout=stream, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL, start_new_session=True)


def finish(process: subprocess.Popen, timeout_s: float, log: pathlib.Path) -> str:
    """Wait for a process (SIGTERM, then SIGKILL its group on timeout); return its output."""
    try:
        process.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGTERM)  # the script's trap stops its nodes
        try:
            process.wait(timeout=20.0)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait()
        pytest.fail(f'{process.args} did not finish within {timeout_s} s:\n'
                    + log.read_text(errors='replace'))
    return log.read_text(errors='replace')


def node_logs(out: pathlib.Path, run: str) -> str:
    """Return every node log of a run, for assertion messages."""
    return '\n'.join(f'--- {p.name}\n' + p.read_text(errors='replace')[-3000:]
                     for p in sorted((out / 'logs' / run).glob('*.log')))


def test_graph_reproduces_the_offline_experiment(install, kill_run, tmp_path,
                                                 ros_subprocess_env):
    """
    Seven runs through the graph: exit 0, valid bags, the offline numbers.

    The runs: ideal plant, realistic plant (with /clock every 7th step only), two laps
    with learning on the realistic plant, a G-code path on the realistic plant, friction
    adaptation, the Kalman observer, and adaptation on a plant with Stribeck friction.

    ``kill_run`` is only asked for so that the safe-state run goes on meanwhile.
    """
    scenario = write_scenario(tmp_path)
    env = graph_env(ros_subprocess_env)
    out, offline = tmp_path / 'graph', tmp_path / 'offline'
    started = time.monotonic()
    log = tmp_path / 'run_graph.log'
    process = start(sourced(install, str(SCRIPT), str(scenario), '--out', str(out)), env, log)
    # the offline reference with the same installed code, while the graph runs
    reference = subprocess.run(
        sourced(install, str(install.parent / 'sr4c_contour' / 'lib' / 'sr4c_contour' /
                             'experiment'), str(scenario), '--out', str(offline), '--quiet'),
        env=env, capture_output=True, text=True, timeout=GRAPH_TIMEOUT_S)
    output = finish(process, GRAPH_TIMEOUT_S, log)
    wall_s = time.monotonic() - started
    assert reference.returncode == 0, reference.stdout + reference.stderr
    assert process.returncode == 0, output + ''.join(node_logs(out, run) for run in RUNS)
    assert 'Contour error (commanded path)' in output  # analyze printed its tables

    diagnostics = json.loads((out / 'graph_diagnostics.json').read_text())
    factors = {}
    for run in RUNS:
        bag = out / 'bags' / run
        graph = RunRecord.from_npz(out / f'{run}.npz')
        reference_record = RunRecord.from_npz(offline / f'{run}.npz')
        last_ns = int(round(reference_record.t_s[-1] * 1e9))  # the offline run's last step
        counts = []
        for reader in (read_bag, read_bag_mcap):
            data = reader(bag)
            counts.append({t: len(m) for t, m in data.items()})
            truth = [arrays_from_joint_state(m, JOINT_NAMES) for _, m in
                     data['/sim/true_joint_states']]
            assert truth[-1].stamp_ns == last_ns, reader.__name__
            # /clock came at the steps that are multiples of the run's clock period, and only
            # there (step 0 repeated while the graph started up)
            ticks = {m.clock.sec * 10**9 + m.clock.nanosec for _, m in data['/clock']}
            period_ns = CLOCK_PERIODS.get(run, 1) * 10**6
            assert ticks == set(range(0, last_ns + 1, period_ns)), (run, reader.__name__)
        assert counts[0] == counts[1]

        np.testing.assert_array_equal(graph.t_s, reference_record.t_s)
        for name in SERIES:
            if getattr(reference_record, name) is None:  # no exact curve of a G-code path
                assert getattr(graph, name) is None, f'{run}: {name}'
                continue
            diff = np.max(np.abs(getattr(graph, name) - getattr(reference_record, name)))
            assert diff <= TOLERANCE_M, f'{run}: {name} differs by {diff}'
        tracking = np.max(np.abs(graph.tracking_error_m - reference_record.tracking_error_m))
        assert tracking <= TOLERANCE_M, f'{run}: tracking error differs by {tracking}'
        assert np.max(np.abs(graph.tau_nm - reference_record.tau_nm)) <= 1e-9  # N m
        assert np.max(reference_record.contour_error_commanded_m) > 1e-6  # not trivially 0

        [(name, status)] = diagnostics[run].items()
        values = status['values']
        assert values['state'] == 'done' and values['steps'] == str(len(reference_record.t_s)), \
            values
        assert values['command_timeouts'] == '0' and values['rejected_commands'] == '0'
        factors[run] = float(values['real_time_factor'])
    tables = (out / 'tables.txt').read_text()
    assert tables == (offline / 'tables.txt').read_text()
    retries = output.count('running it again')  # late discovery of the logger (run_graph.sh)
    assert 'Laps of graph_learning' in tables
    print(f'\n[graph] {wall_s:.1f} s wall for {len(RUNS)} runs ({retries} repeated); lockstep '
          f'real-time factors {factors}')


class KillRun(threading.Thread):
    """
    The safe-state run in a thread of its own, concurrent with the three-run test.

    It runs on a DDS domain of its own (the session's + KILL_DOMAIN_OFFSET) with a private
    context: a probe follows /clock and the logger's counters and SIGKILLs the controller's
    process group (pid from the script's pid file) mid-run. Results and any exception are kept
    for the test, which joins the thread.
    """

    def __init__(self, install: pathlib.Path, tmp: pathlib.Path, domain_id: int) -> None:
        """Prepare the scenario and the environment; start() runs it."""
        super().__init__(name='kill_run', daemon=True)
        self.install, self.tmp, self.domain_id = install, tmp, domain_id
        self.scenario = tmp / 'scenario.yaml'
        self.scenario.write_text(KILL_SCENARIO)
        self.out, self.log = tmp / 'graph', tmp / 'run_graph.log'
        self.pid_file = self.out / 'logs' / 'graph_kill' / 'controller.pid'
        self.error: BaseException | None = None
        self.output = ''
        self.returncode = None
        self.killed_at_ns = None

    def run(self) -> None:
        """Start the script, kill the controller mid-run, wait for the script."""
        try:
            self._run()
        except BaseException as error:  # re-raised in the test
            self.error = error

    def _run(self) -> None:
        env = dict(os.environ, ROS_DOMAIN_ID=str(self.domain_id),
                   ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', PYTHONUNBUFFERED='1')
        env['PATH'] = os.pathsep.join([str(pathlib.Path(sys.executable).parent), env['PATH']])
        env.pop('AMENT_PREFIX_PATH', None)
        context = Context()
        rclpy.init(context=context, domain_id=self.domain_id)
        probe = rclpy.create_node('kill_probe', context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(probe)
        now, recorded = [0], {}

        def on_clock(msg: Clock) -> None:
            now[0] = msg.clock.sec * 10**9 + msg.clock.nanosec

        def on_diagnostics(msg: DiagnosticArray) -> None:
            for status in msg.status:
                if status.name.endswith(': recorder'):
                    recorded.update({kv.key: kv.value for kv in status.values})

        probe.create_subscription(Clock, topics.CLOCK, on_clock, qos.STATE_QOS)
        probe.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, on_diagnostics,
                                  qos.DIAGNOSTICS_QOS)

        def mid_run() -> bool:
            # after KILL_AT_SIM_S, and once the logger records the controller's output (its
            # discovery of the controller can lag: see run_graph.sh)
            return (now[0] >= KILL_AT_SIM_S * 1e9 and self.pid_file.is_file()
                    and int(recorded.get('/contour_error_local', '0')) >= MIN_RECORDED_STEPS)

        process = start(sourced(self.install, str(SCRIPT), str(self.scenario), '--out',
                                str(self.out)), env, self.log)
        try:
            deadline = time.monotonic() + GRAPH_TIMEOUT_S
            while process.poll() is None and not mid_run() and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.02)
            if process.poll() is None and mid_run():
                os.killpg(int(self.pid_file.read_text()), signal.SIGKILL)  # its own group
                self.killed_at_ns = now[0]
                # Destroy the probe only once the dead controller left the graph: destroying a
                # node still matched to a SIGKILLed peer crashed the test process once
                # (test_logger_signals.py, Recording.close).
                deadline = time.monotonic() + FORGET_TIMEOUT_S
                while (probe.count_publishers(topics.JOINT_EFFORT_COMMAND)
                       and time.monotonic() < deadline):
                    executor.spin_once(timeout_sec=0.1)
        finally:
            executor.shutdown()
            probe.destroy_node()
            context.try_shutdown()
            self.output = finish(process, GRAPH_TIMEOUT_S, self.log)
            self.returncode = process.returncode


@pytest.fixture(scope='module')
def kill_run(install, tmp_path_factory, ros_domain_id) -> KillRun:
    """Start the safe-state run in the background (the three-run test asks for it first)."""
    run = KillRun(install, tmp_path_factory.mktemp('kill'), ros_domain_id + KILL_DOMAIN_OFFSET)
    run.start()
    yield run
    run.join(timeout=2 * GRAPH_TIMEOUT_S)


def test_killed_controller_brings_the_arm_to_rest_in_the_safe_state(kill_run):
    """SIGKILL the controller mid-run: robot_sim times out into the safe state, the arm stops."""
    kill_run.join(timeout=2 * GRAPH_TIMEOUT_S)
    assert not kill_run.is_alive()
    if kill_run.error is not None:
        raise kill_run.error
    out, output, killed_at_ns = kill_run.out, kill_run.output, kill_run.killed_at_ns
    assert killed_at_ns is not None, output + node_logs(out, 'graph_kill')
    assert killed_at_ns < 0.6e9, f'killed late, at {killed_at_ns} ns of 1.6 s'
    logs = node_logs(out, 'graph_kill')
    assert kill_run.returncode == 1, output + logs  # a node failed: the controller
    assert 'controller of run graph_kill exited with status 137' in output, output
    sim_log = (out / 'logs' / 'graph_kill' / 'robot_sim.log').read_text()
    assert 'entering the SAFE STATE' in sim_log, sim_log
    assert 'run NOT complete, it ended in the SAFE STATE: 1601/1601 steps' in sim_log, sim_log
    assert 'robot_sim of run graph_kill exited with status 3' in output, output

    # where the safe state really began: the probe's view of /clock lags robot_sim (one run
    # under load: the probe saw < 0.6 s, robot_sim entered the safe state at step 795)
    entered = re.findall(r'entering the SAFE STATE at step (\d+)', sim_log)
    [safe_from_step] = [int(k) for k in entered]
    safe_from_s = safe_from_step * 1e-3
    assert safe_from_s < 1.2, sim_log  # a decay of at least 0.3 s before the last window
    # brake_time_constant_s 0.05 s per joint; with the coupling the slowest mode decays by
    # e in ~0.08 s (measured on these bags), from |v| < 0.2 rad/s when the safe state began
    decay_s = 0.08
    v_bound = 0.2 * math.exp(-(1.5 - safe_from_s) / decay_s)
    bag = out / 'bags' / 'graph_kill'
    for reader in (read_bag, read_bag_mcap):
        data = reader(bag)
        truth = [arrays_from_joint_state(m, JOINT_NAMES, require=('position', 'velocity'))
                 for _, m in data['/sim/true_joint_states']]
        stamps = np.array([a.stamp_ns for a in truth])
        assert stamps[-1] == 1_600_000_000, reader.__name__  # robot_sim finished the run
        v = np.array([a.v for a in truth])
        q = np.array([a.q for a in truth])
        last = stamps >= 1_500_000_000  # the last 0.1 s of sim time
        assert np.max(np.abs(v[last])) < v_bound, (np.max(np.abs(v[last])), v_bound)
        # what is left of an exponential decay moves the joint by at most v decay_s
        assert np.max(np.abs(q[last] - q[-1])) < v_bound * decay_s
        moving = stamps <= killed_at_ns
        assert np.max(np.abs(v[moving])) > 1e-3  # it did move before

    record, info = record_from_bag(bag)
    assert info.truncated and info.last_step < 1600
    assert info.missing_steps['/joint_effort_command'], info.notes
    # robot_sim paces the safe state (safe_state_real_time_factor, default real time) so that
    # it does not outrun the recorder: every true state of the run is in the bag, also after
    # the kill (what the killed controller had not delivered is gone with it)
    assert not info.missing_steps['/sim/true_joint_states'], info.notes
    assert 'truncated' in '\n'.join(info.notes)
    [(name, status)] = info.graph_diagnostics.items()
    values = status['values']
    assert values['command_timeouts'] == '1', values
    # The safe state began after the last command robot_sim applied, and that is at or after
    # the last complete step of the bag: the logger may lag the controller, and what a
    # SIGKILLed controller had published but not yet delivered dies with it. It also began
    # after the kill (robot_sim was at least at the step the probe saw then), and it lasted
    # to the end of the run (1601 steps, checked above).
    safe_steps = int(values['safe_state_steps'])
    killed_at_step = killed_at_ns // 1_000_000
    assert 0 < safe_steps <= 1600 - info.last_step, (values, info.last_step)
    assert safe_steps <= 1601 - killed_at_step, (values, killed_at_step)
    assert int(values['steps']) - safe_steps >= info.last_step, values
    assert 'TRUNCATED' in output  # analyze said so


@pytest.mark.parametrize('args, message', [
    (['--runs', 'nosuch'], "has no run 'nosuch'"),
    (['--bogus'], "unknown option '--bogus'"),
    (['missing.yaml'], "scenario file 'missing.yaml' does not exist"),
])
def test_bad_arguments_exit_2_before_any_node_starts(install, tmp_path, ros_subprocess_env,
                                                     args, message):
    """Unknown runs, options and files are refused with exit code 2 and the reason."""
    scenario = write_scenario(tmp_path)
    first = [] if args[0].endswith('.yaml') else [str(scenario)]
    done = subprocess.run(sourced(install, str(SCRIPT), *first, *args, '--out',
                                  str(tmp_path / 'out')),
                          env=graph_env(ros_subprocess_env), capture_output=True, text=True,
                          timeout=60.0, cwd=tmp_path)
    assert done.returncode == 2, done.stdout + done.stderr
    assert message in done.stderr, done.stderr
    assert not (tmp_path / 'out' / 'logs').exists()  # no node was started
