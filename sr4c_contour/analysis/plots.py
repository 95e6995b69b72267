"""
PNG figures shaped like the paper's Figures 9-13, drawn off-screen with the Agg canvas.

Figures are built as ``matplotlib.figure.Figure`` objects on a ``FigureCanvasAgg``, never through
``pyplot``: nothing needs a display and no figure stays registered after a call.

Every figure answers one question (its title), names runs in the reader's words (``labels``,
chosen by :mod:`sr4c_contour.analysis.figure_plan`; the run key when none is given) and keeps
legends outside the data: one legend under the axes for the whole figure.

Errors are micrometres on a path 200 mm wide, so :func:`plot_paths` draws the full path with the
deviations from the commanded path magnified by a stated power-of-ten factor, and two details
without magnification: the self-crossing in um on both axes, and the lobe tip (the sample
farthest from the path centroid) with the tangential coordinate in mm and the normal offset in
um (geometry in :mod:`sr4c_contour.analysis.path_geometry`).
"""

import math
import os
import pathlib
from typing import Optional, Sequence

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
import numpy as np

from sr4c_contour.analysis.path_geometry import (
    auto_exaggeration, check_samples, find_self_crossing, max_step, path_normal_deviation,
    PlotError, unit_tangents)
from sr4c_contour.core.experiment.metrics import max_abs, rms_time_integral, UM_PER_M
from sr4c_contour.core.experiment.run_record import RunRecord

__all__ = ['auto_exaggeration', 'find_self_crossing', 'path_normal_deviation',
           'plot_contour_comparison', 'plot_paths', 'plot_tracking_errors', 'PlotError']

DPI = 120
MM_PER_M = 1e3
_MAX_MAIN_POINTS = 4000
_CONTOUR_KINDS = {
    'commanded': ('contour_error_commanded_m', 'distance of the tool from the commanded path'),
    'exact': ('contour_error_exact_m', 'distance of the tool from the exact lemniscate'),
    'estimate': ('contour_estimate_m', "the controller's estimate (Eq. 7)"),
}
_LOG_FLOOR_UM = 1e-3
"""Lower end of a logarithmic error axis (1 nm): errors below it are drawn at it."""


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


def _labels(runs: list[RunRecord], labels: Optional[Sequence[str]]) -> list[str]:
    """
    Return the legend text of each run.

    :param runs: the records.
    :param labels: one label per run, or None for the run keys.
    :return: the labels.
    :raises PlotError: if the number of labels differs from the number of runs.
    """
    if labels is None:
        return [r.label for r in runs]
    result = [str(text) for text in labels]
    if len(result) != len(runs):
        raise PlotError(f'labels must hold one text per run ({len(runs)}), got {len(result)}')
    return result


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


_RUN_COLORS = ('tab:blue', 'tab:red', 'tab:orange', 'tab:purple', 'tab:brown', 'tab:cyan')
_EXACT_STYLE = {'color': 'tab:green', 'linestyle': '--', 'linewidth': 1.0}
_PATH_STYLE = {'color': 'black', 'linewidth': 1.2}


def plot_paths(records: Sequence[RunRecord], path_samples, exact_samples, out_png,
               exaggeration: Optional[float] = None,
               crossing_half_width_m: Optional[float] = None,
               tip_half_length_m: Optional[float] = None,
               labels: Optional[Sequence[str]] = None,
               title: Optional[str] = None) -> pathlib.Path:
    """
    Draw the paths in the Y-Z plane (Figs. 9/10): commanded, exact and the tool's.

    Left: the whole path in mm; the exact lemniscate and each tool trace are drawn at their
    foot point on the commanded path plus ``exaggeration`` times their normal deviation from it
    (factor in the panel title; chosen by :func:`auto_exaggeration` if None). Right,
    without magnification: the self-crossing (um on both axes, box of half width
    ``crossing_half_width_m``, default max(20 um, 3 x the largest commanded contour error)) and
    the lobe tip (tangential coordinate in mm over +-``tip_half_length_m``, default 1 % of the
    path size; normal offset in um, positive outwards). One legend below all panels.

    :param records: runs to draw (their ``x_actual_m``), at most six.
    :param path_samples: (M, 3) commanded path in m, in path order.
    :param exact_samples: (N, 3) exact lemniscate in m, or None.
    :param out_png: output file.
    :param exaggeration: magnification of the deviations in the overview, or None for auto.
    :param crossing_half_width_m: half width of the crossing detail, or None for auto.
    :param tip_half_length_m: half length of the lobe-tip detail, or None for auto.
    :param labels: legend text per run (default: the run keys).
    :param title: the figure's title (default: a description of what is drawn).
    :return: the path written.
    :raises PlotError: on invalid input.
    """
    runs = _records(records)
    if len(runs) > len(_RUN_COLORS):
        raise PlotError(f'plot_paths draws at most {len(_RUN_COLORS)} runs legibly, got '
                        f'{len(runs)}')
    names = _labels(runs, labels)
    path = check_samples('path_samples', path_samples, min_rows=8)
    exact = None if exact_samples is None else check_samples('exact_samples', exact_samples)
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

    figure = _new_figure(13.0, 7.0)
    grid = figure.add_gridspec(2, 2, width_ratios=(1.6, 1.0))
    overview = figure.add_subplot(grid[:, 0])
    crossing_axes = figure.add_subplot(grid[0, 1])
    tip_axes = figure.add_subplot(grid[1, 1])

    overview.plot(*_to_yz_mm(path), label='commanded path', **_PATH_STYLE)
    if exact_split is not None:
        foot, dev = exact_split
        overview.plot(*_to_yz_mm(foot + exaggeration * dev), label='exact lemniscate',
                      **_EXACT_STYLE)
    for name, color, (foot, dev) in zip(names, _RUN_COLORS, deviations):
        overview.plot(*_to_yz_mm(foot + exaggeration * dev), linewidth=0.9, color=color,
                      label=f'tool, {name}' + (f' (deviation x{exaggeration:g})'
                                               if exaggeration != 1.0 else ''))
    overview.set_aspect('equal', adjustable='datalim')
    overview.set_xlabel('Y / mm')
    overview.set_ylabel('Z / mm')
    overview.set_title(f'whole path; deviations from the commanded path drawn '
                       f'x{exaggeration:g}', fontsize='medium')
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
        overview.plot(*(crossing * MM_PER_M), marker='s', markersize=9, markerfacecolor='none',
                      color='0.4', linestyle='none', label='detail: crossing')

    tip_length = 0.01 * extent if tip_half_length_m is None else float(tip_half_length_m)
    tip = _draw_tip(tip_axes, runs, path_yz, None if exact is None else exact[:, 1:],
                    tip_length)
    overview.plot(*(tip * MM_PER_M), marker='o', markersize=9, markerfacecolor='none',
                  color='0.4', linestyle='none', label='detail: lobe tip')
    handles, texts = overview.get_legend_handles_labels()
    figure.legend(handles, texts, loc='outside lower center', ncols=3, fontsize='small',
                  frameon=False)
    figure.suptitle(title or 'Commanded path, exact lemniscate and the tool in the Y-Z plane',
                    fontsize='large')
    return _save(figure, out_png)


def _draw_crossing(axes, runs: list[RunRecord], path_yz: np.ndarray,
                   exact_yz: Optional[np.ndarray], crossing: np.ndarray,
                   half_width: float) -> None:
    """
    Draw the um-scale detail around the self-crossing (no legend: the figure's explains it).

    :param axes: target axes.
    :param runs: the records.
    :param path_yz: commanded path (M, 2) in m.
    :param exact_yz: exact lemniscate (N, 2) in m or None.
    :param crossing: crossing point (2,) in m.
    :param half_width: half width of the box in m.
    """
    def local(points: np.ndarray) -> np.ndarray:
        # Keep every sample whose segment can pass through the box, so lines are not cut.
        near = _near(points, crossing, 1.5 * half_width + max_step(points))
        return (near - crossing) * UM_PER_M

    axes.plot(*local(path_yz).T, **_PATH_STYLE)
    if exact_yz is not None:
        axes.plot(*local(exact_yz).T, **_EXACT_STYLE)
    for record, color in zip(runs, _RUN_COLORS):
        axes.plot(*local(record.x_actual_m[:, 1:]).T, linewidth=0.9, color=color)
    limit = half_width * UM_PER_M
    axes.set_xlim(-limit, limit)
    axes.set_ylim(-limit, limit)
    axes.set_aspect('equal', adjustable='box')
    axes.set_xlabel('Y from the crossing / um')
    axes.set_ylabel('Z from the crossing / um')
    # + 0.0 turns a -0.0 from rounding into 0.0
    y_mm, z_mm = (round(float(v) * MM_PER_M, 1) + 0.0 for v in crossing)
    axes.set_title(f'at the crossing ({y_mm:.1f}, {z_mm:.1f}) mm, true scale', fontsize='medium')
    axes.grid(True, linewidth=0.3)


def _draw_tip(axes, runs: list[RunRecord], path_yz: np.ndarray,
              exact_yz: Optional[np.ndarray], half_length: float) -> np.ndarray:
    """
    Draw the detail at the lobe tip: tangential mm against normal um (no legend).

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
    tangent = unit_tangents(path_yz)[k]
    normal = np.array([-tangent[1], tangent[0]])
    if np.dot(normal, tip - centroid) < 0.0:
        normal = -normal

    def local(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        near = _near(points, tip, half_length + max_step(points))
        offset = near - tip
        return offset @ tangent * MM_PER_M, offset @ normal * UM_PER_M

    axes.plot(*local(path_yz), **_PATH_STYLE)
    if exact_yz is not None:
        axes.plot(*local(exact_yz), **_EXACT_STYLE)
    for record, color in zip(runs, _RUN_COLORS):
        axes.plot(*local(record.x_actual_m[:, 1:]), linewidth=0.9, color=color)
    axes.set_xlim(-half_length * MM_PER_M, half_length * MM_PER_M)
    axes.set_xlabel('along the path at the tip / mm')
    axes.set_ylabel('outwards from the path / um')
    ends = ', where the path starts and ends' if min(k, path_yz.shape[0] - 1 - k) <= 2 else ''
    axes.set_title(f'at the lobe tip{ends}, true scale', fontsize='medium')
    axes.grid(True, linewidth=0.3)
    return tip


def plot_tracking_errors(record: RunRecord, out_png,
                         label: Optional[str] = None) -> pathlib.Path:
    """
    Draw the tracking errors in Y and Z in um against time (Figs. 11/12).

    Time is measured from the first sample; the panel titles give max |e| and the Eq. 37 RMS
    over the whole record.

    :param record: the run.
    :param out_png: output file.
    :param label: the run in words for the title (default: its key).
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
        axes.set_title(f'{name}: max |e| {max_abs(values) * UM_PER_M:.3g} um, RMS (Eq. 37) '
                       f'{rms_time_integral(record.t_s, values) * UM_PER_M:.3g} um',
                       fontsize='medium')
        axes.set_ylabel(f'tracking error {name} / um')
        axes.grid(True, linewidth=0.3)
    axes_z.set_xlabel('time since start / s')
    figure.suptitle(f'How far the tool is from where it should be now (actual - desired): '
                    f'{label or record.label}', fontsize='medium')
    return _save(figure, out_png)


def plot_contour_comparison(records: Sequence[RunRecord], out_png,
                            kind: str = 'commanded', labels: Optional[Sequence[str]] = None,
                            title: Optional[str] = None,
                            log_scale: bool = False) -> pathlib.Path:
    """
    Draw the contour error in um against time for several runs on one axis (Fig. 13).

    :param records: the runs; time is measured from each run's first sample.
    :param out_png: output file.
    :param kind: 'commanded' (distance to the commanded path), 'exact' (to the exact
        lemniscate) or 'estimate' (Eq. 7).
    :param labels: legend text per run (default: the run keys); max and RMS are appended.
    :param title: the figure's title (the question it answers).
    :param log_scale: logarithmic error axis (for runs whose errors differ by decades).
    :return: the path written.
    :raises PlotError: on no records, an unknown kind, or a run without that series.
    """
    runs = _records(records)
    if kind not in _CONTOUR_KINDS:
        raise PlotError(f'kind must be one of {sorted(_CONTOUR_KINDS)}, got {kind!r}')
    names = _labels(runs, labels)
    field_name, description = _CONTOUR_KINDS[kind]
    figure = _new_figure(10.0, 5.5)
    axes = figure.add_subplot()
    lows = []
    for index, (record, name) in enumerate(zip(runs, names)):
        values = getattr(record, field_name)
        if values is None:
            raise PlotError(f'record {record.label!r} has no {field_name}')
        shown = np.abs(values) * UM_PER_M
        if log_scale:
            shown = np.maximum(shown, _LOG_FLOOR_UM)
            lows.append(float(np.percentile(shown, 2.0)))
        # The first run is drawn wide and underneath: a run equal to it stays visible on top.
        axes.plot(record.t_s - record.t_s[0], shown, linewidth=2.6 if index == 0 else 0.9,
                  alpha=0.45 if index == 0 else 1.0, zorder=1 if index == 0 else 2 + index,
                  label=(f'{name}: max {max_abs(values) * UM_PER_M:.3g} um, RMS '
                         f'{rms_time_integral(record.t_s, values) * UM_PER_M:.3g} um'))
    if log_scale:
        axes.set_yscale('log')
        # the start from rest (zero error) would stretch the axis down to the floor
        axes.set_ylim(bottom=10.0 ** math.floor(math.log10(max(min(lows), _LOG_FLOOR_UM))))
    axes.set_xlabel('time since start / s')
    axes.set_ylabel(f'contour error / um{" (log scale)" if log_scale else ""}')
    axes.set_title(f'contour error: {description}', fontsize='medium')
    axes.grid(True, linewidth=0.3, which='both' if log_scale else 'major')
    figure.legend(loc='outside lower center', ncols=1, fontsize='small', frameon=False)
    figure.suptitle(title or 'Contour error against time', fontsize='large')
    return _save(figure, out_png)
