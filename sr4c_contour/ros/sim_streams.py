"""
robot_sim's per-step streams: the measured state, ``/clock`` and the truth, as CDR bytes.

:class:`SimStreams` owns the three publishers and one serialized template per stream
(:mod:`sr4c_contour.ros.conversions.cdr`: the bytes rclpy would serialize, so readers see the
typed messages); each step it refills and publishes them in the order the lockstep needs: the
measured state first (the one message on the critical path: the controller answers it while
robot_sim publishes the others, and latency counts from its publication), then ``/clock``
(only at the steps that are multiples of ``rates.clock_period_steps``) and
``sim/true_joint_states``.
"""

from typing import Callable

from rclpy.event_handler import PublisherEventCallbacks
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from sr4c_contour.core.sim.protocol_states import StepSample
from sr4c_contour.ros import qos, topics
from sr4c_contour.ros.conversions import clock_cdr, JointStateCdrWriter


def without_event_handlers() -> PublisherEventCallbacks:
    """
    Return publisher options without rclpy's default QoS-event handlers.

    The default handlers (incompatible QoS / type warnings) are two waitables per publisher
    that the executor rebuilds into its wait set on every wake-up; on the per-step path that
    costs more than the publishing. The command subscription keeps them: that is where a
    mismatched controller would show.

    :return: the event callbacks to pass as ``event_callbacks``.
    """
    return PublisherEventCallbacks(use_default_callbacks=False)


class SimStreams:
    """
    The three per-step messages of robot_sim and their publishers (module docstring).

    :param node: the robot_sim node.
    :param clock_period_steps: ``/clock`` goes out at the steps k with k % N == 0.
    :param joint_names: the arm's joints, in the order of the state vectors.
    """

    def __init__(self, node: Node, clock_period_steps: int,
                 joint_names: tuple[str, ...] = topics.JOINT_NAMES) -> None:
        """Create the three publishers (without event handlers) and their messages."""
        self._names = tuple(joint_names)
        self._clock_period_steps = clock_period_steps
        self._clock_due = True
        self._state_writer = JointStateCdrWriter(self._names, '', ('position',))
        self._true_writer = JointStateCdrWriter(self._names, '',
                                                ('position', 'velocity', 'effort'))
        self._clock_msg = self._state_msg = self._true_msg = b''  # the current step's bytes
        options = {'event_callbacks': without_event_handlers()}
        self.clock_pub = node.create_publisher(Clock, topics.CLOCK, qos.STATE_QOS, **options)
        self.true_pub = node.create_publisher(JointState, topics.TRUE_JOINT_STATES,
                                              qos.STATE_QOS, **options)
        self.state_pub = node.create_publisher(JointState, topics.JOINT_STATES, qos.STATE_QOS,
                                               **options)

    @property
    def publishers(self) -> tuple:
        """Return the clock, truth and state publishers, whose acknowledgements end a run."""
        return self.clock_pub, self.true_pub, self.state_pub

    def publish_new(self, sample: StepSample, published: Callable[[], None]) -> None:
        """
        Refill the three messages with a new step and publish them, the measured state first.

        :param sample: the step the protocol prepared.
        :param published: called right after the measured state went out (the latency mark).
        """
        stamp = sample.stamp_ns
        self._state_msg = self._state_writer.write(stamp, sample.q_measured)
        self.state_pub.publish(self._state_msg)
        published()
        self._clock_due = sample.k % self._clock_period_steps == 0
        if self._clock_due:
            self._clock_msg = clock_cdr(stamp)
        self._true_msg = self._true_writer.write(stamp, sample.q, sample.v,
                                                 sample.applied_torque_nm)
        self._publish_companions()

    def republish(self, published: Callable[[], None]) -> None:
        """
        Publish the current step's three messages again (the measured state first).

        :param published: called right after the measured state went out.
        """
        self.state_pub.publish(self._state_msg)
        published()
        self._publish_companions()

    def _publish_companions(self) -> None:
        if self._clock_due:
            self.clock_pub.publish(self._clock_msg)
        self.true_pub.publish(self._true_msg)
