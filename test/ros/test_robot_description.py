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
    return [j.get('name') for j in root.iter('joint') if j.get('type') != 'fixed']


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
