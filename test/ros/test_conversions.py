"""Message <-> numpy conversions, time conversions, and the topic/QoS tables they rely on."""

import ast
from fractions import Fraction
import math
import pathlib
import random

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticStatus
import numpy as np
import pytest
from rclpy.qos import DurabilityPolicy, HistoryPolicy, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState
from sr4c_contour.ros import qos, topics
from sr4c_contour.ros.conversions import (
    arrays_from_joint_state, clock_msg, command_rejection, CommandRejection, diagnostics_msg,
    diagnostics_values, effort_from_command, joint_state_msg, MessageError, ns_from_sec,
    ns_from_time, path_msg, points_from_path, robot_description_msg, setpoint_from_msg,
    setpoint_msg, setpoint_window_msg, SetpointWindowWriter, time_from_ns, vector3_from_msg,
    vector3_stamped, window_from_msg)
from sr4c_contour.ros.topics import JOINT_NAMES

Q = np.array([0.1, -0.2, 0.3, -0.4, 0.5, -0.6])


def _raw_joint_state(names, position=(), velocity=(), effort=()) -> JointState:
    """Build a JointState directly, bypassing joint_state_msg's own checks."""
    msg = JointState()
    msg.header.stamp = Time(sec=3, nanosec=7)
    msg.name = list(names)
    msg.position = [float(x) for x in position]
    msg.velocity = [float(x) for x in velocity]
    msg.effort = [float(x) for x in effort]
    return msg


# ---------------------------------------------------------------------------------------------
# JointState
# ---------------------------------------------------------------------------------------------

def test_joint_state_round_trip_reorders_by_name():
    """A message listing the joints in another order comes back in the expected order."""
    reversed_names = list(reversed(JOINT_NAMES))
    msg = joint_state_msg(reversed_names, Q[::-1], effort=10 * Q[::-1], stamp=3_000_000_007)
    assert msg.velocity.tolist() == []
    arrays = arrays_from_joint_state(msg, JOINT_NAMES)
    assert arrays.stamp_ns == 3_000_000_007
    # exact: the values only pass through float64 lists
    np.testing.assert_array_equal(arrays.q, Q)
    np.testing.assert_array_equal(arrays.effort, 10 * Q)
    assert arrays.v is None


def test_measured_layout_gives_what_the_general_path_gives():
    """robot_sim's layout (the names in order, positions only) equals a reordered message."""
    rng = np.random.default_rng(7)
    for _ in range(50):
        q = rng.normal(scale=3.0, size=6)
        fast = arrays_from_joint_state(joint_state_msg(JOINT_NAMES, q, stamp=12_000_000_003),
                                       JOINT_NAMES)
        general = arrays_from_joint_state(
            joint_state_msg(list(reversed(JOINT_NAMES)), q[::-1], stamp=12_000_000_003),
            JOINT_NAMES)
        assert fast.stamp_ns == general.stamp_ns == 12_000_000_003
        assert fast.q.tobytes() == general.q.tobytes() == q.tobytes()
        assert fast.q.flags.writeable and fast.v is None and fast.effort is None


@pytest.mark.parametrize('bad, where', [(math.nan, 'joint_1'), (math.inf, 'joint_6')])
def test_measured_layout_with_a_non_finite_position_is_rejected(bad, where):
    """The measured layout with NaN/inf is refused, naming the joint, like any other."""
    q = list(Q)
    q[JOINT_NAMES.index(where)] = bad
    msg = _raw_joint_state(JOINT_NAMES, position=q)
    with pytest.raises(MessageError, match=rf'position is not finite at {where}'):
        arrays_from_joint_state(msg, JOINT_NAMES)


def test_measured_layout_with_other_names_is_rejected():
    """Positions only, in order, but a renamed or repeated joint: the general path refuses."""
    msg = _raw_joint_state(list(JOINT_NAMES[:5]) + ['joint_7'], position=Q)
    with pytest.raises(MessageError, match=r"unknown joint names \['joint_7'\]"):
        arrays_from_joint_state(msg, JOINT_NAMES)
    msg = _raw_joint_state(list(JOINT_NAMES[:5]) + ['joint_5'], position=Q)
    with pytest.raises(MessageError, match=r"duplicate name 'joint_5'"):
        arrays_from_joint_state(msg, JOINT_NAMES)


@pytest.mark.parametrize('field, bad, where', [
    ('position', math.nan, 'joint_3'),
    ('position', math.inf, 'joint_3'),
    ('effort', -math.inf, 'joint_3'),
    ('velocity', math.nan, 'joint_3'),
])
def test_non_finite_values_are_rejected(field, bad, where):
    """Reject NaN and +-inf in any field with a MessageError naming the field and joint."""
    values = {f: list(Q) for f in ('position', 'velocity', 'effort')}
    values[field][2] = bad
    msg = _raw_joint_state(JOINT_NAMES, **values)
    with pytest.raises(MessageError, match=rf'{field} is not finite at {where}'):
        arrays_from_joint_state(msg, JOINT_NAMES)


def test_non_finite_values_are_rejected_when_building():
    """joint_state_msg refuses NaN before it reaches the wire."""
    q = Q.copy()
    q[5] = math.nan
    with pytest.raises(MessageError, match='position is not finite at joint_6'):
        joint_state_msg(JOINT_NAMES, q, stamp=0)


def test_wrong_length_is_rejected():
    """A field with a value count other than the number of names is refused."""
    msg = _raw_joint_state(JOINT_NAMES, position=Q[:5])
    with pytest.raises(MessageError, match=r'JointState.position has 5 values, expected 6'):
        arrays_from_joint_state(msg, JOINT_NAMES)
    with pytest.raises(MessageError, match=r'effort has 7 values, expected 6'):
        joint_state_msg(JOINT_NAMES, Q, effort=np.zeros(7), stamp=0)


def test_required_field_missing_is_rejected():
    """An empty field that the caller requires is a length error, not None."""
    msg = _raw_joint_state(JOINT_NAMES, position=Q)
    with pytest.raises(MessageError, match=r'JointState.effort has 0 values, expected 6'):
        arrays_from_joint_state(msg, JOINT_NAMES, require=('effort',))


def test_unknown_name_is_rejected():
    """A joint the receiver does not know is named in the error."""
    names = list(JOINT_NAMES[:5]) + ['joint_7']
    msg = _raw_joint_state(names, position=Q)
    with pytest.raises(MessageError, match=r"unknown joint names \['joint_7'\]"):
        arrays_from_joint_state(msg, JOINT_NAMES)


def test_missing_name_is_rejected():
    """A message with fewer joints than expected names the missing one."""
    msg = _raw_joint_state(JOINT_NAMES[:5], position=Q[:5])
    with pytest.raises(MessageError, match=r"lacks joints \['joint_6'\]"):
        arrays_from_joint_state(msg, JOINT_NAMES)


def test_duplicate_name_is_rejected():
    """A name listed twice is refused in a message and when building one."""
    names = list(JOINT_NAMES[:5]) + ['joint_2']
    msg = _raw_joint_state(names, position=Q)
    with pytest.raises(MessageError, match=r"JointState.name has the duplicate name 'joint_2'"):
        arrays_from_joint_state(msg, JOINT_NAMES)
    with pytest.raises(MessageError, match=r"duplicate name 'joint_2'"):
        joint_state_msg(names, Q, stamp=0)


def test_message_error_is_a_value_error():
    """Callers that catch ValueError for bad input also catch MessageError."""
    assert issubclass(MessageError, ValueError)


# ---------------------------------------------------------------------------------------------
# setpoint, vectors, path
# ---------------------------------------------------------------------------------------------

def test_setpoint_round_trip():
    """Every value of the one-point trajectory comes back in its place."""
    p, v, a = np.array([0.42, 0.01, 0.715]), np.array([0.1, -0.2, 0.0]), np.array([1., 2., 3.])
    msg = setpoint_msg(p, v, a, 0.25, 0.05, -0.01, stamp=12_000_000)
    assert msg.joint_names == ['tcp_x', 'tcp_y', 'tcp_z', 'path_u']
    assert msg.header.frame_id == 'base_link' and len(msg.points) == 1
    sp = setpoint_from_msg(msg)
    assert sp.stamp_ns == 12_000_000
    np.testing.assert_array_equal(sp.p, p)
    np.testing.assert_array_equal(sp.v, v)
    np.testing.assert_array_equal(sp.a, a)
    assert (sp.u, sp.du, sp.ddu) == (0.25, 0.05, -0.01)


def test_setpoint_errors():
    """Wrong point count, names, frame, or a non-finite u are each refused by name."""
    good = setpoint_msg([0, 0, 0], [0, 0, 0], [0, 0, 0], 0.0, 0.0, 0.0, stamp=0)
    two = setpoint_msg([0, 0, 0], [0, 0, 0], [0, 0, 0], 0.0, 0.0, 0.0, stamp=0)
    two.points = [good.points[0], good.points[0]]
    with pytest.raises(MessageError, match='has 2 points, expected exactly 1'):
        setpoint_from_msg(two)
    renamed = setpoint_msg([0, 0, 0], [0, 0, 0], [0, 0, 0], 0.0, 0.0, 0.0, stamp=0)
    renamed.joint_names = ['x', 'y', 'z', 'u']
    with pytest.raises(MessageError, match='joint_names'):
        setpoint_from_msg(renamed)
    with pytest.raises(MessageError, match="frame_id is 'world'"):
        setpoint_from_msg(setpoint_msg([0, 0, 0], [0, 0, 0], [0, 0, 0], 0.0, 0.0, 0.0,
                                       stamp=0, frame_id='world'))
    with pytest.raises(MessageError, match='setpoint position is not finite at path_u'):
        setpoint_msg([0, 0, 0], [0, 0, 0], [0, 0, 0], math.nan, 0.0, 0.0, stamp=0)
    with pytest.raises(MessageError, match='setpoint velocity has 2 values, expected 3'):
        setpoint_msg([0, 0, 0], [0, 0], [0, 0, 0], 0.0, 0.0, 0.0, stamp=0)


def test_setpoint_window_round_trip_is_exact():
    """Times (ns) and all 12 values of each point come back exactly, also via CDR bytes."""
    rng = np.random.default_rng(5)
    rows = rng.normal(size=(9, 12)) * 10.0 ** rng.integers(-12, 3, size=(9, 12))
    stamps = [3 * 10**9 + 999_999_000 + 1_000_000 * i for i in range(9)]  # crosses a second
    msg = setpoint_window_msg(stamps, rows)
    assert msg.joint_names == ['tcp_x', 'tcp_y', 'tcp_z', 'path_u']
    assert ns_from_time(msg.header.stamp) == stamps[0]
    assert (msg.points[1].time_from_start.sec, msg.points[1].time_from_start.nanosec) == \
        (0, 1_000_000)
    data = serialize_message(msg)
    for got in (window_from_msg(msg), window_from_msg(deserialize_message(data, type(msg)))):
        assert got.stamps_ns == stamps
        assert got.rows.tobytes() == rows.tobytes()
    one = window_from_msg(setpoint_msg([1, 2, 3], [4, 5, 6], [7, 8, 9], 0.5, 0.1, 0.2,
                                       stamp=7_000_000))
    assert one.stamps_ns == [7_000_000]  # a one-point setpoint is a window of one
    assert one.rows.tolist() == [[1, 2, 3, 0.5, 4, 5, 6, 0.1, 7, 8, 9, 0.2]]


def test_window_writer_reuses_its_message_and_shrinks():
    """One preallocated message: a shorter window leaves no stale points behind."""
    writer = SetpointWindowWriter()
    long = writer.fill([0, 1, 2], np.ones((3, 12)))
    assert len(long.points) == 3
    short = writer.fill([10, 20], np.zeros((2, 12)))
    assert short is long and len(short.points) == 2
    assert window_from_msg(short).stamps_ns == [10, 20]
    assert window_from_msg(short).rows.tolist() == np.zeros((2, 12)).tolist()


def test_setpoint_window_errors():
    """Each contract violation is refused naming the point and field."""
    rows = np.zeros((3, 12))
    with pytest.raises(MessageError, match='as many rows as stamps'):
        setpoint_window_msg([0, 1], rows)
    with pytest.raises(MessageError, match='increase strictly: point 2'):
        setpoint_window_msg([0, 5, 5], rows)
    bad = rows.copy()
    bad[1, 7] = math.inf
    with pytest.raises(MessageError, match='point 1 .* 12 finite values'):
        setpoint_window_msg([0, 1, 2], bad)
    msg = setpoint_window_msg([0, 1, 2], rows)
    msg.points[2].accelerations[3] = math.nan
    with pytest.raises(MessageError, match='point 2 accelerations is not finite at path_u'):
        window_from_msg(msg)
    msg = setpoint_window_msg([0, 1, 2], rows)
    msg.points[1].velocities = [0.0, 0.0]
    with pytest.raises(MessageError, match='point 1 has 4 positions, 2 velocities'):
        window_from_msg(msg)
    msg = setpoint_window_msg([0, 1, 2], rows)
    msg.points[2].time_from_start.nanosec = 1
    with pytest.raises(MessageError, match='point 2 is at 1 ns'):
        window_from_msg(msg)
    msg.points = []
    with pytest.raises(MessageError, match='no points'):
        window_from_msg(msg)
    msg = setpoint_window_msg([0], rows[:1], frame_id='world')
    with pytest.raises(MessageError, match="frame_id is 'world'"):
        window_from_msg(msg)


def test_vector3_round_trip_and_errors():
    """Vector3Stamped keeps x, y, z, stamp and frame; NaN is refused."""
    msg = vector3_stamped([1e-6, -2e-6, 3e-6], stamp=5, frame_id='local_task_frame')
    stamp, vec = vector3_from_msg(msg, expected_frame='local_task_frame')
    assert stamp == 5
    np.testing.assert_array_equal(vec, [1e-6, -2e-6, 3e-6])
    with pytest.raises(MessageError, match="frame_id is 'local_task_frame'"):
        vector3_from_msg(msg, expected_frame='base_link')
    with pytest.raises(MessageError, match='not finite at y'):
        vector3_stamped([0.0, math.inf, 0.0], stamp=0, frame_id='base_link')


def test_path_round_trip_and_errors():
    """Path poses carry the points with identity orientation; bad shapes are refused."""
    points = np.column_stack([np.linspace(0, 1, 7), np.zeros(7), np.full(7, 0.715)])
    msg = path_msg(points, stamp=0)
    assert msg.header.frame_id == 'base_link' and len(msg.poses) == 7
    assert all(p.pose.orientation.w == 1.0 for p in msg.poses)
    np.testing.assert_array_equal(points_from_path(msg), points)
    with pytest.raises(MessageError, match=r'shape \(N, 3\)'):
        path_msg(points[:, :2], stamp=0)
    bad = points.copy()
    bad[4, 1] = math.nan
    with pytest.raises(MessageError, match='path point 4 is not finite'):
        path_msg(bad, stamp=0)


# ---------------------------------------------------------------------------------------------
# time
# ---------------------------------------------------------------------------------------------

EDGE_NS = [0, 1, 999_999_999, 1_000_000_000, 1_000_000_001, 1_700_000_000_123_456_789,
           (2**31 - 1) * 1_000_000_000 + 999_999_999]


def test_ns_time_round_trip_is_exact():
    """Integer ns -> Time -> ns is the identity (pure integer arithmetic)."""
    rng = random.Random(1)
    values = EDGE_NS + [rng.randrange(0, 2**31 * 1_000_000_000) for _ in range(2000)]
    for ns in values:
        stamp = time_from_ns(ns)
        assert 0 <= stamp.nanosec < 1_000_000_000
        assert ns_from_time(stamp) == ns
        assert ns_from_time(clock_msg(ns).clock) == ns


def _nearest_float_s(ns: int) -> float:
    """Return the float nearest to ns / 1e9 s (exact rational rounding: the oracle)."""
    return float(Fraction(ns, 1_000_000_000))


def test_float_seconds_to_ns_is_exact_below_2_pow_52_ns():
    """
    The float nearest to ns / 1e9 s rounds back to ns while a float tells neighbouring ns apart.

    Below 2**52 ns the float spacing of t/1e9 s is under 1 ns, so correct rounding must return
    the same integer: any error would show as a mismatch.
    """
    rng = random.Random(2)
    values = [0, 1, 999_999_999, 2**52 - 1] + [rng.randrange(0, 2**52) for _ in range(5000)]
    for ns in values:
        assert ns_from_sec(_nearest_float_s(ns)) == ns


def test_float_seconds_are_lossy_for_epoch_times():
    """Wall-clock epoch ns do not survive a float: why stamps are integers of ns."""
    ns = 1_700_000_000_123_456_789
    assert ns_from_sec(_nearest_float_s(ns)) != ns
    # float spacing at 1.7e9 s is 2**-22 s: the error is at most half of it (119.2 ns) + 0.5 ns
    assert abs(ns_from_sec(_nearest_float_s(ns)) - ns) <= 120


def test_float_seconds_round_to_nearest_ns():
    """0.1 s is 0.1000000000000000055... as a float: the nearest ns is 100000000."""
    assert ns_from_sec(0.1) == 100_000_000
    assert ns_from_sec(1e-9) == 1
    assert ns_from_sec(0.4e-9) == 0
    assert time_from_ns(ns_from_sec(2.5)) == Time(sec=2, nanosec=500_000_000)


@pytest.mark.parametrize('bad', [-1, 2**31 * 1_000_000_000, 1.5, True])
def test_time_from_ns_rejects_out_of_range_and_non_integers(bad):
    """Negative, too large, float or bool ns cannot become a Time."""
    with pytest.raises(MessageError):
        time_from_ns(bad)


def test_time_rejects_nanosec_overflow_and_nan():
    """A Time with nanosec >= 1e9, and NaN seconds, are refused."""
    with pytest.raises(MessageError, match='nanosec = 1000000000'):
        ns_from_time(Time(sec=0, nanosec=1_000_000_000))
    with pytest.raises(MessageError, match='not finite'):
        ns_from_sec(math.nan)


# ---------------------------------------------------------------------------------------------
# contract tables
# ---------------------------------------------------------------------------------------------

def test_topic_table_is_documented_and_resolvable():
    """Every topic is in the module docstring, has a QoS profile and an importable type."""
    doc = topics.__doc__
    for spec in topics.TOPICS:
        assert f'``{spec.name}`` -- {spec.msgtype}' in doc, spec.name
        assert f'QoS {spec.qos}' in doc, spec.name
        qos.profile(spec.qos)
        assert topics.message_class(spec.msgtype).__name__ == spec.msgtype.split('/')[-1]
    assert len(set(topics.TOPIC_NAMES)) == len(topics.TOPICS)
    assert {s.name for s in topics.TOPICS if s.latched} == {
        'path', 'path_definition', 'experiment_config', 'trajectory_done', 'robot_description',
        'setpoint'}
    assert topics.markdown_table().count('\n') == len(topics.TOPICS) + 2
    with pytest.raises(topics.UnknownTopicError, match="'odom' is not in"):
        topics.topic_spec('odom')


def test_qos_profiles_match_their_documented_policies():
    """Reliable everywhere; only the latched profiles are transient_local."""
    for name, profile in qos.PROFILES.items():
        assert profile.reliability == ReliabilityPolicy.RELIABLE, name
        assert profile.history == HistoryPolicy.KEEP_LAST, name
        latched = name in ('LATCHED_QOS', 'RECORD_LATCHED_QOS', 'WINDOW_QOS')
        expected = DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE
        assert profile.durability == expected, name
    assert qos.LATCHED_QOS.depth == 1
    assert qos.WINDOW_QOS.depth >= 10  # a horizon of several windows reaches a late joiner
    assert qos.RECORD_QOS.depth >= 10000 and qos.RECORD_LATCHED_QOS.depth >= 10000
    # Writers of recorded streams keep 1 s at 1 kHz for the logger to catch up (qos.py).
    assert qos.STATE_QOS.depth >= 1000 and qos.COMMAND_QOS.depth >= 1000


# ---------------------------------------------------------------------------------------------
# builders that refill one message, diagnostics
# ---------------------------------------------------------------------------------------------

def test_builders_refill_a_message_and_leave_it_untouched_when_refused():
    """A node refills one message per cycle; a refused call must not half-update it."""
    msg = joint_state_msg(JOINT_NAMES, effort=Q, stamp=5)
    again = joint_state_msg(JOINT_NAMES, effort=2 * Q, stamp=6, msg=msg)
    assert again is msg and list(msg.effort) == (2 * Q).tolist()
    assert ns_from_time(msg.header.stamp) == 6 and len(msg.position) == 0
    with pytest.raises(MessageError, match='effort is not finite at joint_2: nan'):
        joint_state_msg(JOINT_NAMES, effort=np.where(Q < 0, math.nan, Q), stamp=7, msg=msg)
    assert list(msg.effort) == (2 * Q).tolist() and ns_from_time(msg.header.stamp) == 6

    setpoint = setpoint_msg([1, 2, 3], [4, 5, 6], [7, 8, 9], 0.5, 0.1, 0.0, stamp=1)
    with pytest.raises(MessageError, match='not finite at tcp_y'):
        setpoint_msg([1, math.inf, 3], [4, 5, 6], [7, 8, 9], 0.6, 0.1, 0.0, stamp=2,
                     msg=setpoint)
    back = setpoint_from_msg(setpoint)
    assert back.stamp_ns == 1 and back.u == 0.5 and back.p.tolist() == [1.0, 2.0, 3.0]

    vector = vector3_stamped([1.0, 2.0, 3.0], stamp=3, frame_id='base_link')
    with pytest.raises(MessageError):
        vector3_stamped([1.0, math.nan, 3.0], stamp=4, frame_id='x', msg=vector)
    assert vector3_from_msg(vector, expected_frame='base_link')[0] == 3


def test_diagnostics_round_trip_writes_numbers_plainly():
    """Values are written as plain numbers (nan, not np.float64(nan)) and read back by name."""
    msg = diagnostics_msg('/robot_sim: simulation', DiagnosticStatus.WARN, 'safe_state',
                          {'latency_p50_ms': np.float64(math.nan), 'steps': np.int64(12),
                           'mode': 'lockstep', 'ratio': 0.25}, stamp=1_500_000_000)
    assert ns_from_time(msg.header.stamp) == 1_500_000_000
    status = diagnostics_values(msg)['/robot_sim: simulation']
    assert status['level'] == 1 and status['message'] == 'safe_state'
    assert status['values'] == {'latency_p50_ms': 'nan', 'steps': '12', 'mode': 'lockstep',
                                'ratio': '0.25'}


# ---------------------------------------------------------------------------------------------
# torque commands: the fast path, the reasons of a refusal
# ---------------------------------------------------------------------------------------------

def test_effort_from_command_takes_the_controllers_layout_and_any_other_valid_one():
    """The exact layout and a reordered command with positions give the same torques."""
    exact = joint_state_msg(JOINT_NAMES, effort=Q, stamp=1)
    np.testing.assert_array_equal(effort_from_command(exact, list(JOINT_NAMES)), Q)
    order = [3, 0, 5, 1, 4, 2]
    shuffled = JointState(name=[JOINT_NAMES[i] for i in order], position=Q[order].tolist(),
                          effort=(2 * Q)[order].tolist())
    np.testing.assert_array_equal(effort_from_command(shuffled, JOINT_NAMES), 2 * Q)
    bad = JointState(name=list(JOINT_NAMES),
                     effort=np.where(np.arange(6) == 2, math.nan, Q).tolist())
    with pytest.raises(MessageError, match='effort is not finite at joint_3: nan'):
        effort_from_command(bad, JOINT_NAMES)


@pytest.mark.parametrize('names, effort, reason', [
    (list(JOINT_NAMES), [0.0] * 5 + [math.nan], CommandRejection.NON_FINITE),
    (list(JOINT_NAMES), [math.inf] + [0.0] * 5, CommandRejection.NON_FINITE),
    (list(JOINT_NAMES), [0.0] * 5, CommandRejection.WRONG_LENGTH),
    (list(JOINT_NAMES), [], CommandRejection.WRONG_LENGTH),
    (list(JOINT_NAMES[:5]) + ['joint_7'], [0.0] * 6, CommandRejection.UNKNOWN_NAMES),
    (list(JOINT_NAMES[:5]) + ['joint_1'], [0.0] * 6, CommandRejection.DUPLICATE_NAMES),
    (list(JOINT_NAMES[:5]), [0.0] * 5, CommandRejection.MISSING_NAMES),
])
def test_command_rejection_names_the_defect_the_parser_refused(names, effort, reason):
    """Each malformed command is refused by the parser, and classified by its defect."""
    msg = JointState(name=names, effort=effort)
    with pytest.raises(MessageError):
        effort_from_command(msg, JOINT_NAMES)
    assert command_rejection(msg, JOINT_NAMES) is reason


def test_robot_description_carries_the_urdf_and_refuses_other_text():
    """The URDF goes out unchanged; text without a <robot> element is refused."""
    urdf = '<?xml version="1.0"?>\n<robot name="sr4c"></robot>\n'
    assert robot_description_msg(urdf).data == urdf
    with pytest.raises(MessageError, match='must be URDF text with a <robot> element'):
        robot_description_msg('kind: nurbs')


def test_no_node_imports_another_node():
    """Shared node support lives in sr4c_contour.ros, not in one of the nodes."""
    nodes = pathlib.Path(topics.__file__).resolve().parents[1] / 'nodes'
    names = {path.stem for path in nodes.glob('*.py')} - {'__init__'}
    for path in nodes.glob('*.py'):
        tree = ast.parse(path.read_text())
        imported = {node.module for node in ast.walk(tree)
                    if isinstance(node, ast.ImportFrom) and node.module}
        assert not {f'sr4c_contour.nodes.{name}' for name in names} & imported, path.name
