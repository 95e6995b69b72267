"""
A sim-time node's one ``/clock`` subscription: guarded ticks drive the node clock.

With ``use_sim_time`` rclpy's TimeSource subscribes to ``/clock`` itself (best effort, depth 1)
and follows every tick. The trajectory and controller nodes also need every tick through a
:class:`~sr4c_contour.core.sim.clock_guard.ClockGuard` (reliable, deep queue: the guard must see
the sequence to tell a jump from a step), which made two subscriptions and two Python callbacks
per tick on the lockstep critical path. :class:`GuardedSimClock` keeps one: the guarded
subscription. It drops the TimeSource's subscription (rclpy has no public switch for that;
``use_sim_time`` stays true and the node clock stays a ROS-time clock) and sets the node
clock to each tick the guard accepts, so ``get_clock().now()`` (diagnostics and parameter-event
stamps) is the guarded sim time: a stray tick from a second publisher is counted and reaches
neither the node's logic nor its stamps. ``use_sim_time`` is fixed at start-up (a change is
refused with the reason), since switching it on again would bring the TimeSource's
subscription back. Before the guard has accepted a tick (it waits for two consecutive ones,
whatever came first) the node clock is not moved.

Given a :class:`~sr4c_contour.ros.critical_inputs.CriticalInputs`, the ticks are taken by its
thread as CDR bytes (the controller's step needs the sim clock; the executor's dispatch of a
message costs more than the rest of the tick, bench/README.md), the publisher count still from
the executor's ``matched`` events.
"""

from typing import Callable, Optional

from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message
from rclpy.time import Time
from rosgraph_msgs.msg import Clock
from sr4c_contour.core.sim.clock_guard import ACCEPTED, ClockGuard, Tick
from sr4c_contour.core.sim.step_time import NS_PER_S
from sr4c_contour.ros import qos, topics
from sr4c_contour.ros.conversions import clock_ns_from_cdr
from sr4c_contour.ros.critical_inputs import CriticalInputs

USE_SIM_TIME = 'use_sim_time'


def _drop_time_source_subscription(node: Node) -> bool:
    """
    Destroy the /clock subscription of the node's TimeSource; tell whether sim time is on.

    :param node: the node.
    :return: whether the node clock is a ROS-time clock following sim time.
    """
    # rclpy (Jazzy) has no public accessor for a node's TimeSource or its subscription.
    source = node._time_source
    subscription = getattr(source, '_clock_sub', None)
    if subscription is not None:
        node.destroy_subscription(subscription)
        source._clock_sub = None
    return bool(source.ros_time_is_active)


class GuardedSimClock:
    """
    The node's one /clock subscription, through a ClockGuard (see the module docstring).

    :param node: the node (created with ``use_sim_time`` true for sim time).
    :param control_hz: control rate, the guard's grid.
    :param period_steps: control steps between two ticks (``rates.clock_period_steps``).
    :param on_tick: called with (stamp ns, the guard's classification) for every tick, after
        the node clock has followed an accepted one.
    :param inputs: take the ticks on this thread (as bytes) instead of the executor.
    """

    def __init__(self, node: Node, control_hz: int, period_steps: int,
                 on_tick: Callable[[int, Tick], None],
                 inputs: Optional[CriticalInputs] = None) -> None:
        """Replace the TimeSource's subscription by the guarded one."""
        self.guard = ClockGuard(control_hz, period_steps)
        self.publishers_max = 0
        self._node = node
        self._on_tick = on_tick
        self._clock = node.get_clock()
        self._follow = _drop_time_source_subscription(node)
        node.add_on_set_parameters_callback(self._refuse_use_sim_time_change)
        events = SubscriptionEventCallbacks(matched=self._on_matched)
        if inputs is None:
            self.subscription = node.create_subscription(
                Clock, topics.CLOCK, self._on_clock, qos.STATE_QOS, event_callbacks=events)
        else:
            self.subscription = inputs.subscribe(Clock, topics.CLOCK, qos.STATE_QOS,
                                                 self._on_clock_cdr, event_callbacks=events)

    @property
    def time_ns(self):
        """Return the last accepted tick, ns (None before one)."""
        return self.guard.time_ns

    def _on_clock_cdr(self, data: bytes) -> None:
        ns = clock_ns_from_cdr(data)
        if ns is None:  # big-endian CDR, say: rare enough for the typed path
            self._on_clock(deserialize_message(data, Clock))
        else:
            self._tick(ns)

    def _on_clock(self, msg: Clock) -> None:
        stamp = msg.clock
        self._tick(stamp.sec * NS_PER_S + stamp.nanosec)

    def _tick(self, ns: int) -> None:
        tick = self.guard.classify(ns)
        if self._follow and tick in ACCEPTED:
            self._clock.set_ros_time_override(Time(nanoseconds=ns,
                                                   clock_type=ClockType.ROS_TIME))
        self._on_tick(ns, tick)

    def _on_matched(self, info) -> None:
        count = info.current_count
        if count > max(1, self.publishers_max):
            self._node.get_logger().warning(f'{count} publishers of /clock: ticks that do not '
                                            'follow the run are ignored')
        self.publishers_max = max(self.publishers_max, count)

    def _refuse_use_sim_time_change(self, parameters: list[Parameter]) -> SetParametersResult:
        for parameter in parameters:
            if parameter.name == USE_SIM_TIME and parameter.value != self._follow:
                reason = (f'{USE_SIM_TIME} is fixed at start-up ({self._follow}): the node '
                          'clock follows its guarded /clock subscription')
                self._node.get_logger().warning(f'parameter change refused: {reason}')
                return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)
