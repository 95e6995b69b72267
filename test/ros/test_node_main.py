"""run_node's batched spinning: spin_batch runs what queued up; a signal ends the sleep."""

import signal
import time

import pytest
import rclpy
from rclpy.context import Context
from sr4c_contour.ros import qos
from sr4c_contour.ros.node_main import EVENTS, make_executor, ShutdownRequest, SINGLE, \
    spin_batch
from std_msgs.msg import Float64

N_MESSAGES = 50
WAIT_S = 20.0
"""Longest wait for a condition (s): generous, the machine may be loaded."""


@pytest.fixture
def context():
    """Give a test its own initialised rclpy context, shut down afterwards."""
    ctx = Context()
    rclpy.init(context=ctx)
    yield ctx
    rclpy.try_shutdown(context=ctx)


@pytest.mark.parametrize('kind', [EVENTS, SINGLE])
def test_spin_batch_runs_the_messages_that_queued_while_the_node_slept(context, kind):
    """Messages published while nobody spins are all handled, in order, by spin_batch."""
    sender = rclpy.create_node('batch_sender', context=context)
    receiver = rclpy.create_node('batch_receiver', context=context)
    received = []
    receiver.create_subscription(Float64, 'batch_topic', lambda msg: received.append(msg.data),
                                 qos.STATE_QOS)
    publisher = sender.create_publisher(Float64, 'batch_topic', qos.STATE_QOS)
    executor = make_executor(kind, context=context)
    executor.add_node(receiver)
    try:
        deadline = time.monotonic() + WAIT_S
        while publisher.get_subscription_count() < 1 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert publisher.get_subscription_count() == 1
        for i in range(N_MESSAGES):
            publisher.publish(Float64(data=float(i)))
        while len(received) < N_MESSAGES and time.monotonic() < deadline:
            spin_batch(executor, 1.0)
        assert received == [float(i) for i in range(N_MESSAGES)]
        start = time.monotonic()
        spin_batch(executor, WAIT_S)  # nothing left: the batch ends when quiet, not at budget
        assert time.monotonic() - start < WAIT_S
        assert len(received) == N_MESSAGES
    finally:
        executor.shutdown()
        receiver.destroy_node()
        sender.destroy_node()


def test_shutdown_request_wait_ends_at_the_signal():
    """The batch sleep (ShutdownRequest.wait) times out quietly and ends at once on a signal."""
    request = ShutdownRequest()
    assert request.wait(0.01) is False
    request(signal.SIGTERM, None)  # what the installed handler does
    start = time.monotonic()
    assert request.wait(WAIT_S) is True
    assert time.monotonic() - start < WAIT_S
    assert request.requested and request.signum == signal.SIGTERM
