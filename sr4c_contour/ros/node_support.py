"""
What every sr4c_contour node shares: its parameter table, sim time, the diagnostics timer.

Parameters. :data:`NODE_PARAMETERS` lists the own parameters of each node (type, default,
unit, range or choices, description), next to the run settings of
:data:`~sr4c_contour.core.experiment.scenario.RUN_SCHEMA` that it uses.
:func:`declare_parameters` validates and declares both in one step
(:func:`sr4c_contour.ros.parameters.declare_node_parameters`); an override that no node of the
graph knows is refused with a "did you mean", one that belongs to another node (given through
``/**`` or a shared ``-p``) is accepted and logged as unused.

Sim time. The trajectory and controller nodes follow robot_sim's ``/clock``
(:func:`sim_time_kwargs`); robot_sim itself runs on wall time.

Diagnostics. :class:`DiagnosticsTimer` publishes a node's status on ``diagnostics`` every
``diagnostics_period_s`` of wall (steady) time, so it keeps coming while sim time stands still.

Acknowledgements. :func:`wait_for_acknowledgements` waits for several publishers' readers
under one deadline (robot_sim, before it exits).
"""

import time
from types import MappingProxyType
from typing import Any, Callable, Iterable, Mapping, Optional, Sequence

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.publisher import Publisher

from sr4c_contour.core.experiment.run_config import RUN_SCHEMA
from sr4c_contour.core.sim.protocol_settings import Mode
from sr4c_contour.ros import qos, topics
from sr4c_contour.ros.conversions import diagnostics_msg
from sr4c_contour.ros.parameters import declare_node_parameters, NodeParameter, NodeParameters

MIN_BRAKE_PERIODS = 10
"""robot_sim's brake_time_constant_s must be at least this many control periods."""

MODES = tuple(mode.value for mode in Mode)
"""robot_sim's stepping modes (its ``mode`` parameter): the values of ``Mode``."""

CRITICAL_INPUTS = ('thread', 'executor')
"""The controller's ``critical_inputs`` choices: who takes the inputs of a step."""

_P = NodeParameter
DIAGNOSTICS_PERIOD = _P('diagnostics_period_s', 1.0, 'Period of the diagnostics message, on '
                        'wall (steady) time', 's', minimum=0.01, maximum=60.0)


def _spin_batch_period(default_s: float) -> NodeParameter:
    return _P('spin_batch_period_s', default_s, 'Wall time the node sleeps between two passes '
              'over the messages queued meanwhile (0: woken by every message). A node off the '
              'lockstep critical path saves a wake-up per message; a message waits at most '
              'this long, none is dropped', 's', minimum=0.0, maximum=1.0)


CONTROLLER_PARAMETERS = (
    _P('stale_state_s', 0.05, 'A joint state whose stamp is older than this behind the node '
       'clock (sim time) is not answered', 's', minimum=1e-6, maximum=3600.0),
    _P('min_error_subscribers', 0, 'Hold the first command back until tracking_error and '
       'contour_error_local each have this many matched subscriptions and '
       'joint_effort_command one more (the simulator): set 1 when an error_logger records the '
       'run, so the bag has every step', 'count', minimum=0, maximum=100),
    _P('tracking_error_every_steps', 1, 'Publish tracking_error for the control steps k with '
       'k % N == 0 (by the stamp): 1 = every step, as the topic contract says; 0 = never. '
       'Analysis does not need it (the bag has the truth and the setpoints); what it costs '
       'the controller is measured in bench/README.md', 'steps',
       minimum=0, maximum=1000000),
    _P('critical_inputs', 'thread', 'Who takes joint_states, /clock and setpoint, the inputs '
       'of a control step: thread = a thread of the node waiting on them and taking their bytes '
       'itself (sr4c_contour.ros.critical_inputs; less CPU per message than an executor '
       'dispatch, bench/README.md); executor = the executor, like every other topic. The '
       'commands are the same either way', choices=CRITICAL_INPUTS),
    DIAGNOSTICS_PERIOD,
)
TRAJECTORY_PARAMETERS = (
    _P('run_name', '', "Name of the run in experiment_config; '' = the node's name"),
    _P('path_samples', 1000, 'Number of points of the path topic (equally spaced in u)',
       'count', minimum=2, maximum=100000),
    DIAGNOSTICS_PERIOD,
    _P('setpoint_horizon_steps', 1000, 'How far ahead of /clock the published setpoint windows '
       f'reach (at most {qos.WINDOW_DEPTH} windows, the depth a late controller receives)',
       'control steps', minimum=1, maximum=1000000),
    _P('setpoint_refill_steps', 20, 'Points per setpoint window: a window goes out whenever '
       'this many steps ahead are ready (at most setpoint_horizon_steps - '
       'rates.clock_period_steps)', 'control steps',
       minimum=1, maximum=1000000),
    _spin_batch_period(0.01),
)
ROBOT_SIM_PARAMETERS = (
    _P('mode', 'lockstep', 'lockstep: advance one step per command stamped t_k '
       '(deterministic); realtime: a wall timer at the control rate, commands zero-order held',
       choices=MODES),
    _P('command_timeout_s', 1.0, 'Wall time without the awaited (lockstep) or any (realtime) '
       'valid command after which the simulator enters the safe state', 's', minimum=0.001,
       maximum=3600.0),
    _P('startup_timeout_s', 30.0, 'Wall time to wait for the first command (step 0) before '
       'giving up with exit code 1', 's', minimum=0.1, maximum=3600.0),
    _P('brake_time_constant_s', 0.05, 'Decay time constant (sim time) of the safe-state joint '
       f'damping D_i = M_ii / tau, at least {MIN_BRAKE_PERIODS} control periods', 's',
       minimum=1e-4, maximum=10.0),
    _P('safe_state_real_time_factor', 1.0, 'lockstep: the most sim seconds per wall second '
       'the safe state steps at, so that the recorder keeps every sample (a burst faster than '
       'it takes them would overwrite samples in the keep-last writer history, qos.py); 0 = as '
       'fast as possible', '', minimum=0.0, maximum=1000.0),
    _P('exit_when_done', True, 'Shut down (exit 0) after the last step instead of idling'),
    _P('hold_first_step', False, 'Publish step 0 (again every 0.1 s) but take no command '
       'until this is set false, e.g. by a supervisor once the recorder has the start-up '
       'topics; startup_timeout_s then counts from that release. Can only be cleared',
       read_only=False),
    DIAGNOSTICS_PERIOD,
    _P('max_command_age_s', 0.02, 'realtime: when the command held is older than this (sim '
       'time; the controller answers, but too late for the loop to stay stable), the '
       'simulator enters the safe state', 's', minimum=0.001, maximum=3600.0),
)
ERROR_LOGGER_PARAMETERS = (
    _P('bag_path', '', 'Directory of the rosbag2 bag to create (metadata.yaml + MCAP file), '
       "relative to the working directory; must not exist or be empty; '' = "
       'sr4c_bag_<UTC date-time>'),
    _P('topics', list(topics.TOPIC_NAMES), 'Contract topic names to record (relative names '
       'resolve in the node namespace); default: every topic of the contract'),
    DIAGNOSTICS_PERIOD,
    _P('flush_period_s', 1.0, 'Period of closing, flushing and fsyncing the pending MCAP '
       'chunk, on wall (steady) time: the most a SIGKILL or power cut loses', 's',
       minimum=0.05, maximum=60.0),
    _spin_batch_period(0.01),
)

TRACE_MARKERS_PARAMETERS = (
    _P('trace_period_s', 0.01, 'Sim time between two trace points (by the header stamps of '
       'the joint states)', 's', minimum=0.001, maximum=10.0),
    _P('publish_period_s', 0.2, 'Wall time between two contour_trace messages', 's',
       minimum=0.02, maximum=60.0),
    _P('max_trace_points', 20000, 'Longest trace kept; older points are dropped', 'points',
       minimum=2, maximum=1_000_000),
    _P('color_full_scale_um', 0.0, 'Contour error drawn in full red; 0 for the largest error '
       'seen so far, rounded up to 1, 2 or 5 x 10^n', 'um', minimum=0.0, maximum=1e6,
       read_only=False),
    _P('deviation_magnification', 1.0, 'Trace points drawn at foot + m (x - foot)', '',
       minimum=1.0, maximum=1e5, read_only=False),
    _P('line_width_m', 0.001, 'Width of the trace line', 'm', minimum=1e-5, maximum=0.1,
       read_only=False),
)
"""trace_markers: trace_period_s, publish_period_s and max_trace_points are read-only."""

NODE_PARAMETERS: Mapping[str, tuple[NodeParameter, ...]] = MappingProxyType({
    'controller': CONTROLLER_PARAMETERS,
    'trajectory': TRAJECTORY_PARAMETERS,
    'robot_sim': ROBOT_SIM_PARAMETERS,
    'error_logger': ERROR_LOGGER_PARAMETERS,
    'trace_markers': TRACE_MARKERS_PARAMETERS,
})
"""The own parameters of each node of the graph, by node name."""

GRAPH_WIDE = frozenset({'run_name'})
"""Node parameters that ``experiment --emit-ros-params`` gives every node (under ``/**``)."""


def declare_parameters(node: Node, node_name: str,
                       run_keys: Iterable[str] = ()) -> NodeParameters:
    """
    Validate and declare the parameters of one of the graph's nodes.

    :param node: the node, before any of its own parameters is declared.
    :param node_name: its entry in :data:`NODE_PARAMETERS` (the default node name; the node
        may run under another name).
    :param run_keys: the keys of RUN_SCHEMA the node uses.
    :return: the validated values.
    :raises ParameterError: for an unknown override or an invalid node parameter.
    :raises ScenarioError: for an invalid run setting.
    """
    elsewhere: dict[str, list[str]] = {}
    for other, parameters in NODE_PARAMETERS.items():
        if other != node_name:
            for parameter in parameters:
                elsewhere.setdefault(parameter.key, []).append(other)
    values = declare_node_parameters(
        node, NODE_PARAMETERS[node_name], run_keys,
        elsewhere={key: ', '.join(nodes) for key, nodes in elsewhere.items()},
        silent=set(RUN_SCHEMA) | GRAPH_WIDE)
    unused = [key for key in values.unused if key not in GRAPH_WIDE]
    if unused:
        node.get_logger().warning(
            'parameters of other nodes given to this one, ignored: ' + ', '.join(
                f'{key} ({elsewhere[key] and ", ".join(elsewhere[key])})' for key in unused))
    return values


def sim_time_kwargs(kwargs: Mapping[str, Any]) -> dict[str, Any]:
    """
    Return Node keyword arguments with ``use_sim_time`` true unless the caller sets it.

    The graph's nodes follow robot_sim's /clock; constructor overrides take precedence over
    command-line parameters in rclpy, so only an explicit ``parameter_overrides`` entry (tests)
    can turn it off.

    :param kwargs: the keyword arguments given to the node.
    :return: a copy with ``Parameter('use_sim_time', True)`` in front of the overrides.
    """
    overrides = [Parameter('use_sim_time', value=True)]
    overrides += list(kwargs.get('parameter_overrides') or ())
    return {**kwargs, 'parameter_overrides': overrides}


Status = tuple[bytes, str, Mapping[str, Any]]
"""What a node reports: DiagnosticStatus level, summary message, values."""


class DiagnosticsTimer:
    """
    Publish one DiagnosticStatus of a node on ``diagnostics``, periodically on wall time.

    :param node: the publishing node; the status is named ``<fully qualified name>: <role>``.
    :param role: what the status is about.
    :param period_s: wall (steady) time between messages.
    :param status: returns the current (level, message, values).
    :param stamp: returns the header stamp; default the node clock's now.
    :param publisher_options: further keyword arguments of ``create_publisher``.
    """

    def __init__(self, node: Node, role: str, period_s: float, status: Callable[[], Status],
                 *, stamp: Optional[Callable[[], Time]] = None,
                 publisher_options: Optional[Mapping[str, Any]] = None) -> None:
        """Create the publisher and the wall-clock timer."""
        self._node = node
        self._name = f'{node.get_fully_qualified_name()}: {role}'
        self._status = status
        self._stamp = stamp or (lambda: node.get_clock().now().to_msg())
        self.publisher = node.create_publisher(DiagnosticArray, topics.DIAGNOSTICS,
                                               qos.DIAGNOSTICS_QOS,
                                               **dict(publisher_options or {}))
        self.timer = node.create_timer(period_s, self.publish,
                                       clock=Clock(clock_type=ClockType.STEADY_TIME))

    def publish(self) -> None:
        """Publish the current status now (also called by the timer)."""
        level, message, values = self._status()
        self.publisher.publish(diagnostics_msg(self._name, level, message, values,
                                               stamp=self._stamp()))

    def cancel(self) -> None:
        """Stop the periodic messages (publish() still works)."""
        self.timer.cancel()


ACK_POLL_S = 0.01
"""How long :func:`wait_for_acknowledgements` waits for one publisher before the next (s)."""


def wait_for_acknowledgements(publishers: Sequence[Publisher], timeout_s: float,
                              poll_s: float = ACK_POLL_S) -> list[str]:
    """
    Wait until the readers of every publisher acknowledged what it sent, all under one deadline.

    ``Publisher.wait_for_all_acked`` waits for one publisher, so waiting for several in turn
    adds up their timeouts. A reliable reader acknowledges when the writer's next heartbeat
    reaches it (Fast DDS: every 3 s by default), so running out of time is common and does
    not by itself mean that a sample was lost. This polls the publishers not yet acknowledged
    in turn, ``poll_s`` each, until all are or ``timeout_s`` has passed.

    :param publishers: the publishers.
    :param timeout_s: the deadline, s from now.
    :param poll_s: the wait for one publisher per turn, s.
    :return: the topics of the publishers still not acknowledged (empty when all were).
    """
    deadline = time.monotonic() + timeout_s
    wait = Duration(nanoseconds=int(poll_s * 1e9))
    pending = list(publishers)
    while pending:
        pending = [publisher for publisher in pending if not publisher.wait_for_all_acked(wait)]
        if time.monotonic() >= deadline:
            break
    return [publisher.topic_name for publisher in pending]
