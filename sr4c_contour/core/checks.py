"""
The input checks of arrays and numbers, one home for the package: one wording per rule.

Every check takes the error class to raise, so a refusal stays the kind of its caller's
subpackage (``ControllerInputError``, ``PlantConfigError``, ``MessageError``, ...), and names
the value and what was expected. The checks on the control loop's path cost as little as
possible when the input is good (:func:`finite_array`, :func:`finite_scalar`,
:func:`all_finite`); a compiled step checks inside its kernel instead.
"""

import math
from numbers import Real
from typing import Any, Optional, Sequence

import numpy as np

from sr4c_contour.core.errors import format_value, Sr4cError

ErrorType = type[Sr4cError]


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


def first_non_finite(array: np.ndarray) -> Optional[int]:
    """
    Return the flat index of the first entry that is NaN or infinite.

    :param array: a float array.
    :return: the index, or None when every entry is finite.
    """
    if all_finite(array):
        return None
    return int(np.flatnonzero(~np.isfinite(array.ravel()))[0])


def finite_array(value: Any, shape: tuple[int, ...], name: str, error: ErrorType) -> np.ndarray:
    """
    Return ``value`` as a finite float array of the given shape.

    :param value: array-like.
    :param shape: expected shape.
    :param name: name used in the error message.
    :param error: the error class to raise.
    :return: a float64 array (a copy when a conversion was needed).
    :raises error: on a wrong shape or a non-finite entry.
    """
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as cause:
        raise error(f'{name} must be a numeric array of shape {shape}, got {value!r}') from cause
    if array.shape != shape:
        raise error(f'{name} must have shape {shape}, got shape {array.shape}')
    if not all_finite(array):
        raise error(f'{name} has non-finite entries: {array.tolist()}')
    return array


def frozen_array(value: Any, shape: tuple[int, ...], name: str, error: ErrorType) -> np.ndarray:
    """
    Return a validated read-only copy of ``value`` (:func:`finite_array`).

    :param value: array-like.
    :param shape: expected shape.
    :param name: name used in the error message.
    :param error: the error class to raise.
    :return: a new read-only float64 array.
    """
    array = np.array(finite_array(value, shape, name, error), dtype=float)
    array.setflags(write=False)
    return array


def finite_scalar(value: Any, name: str, error: ErrorType) -> float:
    """
    Return ``value`` as a finite float.

    :param value: a real number.
    :param name: name used in the error message.
    :param error: the error class to raise.
    :return: the float.
    :raises error: for a bool, a non-number or a NaN or infinity.
    """
    if type(value) is float and math.isfinite(value):
        return value  # the common case, without the abstract-class check of Real
    if isinstance(value, bool) or not isinstance(value, Real) or not math.isfinite(value):
        raise error(f'{name} must be a finite number, got {value!r}')
    return float(value)


def number(value: Any, name: str, error: ErrorType, minimum: float = -math.inf,
           maximum: float = math.inf, strictly_positive: bool = False) -> float:
    """
    Return a finite number within ``[minimum, maximum]`` (``(minimum, maximum]`` if strict).

    :param value: the number.
    :param name: name used in the error message.
    :param error: the error class to raise.
    :param minimum: lower bound.
    :param maximum: upper bound.
    :param strictly_positive: exclude the lower bound.
    :return: the float.
    :raises error: naming the value and the interval.
    """
    if isinstance(value, bool) or not isinstance(value, Real):
        raise error(f'{name} must be a number, got {value!r}')
    value = float(value)
    low_ok = value > minimum if strictly_positive else value >= minimum
    if not (math.isfinite(value) and low_ok and value <= maximum):
        bracket = '(' if strictly_positive else '['
        raise error(f'{name} = {value!r} is outside {bracket}{minimum}, {maximum}]')
    return value


def integer(value: Any, name: str, error: ErrorType, minimum: int, maximum: int) -> int:
    """
    Return an integer within ``[minimum, maximum]``.

    :param value: the integer (numpy integers too; not a bool).
    :param name: name used in the error message.
    :param error: the error class to raise.
    :param minimum: lower bound.
    :param maximum: upper bound.
    :return: the int.
    :raises error: naming the value and the interval.
    """
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise error(f'{name} must be an integer, got {value!r}')
    if not minimum <= value <= maximum:
        raise error(f'{name} = {value} is outside [{minimum}, {maximum}]')
    return int(value)


def vector(value: Any, name: str, error: ErrorType, length: Optional[int] = None,
           minimum: float = 0.0, strictly_positive: bool = False) -> tuple[float, ...]:
    """
    Return a vector of finite numbers at or above a bound (one entry per joint, say).

    :param value: a sequence of numbers.
    :param name: name used in the error message.
    :param error: the error class to raise.
    :param length: the number of entries expected (None: any, at least one).
    :param minimum: lower bound of every entry.
    :param strictly_positive: exclude the bound.
    :return: the entries as a tuple of floats.
    :raises error: naming the vector, what was expected and the values given.
    """
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as cause:
        raise error(f'{name} must be {length or "a list of"} numbers, got {value!r}') from cause
    if array.ndim != 1 or not array.size or (length is not None and array.shape != (length,)):
        raise error(f'{name} must have {length or "one or more"} entries, got shape '
                    f'{array.shape}')
    bad = ~np.isfinite(array) | (array <= minimum if strictly_positive else array < minimum)
    if bad.any():
        relation = '>' if strictly_positive else '>='
        raise error(f'{name} must be {array.size} finite numbers {relation} {minimum:g}, got '
                    f'{format_value(array)}')
    return tuple(float(x) for x in array)


def labelled_non_finite(array: np.ndarray, labels: Optional[Sequence[str]] = None) -> str:
    """
    Name the first entry of an array that is not finite (for a message), or ''.

    :param array: a 1-D float array.
    :param labels: names of the entries (e.g. joint names); default ``index i``.
    :return: ``'<label>: <value>'``, or '' when every entry is finite.
    """
    index = first_non_finite(array)
    if index is None:
        return ''
    label = labels[index] if labels is not None and index < len(labels) else f'index {index}'
    return f'{label}: {format_value(array.ravel()[index])}'
