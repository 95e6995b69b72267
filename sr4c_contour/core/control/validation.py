"""
The control errors, and the input checks of :mod:`sr4c_contour.core.checks` raising them.

Every check raises a :class:`ControlError` subclass whose message names the value and what was
expected, and costs as little as possible on the happy path (the loop calls them every step).
"""

import math
from numbers import Real
from typing import Any

import numpy as np

from sr4c_contour.core import checks
from sr4c_contour.core.checks import finite_array, finite_scalar
from sr4c_contour.core.errors import ControlError


class ControllerInputError(ControlError):
    """A controller was given a state or a setpoint of the wrong shape or with NaN/inf."""


class GainError(ControlError):
    """A gain is missing, not a finite number, or outside its allowed range."""


class ControllerNameError(ControlError):
    """:func:`build_controller` was asked for a controller that does not exist."""


def as_array(value: Any, shape: tuple[int, ...], name: str) -> np.ndarray:
    """
    Return ``value`` as a finite float array of the given shape (:func:`core.checks.finite_array`).

    :param value: array-like.
    :param shape: expected shape.
    :param name: name used in the error message.
    :return: a float64 array (a copy when a conversion was needed).
    :raises ControllerInputError: on a wrong shape or a non-finite entry.
    """
    return finite_array(value, shape, name, ControllerInputError)


def frozen_array(value: Any, shape: tuple[int, ...], name: str) -> np.ndarray:
    """Return a validated read-only copy of ``value`` (ControllerInputError otherwise)."""
    return checks.frozen_array(value, shape, name, ControllerInputError)


def as_scalar(value: Any, name: str) -> float:
    """Return ``value`` as a finite float or raise :class:`ControllerInputError`."""
    if type(value) is float and math.isfinite(value):
        return value  # the common case, without a call
    return finite_scalar(value, name, ControllerInputError)


def check_gain(name: str, value: Any, low: float, high: float, unit: str = '') -> float:
    """
    Validate one scalar gain against its closed range.

    :param name: gain name used in the message.
    :param value: the gain.
    :param low: smallest allowed value.
    :param high: largest allowed value.
    :param unit: unit for the message.
    :return: the gain as a float.
    :raises GainError: when it is not a finite number in [low, high].
    """
    suffix = f' {unit}' if unit else ''
    if isinstance(value, bool) or not isinstance(value, Real) or not math.isfinite(value):
        raise GainError(f'{name} must be a finite number in [{low:g}, {high:g}]{suffix}, '
                        f'got {value!r}')
    if not low <= value <= high:
        raise GainError(f'{name} = {value!r}{suffix} is outside the allowed range '
                        f'[{low:g}, {high:g}]{suffix}')
    return float(value)


def omega_of(bandwidth_hz: float) -> float:
    """Return the angular frequency 2 pi f in rad/s of a bandwidth in Hz."""
    return 2.0 * math.pi * bandwidth_hz
