"""
``analyze --view``: the companion bag, read back by rosbags and by the mcap ROS 2 reader.

The recorded bag is written here the way error_logger writes one (rosbags' rosbag2 writer,
version 9, MCAP; rclpy messages in the CDR that DDS delivers), from a short offline run whose
true joint positions are kept step by step. Step 0 is written twice, as robot_sim repeats it
while it waits for the graph. Oracles:

- the tool frame composed from /tf and /tf_static equals the plain numpy DH chain of Table 1
  (``dh_forward_kinematics``, not Pinocchio) at the recorded q;
- the contour error topic equals the offline run's true contour error (run_closed_loop's
  evaluator, fed the same states) and a brute-force distance to 200 000 samples of the path;
- message counts are the distinct recorded steps; robot_description is config/sr4c.urdf.
"""

import pathlib

import numpy as np
from PIL import Image
import pytest
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import get_typestore, Stores
from sr4c_contour.analysis import cli
from sr4c_contour.analysis.animate import (
    AnimationError, AnimationOptions, frame_indices, render_animation)
from sr4c_contour.analysis.arm_frames import ArmFrames
from sr4c_contour.analysis.bag_reader import read_bag, read_bag_mcap
from sr4c_contour.analysis.rosbags_msgs import serialize as serialize_message
from sr4c_contour.analysis.view import (
    CONTOUR_ERROR_EXACT_UM, CONTOUR_ERROR_UM, CONTOUR_TRACE, PATH_MARKERS, read_run_kinematics,
    ROBOT_DESCRIPTION, TF, TF_STATIC, view_path, ViewError, write_view)
from sr4c_contour.core.experiment.run_path import path_definition
from sr4c_contour.core.experiment.setpoints import SetpointGenerator
from sr4c_contour.core.robot.tables import dh_forward_kinematics
from sr4c_contour.ros import topics
from sr4c_contour.ros.conversions import (
    experiment_config_yaml, joint_state_msg, setpoint_msg, vector3_stamped)
from sr4c_contour.ros.topics import JOINT_NAMES, LOCAL_TASK_FRAME
from std_msgs.msg import String
import yaml

REPO = pathlib.Path(__file__).resolve().parents[2]
TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
# Products of about ten unit-scale rotations and translations below 1 m: rounding ~1e-15 m;
# quaternions round-trip through CDR as float64. 1e-12 m leaves room for the summation order.
FK_TOLERANCE_M = 1e-12


@pytest.fixture(scope='module')
def offline(short_offline_run):
    """Run a 0.2 s offline experiment on a 5 mm lemniscate; keep the true q of every step."""
    return short_offline_run('short_view')


def write_recorded_bag(bag: pathlib.Path, offline, repeat_first: int = 2) -> None:
    """Write the offline run as error_logger records it (bag times in wall-clock order)."""
    config, record, setup, q_steps = offline
    generator = SetpointGenerator(setup.commanded_path, setup.time_law)
    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        connections = {}
        for name, msgtype in ((topics.EXPERIMENT_CONFIG, 'std_msgs/msg/String'),
                              (topics.PATH_DEFINITION, 'std_msgs/msg/String'),
                              (topics.TRUE_JOINT_STATES, 'sensor_msgs/msg/JointState'),
                              (topics.SETPOINT, 'trajectory_msgs/msg/JointTrajectory'),
                              (topics.CONTOUR_ERROR_LOCAL, 'geometry_msgs/msg/Vector3Stamped'),
                              (topics.JOINT_EFFORT_COMMAND, 'sensor_msgs/msg/JointState')):
            connections[name] = writer.add_connection('/' + name, msgtype, typestore=TYPESTORE)
        wall = 1_700_000_000_000_000_000
        writer.write(connections[topics.EXPERIMENT_CONFIG], wall,
                     serialize_message(String(data=experiment_config_yaml(config))))
        writer.write(connections[topics.PATH_DEFINITION], wall,
                     serialize_message(String(data=yaml.safe_dump(path_definition(config)))))
        steps = [0] * repeat_first + list(range(1, setup.n_steps))
        for k in steps:
            wall += 1000
            stamp = k * 1_000_000
            sample = generator.sample(record.t_s[k])
            messages = {
                topics.TRUE_JOINT_STATES: joint_state_msg(JOINT_NAMES, q_steps[k], stamp=stamp),
                topics.SETPOINT: setpoint_msg(
                    sample.position_m, sample.velocity_m_s, sample.acceleration_m_s2, sample.u,
                    sample.du_dt, sample.d2u_dt2, stamp=stamp),
                topics.CONTOUR_ERROR_LOCAL: vector3_stamped(
                    record.eps_local_m[k], stamp=stamp, frame_id=LOCAL_TASK_FRAME),
                topics.JOINT_EFFORT_COMMAND: joint_state_msg(
                    JOINT_NAMES, effort=record.tau_nm[k], stamp=stamp)}
            for name, msg in messages.items():
                writer.write(connections[name], wall, serialize_message(msg))


def _matrix(transform) -> np.ndarray:
    """Return the 4x4 matrix of a geometry_msgs/Transform (either reader's objects)."""
    x, y, z, w = (transform.rotation.x, transform.rotation.y, transform.rotation.z,
                  transform.rotation.w)
    rotation = np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    out = np.eye(4)
    out[:3, :3] = rotation
    out[:3, 3] = (transform.translation.x, transform.translation.y, transform.translation.z)
    return out


def _chain(tf_msg, static_msg, tip: str = 'tcp') -> np.ndarray:
    """Compose base_link -> tip from the transforms of one /tf and the /tf_static message."""
    parent_of = {t.child_frame_id: (t.header.frame_id, _matrix(t.transform))
                 for t in list(tf_msg.transforms) + list(static_msg.transforms)}
    pose, frame = np.eye(4), tip
    while frame != 'base_link':
        parent, matrix = parent_of[frame]
        pose = matrix @ pose
        frame = parent
    return pose


@pytest.fixture(scope='module')
def companion(offline, tmp_path_factory):
    """Write the recorded bag and its companion once; return (bag, summary, both readouts)."""
    bag = tmp_path_factory.mktemp('view') / 'short_view'
    write_recorded_bag(bag, offline)
    summary = write_view(bag)
    return bag, summary, read_bag(summary.path), read_bag_mcap(summary.path)


def test_companion_sits_beside_the_bag_and_both_readers_agree(offline, companion):
    """Every topic is there with the recorded step count, for rosbags and mcap_ros2 alike."""
    _, _, setup, _ = offline
    bag, summary, by_rosbags, by_mcap = companion
    assert summary.path == view_path(bag) == bag.parent / 'short_view_view'
    n = setup.n_steps  # step 0 was recorded twice: counted once
    expected = {ROBOT_DESCRIPTION: 1, TF_STATIC: 1, PATH_MARKERS: 1, TF: n,
                CONTOUR_ERROR_UM: n, CONTOUR_ERROR_EXACT_UM: n}
    for reader in (by_rosbags, by_mcap):
        counts = {topic: len(messages) for topic, messages in reader.items()}
        assert {k: counts[k] for k in expected} == expected
        assert set(counts) == set(expected) | {CONTOUR_TRACE}
    # a trace message every 0.1 s of sim time and at the last step: steps 0, 100, ..., n - 1
    assert len(by_rosbags[CONTOUR_TRACE]) == len(set(range(0, n, 100)) | {n - 1})
    assert summary.message_counts == {k: len(v) for k, v in by_rosbags.items()}
    meta = yaml.safe_load((summary.path / 'metadata.yaml').read_text())
    info = meta['rosbag2_bagfile_information']
    assert info['version'] == 9 and info['storage_identifier'] == 'mcap'
    assert info['message_count'] == sum(expected.values()) + len(by_rosbags[CONTOUR_TRACE])


def test_tool_frame_from_tf_is_the_dh_forward_kinematics_of_the_recorded_state(offline,
                                                                               companion):
    """base_link -> ... -> tcp from /tf + /tf_static equals numpy DH at the recorded q."""
    _, _, setup, q_steps = offline
    _, _, by_rosbags, by_mcap = companion
    for reader in (by_rosbags, by_mcap):
        static = reader[TF_STATIC][0][1]
        assert [(t.header.frame_id, t.child_frame_id) for t in static.transforms] == \
            [('link_6', 'tcp')]
        for k, (t_ns, msg) in enumerate(reader[TF]):
            assert t_ns == k * 1_000_000  # logged at the sim time of the sample
            assert {(t.header.stamp.sec, t.header.stamp.nanosec) for t in msg.transforms} == \
                {divmod(t_ns, 1_000_000_000)}
            expected = dh_forward_kinematics(q_steps[k])[-1]
            np.testing.assert_allclose(_chain(msg, static), expected, rtol=0,
                                       atol=FK_TOLERANCE_M)


def test_contour_error_topic_is_the_true_error_of_the_run(offline, companion):
    """Float64 in um: equal to the offline record and to a brute-force distance to the path."""
    _, record, setup, q_steps = offline
    _, _, by_rosbags, by_mcap = companion
    values = np.array([m.data for _, m in by_mcap[CONTOUR_ERROR_UM]]) * 1e-6
    # the same tracker fed the same states in the same order: equal to rounding (um <-> m)
    np.testing.assert_allclose(values, record.contour_error_commanded_m, rtol=1e-12, atol=0)
    exact = np.array([m.data for _, m in by_rosbags[CONTOUR_ERROR_EXACT_UM]]) * 1e-6
    np.testing.assert_allclose(exact, record.contour_error_exact_m, rtol=1e-12, atol=0)
    # brute force: 200 000 samples of a ~26 mm path, h apart (at most ~0.5 um: the parametric
    # speed is 3.7x the median at the ends); the distance to the nearest sample exceeds the
    # true distance by at most h^2 / (8 d) + the chord error h^2 k / 8 (k <= 3 / a = 600 /m on
    # a lemniscate of a = 5 mm, at the lobe tips). The contour
    # error follows the branch the tool is on (at the crossing the other branch can be
    # nearer), so the search is limited to u within 0.1 of the setpoint's u (cyclically: the
    # lemniscate is closed, and at the end the tool may still be short of u = 1).
    curve = setup.commanded_path
    span = curve.u_end - curve.u_start
    u = np.linspace(curve.u_start, curve.u_end, 200_000)
    samples = curve.derivatives(u, 0)[0]
    h = float(np.max(np.linalg.norm(np.diff(samples, axis=0), axis=1)))
    for k in range(0, setup.n_steps, 15):
        x = dh_forward_kinematics(q_steps[k])[-1][:3, 3]
        gap = np.abs(u - record.u_desired[k])
        near = np.minimum(gap, span - gap) < 0.1 * span
        brute = float(np.min(np.linalg.norm(samples[near] - x, axis=1)))
        assert values[k] <= brute + 1e-12, k
        assert brute - values[k] <= h ** 2 / (8 * brute) + h ** 2 * 600.0 / 8 + 1e-12, k


def test_robot_description_and_markers(offline, companion):
    """robot_description is the URDF file; the last trace holds the decimated TCP trace."""
    _, record, setup, q_steps = offline
    _, summary, by_rosbags, _ = companion
    assert by_rosbags[ROBOT_DESCRIPTION][0][1].data == (REPO / 'config' / 'sr4c.urdf').read_text()
    path_ns = [m.ns for m in by_rosbags[PATH_MARKERS][0][1].markers]
    assert path_ns == ['commanded_path', 'exact_path']
    last = {m.ns: m for m in by_rosbags[CONTOUR_TRACE][-1][1].markers}
    trace_steps = sorted(set(range(0, setup.n_steps, 10)) | {setup.n_steps - 1})
    points = np.array([(p.x, p.y, p.z) for p in last['trace'].points])
    expected = np.array([dh_forward_kinematics(q_steps[k])[-1][:3, 3] for k in trace_steps])
    np.testing.assert_allclose(points, expected, rtol=0, atol=FK_TOLERANCE_M)
    assert len(last['trace'].colors) == len(trace_steps)
    largest = float(np.max(record.contour_error_commanded_m))
    assert largest <= summary.full_scale_m <= 5 * largest  # 1-2-5 rounding up
    assert abs(summary.max_contour_error_m - largest) <= 1e-15


def test_analyze_view_writes_the_companion_and_skips_it_as_a_bag(offline, tmp_path, capsys):
    """With --view, analyze writes BAG_view; analysing the directory again ignores it."""
    bags = tmp_path / 'bags'
    bags.mkdir()
    write_recorded_bag(bags / 'run', offline, repeat_first=1)
    assert cli.main([str(bags), '--out', str(tmp_path / 'out'), '--view']) == 0
    assert (bags / 'run_view' / 'metadata.yaml').is_file()
    assert 'run_view' in capsys.readouterr().out
    assert [p.name for p in cli.expand_bag_dirs([str(bags)])] == ['run']
    # a second --view replaces the earlier companion
    assert cli.main([str(bags / 'run'), '--out', str(tmp_path / 'out'), '--view']) == 0


def test_a_directory_that_is_not_a_companion_is_never_replaced(offline, tmp_path):
    """write_view refuses to delete a directory holding anything else."""
    bag = tmp_path / 'run'
    write_recorded_bag(bag, offline, repeat_first=1)
    target = tmp_path / 'run_view'
    target.mkdir()
    (target / 'notes.txt').write_text('mine')
    with pytest.raises(ViewError, match=r"holds \['notes.txt'\]"):
        write_view(bag)
    assert (target / 'notes.txt').read_text() == 'mine'


def test_stick_figure_runs_through_the_dh_joint_origins_to_the_tool(offline):
    """Base origin, every joint origin of the numpy DH chain and the TCP are on the polyline."""
    _, _, _, q_steps = offline
    frames = ArmFrames()
    for q in q_steps[::50]:
        points = frames.stick_points(q)
        chain = dh_forward_kinematics(q)
        np.testing.assert_allclose(points[0], np.zeros(3), rtol=0, atol=0)
        np.testing.assert_allclose(points[-1], chain[-1][:3, 3], rtol=0, atol=FK_TOLERANCE_M)
        # joint i + 1 turns about the z axis of DH frame {i}: a corner of the polyline (the
        # joint's origin) lies on that axis
        for i in range(1, 6):
            along_z = np.abs((points - chain[i][:3, 3]) @ chain[i][:3, 2])
            radial = np.linalg.norm(points - chain[i][:3, 3]
                                    - np.outer(along_z, chain[i][:3, 2]), axis=1)
            assert np.min(radial) < FK_TOLERANCE_M, i


def test_animation_has_one_frame_per_sampled_instant(companion, tmp_path):
    """The GIF holds the frames frame_indices picks, and a PNG of one frame is written."""
    bag, _, _, _ = companion
    run = read_run_kinematics(bag)
    options = AnimationOptions(fps=10.0, speed=0.3, width_in=4.0, height_in=2.5, dpi=40)
    gif = render_animation(run, tmp_path / 'a.gif', options, frame_png=tmp_path / 'a.png')
    expected = frame_indices(run.t_s, options.fps, options.speed)
    assert expected[0] == 0 and expected[-1] == len(run.t_s) - 1
    with Image.open(gif) as image:
        assert image.format == 'GIF'
        assert image.n_frames == len(expected)
        assert image.size == (160, 100)
    with Image.open(tmp_path / 'a.png') as image:
        assert image.size == (160, 100)
    with pytest.raises(AnimationError, match='must end in .gif'):
        render_animation(run, tmp_path / 'a.mp4', options)
    with pytest.raises(AnimationError, match=r'fps = 0.0 is outside \[1.0, 60.0\]'):
        render_animation(run, tmp_path / 'b.gif', AnimationOptions(fps=0.0))
