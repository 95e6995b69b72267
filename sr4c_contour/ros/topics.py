"""
The topic contract of sr4c_contour: every topic, its type, publisher, QoS, rate, frame, units.

Names are relative (they resolve under the node namespace, so namespaces and remaps work) except
``/clock``. QoS profile names refer to :mod:`sr4c_contour.ros.qos`. ``TOPICS`` below is the
machine-readable form of this list; tests and the README are generated from it.

``/clock`` -- rosgraph_msgs/msg/Clock
    publisher robot_sim; QoS STATE_QOS; once per simulation (control) step; no frame; s.
    Simulation time; every node runs with ``use_sim_time`` and follows it.
``joint_states`` -- sensor_msgs/msg/JointState
    publisher robot_sim; QoS STATE_QOS; once per control step; joint space; rad.
    Measured joint positions (encoder-quantised, noisy) for joint_1..joint_6, header.stamp = sim
    time of the sample; velocity and effort empty (the controller estimates velocity).
``sim/true_joint_states`` -- sensor_msgs/msg/JointState
    publisher robot_sim; QoS STATE_QOS; once per control step; joint space; rad, rad/s, N m.
    Simulator truth: q, v and the applied effort, for analysis only (no controller reads it).
``setpoint`` -- trajectory_msgs/msg/JointTrajectory
    publisher trajectory; QoS WINDOW_QOS; one window per ``setpoint_refill_steps`` control
    steps, published ahead; base_link; m, m/s, m/s^2.
    A window of setpoints for consecutive control steps, joint_names ['tcp_x', 'tcp_y',
    'tcp_z', 'path_u']: per point, positions = desired TCP position (m) and path parameter u;
    velocities m/s and du/dt (1/s); accelerations m/s^2 and d2u/dt2 (1/s^2); effort empty.
    Point i is the setpoint of sim time header.stamp + points[i].time_from_start (integer ns;
    the trajectory node puts every point on the control grid, t_k = k / control_hz, and
    header.stamp at the first point's t_k). The node keeps its windows ``setpoint_horizon_steps``
    ahead of /clock; the controller buffers them and samples at each joint state's stamp
    (between points: quintic through both points). A one-point message is a window of one.
``path`` -- nav_msgs/msg/Path
    publisher trajectory; QoS LATCHED_QOS; once at start-up; base_link; m.
    The commanded path sampled for RViz (orientations identity).
``path_definition`` -- std_msgs/msg/String
    publisher trajectory; QoS LATCHED_QOS; once at start-up; base_link; m.
    YAML of the path definition (NURBS: degree, knots, weights, control points in m; or the
    quintic variant and its via points), so that a bag alone defines the path.
``experiment_config`` -- std_msgs/msg/String
    publisher trajectory (or the launcher script); QoS LATCHED_QOS; once at start-up; no frame;
    SI units as written in the scenario. YAML of the scenario.
``trajectory_done`` -- std_msgs/msg/Bool
    publisher trajectory; QoS LATCHED_QOS; on change; no frame; no unit.
    True once the time law has finished.
``joint_effort_command`` -- sensor_msgs/msg/JointState
    publisher controller; QoS COMMAND_QOS; once per control step; joint space; N m.
    Effort for joint_1..joint_6 (position and velocity empty); header.stamp = sim time of the
    joint_states sample it answers (the simulator matches on it in lockstep).
``tracking_error`` -- geometry_msgs/msg/Vector3Stamped
    publisher controller; QoS STATE_QOS; once per control step (the controller's
    ``tracking_error_every_steps``: every N-th step, 0 = never); base_link; m.
    e = X - X_d, measured minus desired TCP position. For viewers: analysis takes the
    tracking error from the truth and the setpoints.
``contour_error_local`` -- geometry_msgs/msg/Vector3Stamped
    publisher controller; QoS STATE_QOS; once per control step; local_task_frame; m.
    eps = T e in the local task frame: x = eps_b (binormal), y = eps_n (normal),
    z = eps_t (tangential).
``robot_description`` -- std_msgs/msg/String
    publisher robot_sim; QoS LATCHED_QOS; once at start-up; no frame; m, kg (URDF).
    The URDF of the simulated arm, identical to ``config/sr4c.urdf``, on the topic RViz's
    RobotModel display and Foxglove read (robot_state_publisher offers the same topic).
``diagnostics`` -- diagnostic_msgs/msg/DiagnosticArray
    publisher every node; QoS DIAGNOSTICS_QOS; about 1 Hz (wall time); no frame; counts.
    Counters: rejected commands, missed deadlines, timeouts, stale states, messages recorded.
"""

from dataclasses import dataclass
import importlib

from sr4c_contour.ros.errors import UnknownTopicError
from sr4c_contour.ros.qos import QosName

CLOCK = '/clock'
JOINT_STATES = 'joint_states'
TRUE_JOINT_STATES = 'sim/true_joint_states'
SETPOINT = 'setpoint'
PATH = 'path'
PATH_DEFINITION = 'path_definition'
EXPERIMENT_CONFIG = 'experiment_config'
TRAJECTORY_DONE = 'trajectory_done'
JOINT_EFFORT_COMMAND = 'joint_effort_command'
TRACKING_ERROR = 'tracking_error'
CONTOUR_ERROR_LOCAL = 'contour_error_local'
DIAGNOSTICS = 'diagnostics'
ROBOT_DESCRIPTION = 'robot_description'

JOINT_NAMES = ('joint_1', 'joint_2', 'joint_3', 'joint_4', 'joint_5', 'joint_6')
SETPOINT_NAMES = ('tcp_x', 'tcp_y', 'tcp_z', 'path_u')
BASE_FRAME = 'base_link'
LOCAL_TASK_FRAME = 'local_task_frame'


@dataclass(frozen=True)
class TopicSpec:
    """
    One row of the topic contract.

    :param name: topic name, relative unless it starts with '/'.
    :param msgtype: ROS 2 type string, e.g. 'sensor_msgs/msg/JointState'.
    :param publisher: the node (or nodes) that publish it.
    :param qos: the profile (:class:`~sr4c_contour.ros.qos.QosName`).
    :param rate: when it is published.
    :param frame: coordinate frame of the data ('' when not spatial).
    :param units: units of the numerical fields.
    :param description: what it carries.
    """

    name: str
    msgtype: str
    publisher: str
    qos: QosName
    rate: str
    frame: str
    units: str
    description: str

    @property
    def latched(self) -> bool:
        """Tell whether the topic is transient_local (late subscribers get the last samples)."""
        return self.qos.latched


_Q = QosName
_STEP = 'every control step'
TOPICS: tuple[TopicSpec, ...] = (
    TopicSpec(CLOCK, 'rosgraph_msgs/msg/Clock', 'robot_sim', _Q.STATE,
              'every rates.clock_period_steps control steps (default 1: every step)', '', 's',
              'simulation time'),
    TopicSpec(JOINT_STATES, 'sensor_msgs/msg/JointState', 'robot_sim', _Q.STATE, _STEP,
              'joint space', 'rad',
              'measured joint positions (quantised, noisy), stamp = sim time of the sample, '
              'velocity empty'),
    TopicSpec(TRUE_JOINT_STATES, 'sensor_msgs/msg/JointState', 'robot_sim', _Q.STATE, _STEP,
              'joint space', 'rad, rad/s, N m',
              'simulator truth q, v, applied effort; for analysis only'),
    TopicSpec(SETPOINT, 'trajectory_msgs/msg/JointTrajectory', 'trajectory', _Q.WINDOW,
              'one window per setpoint_refill_steps steps, ahead', BASE_FRAME,
              'm, m/s, m/s^2; u, 1/s, 1/s^2',
              'window of setpoints ahead, joint_names tcp_x, tcp_y, tcp_z, path_u; point i is '
              'for header.stamp + time_from_start (on the control grid)'),
    TopicSpec(PATH, 'nav_msgs/msg/Path', 'trajectory', _Q.LATCHED, 'once', BASE_FRAME, 'm',
              'the path sampled for RViz'),
    TopicSpec(PATH_DEFINITION, 'std_msgs/msg/String', 'trajectory', _Q.LATCHED, 'once',
              BASE_FRAME, 'm', 'YAML path definition (NURBS or quintic), defines the path'),
    TopicSpec(EXPERIMENT_CONFIG, 'std_msgs/msg/String', 'trajectory or launcher', _Q.LATCHED,
              'once', '', 'SI', 'YAML of the scenario'),
    TopicSpec(TRAJECTORY_DONE, 'std_msgs/msg/Bool', 'trajectory', _Q.LATCHED, 'on change', '',
              '', 'true when the time law has finished'),
    TopicSpec(JOINT_EFFORT_COMMAND, 'sensor_msgs/msg/JointState', 'controller', _Q.COMMAND,
              _STEP, 'joint space', 'N m',
              'joint efforts, stamp = stamp of the joint_states sample answered (lockstep)'),
    TopicSpec(TRACKING_ERROR, 'geometry_msgs/msg/Vector3Stamped', 'controller', _Q.STATE,
              'every control step (every N-th: tracking_error_every_steps)', BASE_FRAME, 'm',
              'e = X - X_d; for viewers (analysis uses the truth)'),
    TopicSpec(CONTOUR_ERROR_LOCAL, 'geometry_msgs/msg/Vector3Stamped', 'controller',
              _Q.STATE, _STEP, LOCAL_TASK_FRAME, 'm',
              'eps in the local task frame: x = eps_b, y = eps_n, z = eps_t'),
    TopicSpec(ROBOT_DESCRIPTION, 'std_msgs/msg/String', 'robot_sim', _Q.LATCHED, 'once', '',
              'm, kg (URDF)', 'the URDF of the simulated arm, identical to config/sr4c.urdf'),
    TopicSpec(DIAGNOSTICS, 'diagnostic_msgs/msg/DiagnosticArray', 'every node',
              _Q.DIAGNOSTICS, 'about 1 Hz wall time', '', 'counts',
              'counters: rejected commands, missed deadlines, timeouts, stale states, '
              'messages recorded'),
)

TOPIC_NAMES: tuple[str, ...] = tuple(spec.name for spec in TOPICS)
_BY_NAME = {spec.name: spec for spec in TOPICS}


def topic_spec(name: str) -> TopicSpec:
    """
    Look up a contract topic by its (unresolved) name.

    :param name: the name as in the contract, e.g. 'joint_states' or '/clock'.
    :return: its row of :data:`TOPICS`.
    :raises UnknownTopicError: if the name is not in the contract.
    """
    try:
        return _BY_NAME[name]
    except KeyError:
        raise UnknownTopicError(
            f'topic {name!r} is not in the sr4c_contour contract; expected one of '
            f'{", ".join(TOPIC_NAMES)}') from None


def message_class(msgtype: str) -> type:
    """
    Import the Python message class for a ROS 2 type string.

    :param msgtype: 'package/msg/Type', e.g. 'sensor_msgs/msg/JointState'.
    :return: the generated message class.
    :raises UnknownTopicError: if the string is malformed or the type cannot be imported.
    """
    parts = msgtype.split('/')
    if len(parts) != 3 or parts[1] != 'msg' or not all(parts):
        raise UnknownTopicError(f'message type {msgtype!r} is not of the form package/msg/Type')
    try:
        return getattr(importlib.import_module(f'{parts[0]}.msg'), parts[2])
    except (ImportError, AttributeError) as error:
        raise UnknownTopicError(f'message type {msgtype!r} cannot be imported: {error}') from None


def markdown_table() -> str:
    """
    Render the contract as a Markdown table (for the README).

    :return: the table, one row per topic, with a trailing newline.
    """
    header = ('topic', 'type', 'publisher', 'QoS', 'rate', 'frame', 'units', 'description')
    lines = ['| ' + ' | '.join(header) + ' |', '|' + ' --- |' * len(header)]
    for spec in TOPICS:
        cells = (f'`{spec.name}`', f'`{spec.msgtype}`', spec.publisher, spec.qos, spec.rate,
                 spec.frame or '-', spec.units or '-', spec.description)
        lines.append('| ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines) + '\n'
