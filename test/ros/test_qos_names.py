"""QoS profiles by name: the enum of the contract's QoS column, latched from the profile."""

from rclpy.qos import DurabilityPolicy
from sr4c_contour.ros import qos, topics


def test_each_name_is_the_profile_of_that_name():
    """QosName.X's value is the name of the module's profile, and its profile is that object."""
    assert set(qos.PROFILES) == set(qos.QosName)
    for name in qos.QosName:
        assert getattr(qos, name.value) is name.profile is qos.profile(name.value)


def test_latched_is_what_the_profile_says():
    """A topic is latched when its profile is transient_local, nothing else decides it."""
    latched = {spec.name for spec in topics.TOPICS if spec.latched}
    assert latched == {spec.name for spec in topics.TOPICS
                       if qos.profile(spec.qos).durability == DurabilityPolicy.TRANSIENT_LOCAL}
    assert {topics.PATH, topics.PATH_DEFINITION, topics.EXPERIMENT_CONFIG, topics.SETPOINT,
            topics.TRAJECTORY_DONE, topics.ROBOT_DESCRIPTION} == latched
    assert all(isinstance(spec.qos, qos.QosName) for spec in topics.TOPICS)
