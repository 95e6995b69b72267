"""
The path figures (the paper's Figures 9 and 10): the path with magnified deviations, two details.

Errors are micrometres on a path 200 mm wide, so :func:`plot_paths` draws the full path with the
deviations from the commanded path magnified by a stated power-of-ten factor, and two details
without magnification: the self-crossing in um on both axes, and the lobe tip (the sample
farthest from the path centroid) with the tangential coordinate in mm and the normal offset in
um (geometry in :mod:`sr4c_contour.analysis.path_geometry`).
"""

import math
import pathlib
from typing import Optional, Sequence

import numpy as np

from sr4c_contour.analysis.figure_tools import (
    check_records, legend_labels, MM_PER_M, near_points, new_figure, save_png, stride, yz_mm)
from sr4c_contour.analysis.path_geometry import (
    auto_exaggeration, check_samples, find_self_crossing, max_step, path_normal_deviation,
    PlotError, unit_tangents)
from sr4c_contour.core.experiment.metrics import max_abs, UM_PER_M
from sr4c_contour.core.experiment.run_record import RunRecord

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
    runs = check_records(records)
    if len(runs) > len(_RUN_COLORS):
        raise PlotError(f'plot_paths draws at most {len(_RUN_COLORS)} runs legibly, got '
                        f'{len(runs)}')
    names = legend_labels(runs, labels)
    path = check_samples('path_samples', path_samples, min_rows=8)
    exact = None if exact_samples is None else check_samples('exact_samples', exact_samples)
    path_yz = path[:, 1:]
    extent = float(np.max(np.ptp(path_yz, axis=0)))
    actual = [r.x_actual_m[::stride(r.n_samples)] for r in runs]
    deviations = [path_normal_deviation(p, path) for p in actual]
    exact_split = None if exact is None else path_normal_deviation(
        exact[::stride(exact.shape[0])], path)
    max_dev = max([max_abs(d) for _, d in deviations]
                  + ([] if exact_split is None else [max_abs(exact_split[1])]))
    if exaggeration is None:
        exaggeration = auto_exaggeration(max_dev, extent)
    if not (math.isfinite(exaggeration) and exaggeration > 0.0):
        raise PlotError(f'exaggeration must be finite and > 0, got {exaggeration!r}')

    figure = new_figure(13.0, 7.0)
    grid = figure.add_gridspec(2, 2, width_ratios=(1.6, 1.0))
    overview = figure.add_subplot(grid[:, 0])
    crossing_axes = figure.add_subplot(grid[0, 1])
    tip_axes = figure.add_subplot(grid[1, 1])

    overview.plot(*yz_mm(path), label='commanded path', **_PATH_STYLE)
    if exact_split is not None:
        foot, dev = exact_split
        overview.plot(*yz_mm(foot + exaggeration * dev), label='exact lemniscate',
                      **_EXACT_STYLE)
    for name, color, (foot, dev) in zip(names, _RUN_COLORS, deviations):
        overview.plot(*yz_mm(foot + exaggeration * dev), linewidth=0.9, color=color,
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
    return save_png(figure, out_png)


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
        near = near_points(points, crossing, 1.5 * half_width + max_step(points))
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
        near = near_points(points, tip, half_length + max_step(points))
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
