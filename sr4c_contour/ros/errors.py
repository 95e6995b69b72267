"""
Every refusal of the ROS layer and the nodes: one root, :class:`RosError`, under Sr4cError.

A node's ``main`` (:func:`sr4c_contour.ros.node_main.run_node`) reports a
:class:`~sr4c_contour.core.errors.Sr4cError` raised while it starts as one FATAL line and exit
code 2; at run time a node counts and reports it (a message it rejects), never crashes on it.
"""

from sr4c_contour.core.errors import Sr4cError


class RosError(Sr4cError):
    """A message, parameter, topic or set-up that the ROS layer refuses; names the value."""


class MessageError(RosError):
    """A message, or an array meant for one, that does not satisfy the topic contract."""


class MarkerInputError(MessageError):
    """Marker input of the wrong shape, non-finite, or a scale that is not positive."""


class DefinitionRoundTripError(MessageError):
    """The YAML of a path definition does not read back to exactly the same values."""


class ParameterError(RosError):
    """A node parameter or parameter override is refused; the message names key and value."""


class SimConfigError(ParameterError):
    """robot_sim's parameters do not fit together; the message names them and the rule."""


class WindowParameterError(ParameterError):
    """setpoint_horizon_steps and setpoint_refill_steps do not fit together."""


class BagPathError(ParameterError):
    """The bag_path parameter names something the logger must not write into."""


class LoggerConfigError(ParameterError):
    """An invalid topics list or other logger parameter."""


class UnknownTopicError(RosError):
    """A topic name that is not part of the contract."""


class UnknownQosError(RosError):
    """A QoS profile name that is not defined here."""


class ExecutorChoiceError(RosError):
    """SR4C_EXECUTOR (or the executor argument) names no known executor."""


class BagWriterError(RosError, RuntimeError):
    """The installed rosbags does not have the MCAP writer internals this writer relies on."""
