"""In-process tests of the trajectory node (private context, probe node) and its time helpers."""

from fractions import Fraction

import numpy as np
import pytest
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sr4c_contour.core.experiment.closed_loop import (
    build_setup, NS_PER_S, path_definition, path_from_definition, SetpointGenerator,
    stamp_time_s, step_index, step_time_s)
from sr4c_contour.core.experiment.scenario import (make_run_config, scenario_from_mapping,
                                                   ScenarioError)
from sr4c_contour.core.robot.kinematics import PathInfeasibleError
from sr4c_contour.nodes.trajectory import main, TrajectoryNode
from sr4c_contour.ros import qos, topics
from sr4c_contour.ros.conversions import (clock_msg, DefinitionRoundTripError, ns_from_time,
                                          parse_path_definition, path_definition_yaml,
                                          points_from_path)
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


@pytest.mark.parametrize('control_hz', [1000, 3000, 7, 20000])
def test_step_time_and_index_match_offline_grid(control_hz):
    """step_time_s is np.arange(n) * period bitwise; step_index inverts rounded ns stamps."""
    period = 1.0 / control_hz
    n = 50000
    grid = np.arange(n) * period  # what run_closed_loop uses
    assert all(step_time_s(k, period) == grid[k] for k in range(n))
    # Stamps as an exact rational k / rate rounded to ns (the oracle: Fraction arithmetic).
    stamps = [round(Fraction(k * NS_PER_S, control_hz)) for k in range(0, n, 13)]
    assert [step_index(ns, control_hz) for ns in stamps] == list(range(0, n, 13))
    assert all(stamp_time_s(ns, control_hz) == grid[k]
               for k, ns in zip(range(0, n, 13), stamps))


def test_off_grid_stamps():
    """A stamp more than 1 us from the grid is not a step and keeps its own exact time."""
    assert step_index(1_001_000, 1000) == 1  # 1 us off: still step 1
    assert step_index(1_001_001, 1000) is None
    assert step_index(1_500_000, 1000) is None
    assert stamp_time_s(1_500_000, 1000) == float(Fraction(1_500_000, NS_PER_S))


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
    """Publish /clock ticks and wait for the setpoint answering each."""

    def __init__(self, probe, executor, spin_until) -> None:
        """Create the clock publisher and the setpoint and done subscriptions."""
        self.executor, self.spin_until = executor, spin_until
        self.clock_pub = probe.create_publisher(Clock, topics.CLOCK, qos.STATE_QOS)
        self.setpoints = Recorder(probe, JointTrajectory, topics.SETPOINT, qos.STATE_QOS)
        self.done = Recorder(probe, Bool, topics.TRAJECTORY_DONE, qos.LATCHED_QOS)

    def wait_matched(self) -> None:
        """Wait for the node's two /clock subscriptions (its own and the time source's)."""
        assert self.spin_until(self.executor, lambda: (
            self.clock_pub.get_subscription_count() >= 2
            and self.setpoints.sub.get_publisher_count() >= 1
            and self.done.sub.get_publisher_count() >= 1), DISCOVERY_TIMEOUT_S)

    def tick(self, ns: int) -> JointTrajectory:
        """Publish one tick and return the next setpoint received."""
        count = len(self.setpoints.messages)
        self.clock_pub.publish(clock_msg(ns))
        assert self.spin_until(self.executor, lambda: len(self.setpoints.messages) > count,
                               DELIVERY_TIMEOUT_S), f'no setpoint for the tick at {ns} ns'
        return self.setpoints.messages[count]


def assert_setpoint_equals(msg: JointTrajectory, sample) -> None:
    """Check a setpoint message against a SetpointSample, bit for bit."""
    point = msg.points[0]
    assert msg.joint_names == list(topics.SETPOINT_NAMES)
    assert msg.header.frame_id == topics.BASE_FRAME
    assert list(point.positions) == [*sample.position_m.tolist(), sample.u]
    assert list(point.velocities) == [*sample.velocity_m_s.tolist(), sample.du_dt]
    assert list(point.accelerations) == [*sample.acceleration_m_s2.tolist(), sample.d2u_dt2]


def test_one_setpoint_per_tick_equal_to_generator(make_trajectory, probe, executor, spin_until):
    """Every tick k * period gets one setpoint equal to SetpointGenerator.sample(t_k)."""
    node = make_trajectory(**SHORT_RUN)
    driver = ClockDriver(probe, executor, spin_until)
    driver.wait_matched()
    config = offline_config(**SHORT_RUN)
    offline = build_setup(config)
    generator = SetpointGenerator(offline.commanded_path, offline.time_law)
    n = offline.n_steps
    assert node.setup.n_steps == n == 61
    t = np.arange(n + 3) * config.control_period_s
    period_ns = NS_PER_S // config['rates.control_hz']
    for k in range(n + 3):  # three ticks past the end: held setpoints, done stays true
        msg = driver.tick(k * period_ns)
        assert ns_from_time(msg.header.stamp) == k * period_ns
        assert_setpoint_equals(msg, generator.sample(t[k]))
        assert node.done is (k >= n - 1), f'trajectory_done wrong after step {k}'
    # Later ticks are answered after earlier ones, so any duplicate would already be here.
    assert [ns_from_time(m.header.stamp) for m in driver.setpoints.messages] == \
        [k * period_ns for k in range(n + 3)]
    assert spin_until(executor, lambda: len(driver.done.messages) == 2, DELIVERY_TIMEOUT_S)
    assert [m.data for m in driver.done.messages] == [False, True]
    assert node.counters == {'setpoints_published': n + 3, 'setpoints_repeated': 0,
                             'off_grid_stamps': 0, 'nonfinite_setpoints': 0}


def test_repeated_and_off_grid_ticks(make_trajectory, probe, executor, spin_until):
    """A repeated stamp re-sends the same setpoint; an off-grid stamp is sampled at itself."""
    node = make_trajectory(**SHORT_RUN)
    driver = ClockDriver(probe, executor, spin_until)
    driver.wait_matched()
    offline = build_setup(offline_config(**SHORT_RUN))
    generator = SetpointGenerator(offline.commanded_path, offline.time_law)
    first = driver.tick(0)
    again = driver.tick(0)
    assert again == first
    assert node.counters['setpoints_published'] == 1
    assert node.counters['setpoints_repeated'] == 1
    off = driver.tick(12_345_678)  # 12.345678 ms: not a 1 kHz step
    assert_setpoint_equals(off, generator.sample(12_345_678 / NS_PER_S))
    assert node.counters['off_grid_stamps'] == 1
    assert not node.done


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
    key = 'controller.contour_bandwidth_hz'
    before = node.get_parameter(key).value
    result, = node.set_parameters([Parameter(key, value=before + 5.0)])
    assert not result.successful
    assert key in result.reason
    assert node.get_parameter(key).value == before
