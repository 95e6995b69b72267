"""
Numpy <-> ROS message helpers for the topic contract, with strict validation of what comes in.

This package is the only place where sr4c_contour builds or parses a message: nodes, analysis
and tests use its builders (which can refill one message object per cycle, checking everything
before the message is touched) and its parsers. Everything is SI (m, rad, s, N m). Incoming
messages are checked for the contract's names, lengths and finite values; a violation raises
:class:`MessageError` naming the field, the joint and what was expected. Times are exact
integers of nanoseconds (float seconds from a parameter are rounded to the nearest one by
:func:`ns_from_sec`). One module per message family:

- :mod:`.base`: times, ``rosgraph_msgs/Clock``, the shared checks and :class:`MessageError`;
- :mod:`.joint_state`: ``sensor_msgs/JointState`` (states and torque commands);
- :mod:`.cdr`: the per-step JointStates, ``/clock`` and error vectors read or written as
  serialized CDR bytes (the same wire as the typed messages, without the Python objects);
- :mod:`.origin`: who sent a torque command and for which run (its ``header.frame_id``);
- :mod:`.setpoint`: ``trajectory_msgs/JointTrajectory`` (setpoint and setpoint windows);
- :mod:`.geometry`: ``geometry_msgs/Vector3Stamped`` and ``nav_msgs/Path``;
- :mod:`.diagnostics`: ``diagnostic_msgs/DiagnosticArray``;
- :mod:`.markers`: ``visualization_msgs/MarkerArray`` (contour trace and path markers);
- :mod:`.text`: the YAML of ``path_definition`` and ``experiment_config``, ``robot_description``,
  ``trajectory_done``.

Import the names from here (``from sr4c_contour.ros.conversions import joint_state_msg``).
"""

from sr4c_contour.ros.conversions.base import (  # noqa: F401
    clock_msg, MessageError, ns_from_sec, ns_from_time, NS_PER_S, Stamp, time_from_ns)
from sr4c_contour.ros.conversions.cdr import (  # noqa: F401
    clock_cdr, clock_ns_from_cdr, JointStateCdrReader, JointStateCdrWriter,
    Vector3StampedCdrWriter)
from sr4c_contour.ros.conversions.diagnostics import (  # noqa: F401
    diagnostics_msg, diagnostics_values, HARDWARE_ID)
from sr4c_contour.ros.conversions.geometry import (  # noqa: F401
    path_msg, points_from_path, vector3_from_msg, vector3_stamped)
from sr4c_contour.ros.conversions.joint_state import (  # noqa: F401
    arrays_from_joint_state, command_rejection, CommandRejection, effort_from_command,
    joint_state_msg, JointStateArrays)
from sr4c_contour.ros.conversions.markers import (  # noqa: F401
    ERROR_COLOR_ANCHORS, error_colors, EXACT_RGBA, FOOT_RGBA, MarkerInputError, nice_full_scale,
    path_marker_array, PATH_RGBA, trace_marker_array, UM_PER_M)
from sr4c_contour.ros.conversions.origin import Origin, origin_text, parse_origin  # noqa: F401
from sr4c_contour.ros.conversions.setpoint import (  # noqa: F401
    setpoint_from_msg, setpoint_msg, setpoint_window_msg, SetpointArrays, SetpointWindowArrays,
    SetpointWindowWriter, window_from_msg, WINDOW_ROW_SIZE)
from sr4c_contour.ros.conversions.text import (  # noqa: F401
    DefinitionRoundTripError, done_msg, experiment_config_msg, experiment_config_yaml,
    parse_experiment_config, parse_path_definition, path_definition_msg, path_definition_yaml,
    robot_description_msg)
