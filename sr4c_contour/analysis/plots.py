"""
PNG figures shaped like the paper's Figures 9-13, drawn off-screen with the Agg canvas.

Figures are built as ``matplotlib.figure.Figure`` objects on a ``FigureCanvasAgg``, never through
``pyplot``: nothing needs a display and no figure stays registered after a call.

Errors are micrometres on a path 200 mm wide, so :func:`plot_paths` draws the full path with the
deviations from the commanded path magnified by a stated power-of-ten factor, and two details
without magnification: the self-crossing in um on both axes, and the lobe tip (the sample
farthest from the path centroid) with the tangential coordinate in mm and the normal offset in
um. Details are only as fine as the samples given: a chord of length h on a curve of curvature
k deviates from it by h^2 k / 8.
"""

import math
import os
import pathlib
from typing import Optional, Sequence

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
import numpy as np

from sr4c_contour.core.experiment.metrics import max_abs, rms_time_integral, RunRecord, UM_PER_M

DPI = 120
MM_PER_M = 1e3
_MAX_MAIN_POINTS = 4000
_CHUNK = 256
_CONTOUR_KINDS = {
    'commanded': ('contour_error_commanded_m', 'contour error (distance to the commanded path)'),
    'exact': ('contour_error_exact_m', 'contour error (distance to the exact lemniscate)'),
    'estimate': ('contour_estimate_m', 'contour error estimate (Eq. 7)'),
}


class PlotError(ValueError):
    """Plot input is invalid (no records, wrongly shaped samples, missing series)."""


def _samples(name: str, value, min_rows: int = 2) -> np.ndarray:
    """
    Validate an (M, 3) array of positions in m.

    :param name: argument name for the message.
    :param value: array-like.
    :param min_rows: minimum M.
    :return: float array.
    :raises PlotError: on a wrong shape or non-finite values.
    """
    array = np.asarray(value, dtype=float)
    if array.ndim != 2 or array.shape[1] != 3 or array.shape[0] < min_rows:
        raise PlotError(f'{name} must have shape (M, 3) with M >= {min_rows}, got {array.shape}')
    if not np.all(np.isfinite(array)):
        raise PlotError(f'{name} must be finite')
    return array


def _records(records: Sequence[RunRecord]) -> list[RunRecord]:
    """
    Validate a non-empty sequence of records.

    :param records: the records.
    :return: them as a list.
    :raises PlotError: if empty or not records.
    """
    result = list(records)
    if not result:
        raise PlotError('records must contain at least one RunRecord, got none')
    for record in result:
        if not isinstance(record, RunRecord):
            raise PlotError(f'records must be RunRecord objects, got {type(record).__name__}')
    return result


def _describe(record: RunRecord) -> str:
    """
    Name a run's path, controller and plant.

    :param record: the run.
    :return: 'label: path / controller / plant'.
    """
    return f'{record.label}: {record.path_name} / {record.controller_name} / {record.plant_name}'


def _new_figure(width_in: float, height_in: float) -> Figure:
    """
    Create an off-screen figure on an Agg canvas.

    :param width_in: width in inches.
    :param height_in: height in inches.
    :return: the figure.
    """
    figure = Figure(figsize=(width_in, height_in), dpi=DPI, layout='constrained')
    FigureCanvasAgg(figure)
    return figure


def _save(figure: Figure, out_png: 'str | os.PathLike[str]') -> pathlib.Path:
    """
    Write a figure as PNG, creating parent folders.

    :param figure: the figure.
    :param out_png: output file.
    :return: the path written.
    """
    out = pathlib.Path(out_png)
    out.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(out, format='png', dpi=DPI)
    return out


def _unit_tangents(samples: np.ndarray) -> np.ndarray:
    """
    Return unit tangents of a polyline by central differences (one-sided at the ends).

    Where a difference vanishes (repeated samples) the nearest valid tangent is used.

    :param samples: (M, d) points.
    :return: (M, d) unit vectors (zero only if every sample is the same point).
    """
    raw = np.gradient(samples, axis=0)
    norm = np.linalg.norm(raw, axis=1)
    valid = norm > 1e-15 * max(float(np.max(np.abs(samples))), 1.0)
    if not np.any(valid):
        return np.zeros_like(samples)
    index = np.arange(samples.shape[0])
    valid_index = index[valid]
    nearest = valid_index[np.clip(np.searchsorted(valid_index, index), 0, valid_index.size - 1)]
    return raw[nearest] / norm[nearest][:, None]


def _nearest_global(points: np.ndarray, path: np.ndarray) -> np.ndarray:
    """
    Return the index of the nearest path sample for every point (brute force, in chunks).

    :param points: (K, d).
    :param path: (M, d).
    :return: (K,) indices.
    """
    nearest = np.empty(points.shape[0], dtype=int)
    for start in range(0, points.shape[0], _CHUNK):
        block = points[start:start + _CHUNK]
        distance2 = np.sum((block[:, None, :] - path[None, :, :]) ** 2, axis=2)
        nearest[start:start + _CHUNK] = np.argmin(distance2, axis=1)
    return nearest


def _nearest_sequential(points: np.ndarray, path: np.ndarray, window: int) -> np.ndarray:
    """
    Return nearest path samples, continuing the branch from the previous point.

    The first point is searched globally; every next one only within ``window`` samples of the
    previous foot index (cyclically if the path is closed), so at a self-crossing the search
    stays on the branch being followed.

    :param points: (K, d), in order along the path.
    :param path: (M, d).
    :param window: half width of the search window in samples.
    :return: (K,) indices.
    """
    m = path.shape[0]
    closed = bool(np.linalg.norm(path[0] - path[-1]) <= 2.0 * _max_step(path))
    offsets = np.arange(-window, window + 1)
    nearest = np.empty(points.shape[0], dtype=int)
    previous = int(_nearest_global(points[:1], path)[0])
    for k, point in enumerate(points):
        candidates = (previous + offsets) % m if closed else np.unique(
            np.clip(previous + offsets, 0, m - 1))
        distance2 = np.sum((path[candidates] - point) ** 2, axis=1)
        previous = int(candidates[int(np.argmin(distance2))])
        nearest[k] = previous
    return nearest


def path_normal_deviation(points_m, path_samples_m,
                          sequential: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """
    Split points into a foot point on a sampled path and the deviation normal to it.

    For each point the nearest sample is found, the offset is split along the sample's unit
    tangent, and ``foot = sample + tangential part``, ``deviation = offset - tangential part``.
    The normal part is exact up to the chord error h^2 k / 8 (sample spacing h, curvature k)
    plus h^2 / (8 R) from the nearest-sample offset, R the radius of curvature. With
    ``sequential`` (points in order along the path, e.g. a time series) the search continues
    the branch from the previous point within 1/8 of the samples, so the other branch of a
    self-crossing is never taken; otherwise each point is searched globally and near a crossing
    its nearest sample may lie on the other branch.

    :param points_m: (K, 3) points in m.
    :param path_samples_m: (M, 3) path samples in m, in path order, M >= 2.
    :param sequential: continue the branch from point to point.
    :return: (foot_m, deviation_m), both (K, 3).
    :raises PlotError: on wrongly shaped input.
    """
    points = _samples('points_m', points_m, min_rows=1)
    path = _samples('path_samples_m', path_samples_m)
    tangents = _unit_tangents(path)
    if sequential:
        nearest = _nearest_sequential(points, path, max(2, path.shape[0] // 8))
    else:
        nearest = _nearest_global(points, path)
    offset = points - path[nearest]
    along = np.sum(offset * tangents[nearest], axis=1)[:, None] * tangents[nearest]
    return path[nearest] + along, offset - along


def auto_exaggeration(max_deviation_m: float, extent_m: float, fraction: float = 0.05) -> float:
    """
    Pick a power-of-ten factor that makes the largest deviation about ``fraction`` of the path.

    :param max_deviation_m: largest deviation to show.
    :param extent_m: size of the path (largest side of its bounding box).
    :param fraction: target size of the magnified deviation relative to the path.
    :return: 10**n >= 1, the largest such that max_deviation * factor <= fraction * extent.
    """
    if max_deviation_m <= 0.0 or extent_m <= 0.0:
        return 1.0
    return max(1.0, 10.0 ** math.floor(math.log10(fraction * extent_m / max_deviation_m)))


def _segment_intersection(p1: np.ndarray, p2: np.ndarray, q1: np.ndarray,
                          q2: np.ndarray) -> Optional[np.ndarray]:
    """
    Intersect two 2-D segments.

    :param p1: start of the first segment.
    :param p2: end of the first segment.
    :param q1: start of the second segment.
    :param q2: end of the second segment.
    :return: the intersection point, or None if they do not cross (or are parallel).
    """
    r = p2 - p1
    s = q2 - q1
    denominator = r[0] * s[1] - r[1] * s[0]
    if abs(denominator) <= 1e-300:
        return None
    qp = q1 - p1
    a = (qp[0] * s[1] - qp[1] * s[0]) / denominator
    b = (qp[0] * r[1] - qp[1] * r[0]) / denominator
    if 0.0 <= a <= 1.0 and 0.0 <= b <= 1.0:
        return p1 + a * r
    return None


def find_self_crossing(samples_2d, min_index_gap_fraction: float = 0.125) -> Optional[np.ndarray]:
    """
    Find where a sampled planar curve crosses itself (the lemniscate's double point).

    A coarse search (at most ~800 samples) looks for the closest pair of samples that are at
    least ``min_index_gap_fraction`` of the samples apart (cyclically, so the two ends of a
    closed curve count as neighbours); the segments around that pair are then intersected at
    full resolution. Returns the first crossing found near the closest pair only.

    :param samples_2d: (M, 2) points of the curve, in order.
    :param min_index_gap_fraction: minimum index separation of the two branches.
    :return: the crossing point (2,), or None if the curve does not cross itself.
    :raises PlotError: on a wrong shape or fewer than 8 samples.
    """
    points = np.asarray(samples_2d, dtype=float)
    if points.ndim != 2 or points.shape[1] != 2 or points.shape[0] < 8:
        raise PlotError(f'samples_2d must have shape (M, 2) with M >= 8, got {points.shape}')
    m = points.shape[0]
    stride = max(1, m // 800)
    coarse_index = np.arange(0, m, stride)
    coarse = points[coarse_index]
    gap = np.abs(coarse_index[:, None] - coarse_index[None, :])
    gap = np.minimum(gap, m - 1 - gap)
    distance = np.linalg.norm(coarse[:, None, :] - coarse[None, :, :], axis=2)
    distance[gap < min_index_gap_fraction * m] = np.inf
    i, j = np.unravel_index(int(np.argmin(distance)), distance.shape)
    step = float(np.max(np.linalg.norm(np.diff(coarse, axis=0), axis=1)))
    if not np.isfinite(distance[i, j]) or distance[i, j] > 2.0 * step:
        return None
    span = 2 * stride + 1
    first = range(max(coarse_index[i] - span, 0), min(coarse_index[i] + span, m - 1))
    second = range(max(coarse_index[j] - span, 0), min(coarse_index[j] + span, m - 1))
    for a in first:
        for b in second:
            hit = _segment_intersection(points[a], points[a + 1], points[b], points[b + 1])
            if hit is not None:
                return hit
    return None


def _to_yz_mm(points_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """
    Project points on the Y-Z plane in mm.

    :param points_m: (K, 3) in m.
    :return: (y_mm, z_mm).
    """
    return points_m[:, 1] * MM_PER_M, points_m[:, 2] * MM_PER_M


def _stride(n: int, limit: int = _MAX_MAIN_POINTS) -> int:
    """
    Return a subsampling stride keeping at most about ``limit`` points.

    :param n: number of points.
    :param limit: target.
    :return: the stride >= 1.
    """
    return max(1, math.ceil(n / limit))


def _near(points_yz: np.ndarray, centre: np.ndarray, radius: float) -> np.ndarray:
    """
    Mask points farther than ``radius`` from ``centre`` with NaN (breaks the plotted line).

    :param points_yz: (K, 2).
    :param centre: (2,).
    :param radius: radius in the same unit.
    :return: a copy with far points set to NaN.
    """
    out = points_yz.copy()
    out[np.linalg.norm(points_yz - centre, axis=1) > radius] = np.nan
    return out


def _max_step(points: np.ndarray) -> float:
    """
    Return the largest distance between consecutive points.

    :param points: (K, d).
    :return: the largest step.
    """
    return float(np.max(np.linalg.norm(np.diff(points, axis=0), axis=1)))


def plot_paths(records: Sequence[RunRecord], path_samples, exact_samples, out_png,
               exaggeration: Optional[float] = None,
               crossing_half_width_m: Optional[float] = None,
               tip_half_length_m: Optional[float] = None) -> pathlib.Path:
    """
    Draw the paths in the Y-Z plane (Figs. 9/10): commanded, exact and actual TCP.

    Left: the whole path in mm; the exact lemniscate and each actual TCP are drawn at their
    foot point on the commanded path plus ``exaggeration`` times their normal deviation from it
    (factor in the title and legend; chosen by :func:`auto_exaggeration` if None). Right,
    without magnification: the self-crossing (um on both axes, box of half width
    ``crossing_half_width_m``, default max(20 um, 3 x the largest commanded contour error)) and
    the lobe tip (tangential coordinate in mm over +-``tip_half_length_m``, default 1 % of the
    path size; normal offset in um, positive outwards).

    :param records: runs to draw (their ``x_actual_m``).
    :param path_samples: (M, 3) commanded path in m, in path order.
    :param exact_samples: (N, 3) exact lemniscate in m, or None.
    :param out_png: output file.
    :param exaggeration: magnification of the deviations in the overview, or None for auto.
    :param crossing_half_width_m: half width of the crossing detail, or None for auto.
    :param tip_half_length_m: half length of the lobe-tip detail, or None for auto.
    :return: the path written.
    :raises PlotError: on invalid input.
    """
    runs = _records(records)
    path = _samples('path_samples', path_samples, min_rows=8)
    exact = None if exact_samples is None else _samples('exact_samples', exact_samples)
    path_yz = path[:, 1:]
    extent = float(np.max(np.ptp(path_yz, axis=0)))
    actual = [r.x_actual_m[::_stride(r.n_samples)] for r in runs]
    deviations = [path_normal_deviation(p, path) for p in actual]
    exact_split = None if exact is None else path_normal_deviation(
        exact[::_stride(exact.shape[0])], path)
    max_dev = max([max_abs(d) for _, d in deviations]
                  + ([] if exact_split is None else [max_abs(exact_split[1])]))
    if exaggeration is None:
        exaggeration = auto_exaggeration(max_dev, extent)
    if not (math.isfinite(exaggeration) and exaggeration > 0.0):
        raise PlotError(f'exaggeration must be finite and > 0, got {exaggeration!r}')
    factor = f'x{exaggeration:g}'

    figure = _new_figure(13.0, 7.5)
    grid = figure.add_gridspec(2, 2, width_ratios=(1.6, 1.0))
    overview = figure.add_subplot(grid[:, 0])
    crossing_axes = figure.add_subplot(grid[0, 1])
    tip_axes = figure.add_subplot(grid[1, 1])

    overview.plot(*_to_yz_mm(path), color='black', linewidth=1.2, label='commanded path')
    if exact_split is not None:
        foot, dev = exact_split
        overview.plot(*_to_yz_mm(foot + exaggeration * dev), color='tab:green', linestyle='--',
                      linewidth=1.0, label=f'exact lemniscate (deviation {factor})')
    for record, (foot, dev) in zip(runs, deviations):
        overview.plot(*_to_yz_mm(foot + exaggeration * dev), linewidth=0.9,
                      label=f'actual TCP {record.label} (deviation {factor})')
    overview.set_aspect('equal', adjustable='datalim')
    overview.set_xlabel('Y / mm')
    overview.set_ylabel('Z / mm')
    overview.set_title(f'Y-Z plane, deviations from the commanded path magnified {factor}')
    overview.grid(True, linewidth=0.3)

    largest_contour = max(max_abs(r.contour_error_commanded_m) for r in runs)
    half_width = (max(20e-6, 3.0 * largest_contour) if crossing_half_width_m is None
                  else float(crossing_half_width_m))
    crossing = find_self_crossing(path_yz)
    if crossing is None:
        crossing_axes.text(0.5, 0.5, 'the commanded path does not cross itself',
                           ha='center', va='center', transform=crossing_axes.transAxes)
        crossing_axes.set_axis_off()
    else:
        _draw_crossing(crossing_axes, runs, path_yz, None if exact is None else exact[:, 1:],
                       crossing, half_width)
        overview.plot(*(crossing * MM_PER_M), marker='s', markersize=8, markerfacecolor='none',
                      color='tab:red', linestyle='none', label='crossing detail')

    tip_length = 0.01 * extent if tip_half_length_m is None else float(tip_half_length_m)
    tip = _draw_tip(tip_axes, runs, path_yz, None if exact is None else exact[:, 1:],
                    tip_length)
    overview.plot(*(tip * MM_PER_M), marker='o', markersize=8, markerfacecolor='none',
                  color='tab:purple', linestyle='none', label='lobe-tip detail')
    handles, labels = overview.get_legend_handles_labels()
    figure.legend(handles, labels, loc='outside lower center', ncols=3, fontsize='small')
    figure.suptitle('Paths - ' + '; '.join(_describe(r) for r in runs), fontsize='medium')
    return _save(figure, out_png)


def _draw_crossing(axes, runs: list[RunRecord], path_yz: np.ndarray,
                   exact_yz: Optional[np.ndarray], crossing: np.ndarray,
                   half_width: float) -> None:
    """
    Draw the um-scale detail around the self-crossing.

    :param axes: target axes.
    :param runs: the records.
    :param path_yz: commanded path (M, 2) in m.
    :param exact_yz: exact lemniscate (N, 2) in m or None.
    :param crossing: crossing point (2,) in m.
    :param half_width: half width of the box in m.
    """
    def local(points: np.ndarray) -> np.ndarray:
        # Keep every sample whose segment can pass through the box, so lines are not cut.
        near = _near(points, crossing, 1.5 * half_width + _max_step(points))
        return (near - crossing) * UM_PER_M

    axes.plot(*local(path_yz).T, color='black', linewidth=1.2, label='commanded path')
    if exact_yz is not None:
        axes.plot(*local(exact_yz).T, color='tab:green', linestyle='--', linewidth=1.0,
                  label='exact lemniscate')
    for record in runs:
        axes.plot(*local(record.x_actual_m[:, 1:]).T, linewidth=0.9,
                  label=f'actual TCP {record.label}')
    limit = half_width * UM_PER_M
    axes.set_xlim(-limit, limit)
    axes.set_ylim(-limit, limit)
    axes.set_aspect('equal', adjustable='box')
    axes.set_xlabel('Y - Y_cross / um')
    axes.set_ylabel('Z - Z_cross / um')
    axes.set_title(f'crossing at (Y, Z) = ({crossing[0] * MM_PER_M:.3f}, '
                   f'{crossing[1] * MM_PER_M:.3f}) mm, not magnified', fontsize='medium')
    axes.grid(True, linewidth=0.3)
    axes.legend(loc='best', fontsize='x-small')


def _draw_tip(axes, runs: list[RunRecord], path_yz: np.ndarray,
              exact_yz: Optional[np.ndarray], half_length: float) -> np.ndarray:
    """
    Draw the detail at the lobe tip: tangential mm against normal um.

    :param axes: target axes.
    :param runs: the records.
    :param path_yz: commanded path (M, 2) in m.
    :param exact_yz: exact lemniscate (N, 2) in m or None.
    :param half_length: half length of the window along the tangent in m.
    :return: the tip point (2,) in m.
    """
    centroid = np.mean(path_yz, axis=0)
    k = int(np.argmax(np.linalg.norm(path_yz - centroid, axis=1)))
    tip = path_yz[k]
    tangent = _unit_tangents(path_yz)[k]
    normal = np.array([-tangent[1], tangent[0]])
    if np.dot(normal, tip - centroid) < 0.0:
        normal = -normal

    def local(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        near = _near(points, tip, half_length + _max_step(points))
        offset = near - tip
        return offset @ tangent * MM_PER_M, offset @ normal * UM_PER_M

    axes.plot(*local(path_yz), color='black', linewidth=1.2, label='commanded path')
    if exact_yz is not None:
        axes.plot(*local(exact_yz), color='tab:green', linestyle='--', linewidth=1.0,
                  label='exact lemniscate')
    for record in runs:
        axes.plot(*local(record.x_actual_m[:, 1:]), linewidth=0.9,
                  label=f'actual TCP {record.label}')
    axes.set_xlim(-half_length * MM_PER_M, half_length * MM_PER_M)
    axes.set_xlabel('along the tangent at the tip / mm')
    axes.set_ylabel('normal offset (outwards) / um')
    axes.set_title(f'lobe tip at (Y, Z) = ({tip[0] * MM_PER_M:.3f}, {tip[1] * MM_PER_M:.3f}) mm, '
                   'not magnified', fontsize='medium')
    axes.grid(True, linewidth=0.3)
    axes.legend(loc='best', fontsize='x-small')
    return tip


def plot_tracking_errors(record: RunRecord, out_png) -> pathlib.Path:
    """
    Draw the tracking errors in Y and Z in um against time (Figs. 11/12).

    Time is measured from the first sample; the panel titles give max |e| and the Eq. 37 RMS
    over the whole record.

    :param record: the run.
    :param out_png: output file.
    :return: the path written.
    :raises PlotError: if ``record`` is not a RunRecord.
    """
    _records([record])
    t = record.t_s - record.t_s[0]
    error = record.tracking_error_m
    figure = _new_figure(10.0, 6.0)
    axes_y, axes_z = figure.subplots(2, 1, sharex=True)
    for axes, column, name, color in ((axes_y, 1, 'Y', 'tab:blue'),
                                      (axes_z, 2, 'Z', 'tab:orange')):
        values = error[:, column]
        axes.plot(t, values * UM_PER_M, color=color, linewidth=0.8)
        axes.set_title(f'{name}: max |e| {max_abs(values) * UM_PER_M:.4g} um, RMS (Eq. 37) '
                       f'{rms_time_integral(record.t_s, values) * UM_PER_M:.4g} um',
                       fontsize='medium')
        axes.set_ylabel(f'tracking error {name} / um')
        axes.grid(True, linewidth=0.3)
    axes_z.set_xlabel('time since start / s')
    figure.suptitle(f'Tracking error (actual - desired) - {_describe(record)}',
                    fontsize='medium')
    return _save(figure, out_png)


def plot_contour_comparison(records: Sequence[RunRecord], out_png,
                            kind: str = 'commanded') -> pathlib.Path:
    """
    Draw the contour error in um against time for several runs on one axis (Fig. 13).

    :param records: the runs; time is measured from each run's first sample.
    :param out_png: output file.
    :param kind: 'commanded' (distance to the commanded path), 'exact' (to the exact
        lemniscate) or 'estimate' (Eq. 7).
    :return: the path written.
    :raises PlotError: on no records, an unknown kind, or a run without that series.
    """
    runs = _records(records)
    if kind not in _CONTOUR_KINDS:
        raise PlotError(f'kind must be one of {sorted(_CONTOUR_KINDS)}, got {kind!r}')
    field_name, description = _CONTOUR_KINDS[kind]
    figure = _new_figure(10.0, 5.5)
    axes = figure.add_subplot()
    for record in runs:
        values = getattr(record, field_name)
        if values is None:
            raise PlotError(f'record {record.label!r} has no {field_name}')
        axes.plot(record.t_s - record.t_s[0], values * UM_PER_M, linewidth=0.8,
                  label=(f'{_describe(record)}: max {max_abs(values) * UM_PER_M:.4g} um, '
                         f'RMS (Eq. 37) '
                         f'{rms_time_integral(record.t_s, values) * UM_PER_M:.4g} um'))
    axes.set_xlabel('time since start / s')
    axes.set_ylabel(f'{kind} contour error / um')
    axes.set_title(f'Comparison of the {description}', fontsize='medium')
    axes.grid(True, linewidth=0.3)
    figure.legend(loc='outside lower center', ncols=1, fontsize='small')
    return _save(figure, out_png)
