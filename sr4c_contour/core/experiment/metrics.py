"""
Error metrics of a contouring run: the recorded time series, Eq. 37 and Tables 3/4.

Input is plain numpy time series in SI units (a
:class:`~sr4c_contour.core.experiment.run_record.RunRecord`), so the offline experiment and the
bag analysis share this code without depending on paths, controllers or nodes.

Conventions:

- Tracking error is ``e = x_actual - x_desired`` (Section 3's sign; Section 2.1 uses the
  opposite one). Only its size enters the tables.
- "Contour error (commanded path)" is the distance from the actual point to the commanded curve
  (foot-point projection), "Contour error (exact lemniscate)" the distance to the exact curve the
  commanded NURBS approximates (they differ by up to ~26 um, see PAPER-NOTES.md), "Contour
  estimate Eq. 7" the tangent approximation the controller uses. "Estimate error" is
  ``|estimate| - |commanded contour error|``.
- RMS is Eq. 37 read as a time integral, ``sqrt(1/T int |v|^2 dt)``, evaluated with the
  trapezoidal rule over the recorded (possibly non-uniform) time stamps: a sample RMS would
  over-weight densely sampled stretches.
- Tables report micrometres; everything else is SI.

The record is :mod:`~sr4c_contour.core.experiment.run_record`, the tables
:mod:`~sr4c_contour.core.experiment.error_table` and, as published,
:mod:`~sr4c_contour.core.experiment.paper_tables`; this module holds the two measures, RMS and
max.
"""

import math
from typing import Any

import numpy as np

from sr4c_contour.core.errors import ExperimentError, format_value

UM_PER_M = 1e6


class MetricsError(ExperimentError):
    """Input to a metric (time stamps, values, evaluation window) is invalid."""


def _time_and_values(t: Any, values: Any) -> tuple[np.ndarray, np.ndarray]:
    """
    Validate a time series for the metrics.

    :param t: time stamps in s, shape (K,).
    :param values: samples, shape (K,) or (K, d).
    :return: float arrays (t, values).
    :raises MetricsError: on non-numeric, mis-shaped, non-finite or non-increasing input.
    """
    try:
        t_arr = np.asarray(t, dtype=float)
        v_arr = np.asarray(values, dtype=float)
    except (TypeError, ValueError) as exc:
        raise MetricsError(f'time stamps and values must be numeric: {exc}') from exc
    if t_arr.ndim != 1 or t_arr.size < 2:
        raise MetricsError(f'time stamps must have shape (K,) with K >= 2, got {t_arr.shape}')
    if v_arr.ndim not in (1, 2) or v_arr.shape[0] != t_arr.size:
        raise MetricsError(
            f'values must have shape ({t_arr.size},) or ({t_arr.size}, d), got {v_arr.shape}')
    if not np.all(np.isfinite(t_arr)):
        raise MetricsError('time stamps must be finite')
    if not np.all(np.isfinite(v_arr)):
        raise MetricsError('values must be finite')
    steps = np.diff(t_arr)
    if np.any(steps <= 0.0):
        k = int(np.argmax(steps <= 0.0))
        raise MetricsError(
            f'time stamps must increase strictly: t[{k}] = {format_value(t_arr[k])}, '
            f't[{k + 1}] = {format_value(t_arr[k + 1])}')
    return t_arr, v_arr


def rms_time_integral(t: Any, values: Any) -> float:
    """
    Return Eq. 37, ``sqrt(1/T int_{t0}^{t_end} |v(t)|^2 dt)``, with the trapezoidal rule.

    The integrand is the squared magnitude: ``v^2`` for scalars, ``|v|^2`` (Euclidean norm over
    the columns) for vectors. ``T = t[-1] - t[0]``. Exact for piecewise-constant |v|^2 between
    equal neighbours; otherwise the error is at most ``T h_max^2 max|f''| / 12`` on the
    integral, ``f = |v|^2``.

    :param t: strictly increasing time stamps in s, shape (K,), K >= 2.
    :param values: samples, shape (K,) or (K, d), any unit.
    :return: the RMS in the unit of ``values``.
    :raises MetricsError: on invalid input.
    """
    t_arr, v_arr = _time_and_values(t, values)
    squared = v_arr ** 2 if v_arr.ndim == 1 else np.sum(v_arr ** 2, axis=1)
    integral = float(np.sum(0.5 * (squared[1:] + squared[:-1]) * np.diff(t_arr)))
    return math.sqrt(max(integral, 0.0) / (t_arr[-1] - t_arr[0]))


def max_abs(values: Any) -> float:
    """
    Return max |v| over the samples: absolute value for (K,), row norm for (K, d).

    :param values: samples, shape (K,) or (K, d), K >= 1, finite.
    :return: the maximum magnitude in the unit of ``values``.
    :raises MetricsError: on empty, mis-shaped or non-finite input.
    """
    try:
        v_arr = np.asarray(values, dtype=float)
    except (TypeError, ValueError) as exc:
        raise MetricsError(f'values must be numeric: {exc}') from exc
    if v_arr.ndim not in (1, 2) or v_arr.shape[0] == 0:
        raise MetricsError(f'values must have shape (K,) or (K, d) with K >= 1, got {v_arr.shape}')
    if not np.all(np.isfinite(v_arr)):
        raise MetricsError('values must be finite')
    magnitude = np.abs(v_arr) if v_arr.ndim == 1 else np.linalg.norm(v_arr, axis=1)
    return float(np.max(magnitude))
