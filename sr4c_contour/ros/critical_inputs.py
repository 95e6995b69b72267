"""
Critical inputs: subscriptions a thread of the node waits on and takes itself, not the executor.

Measured in bench/README.md ("What a message costs"): a message delivered to a Python callback
by the EventsExecutor costs its receiver 0.13-0.17 ms of CPU, one taken by the receiver itself
about 0.05 ms; the difference is the executor's dispatch. A node whose step answers one message
(the controller answers each joint state) can take that message, and the few others the step
needs, on a thread of its own: it waits on them through an rcl wait set (the wait releases the
GIL), takes the serialized samples with the call the executors use
(``take_message(msg_type, raw=True)``) and hands each one to its handler, both under the node's
lock.
The subscriptions are in priority order: before a sample is handled, what is queued on the
subscriptions added before its own is handled first (a setpoint window published right before
the state it is for is in the buffer when the state is answered, however DDS interleaved the
two topics). The executor keeps the rest of the node (parameters, timers, latched topics,
events); every callback of the node that touches the state the handlers touch takes the same
lock, so the node's logic sees one message at a time, as under one executor, and stays
deterministic.

The subscriptions are rcl subscriptions of the node (the graph, ``ros2 topic info`` and QoS
matching see them as the node's), created without registering them with the node's executor
list: rclpy has no public way to keep a subscription out of an executor, so
:class:`CriticalInputs` builds them from ``rclpy.impl`` the way ``Node.create_subscription``
does. A subscription's event callbacks (``matched``, ...) still run on the executor, as
waitables of the node.

The thread stops when the node is destroyed (:meth:`CriticalInputs.stop`, called by the node's
``destroy_node``) or its context shuts down; an exception in a handler is logged with its
traceback and stops the thread (the node then answers no more; robot_sim times out into its
safe state), never silently.
"""

import threading
import traceback
from typing import Callable, Optional

from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.type_support import check_is_valid_msg_type

WAKE_PERIOD_NS = 100_000_000
"""Longest wait of the thread (ns) before it looks whether it is to stop."""


class TakenSubscription:
    """
    One subscription of a node that :class:`CriticalInputs` takes from (raw CDR samples).

    :param node: the node.
    :param msg_type: the message class.
    :param topic: the topic name (relative names are resolved as for any subscription).
    :param qos_profile: the QoS of the reader.
    :param on_bytes: called with each serialized sample, under the node's lock.
    :param event_callbacks: callbacks of the subscription's events, run by the executor.
    """

    def __init__(self, node: Node, msg_type, topic: str, qos_profile: QoSProfile,
                 on_bytes: Callable[[bytes], None],
                 event_callbacks: Optional[SubscriptionEventCallbacks] = None) -> None:
        """Create the rcl subscription and its event handlers (not the executor's entity)."""
        check_is_valid_msg_type(msg_type)  # imports the type support, as create_subscription
        with node.handle:
            self.handle = _rclpy.Subscription(node.handle, msg_type, topic,
                                              qos_profile.get_c_qos_profile())
        self.msg_type = msg_type
        self.on_bytes = on_bytes
        self.topic_name = self.handle.get_topic_name()
        self._node = node
        self._event_handlers = []
        if event_callbacks is not None:
            self._event_handlers = event_callbacks.create_event_handlers(
                node.default_callback_group, self.handle, self.topic_name)
            for handler in self._event_handlers:
                node.add_waitable(handler)

    def take(self) -> Optional[bytes]:
        """Return the next serialized sample, or None when none is queued."""
        with self.handle:
            taken = self.handle.take_message(self.msg_type, True)
        return None if taken is None else taken[0]

    def get_publisher_count(self) -> int:
        """Return the number of publishers matched to this subscription."""
        with self.handle:
            return self.handle.get_publisher_count()

    def destroy(self) -> None:
        """Destroy the event handlers and the rcl subscription."""
        for handler in self._event_handlers:
            self._node.remove_waitable(handler)
            handler.destroy()
        self._event_handlers = []
        self.handle.destroy_when_not_in_use()


class CriticalInputs:
    """
    A thread that waits on a node's critical subscriptions and runs their handlers.

    :param node: the node; its other callbacks that share state with the handlers hold
        :attr:`lock`.
    :param lock: the lock every handler runs under (a new one by default).
    """

    def __init__(self, node: Node, lock: Optional[threading.Lock] = None) -> None:
        """Prepare the thread; :meth:`start` starts it once the subscriptions are added."""
        self.lock = lock or threading.Lock()
        self.error: Optional[BaseException] = None
        self._node = node
        self._subscriptions: list[TakenSubscription] = []
        self._wake = _rclpy.GuardCondition(node.context.handle)
        self._stopping = False
        self._thread: Optional[threading.Thread] = None

    def subscribe(self, msg_type, topic: str, qos_profile: QoSProfile,
                  on_bytes: Callable[[bytes], None],
                  event_callbacks: Optional[SubscriptionEventCallbacks] = None
                  ) -> TakenSubscription:
        """
        Add a subscription whose serialized samples this thread takes (before :meth:`start`).

        :param msg_type: the message class.
        :param topic: the topic.
        :param qos_profile: the reader's QoS.
        :param on_bytes: the handler of each sample (under the lock).
        :param event_callbacks: the subscription's event callbacks (run by the executor).
        :return: the subscription.
        :raises RuntimeError: after :meth:`start`.
        """
        if self._thread is not None:
            raise RuntimeError('CriticalInputs.subscribe after start()')
        subscription = TakenSubscription(self._node, msg_type, topic, qos_profile, on_bytes,
                                         event_callbacks)
        self._subscriptions.append(subscription)
        return subscription

    def start(self) -> None:
        """Start the thread (once)."""
        if self._thread is None:
            self._thread = threading.Thread(
                target=self._run, name=f'{self._node.get_name()}_critical_inputs', daemon=True)
            self._thread.start()

    @property
    def running(self) -> bool:
        """Tell whether the thread is taking samples."""
        return self._thread is not None and self._thread.is_alive()

    def stop(self) -> None:
        """Stop the thread, wait for it, destroy the subscriptions (idempotent)."""
        self._stopping = True
        try:
            self._wake.trigger_guard_condition()
        except Exception:  # noqa: BLE001 - the context may be gone already: the thread sees it
            pass
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join()
        for subscription in self._subscriptions:
            subscription.destroy()
        self._subscriptions = []
        self._wake.destroy_when_not_in_use()

    def _run(self) -> None:
        context = self._node.context
        try:
            wait_set = _rclpy.WaitSet(len(self._subscriptions), 1, 0, 0, 0, 0, context.handle)
            while not self._stopping and context.ok():
                wait_set.clear_entities()
                for subscription in self._subscriptions:
                    wait_set.add_subscription(subscription.handle)
                wait_set.add_guard_condition(self._wake)
                wait_set.wait(WAKE_PERIOD_NS)
                ready = wait_set.get_ready_entities('subscription')
                for index, subscription in enumerate(self._subscriptions):
                    if subscription.handle.pointer in ready:
                        self._take_all(index)
        except Exception as error:  # noqa: BLE001 - reported, never swallowed
            if self._stopping or not context.ok():
                return  # shutting down: the wait set's context went away
            self.error = error
            self._node.get_logger().error(
                'critical inputs stopped: ' + ''.join(traceback.format_exception(error)))

    def _take_all(self, index: int) -> None:
        # Taken under the lock: while another callback of the node holds it, the samples stay
        # in the reader's history (keep-last: a stalled node then finds the newest).
        with self.lock:
            self._drain(index)

    def _drain(self, index: int) -> None:
        # Before a sample is handled, whatever came meanwhile on the subscriptions added before
        # its own is, and so on down (their order is a priority: a setpoint sent before a
        # state is in before it, even while a backlog of states is being taken).
        subscription = self._subscriptions[index]
        while not self._stopping:
            data = subscription.take()
            if data is None:
                return
            for earlier in range(index):
                self._drain(earlier)
            subscription.on_bytes(data)
