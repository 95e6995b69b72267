"""
Arms from their URDF (core/robot/description.py), against independent oracles.

Oracle of the kinematics: Universal Robots' published standard DH parameters of the UR5
(d1 = 89.159, a2 = -425, a3 = -392.25, d4 = 109.15, d5 = 94.65, d6 = 82.3 mm; alpha = 90, 0,
0, 90, -90, 0 deg), chained with a plain numpy DH transform (test/core/conftest.py), against
Pinocchio's model of example-robot-data's ``ur5_robot.urdf`` (a xacro output with its own
numbers and rotations). The URDF's root ``base_link`` is the DH base turned by pi about z (its
fixed joint to the link ``base``), and ``tool0`` is the DH frame 6.
"""

import math
import pathlib
import xml.etree.ElementTree as ElementTree

import numpy as np
import pinocchio as pin
import pytest

from sr4c_contour.core.robot.description import (
    description_from_urdf, example_robot_data_directory, latched_description,
    load_description, RobotDescriptionError, sr4c_description, urdf_path)
from sr4c_contour.core.robot.model import RobotModel
from sr4c_contour.core.robot.tables import EFFORT_LIMIT_NM, joint_limits, JOINT_NAMES

UR5 = 'example-robot-data:ur_description/urdf/ur5_robot.urdf'
PANDA = 'example-robot-data:panda_description/urdf/panda.urdf'
UR5_JOINTS = ('shoulder_pan_joint', 'shoulder_lift_joint', 'elbow_joint', 'wrist_1_joint',
              'wrist_2_joint', 'wrist_3_joint')


@pytest.fixture(scope='module')
def ur5() -> RobotModel:
    """Build the UR5 from example-robot-data once."""
    return RobotModel.from_description(load_description(UR5, 'tool0'))


def test_ur5_forward_kinematics_matches_the_published_dh_chain(ur5, ur5_dh_tool0):
    rng = np.random.default_rng(21)
    for q in rng.uniform(-math.pi, math.pi, size=(50, 6)):
        position, rotation = ur5.tcp_pose(q)
        oracle = ur5_dh_tool0(q)
        # the URDF writes pi/2 with 12 digits (1.57079632679, 5e-12 rad off) and lengths with
        # the DH table's own digits: differences of ~1e-11 m; 1e-9 m / 1e-9 leaves room for
        # rounding but not for any wrong offset (the smallest is 5.5 mm)
        np.testing.assert_allclose(position, oracle[:3, 3], rtol=0.0, atol=1e-9)
        np.testing.assert_allclose(rotation, oracle[:3, :3], rtol=0.0, atol=1e-9)


def test_ur5_joints_limits_and_friction_come_from_the_urdf(ur5):
    arm = load_description(UR5, 'tool0')
    assert arm.joint_names == UR5_JOINTS == ur5.joint_names
    # the values of ur5_robot.urdf's <limit> and <dynamics> elements
    np.testing.assert_array_equal(arm.effort_limits_nm, (150.0,) * 3 + (28.0,) * 3)
    np.testing.assert_array_equal(arm.velocity_limits_rad_s, (3.15,) * 3 + (3.2,) * 3)
    np.testing.assert_array_equal(ur5.lower_limits_rad,
                                  [-6.28318530718] * 2 + [-3.14159265359] + [-6.28318530718] * 3)
    np.testing.assert_array_equal(arm.coulomb_nm, (0.0,) * 6)
    np.testing.assert_array_equal(ur5.effort_limits_nm, arm.effort_limits_nm)


def test_ur5_dynamics_is_consistent(ur5):
    q, v = np.array([0.3, -1.2, 1.5, -0.4, 1.1, 0.2]), np.array([0.5, -0.3, 0.2, 0.4, -0.6, 1.0])
    tau = np.array([10.0, -40.0, 20.0, 2.0, -1.0, 0.5])
    a = ur5.forward_dynamics(q, v, tau)
    # ABA against RNEA: two algorithms, round-off only
    np.testing.assert_allclose(ur5.inverse_dynamics(q, v, a), tau, rtol=0.0, atol=1e-9)


def test_panda_chain_locks_the_fingers_and_takes_the_urdf_damping():
    arm = load_description(PANDA, 'panda_hand_tcp')
    assert arm.joint_names == tuple(f'panda_joint{i}' for i in range(1, 8))
    # panda.urdf: <dynamics damping="0.003" friction="0.0"> on each arm joint
    np.testing.assert_array_equal(arm.viscous_nm_s_per_rad, (0.003,) * 7)
    np.testing.assert_array_equal(arm.effort_limits_nm, (87.0,) * 4 + (12.0,) * 3)


def test_the_sr4c_description_is_table_1():
    arm = sr4c_description()
    lower, upper = joint_limits()
    assert arm.joint_names == JOINT_NAMES and arm.sr4c and arm.tcp_frame == 'tcp'
    assert arm.lower_limits_rad == tuple(lower) and arm.upper_limits_rad == tuple(upper)
    assert arm.effort_limits_nm == EFFORT_LIMIT_NM
    assert load_description('', '') is arm and load_description('', 'tcp') is arm


def test_example_robot_data_names_resolve_into_the_package():
    assert urdf_path(UR5) == example_robot_data_directory() / 'ur_description/urdf/ur5_robot.urdf'


def _ur5_text() -> str:
    return urdf_path(UR5).read_text()


@pytest.mark.parametrize('edit, frame, match', [
    (None, 'flange', r"no frame 'flange' for the tool; its links: .*tool0"),
    (None, 'wrist_2_link', r"chain to 'wrist_2_link' has 5 movable joints \(shoulder_pan"),
    (('name="wrist_1_joint" type="revolute"', 'name="wrist_1_joint" type="prismatic"'),
     'tool0', r"joint 'wrist_1_joint' of the chain to 'tool0' is prismatic"),
    (('name="elbow_joint" type="revolute"', 'name="elbow_joint" type="continuous"'),
     'tool0', r"joint 'elbow_joint' of the chain to 'tool0' is continuous"),
    (('effort="28.0" lower="-6.28318530718" upper="6.28318530718" velocity="3.2"/>\n'
      '    <dynamics damping="0.0" friction="0.0"/>\n  </joint>\n  <link name="wrist_3_link">',
      'effort="0.0" lower="-6.28318530718" upper="6.28318530718" velocity="3.2"/>\n'
      '    <dynamics damping="0.0" friction="0.0"/>\n  </joint>\n  <link name="wrist_3_link">'),
     'tool0', r"joint 'wrist_3_joint' has no velocity or effort limit"),
    (('<mass value="3.7"/>', '<mass value="0.0"/>'), 'tool0',
     r"links shoulder_link moved by joint 'shoulder_pan_joint' have no mass"),
])
def test_refusals_name_the_reason(edit, frame, match):
    text = _ur5_text()
    if edit is not None:
        assert edit[0] in text, 'the edit must apply to the file'
        text = text.replace(edit[0], edit[1], 1)
    with pytest.raises(RobotDescriptionError, match=match):
        description_from_urdf(text, frame, 'ur5')


def test_missing_files_and_frames_are_refused(tmp_path: pathlib.Path):
    with pytest.raises(RobotDescriptionError, match=r"no URDF file '.*nowhere.urdf'"):
        load_description(str(tmp_path / 'nowhere.urdf'), 'tool0')
    with pytest.raises(RobotDescriptionError, match="the SR4C has no tool frame 'tool0'"):
        load_description('', 'tool0')


def test_pinocchio_reads_the_ur5_without_meshes():
    # the chain model is built from the XML alone: the meshes' package:// URIs are not opened
    model = pin.buildModelFromXML(_ur5_text())
    assert model.nq == 6


def _leaf_links(text: str) -> set[str]:
    """Return the links of a URDF that no joint has as its parent (read with ElementTree)."""
    root = ElementTree.fromstring(text)
    parents = {joint.find('parent').get('link') for joint in root.findall('joint')}
    return {link.get('name') for link in root.findall('link')} - parents


@pytest.mark.parametrize('name, tip, joints', [(UR5, 'tool0', 6), (PANDA, 'panda_hand_tcp', 7)])
def test_an_empty_tool_frame_is_the_last_link_of_the_urdf(name, tip, joints):
    """robot.tcp_frame empty: the tip of the URDF's last branch, the chain from the base."""
    arm = load_description(name, '')
    assert arm.tcp_frame == tip
    assert tip in _leaf_links(urdf_path(name).read_text())
    assert arm.joint_count == joints
    named = load_description(name, tip)
    assert arm.joint_names == named.joint_names
    q = np.linspace(-0.5, 0.5, joints)
    np.testing.assert_array_equal(RobotModel.from_description(arm).tcp_pose(q)[0],
                                  RobotModel.from_description(named).tcp_pose(q)[0])


def test_a_latched_description_must_have_the_runs_joints():
    """robot_description: the run's arm is taken; other joints are refused by name."""
    run = load_description(UR5, 'tool0')
    text = urdf_path(UR5).read_text()
    assert latched_description(text, run).joint_names == run.joint_names
    renamed = text.replace('name="wrist_2_joint"', 'name="wrist_two"', 1)
    with pytest.raises(RobotDescriptionError,
                       match='missing wrist_2_joint, not of the run wrist_two'):
        latched_description(renamed, run)
    with pytest.raises(RobotDescriptionError, match="no frame 'tool0'"):
        latched_description(urdf_path(PANDA).read_text(), run)
    sr4c = sr4c_description()
    assert latched_description(sr4c.urdf_xml, sr4c) is sr4c
    with pytest.raises(RobotDescriptionError, match='not the URDF generated'):
        latched_description(sr4c.urdf_xml.replace('<mass value="', '<mass value="1', 1), sr4c)
