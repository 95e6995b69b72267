"""
Input checks shared by the control code: arrays, scalars, rotations, gains; the control errors.

Every check raises a :class:`ControlError` subclass whose message names the value and what was
expected, and costs as little as possible on the happy path (the loop calls them every step).
"""

import math
from numbers import Real
from typing import Any

import numpy as np

from sr4c_contour.core.errors import ControlError


class ControllerInputError(ControlError):
    """A controller was given a state or a setpoint of the wrong shape or with NaN/inf."""


class GainError(ControlError):
    """A gain is missing, not a finite number, or outside its allowed range."""


class ControllerNameError(ControlError):
    """:func:`build_controller` was asked for a controller that does not exist."""


def as_array(value: Any, shape: tuple[int, ...], name: str) -> np.ndarray:
    """
    Return ``value`` as a finite float array of the given shape.

    :param value: array-like.
    :param shape: expected shape.
    :param name: name used in the error message.
    :return: a float64 array (a copy when a conversion was needed).
    :raises ControllerInputError: on a wrong shape or a non-finite entry.
    """
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as error:
        raise ControllerInputError(f'{name} must be a numeric array of shape {shape}, '
                                   f'got {value!r}') from error
    if array.shape != shape:
        raise ControllerInputError(f'{name} must have shape {shape}, got shape {array.shape}')
    if not all_finite(array):
        raise ControllerInputError(f'{name} has non-finite entries: {array.tolist()}')
    return array


def all_finite(array: np.ndarray) -> bool:
    """
    Tell whether every entry is finite (on Python floats: cheaper than numpy for a few).

    A sum with an inf or a NaN in it is not finite, so a finite sum settles it at once; only
    a sum that is not finite (a non-finite entry, or finite ones that overflow) looks at each.

    :param array: a float array.
    :return: False when an entry is NaN or infinite.
    """
    values = array.ravel().tolist()
    return math.isfinite(sum(values)) or all(map(math.isfinite, values))


def frozen_array(value: Any, shape: tuple[int, ...], name: str) -> np.ndarray:
    """Return a validated read-only copy of ``value``."""
    array = np.array(as_array(value, shape, name), dtype=float)
    array.setflags(write=False)
    return array


def as_scalar(value: Any, name: str) -> float:
    """Return ``value`` as a finite float or raise :class:`ControllerInputError`."""
    if type(value) is float and math.isfinite(value):
        return value  # the common case, without the abstract-class check of Real
    if isinstance(value, bool) or not isinstance(value, Real) or not math.isfinite(value):
        raise ControllerInputError(f'{name} must be a finite number, got {value!r}')
    return float(value)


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
