"""
The root of every refusal the core raises.

Each subpackage of :mod:`sr4c_contour.core` has one error class derived from
:class:`Sr4cError` (``GeometryError``, ``RobotError``, ``ControlError``, ``SimError``,
``ExperimentError``), and the specific errors derive from those. :class:`Sr4cError` is a
:class:`ValueError`, so callers that catch bad input as ``ValueError`` keep working, while a
node can catch ``Sr4cError`` alone: a refusal of the package is reported and counted, a bug in
numpy, scipy or Pinocchio stays a crash.
"""

from typing import Any

import numpy as np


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


def format_value(value: Any) -> str:
    """
    Write a value plainly for an error or log message.

    numpy scalars print as the numbers they hold (``nan``, ``0.25``, ``3``), not as their repr
    (``np.float64(nan)``); strings are quoted; sequences and arrays are written element by
    element.

    :param value: the value to show.
    :return: the text.
    """
    if isinstance(value, np.ndarray):
        return format_value(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, str):
        return repr(value)
    if isinstance(value, (list, tuple)):
        return '[' + ', '.join(format_value(v) for v in value) + ']'
    if isinstance(value, dict):
        return '{' + ', '.join(f'{format_value(k)}: {format_value(v)}'
                               for k, v in value.items()) + '}'
    return str(value)
