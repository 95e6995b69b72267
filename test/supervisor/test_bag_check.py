"""
The supervisor's bag check (supervisor.bag_check) on real bags of real messages.

The bags are written with rosbags' rosbag2 MCAP writer from messages built by the package's
conversions, serialized as DDS carries them (analysis.rosbags_msgs: rclpy's own serializer adds
8 bytes that rosbags refuses); which steps each topic holds
is what the test chose to write, the oracle. The header stamp read from the raw bytes is
checked against rclpy's own deserialisation.
"""

import pathlib

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import get_typestore, Stores
from sensor_msgs.msg import JointState
from sr4c_contour.analysis.rosbags_msgs import serialize as bag_bytes
from sr4c_contour.ros.conversions import joint_state_msg, setpoint_window_msg, vector3_stamped
from sr4c_contour.ros.topics import JOINT_NAMES
from sr4c_contour.supervisor.bag_check import (
    check_bag, completeness, header_stamp_ns, recorded_steps)

HZ = 1000
N_STEPS = 1203  # past one second of sim time: stamps with sec = 1
WINDOW = 20
TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
TYPES = {'/sim/true_joint_states': 'sensor_msgs/msg/JointState',
         '/joint_effort_command': 'sensor_msgs/msg/JointState',
         '/contour_error_local': 'geometry_msgs/msg/Vector3Stamped',
         '/setpoint': 'trajectory_msgs/msg/JointTrajectory',
         '/clock': 'rosgraph_msgs/msg/Clock'}


def stamp_ns(k: int) -> int:
    """Return t_k in ns at HZ."""
    return k * 1_000_000_000 // HZ


def write_bag(bag: pathlib.Path, skip: dict[str, set[int]]) -> None:
    """Write every step on every per-step topic except the skipped ones (setpoint: windows)."""
    rng = np.random.default_rng(3)
    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        connections = {topic: writer.add_connection(topic, msgtype, typestore=TYPESTORE)
                       for topic, msgtype in TYPES.items()}
        t = 0
        for start in range(0, N_STEPS, WINDOW):
            steps = [k for k in range(start, min(start + WINDOW, N_STEPS))
                     if k not in skip.get('/setpoint', set())]
            if steps:
                window = setpoint_window_msg([stamp_ns(k) for k in steps],
                                             rng.uniform(-1, 1, (len(steps), 12)))
                writer.write(connections['/setpoint'], t, bag_bytes(window))
                t += 1
        for k in range(N_STEPS):
            for topic in ('/sim/true_joint_states', '/joint_effort_command'):
                if k in skip.get(topic, set()):
                    continue
                msg = joint_state_msg(JOINT_NAMES, rng.uniform(-1, 1, 6), stamp=stamp_ns(k))
                writer.write(connections[topic], t, bag_bytes(msg))
                t += 1
            if k not in skip.get('/contour_error_local', set()):
                msg = vector3_stamped(rng.uniform(-1e-4, 1e-4, 3), stamp=stamp_ns(k),
                                      frame_id='local_task_frame')
                writer.write(connections['/contour_error_local'], t, bag_bytes(msg))
                t += 1


def test_header_stamp_from_the_raw_bytes_equals_rclpy():
    """The stamp's sec and nanosec at the payload's start, as rclpy deserialises them."""
    rng = np.random.default_rng(11)
    for stamp in [0, 1, 999_999_999, 1_000_000_000, 123_456_789_012, 2**31 * 10**9 - 1]:
        msg = joint_state_msg(JOINT_NAMES, rng.uniform(-1, 1, 6), stamp=stamp)
        data = serialize_message(msg)
        back = deserialize_message(data, JointState).header.stamp
        assert header_stamp_ns(data) == back.sec * 10**9 + back.nanosec == stamp
    with pytest.raises(ValueError, match='no header stamp'):
        header_stamp_ns(b'\x00\x01\x00\x00\x01')


def test_a_complete_bag(tmp_path):
    """Every step on every per-step topic: complete, /clock not required."""
    bag = tmp_path / 'bag'
    write_bag(bag, {})
    steps = recorded_steps(bag, HZ)
    assert set(steps) == {'sim/true_joint_states', 'setpoint', 'contour_error_local',
                          'joint_effort_command'}
    assert all(recorded == set(range(N_STEPS)) for recorded in steps.values())
    result = check_bag(bag, N_STEPS, HZ)
    assert result.complete and not result.truncated and result.held_steps == N_STEPS
    assert result.summary() == f'the bag holds every one of the {N_STEPS} steps'


def test_missing_first_steps_and_a_truncated_recording(tmp_path):
    """Steps missing at the start of one topic, and a topic that ends early."""
    bag = tmp_path / 'bag'
    skip = {'/contour_error_local': {0, 1, 2}, '/setpoint': {5, 6},
            '/joint_effort_command': set(range(1000, N_STEPS))}
    write_bag(bag, skip)
    result = check_bag(bag, N_STEPS, HZ)
    assert dict(result.missing) == {
        'contour_error_local': (0, 1, 2), 'setpoint': (5, 6),
        'joint_effort_command': tuple(range(1000, N_STEPS))}
    assert result.truncated
    assert result.held_steps == N_STEPS - 3 - 2 - (N_STEPS - 1000)
    assert 'the bag lacks 3 of 1203 steps of /contour_error_local (steps 0..2)' in \
        result.lines()
    assert 'it ends early' in result.summary()


def test_completeness_ignores_off_grid_stamps_and_extra_steps():
    """None (a stamp off the grid) and steps beyond the run do not count."""
    result = completeness({'a': [None, 0, 1, 2, 7], 'b': [0, 2]}, 3)
    assert dict(result.missing) == {'b': (1,)} and not result.truncated
