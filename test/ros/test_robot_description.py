"""
robot_sim publishes the URDF on robot_description, and every JointState names the URDF joints.

The oracle is the file ``config/sr4c.urdf`` of the repository, read as text and parsed with the
standard library's XML parser (not Pinocchio, not the generator): the latched message must be
that file byte for byte, and the names of every JointState robot_sim publishes must be exactly
the URDF's movable joints in the URDF's order, as robot_state_publisher requires.
"""

import pathlib
import xml.etree.ElementTree as ElementTree

import rclpy
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from sr4c_contour.nodes.robot_sim import RobotSim
from sr4c_contour.ros import qos, topics
from std_msgs.msg import String

URDF_FILE = pathlib.Path(__file__).resolve().parents[2] / 'config' / 'sr4c.urdf'
TIMEOUT_S = 10.0


def urdf_movable_joints(text: str) -> list[str]:
    """Return the names of the non-fixed joints of a URDF, in document order."""
    root = ElementTree.fromstring(text)
    # the robot's own <joint> elements, not those named inside <transmission> elements
    return [j.get('name') for j in root.findall('joint') if j.get('type') != 'fixed']


def short_run() -> list[Parameter]:
    """Return overrides for a short ideal run that waits (robot_sim publishes step 0)."""
    values = {'time_law.type': 'linear', 'time_law.duration_s': 0.03, 'time_law.settle_s': 0.01,
              'path.n_points': 40, 'plant.preset': 'ideal', 'exit_when_done': False}
    return [Parameter(key, value=value) for key, value in values.items()]


def test_robot_description_is_the_urdf_file_and_joint_names_match(
        ros_context, executor, spin_until):
    """A late transient-local subscriber gets the file's text; JointState names = URDF joints."""
    sim = RobotSim(context=ros_context, parameter_overrides=short_run())
    executor.add_node(sim)
    probe = rclpy.create_node('description_probe', context=ros_context)
    executor.add_node(probe)
    try:
        # Let robot_sim publish first: the subscriber joins late, as RViz would.
        descriptions: list[String] = []
        states: dict[str, list[JointState]] = {topics.JOINT_STATES: [],
                                               topics.TRUE_JOINT_STATES: []}
        probe.create_subscription(String, topics.ROBOT_DESCRIPTION, descriptions.append,
                                  qos.LATCHED_QOS)
        for name, received in states.items():
            probe.create_subscription(JointState, name, received.append, qos.RECORD_QOS)
        assert spin_until(executor, lambda: descriptions and all(states.values()), TIMEOUT_S), \
            f'received {len(descriptions)} descriptions, ' \
            f'{ {k: len(v) for k, v in states.items()} } joint states'
        text = URDF_FILE.read_text()
        assert descriptions[0].data == text
        joints = urdf_movable_joints(text)
        assert len(joints) == 6
        for name, received in states.items():
            for msg in received:
                assert list(msg.name) == joints, name
                assert len(msg.position) == len(joints), name
    finally:
        executor.remove_node(probe)
        probe.destroy_node()
        executor.remove_node(sim)
        sim.destroy_node()


def test_a_urdf_arm_is_latched_and_named_as_its_file(ros_context, executor, spin_until):
    """robot.urdf_file: the latched text is that file's, JointState names its chain's joints."""
    from sr4c_contour.core.robot.description import urdf_path
    arm = 'example-robot-data:ur_description/urdf/ur5_robot.urdf'
    overrides = short_run() + [
        Parameter('robot.urdf_file', value=arm), Parameter('robot.tcp_frame', value='tool0'),
        Parameter('path.x_mm', value=400.0), Parameter('path.center_z_mm', value=400.0),
        Parameter('tool.ik_seed_rad', value=[0.0, -1.0, 1.5, -0.5, 1.57, 0.0])]
    sim = RobotSim(context=ros_context, parameter_overrides=overrides)
    executor.add_node(sim)
    probe = rclpy.create_node('description_probe', context=ros_context)
    executor.add_node(probe)
    try:
        descriptions: list[String] = []
        states: list[JointState] = []
        probe.create_subscription(String, topics.ROBOT_DESCRIPTION, descriptions.append,
                                  qos.LATCHED_QOS)
        probe.create_subscription(JointState, topics.JOINT_STATES, states.append,
                                  qos.RECORD_QOS)
        assert spin_until(executor, lambda: descriptions and states, TIMEOUT_S)
        text = urdf_path(arm).read_text()
        assert descriptions[0].data == text
        # ur5_robot.urdf's movable joints are exactly the chain base_link -> tool0
        assert list(states[0].name) == urdf_movable_joints(text)
        assert states[0].name[0] == 'shoulder_pan_joint' and len(states[0].position) == 6
        # given only the arm, the node's plant takes the arm's friction rule (2 % of the
        # URDF's effort="150.0" on joint 1), not the SR4C's 0.4 N m
        assert sim.config.plant.coulomb_friction_nm[0] == 0.02 * 150.0
    finally:
        executor.remove_node(probe)
        probe.destroy_node()
        executor.remove_node(sim)
        sim.destroy_node()
