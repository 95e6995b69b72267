"""Times (integer nanoseconds), the Clock message, and the checks every conversion shares."""

from fractions import Fraction
from typing import Optional, Sequence, Union

from builtin_interfaces.msg import Time
import numpy as np
from rosgraph_msgs.msg import Clock
from sr4c_contour.core.checks import labelled_non_finite
from sr4c_contour.core.errors import format_value
from sr4c_contour.ros.errors import MessageError


NS_PER_S = 1_000_000_000
_MAX_TIME_NS = (2**31 - 1) * NS_PER_S + NS_PER_S - 1  # builtin_interfaces/Time.sec is int32

Stamp = Union[Time, int]
"""A stamp argument: a builtin_interfaces/Time or an integer number of nanoseconds."""


# ---------------------------------------------------------------------------------------------
# time
# ---------------------------------------------------------------------------------------------

def time_from_ns(ns: int) -> Time:
    """
    Convert integer nanoseconds to builtin_interfaces/Time, exactly.

    :param ns: nanoseconds since the clock's epoch, 0 <= ns < 2**31 s.
    :return: the Time message.
    :raises MessageError: if ns is not an integer or out of range.
    """
    if isinstance(ns, bool) or not isinstance(ns, (int, np.integer)):
        raise MessageError(f'time in ns must be an integer, got {format_value(ns)} '
                           f'({type(ns).__name__})')
    ns = int(ns)
    if not 0 <= ns <= _MAX_TIME_NS:
        raise MessageError(f'time {ns} ns is outside builtin_interfaces/Time, expected '
                           f'0 <= ns <= {_MAX_TIME_NS}')
    sec, nanosec = divmod(ns, NS_PER_S)
    return Time(sec=sec, nanosec=nanosec)


def ns_from_time(stamp: Time) -> int:
    """
    Convert builtin_interfaces/Time (or anything with sec and nanosec) to integer nanoseconds.

    :param stamp: the Time; also accepts the equivalent classes of rosbags and mcap_ros2.
    :return: nanoseconds.
    :raises MessageError: if nanosec is not in [0, 1e9).
    """
    sec, nanosec = int(stamp.sec), int(stamp.nanosec)
    if not 0 <= nanosec < NS_PER_S:
        raise MessageError(f'Time.nanosec = {nanosec} is not in [0, {NS_PER_S})')
    return sec * NS_PER_S + nanosec


def ns_from_sec(seconds: float) -> int:
    """
    Round float seconds to the nearest integer nanosecond, without intermediate float error.

    :param seconds: finite time in seconds.
    :return: nanoseconds (ties round to even).
    :raises MessageError: if seconds is not finite.
    """
    if not np.isfinite(seconds):
        raise MessageError(f'time {format_value(seconds)} s is not finite')
    return round(Fraction(float(seconds)) * NS_PER_S)


def _stamp(stamp: Stamp) -> Time:
    if isinstance(stamp, Time):
        return stamp
    return time_from_ns(stamp)


def clock_msg(stamp: Stamp, *, msg: Optional[Clock] = None) -> Clock:
    """
    Build a rosgraph_msgs/Clock (or refill ``msg``).

    :param stamp: the simulation time, Time or integer ns.
    :param msg: a message to refill instead of creating one (untouched if the call fails).
    :return: the Clock message.
    :raises MessageError: if the stamp is invalid.
    """
    time = _stamp(stamp)
    msg = Clock() if msg is None else msg
    msg.clock = time
    return msg


# ---------------------------------------------------------------------------------------------
# arrays
# ---------------------------------------------------------------------------------------------

def _finite_vector(what: str, values, length: Optional[int] = None,
                   labels: Optional[Sequence[str]] = None) -> np.ndarray:
    """Return values as a float64 1-D array after checking its length and finiteness."""
    try:
        array = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise MessageError(f'{what} is not numeric: {error}') from None
    if array.ndim != 1:
        raise MessageError(f'{what} must be 1-D, got shape {array.shape}')
    if length is not None and array.shape[0] != length:
        raise MessageError(f'{what} has {array.shape[0]} values, expected {length}')
    bad = labelled_non_finite(array, labels)
    if bad:
        raise MessageError(f'{what} is not finite at {bad}')
    return array


_CHECKED_NAMES: set[tuple[str, ...]] = set()
"""Tuples of names that passed _check_names (a node refills its messages with one of them)."""


def _check_names(what: str, names: Sequence[str]) -> tuple[str, ...]:
    if type(names) is tuple and names in _CHECKED_NAMES:
        return names  # a refill with the names checked before: no copies, no loop
    names = tuple(str(n) for n in names)
    seen: set[str] = set()
    for name in names:
        if name in seen:
            raise MessageError(f'{what} has the duplicate name {name!r}')
        seen.add(name)
    if len(_CHECKED_NAMES) < 64:  # bounded: names from incoming messages vary
        _CHECKED_NAMES.add(names)
    return names
