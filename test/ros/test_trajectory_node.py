"""In-process tests of the trajectory node (private context, probe node) and its time helpers."""

import numpy as np
import pytest
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sr4c_contour.core.experiment.run_path import path_definition, path_from_definition
from sr4c_contour.core.experiment.run_setup import build_setup
from sr4c_contour.core.experiment.scenario import (make_run_config, scenario_from_mapping,
                                                   ScenarioError)
from sr4c_contour.core.experiment.setpoint_window import sample_row
from sr4c_contour.core.experiment.setpoints import SetpointGenerator
from sr4c_contour.core.robot.path_feasibility import PathInfeasibleError
from sr4c_contour.core.sim.step_time import NS_PER_S
from sr4c_contour.nodes.trajectory import main, TrajectoryNode, WindowParameterError
from sr4c_contour.ros import qos, topics
from sr4c_contour.ros.conversions import (
    clock_msg, DefinitionRoundTripError, ns_from_time, parse_path_definition,
    path_definition_yaml, points_from_path, window_from_msg)
from std_msgs.msg import Bool, String
from trajectory_msgs.msg import JointTrajectory
import yaml

DISCOVERY_TIMEOUT_S = 10.0  # TOOLCHAIN.md: matching usually takes 50 ms, sometimes 2-3 s
DELIVERY_TIMEOUT_S = 10.0
# A short run keeps each test at a few seconds: 0.05 s + 0.01 s settle = 61 steps at 1 kHz.
SHORT_RUN = {'time_law.duration_s': 0.05, 'time_law.settle_s': 0.01}
DERIVATIVE_SAMPLES = 2001


@pytest.fixture
def make_trajectory(make_node):
    """Provide ``make(**settings)`` creating TrajectoryNodes (added to the executor)."""
    return lambda **settings: make_node(TrajectoryNode, **settings)


def offline_config(**settings):
    """Return the run configuration the node is given, built independently of ROS."""
    return make_run_config('offline', settings)


class Recorder:
    """Collect messages of one topic."""

    def __init__(self, probe, msgtype, name, profile) -> None:
        """Subscribe the probe to a topic."""
        self.messages = []
        self.sub = probe.create_subscription(msgtype, name, self.messages.append, profile)


def wait_publishers(spin_until, executor, recorders) -> None:
    """Spin until every recorder's subscription matched a publisher."""
    assert spin_until(executor, lambda: all(r.sub.get_publisher_count() >= 1 for r in recorders),
                      DISCOVERY_TIMEOUT_S), 'subscriptions did not match the trajectory node'


# --------------------------------------------------------------------------- time helpers


def test_path_definition_yaml_round_trip_is_exact():
    """Awkward floats survive the YAML exactly; a type YAML cannot write is refused."""
    awkward = [[1e-17, -0.0, 5e-324], [0.1 + 0.2, 1.0 / 3.0, 1e300], [2.0**-1074, 1e16, 7.0]]
    definition = {'type': 'quintic_rest_to_rest', 'units': 'm', 'via_points': awkward}
    back = parse_path_definition(path_definition_yaml(definition))
    assert back == definition
    assert [np.float64(v).tobytes() for row in back['via_points'] for v in row] == \
        [np.float64(v).tobytes() for row in awkward for v in row]  # -0.0 keeps its sign
    with pytest.raises(DefinitionRoundTripError, match='YAML'):
        path_definition_yaml({**definition, 'via_points': np.array(awkward)})


# --------------------------------------------------------------------------- latched topics


@pytest.mark.parametrize('path_type', ['nurbs', 'quintic_spline'])
def test_latched_topics_reach_late_subscriber(path_type, make_trajectory, probe, executor,
                                              spin_until):
    """A subscriber created after the node gets path, path_definition, config and done."""
    settings = {**SHORT_RUN, 'path.type': path_type, 'path_samples': 257}
    node = make_trajectory(**settings)
    recorders = {name: Recorder(probe, msgtype, name, qos.LATCHED_QOS) for name, msgtype in (
        (topics.PATH, topics.message_class('nav_msgs/msg/Path')),
        (topics.PATH_DEFINITION, String), (topics.EXPERIMENT_CONFIG, String),
        (topics.TRAJECTORY_DONE, Bool))}
    wait_publishers(spin_until, executor, recorders.values())
    assert spin_until(executor, lambda: all(r.messages for r in recorders.values()),
                      DELIVERY_TIMEOUT_S), 'latched samples did not arrive'
    assert all(len(r.messages) == 1 for r in recorders.values())
    assert recorders[topics.TRAJECTORY_DONE].messages[0].data is False

    config = offline_config(**{k: v for k, v in settings.items() if k != 'path_samples'})
    offline = build_setup(config)
    curve = offline.commanded_path
    expected = curve.derivatives(np.linspace(curve.u_start, curve.u_end, 257), 0)[0]
    path = recorders[topics.PATH].messages[0]
    assert path.header.frame_id == topics.BASE_FRAME
    assert np.array_equal(points_from_path(path), expected)  # floats are carried exactly

    # experiment_config is a scenario run entry: read back it gives the node's settings.
    entry = yaml.safe_load(recorders[topics.EXPERIMENT_CONFIG].messages[0].data)
    assert entry['name'] == node.get_fully_qualified_name()
    run = scenario_from_mapping({'runs': [entry]}).runs[0]
    assert dict(run.values) == dict(config.values)

    # The definition rebuilds a curve identical to the offline one, derivatives included.
    text = recorders[topics.PATH_DEFINITION].messages[0].data
    assert parse_path_definition(text) == path_definition(config)
    rebuilt = path_from_definition(parse_path_definition(text))
    u = np.linspace(curve.u_start, curve.u_end, DERIVATIVE_SAMPLES)
    for order, (mine, theirs) in enumerate(zip(rebuilt.derivatives(u, 3),
                                               curve.derivatives(u, 3))):
        assert np.array_equal(mine, theirs), f'derivative {order} differs'


def test_run_name_parameter_names_the_experiment(make_trajectory, probe, executor, spin_until):
    """run_name replaces the node name in experiment_config."""
    make_trajectory(**SHORT_RUN, run_name='lemniscate_fast')
    recorder = Recorder(probe, String, topics.EXPERIMENT_CONFIG, qos.LATCHED_QOS)
    wait_publishers(spin_until, executor, [recorder])
    assert spin_until(executor, lambda: recorder.messages, DELIVERY_TIMEOUT_S)
    assert yaml.safe_load(recorder.messages[0].data)['name'] == 'lemniscate_fast'


# --------------------------------------------------------------------------- setpoints


class ClockDriver:
    """Publish /clock ticks and collect the setpoint windows (latched: none is missed)."""

    def __init__(self, probe, executor, spin_until) -> None:
        """Create the clock publisher and the setpoint and done subscriptions."""
        self.executor, self.spin_until = executor, spin_until
        self.clock_pub = probe.create_publisher(Clock, topics.CLOCK, qos.STATE_QOS)
        self.windows = Recorder(probe, JointTrajectory, topics.SETPOINT, qos.WINDOW_QOS)
        self.done = Recorder(probe, Bool, topics.TRAJECTORY_DONE, qos.LATCHED_QOS)

    def wait_matched(self) -> None:
        """Wait for the node's /clock subscription and its setpoint and done publishers."""
        assert self.spin_until(self.executor, lambda: (
            self.clock_pub.get_subscription_count() >= 1
            and self.windows.sub.get_publisher_count() >= 1
            and self.done.sub.get_publisher_count() >= 1), DISCOVERY_TIMEOUT_S)

    def wait_windows(self, count: int) -> None:
        """Spin until ``count`` windows arrived."""
        assert self.spin_until(self.executor, lambda: len(self.windows.messages) >= count,
                               DELIVERY_TIMEOUT_S), f'fewer than {count} setpoint windows'

    def tick(self, node, ns: int) -> None:
        """Publish one tick and spin until the node has taken it."""
        before = node.clock_ticks
        self.clock_pub.publish(clock_msg(ns))
        assert self.spin_until(self.executor, lambda: node.clock_ticks > before,
                               DELIVERY_TIMEOUT_S), f'tick at {ns} ns not taken'
        # the first tick alone is no clock yet (ClockGuard): from the second on it is followed
        assert node.last_stamp_ns == (ns if before else -1), (ns, node.last_stamp_ns)

    def points(self) -> list[tuple[int, np.ndarray]]:
        """Return (t_ns, row) of every point received, in order."""
        out = []
        for msg in self.windows.messages:
            window = window_from_msg(msg)
            out.extend(zip(window.stamps_ns, window.rows))
        return out


def expected_row(sample) -> np.ndarray:
    """Return a SetpointSample in the window row layout."""
    return np.array(sample_row(sample))


@pytest.mark.parametrize('clock_period', [1, 7])
def test_windows_ahead_equal_the_generator(make_trajectory, probe, executor, spin_until,
                                           clock_period):
    """
    Every step's setpoint once, at t_k in ns, equal to SetpointGenerator.sample(t_k).

    With /clock every 7th step (``rates.clock_period_steps``) the windows keep the same margin
    beyond each tick, and trajectory_done latches at the last tick, step 56 of 0..60.
    """
    horizon, refill = 25, 10
    node = make_trajectory(**SHORT_RUN, setpoint_horizon_steps=horizon,
                           setpoint_refill_steps=refill,
                           **{'rates.clock_period_steps': clock_period})
    driver = ClockDriver(probe, executor, spin_until)
    driver.wait_matched()
    driver.wait_windows(2)  # start-up: 20 of the 25 steps ahead are ready
    config = offline_config(**SHORT_RUN)
    offline = build_setup(config)
    generator = SetpointGenerator(offline.commanded_path, offline.time_law)
    n = offline.n_steps
    assert node.setup.n_steps == n == 61
    period_ns = NS_PER_S // config['rates.control_hz']
    last_tick = (n - 1) - (n - 1) % clock_period
    # three ticks past the end: no point beyond the run
    for k in range(0, n + 3 * clock_period, clock_period):
        driver.tick(node, k * period_ns)
        published = node.counters['points_published']
        assert published == n or published > k + horizon - refill, (k, published)
        assert node.done is (k >= last_tick), f'trajectory_done wrong after step {k}'
    driver.wait_windows(node.counters['windows_published'])
    for msg in driver.windows.messages:
        assert msg.joint_names == list(topics.SETPOINT_NAMES)
        assert msg.header.frame_id == topics.BASE_FRAME
        assert len(msg.points) == refill or msg is driver.windows.messages[-1]
        assert ns_from_time(msg.points[0].time_from_start) == 0  # stamp = first point's t_k
    points = driver.points()
    assert [t for t, _ in points] == [k * period_ns for k in range(n)]
    t = np.arange(n) * config.control_period_s  # what run_closed_loop uses
    for k, (_, row) in enumerate(points):
        assert row.tobytes() == expected_row(generator.sample(t[k])).tobytes(), k
    assert spin_until(executor, lambda: len(driver.done.messages) == 2, DELIVERY_TIMEOUT_S)
    assert [m.data for m in driver.done.messages] == [False, True]
    assert node.counters == {'windows_published': 7, 'points_published': n,
                             'repeated_ticks': 0, 'off_grid_stamps': 0,
                             'clock_jumps_back': 0, 'nonfinite_setpoints': 0,
                             'clock_jumps_forward': 0, 'clock_resyncs': 0,
                             'clock_unconfirmed': 1, 'clock_publishers_max': 1}


def test_one_clock_subscription_drives_the_node_clock(make_trajectory, probe, executor,
                                                      spin_until):
    """
    Issue 10: one /clock subscription (the guarded one), which also sets the sim-time clock.

    rclpy's TimeSource would add a second one with use_sim_time: the node drops it, keeps
    use_sim_time true (a change is refused) and the node clock stands at each accepted tick,
    not at a stray one.
    """
    node = make_trajectory(**SHORT_RUN, setpoint_horizon_steps=10, setpoint_refill_steps=5)
    assert [s.topic_name for s in node.subscriptions].count('/clock') == 1
    assert node.get_parameter('use_sim_time').value is True
    assert node.get_clock().ros_time_is_active
    driver = ClockDriver(probe, executor, spin_until)
    driver.wait_matched()
    period_ns = NS_PER_S // 1000
    for k in range(3):
        driver.tick(node, k * period_ns)
        assert node.get_clock().now().nanoseconds == k * period_ns
    driver.clock_pub.publish(clock_msg(1000 * NS_PER_S))  # a stray tick: refused
    assert spin_until(executor, lambda: node.counters['clock_jumps_forward'] == 1,
                      DELIVERY_TIMEOUT_S), 'the stray tick did not arrive'
    assert node.get_clock().now().nanoseconds == 2 * period_ns
    result = node.set_parameters([Parameter('use_sim_time', value=False)])[0]
    assert not result.successful and 'use_sim_time is fixed at start-up' in result.reason
    assert node.get_clock().ros_time_is_active
    assert [s.topic_name for s in node.subscriptions].count('/clock') == 1


def test_repeated_off_grid_and_backward_ticks(make_trajectory, probe, executor, spin_until):
    """
    Repeated, off-grid and jumping ticks add nothing; a clock that really went back restarts.

    Issue 9, bug 4: a single tick that jumps (a stray {sec: 1000}, a tick back) is not
    followed, so it can neither latch trajectory_done nor move the windows; two consecutive
    steps after the jump are (the windows start again there).
    """
    node = make_trajectory(**SHORT_RUN, setpoint_horizon_steps=10, setpoint_refill_steps=5)
    driver = ClockDriver(probe, executor, spin_until)
    driver.wait_matched()
    driver.wait_windows(2)
    driver.tick(node, 0)
    driver.tick(node, 1_000_000)  # two consecutive ticks: the run's clock from here on
    points = node.counters['points_published']

    def ignored(ns: int, counter: str, count: int = 1) -> None:
        driver.clock_pub.publish(clock_msg(ns))
        assert spin_until(executor, lambda: node.counters[counter] == count,
                          DELIVERY_TIMEOUT_S), f'tick at {ns} ns not counted as {counter}'

    ignored(12_345_678, 'off_grid_stamps')  # 12.345678 ms: not a 1 kHz step
    ignored(1000 * NS_PER_S, 'clock_jumps_forward')  # the stray tick of the issue
    assert node.counters['points_published'] == points and node.last_stamp_ns == 1_000_000
    assert not node.done
    driver.clock_pub.publish(clock_msg(1_000_000))
    assert spin_until(executor, lambda: node.counters['repeated_ticks'] == 1,
                      DELIVERY_TIMEOUT_S), 'repeated tick not counted'
    for k in range(2, 7):
        driver.tick(node, k * 1_000_000)
    ignored(1_000_000, 'clock_jumps_back')  # back to step 1, alone: not followed
    assert node.last_stamp_ns == 6_000_000
    before = len(driver.windows.messages)
    driver.tick(node, 2_000_000)  # step 2 right after step 1: the clock did go back
    assert node.counters['clock_resyncs'] == 1
    driver.wait_windows(before + 1)
    starts = [window_from_msg(m).stamps_ns[0] for m in driver.windows.messages[before:]]
    assert starts[0] == 2_000_000  # the windows start again at the clock's step
    assert not node.done


def test_horizon_and_refill_must_fit(ros_context):
    """
    Refused: a refill above the horizon, more windows than the QoS keeps, a short margin.

    The margin beyond the clock, horizon - refill, must cover the steps between two /clock
    ticks (``rates.clock_period_steps``); the same margin with a tick every step is accepted.
    """
    for horizon, refill, period, match in (
            (10, 20, 1, 'refill <= horizon'), (qos.WINDOW_DEPTH * 2 + 1, 2, 1, 'at most'),
            (100, 20, 81, r'setpoint_horizon_steps - setpoint_refill_steps = 100 - 20 must be '
                          r'at least rates.clock_period_steps = 81')):
        with pytest.raises(WindowParameterError, match=match):
            TrajectoryNode(context=ros_context, parameter_overrides=[
                Parameter('setpoint_horizon_steps', value=horizon),
                Parameter('setpoint_refill_steps', value=refill),
                Parameter('rates.clock_period_steps', value=period)])
    TrajectoryNode(context=ros_context, parameter_overrides=[
        Parameter('setpoint_horizon_steps', value=100),
        Parameter('setpoint_refill_steps', value=20),
        Parameter('rates.clock_period_steps', value=80)]).destroy_node()


# --------------------------------------------------------------------------- refusals


@pytest.mark.parametrize('settings, error, reason', [
    ({'path.x_mm': 800.0, 'path.a_mm': 400.0}, PathInfeasibleError, 'unreachable'),
    ({'tool.pitch_deg': -60.0}, PathInfeasibleError, 'joint 5 beyond its lower limit'),
    ({'rates.plant_hz': 1500}, ScenarioError, 'integer multiple'),
    ({'time_law.duration_s': -1.0}, ScenarioError, 'time_law.duration_s'),
])
def test_invalid_run_is_refused_with_reason(settings, error, reason, ros_context):
    """An infeasible path or invalid setting makes the constructor raise with the reason."""
    with pytest.raises(error, match=reason):
        TrajectoryNode(context=ros_context, parameter_overrides=[
            Parameter(key, value=value) for key, value in settings.items()])


def test_main_exits_2_for_an_infeasible_path(capfd):
    """main() (what ros2 run starts) refuses an infeasible path with exit code 2 and why."""
    code = main(['trajectory', '--ros-args', '-p', 'tool.pitch_deg:=-60.0'])
    assert code == 2
    assert 'joint 5 beyond its lower limit' in capfd.readouterr().err


def test_run_settings_cannot_change_at_run_time(make_trajectory):
    """Every run-setting change is refused with the key in the reason; the value stays."""
    node = make_trajectory(**SHORT_RUN)
    key = 'controller.local_frame_ccc.contour_bandwidth_hz'
    before = node.get_parameter(key).value
    result, = node.set_parameters([Parameter(key, value=before + 5.0)])
    assert not result.successful
    assert key in result.reason
    assert node.get_parameter(key).value == before


# --------------------------------------------------------------------------- G-code paths

#: A line at F 1200 (20 mm/s) and an R2 quarter arc at F 600 (10 mm/s): 6.1 mm, 0.5 s.
SHORT_GCODE = 'G21 G17 G90\nG0 X0 Y0\nG1 X3 F1200\nG3 X5 Y2 I0 J2 F600\nM30\n'


def gcode_settings(tmp_path) -> dict:
    """Write the short program; return the settings of a run along it."""
    program = tmp_path / 'short.nc'
    program.write_text(SHORT_GCODE)
    return {'path.type': 'gcode', 'path.file': str(program), 'time_law.type': 'constant_feed',
            'time_law.settle_s': 0.0}


def test_a_gcode_path_is_published_as_offline(make_trajectory, probe, executor, spin_until,
                                              tmp_path):
    """
    The node reads the program from the typed config and publishes the offline definition.

    The definition carries the feed blocks (a bag alone rebuilds the time law); the windows
    published at start-up are the offline generator's setpoints, bit for bit.
    """
    settings = gcode_settings(tmp_path)
    node = make_trajectory(**settings)
    definition = Recorder(probe, String, topics.PATH_DEFINITION, qos.LATCHED_QOS)
    driver = ClockDriver(probe, executor, spin_until)
    wait_publishers(spin_until, executor, [definition])
    driver.wait_matched()
    assert spin_until(executor, lambda: definition.messages, DELIVERY_TIMEOUT_S)
    offline = build_setup(offline_config(**settings))
    published = parse_path_definition(definition.messages[0].data)
    assert published == offline.definition
    assert [b['feed_m_s'] for b in published['feed_blocks']] == [0.02, 0.01]
    assert node.setup.n_steps == offline.n_steps
    assert node.setup.time_law.duration_s == offline.time_law.duration_s
    driver.wait_windows(1)
    generator = SetpointGenerator(offline.commanded_path, offline.time_law)
    points = driver.points()
    assert len(points) >= 10
    t = np.arange(offline.n_steps) * offline.config.control_period_s
    for k, (stamp, row) in enumerate(points):
        assert stamp == k * (NS_PER_S // 1000)
        assert row.tobytes() == expected_row(generator.sample(t[k])).tobytes(), k


def test_main_exits_2_for_a_refused_gcode_line(tmp_path, capfd):
    """A program with an unsupported word: exit 2, the reason with file:line:column."""
    program = tmp_path / 'bad.nc'
    program.write_text('G21 G17 G90\nG0 X0 Y0\nG1 X3 F1200 G43\n')
    code = main(['trajectory', '--ros-args', '-p', 'path.type:=gcode', '-p',
                 f'path.file:={program}', '-p', 'time_law.type:=constant_feed'])
    assert code == 2
    assert f'{program}:3:13:' in capfd.readouterr().err
