"""
What the supervisor sees of a run over DDS: the nodes' diagnostics, and the release of step 0.

One :class:`DomainWatch` per ROS domain the supervisor runs graphs on: a private rclpy
context on that domain, a node that subscribes to ``/diagnostics`` and keeps the last status
of each source, and a client of robot_sim's ``set_parameters`` service to clear its
``hold_first_step`` (the release). An executor spins it in a thread of its own, so the main
loop only reads what arrived. Only this module of the supervisor uses rclpy.
"""

import threading
from typing import Any, Optional

from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.srv import SetParameters
import rclpy
from rclpy.context import Context
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future
from sr4c_contour.ros import qos, topics
from sr4c_contour.ros.conversions import diagnostics_values
from sr4c_contour.supervisor.graph_nodes import CONTROLLER, LOGGER, ROBOT_SIM

HOLD_PARAMETER = 'hold_first_step'
SIMULATION = f'/{ROBOT_SIM}: simulation'
RECORDER = f'/{LOGGER}: recorder'
CONTROLLER_STATUS = f'/{CONTROLLER}: controller'
CONTROLLER_WAIT = f'/{CONTROLLER}: path_ready'
"""What the release waits for once the recorder is ready: the controller took the path and
loaded the compiled code of its step (which may take a minute when the kernel cache is cold)."""
STARTUP_TOPICS = ('/clock', '/' + topics.TRUE_JOINT_STATES, '/' + topics.SETPOINT,
                  '/' + topics.PATH_DEFINITION, '/' + topics.EXPERIMENT_CONFIG)
"""What the recorder must have recorded before robot_sim is released."""


def missing_startup_topics(recorder: Optional[dict[str, str]]) -> list[str]:
    """
    Return the start-up topics the recorder has not recorded a message of yet.

    :param recorder: the values of the recorder's last status, None if none arrived.
    :return: the topics, in :data:`STARTUP_TOPICS` order.
    """
    counts = recorder or {}

    def count(topic: str) -> int:
        try:
            return int(counts.get(topic, '0'))
        except ValueError:
            return 0
    return [topic for topic in STARTUP_TOPICS if count(topic) < 1]


def controller_ready(controller: Optional[dict[str, str]]) -> bool:
    """
    Tell whether the controller reported its path (and so its compiled step) ready.

    :param controller: the values of the controller's last status, None if none arrived.
    :return: True when its ``path_ready`` value is true.
    """
    return controller is not None and controller.get('path_ready') == 'True'


class DomainWatch:
    """
    The supervisor's view of one ROS domain (see the module docstring).

    :param domain_id: the domain.
    """

    def __init__(self, domain_id: int) -> None:
        """Create the context, the node, its subscription and client; start spinning."""
        self.domain_id = domain_id
        self._lock = threading.Lock()
        self._statuses: dict[str, dict[str, Any]] = {}
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node(f'graph_supervisor_{domain_id}', context=self.context,
                                      start_parameter_services=False, enable_rosout=False)
        self.node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self._on_diagnostics,
                                      qos.DIAGNOSTICS_QOS)
        self._release = self.node.create_client(SetParameters, f'/{ROBOT_SIM}/set_parameters')
        self._executor = SingleThreadedExecutor(context=self.context)
        self._executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, name=f'watch_{domain_id}',
                                        daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        try:
            self._executor.spin()
        except ExternalShutdownException:
            pass

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        statuses = diagnostics_values(msg)
        with self._lock:
            self._statuses.update(statuses)

    def reset(self) -> None:
        """Forget every status (a new run starts on this domain)."""
        with self._lock:
            self._statuses.clear()

    def values(self, name: str) -> Optional[dict[str, str]]:
        """
        Return the values of the last status of one source.

        :param name: the status name (:data:`SIMULATION`, :data:`RECORDER`).
        :return: key -> value, None before the first one arrived.
        """
        with self._lock:
            status = self._statuses.get(name)
        return None if status is None else dict(status['values'])

    @property
    def release_ready(self) -> bool:
        """Tell whether robot_sim's set_parameters service is there."""
        return self._release.service_is_ready()

    def release(self) -> Future:
        """
        Clear robot_sim's hold_first_step (asynchronously).

        :return: the future of the SetParameters response.
        """
        request = SetParameters.Request()
        request.parameters = [Parameter(HOLD_PARAMETER, Parameter.Type.BOOL,
                                        False).to_parameter_msg()]
        return self._release.call_async(request)

    def close(self) -> None:
        """Stop spinning and shut the context down."""
        self._executor.shutdown()
        self._thread.join(timeout=5.0)
        self.node.destroy_node()
        self.context.try_shutdown()


def release_failure(future: Future) -> Optional[str]:
    """
    Return why a finished release call failed, or None when robot_sim took it.

    :param future: a done future of :meth:`DomainWatch.release`.
    :return: the reason, or None.
    """
    error = future.exception()
    if error is not None:
        return f'the set_parameters call failed: {error}'
    results = future.result().results
    if not results or not results[0].successful:
        reason = results[0].reason if results else 'no result'
        return f'robot_sim refused {HOLD_PARAMETER} = false: {reason}'
    return None
