"""wait_for_acknowledgements: several publishers under one deadline."""

import time

import rclpy
from sr4c_contour.ros import qos
from sr4c_contour.ros.node_support import wait_for_acknowledgements
from std_msgs.msg import Float64

WAIT_S = 20.0
"""Deadline of the real waits (s): generous, the machine may be loaded."""


class Stub:
    """A publisher whose readers acknowledge at its ``acked_at``-th wait (never: None)."""

    def __init__(self, topic_name: str, acked_at=None) -> None:
        """Remember the topic and when the acknowledgement comes."""
        self.topic_name = topic_name
        self.acked_at = acked_at
        self.waits = 0

    def wait_for_all_acked(self, timeout) -> bool:
        """Count the wait; tell whether the readers acknowledged by now."""
        self.waits += 1
        return self.acked_at is not None and self.waits >= self.acked_at


def test_the_deadline_is_shared_and_only_the_laggards_are_named():
    """A publisher acknowledged on its third wait is dropped; those never acked are named."""
    early, never, late = Stub('/early', 1), Stub('/never'), Stub('/late', 3)
    pending = wait_for_acknowledgements((early, never, late), timeout_s=0.05, poll_s=0.001)
    assert pending == ['/never']
    assert early.waits == 1 and late.waits == 3 and never.waits >= 3


def test_one_turn_even_with_no_time_left():
    """A deadline already past still asks every publisher once."""
    first, second = Stub('/a'), Stub('/b', 1)
    assert wait_for_acknowledgements((first, second), timeout_s=0.0) == ['/a']
    assert first.waits == second.waits == 1


def test_real_publishers_with_and_without_a_reader(ros_context):
    """Real rclpy publishers: one nobody reads, one with a reader; both end acknowledged."""
    node = rclpy.create_node('ack_probe', context=ros_context)
    try:
        lonely = node.create_publisher(Float64, 'ack_lonely', qos.STATE_QOS)
        read = node.create_publisher(Float64, 'ack_read', qos.STATE_QOS)
        node.create_subscription(Float64, 'ack_read', lambda msg: None, qos.STATE_QOS)
        deadline = time.monotonic() + WAIT_S
        while read.get_subscription_count() < 1 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert read.get_subscription_count() == 1
        for k in range(10):
            lonely.publish(Float64(data=float(k)))
            read.publish(Float64(data=float(k)))
        assert wait_for_acknowledgements((lonely, read), timeout_s=WAIT_S) == []
    finally:
        node.destroy_node()
