"""
The control-step grid: step k happens at t_k = k / control_hz, in one arithmetic for everyone.

The simulator stamps step k with :func:`step_stamp_ns` (integer nanoseconds, exact rational
rounding, no drift); whoever receives a stamp maps it back to k with :func:`step_index`; and the
float time at which the setpoint and the controller are evaluated is :func:`step_time_s`, the
same correctly rounded product ``k * period`` that :func:`step_times_s` (``np.arange(n) *
period``) gives the offline loop. The node graph and the offline experiment compute the same
numbers because they take all three from here.
"""

import numpy as np

NS_PER_S = 1_000_000_000
STEP_GRID_TOLERANCE_NS = 1000
"""Largest distance (ns) of a stamp from k / control_hz for it to count as control step k."""


def step_stamp_ns(k: int, control_hz: int) -> int:
    """
    Return t_k = k / control_hz in integer nanoseconds, rounded to the nearest ns.

    Exact rational arithmetic: no drift over a long run, and equal to ``k * period_ns`` for
    every rate that divides 1 GHz.

    :param k: step index, >= 0.
    :param control_hz: control rate, Hz.
    :return: nanoseconds.
    """
    return (2 * int(k) * NS_PER_S + int(control_hz)) // (2 * int(control_hz))


def step_time_s(k: int, period_s: float) -> float:
    """
    Return the time of control step k exactly as the offline loop computes it.

    The offline loop uses ``np.arange(n) * period`` (:func:`step_times_s`): one correctly
    rounded float64 product of k and the period, which ``float(k) * period_s`` reproduces bit
    for bit (k < 2**53 converts exactly). Anything else (summing periods, ``k / control_hz``,
    ``ns * 1e-9``) differs from it in the last bit for some k.

    :param k: step index.
    :param period_s: control period (``RunConfig.control_period_s``), s.
    :return: t_k, s.
    """
    return float(k) * period_s


def step_times_s(n: int, period_s: float) -> np.ndarray:
    """
    Return t_0 .. t_{n-1} of the offline loop; element k equals :func:`step_time_s` (k).

    :param n: number of steps.
    :param period_s: control period, s.
    :return: (n,) float64, s.
    """
    return np.arange(n) * period_s


def step_index(t_ns: int, control_hz: int,
               tolerance_ns: int = STEP_GRID_TOLERANCE_NS) -> int | None:
    """
    Return the control step whose time k / control_hz is a stamp (integer ns arithmetic).

    :param t_ns: the stamp, integer ns of simulation time.
    :param control_hz: control rate, Hz.
    :param tolerance_ns: largest accepted |t_ns - k / control_hz| (ns); a stamp rounded to
        the nanosecond is within 0.5 ns.
    :return: k >= 0, or None when the stamp is not on the control grid.
    """
    scaled = int(t_ns) * int(control_hz)  # k * NS_PER_S when t_ns is exactly on the grid
    k = (2 * scaled + NS_PER_S) // (2 * NS_PER_S)
    if k < 0 or abs(scaled - k * NS_PER_S) > tolerance_ns * control_hz:
        return None
    return k


def stamp_time_s(t_ns: int, control_hz: int) -> float:
    """
    Return the time a stamp stands for: t_k of its control step, or the stamp itself.

    :param t_ns: the stamp, integer ns.
    :param control_hz: control rate, Hz.
    :return: :func:`step_time_s` of :func:`step_index` for a stamp on the control grid,
        otherwise t_ns / 1e9 correctly rounded, s.
    """
    k = step_index(t_ns, control_hz)
    if k is None:
        return int(t_ns) / NS_PER_S  # int / int is correctly rounded in Python
    return step_time_s(k, 1.0 / control_hz)
