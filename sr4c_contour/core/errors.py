"""
The root of every refusal the core raises.

Each subpackage of :mod:`sr4c_contour.core` has one error class derived from
:class:`Sr4cError` (``GeometryError``, ``RobotError``, ``ControlError``, ``SimError``,
``ExperimentError``), and the specific errors derive from those. :class:`Sr4cError` is a
:class:`ValueError`, so callers that catch bad input as ``ValueError`` keep working, while a
node can catch ``Sr4cError`` alone: a refusal of the package is reported and counted, a bug in
numpy, scipy or Pinocchio stays a crash.
"""


class Sr4cError(ValueError):
    """Bad input or a state the package refuses: the message names the value and the rule."""


class GeometryError(Sr4cError):
    """A curve, projection, time law or local frame cannot be built or evaluated."""


class RobotError(Sr4cError):
    """The robot model, inverse kinematics or a path's feasibility check refused its input."""


class ControlError(Sr4cError):
    """A controller, its gains or its estimator refused its input."""


class SimError(Sr4cError):
    """The simulated plant refused its configuration or input, or cannot continue."""


class ExperimentError(Sr4cError):
    """A scenario, run configuration, run record or metric refused its input."""
