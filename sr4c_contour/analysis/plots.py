"""
PNG figures shaped like the paper's Figures 9-13, drawn off-screen with the Agg canvas.

Figures are built as ``matplotlib.figure.Figure`` objects on a ``FigureCanvasAgg``, never through
``pyplot``: nothing needs a display and no figure stays registered after a call.

Every figure answers one question (its title), names runs in the reader's words (``labels``,
chosen by :mod:`sr4c_contour.analysis.figure_plan`; the run key when none is given) and keeps
legends outside the data: one legend under the axes for the whole figure.

The path figures (Figs. 9/10, :func:`plot_paths`) are :mod:`sr4c_contour.analysis.path_plots`;
this module draws the error figures and is where every figure is imported from. What all
figures share is :mod:`sr4c_contour.analysis.figure_tools`.
"""

import math
import pathlib
from typing import Optional, Sequence

import numpy as np

from sr4c_contour.analysis.figure_tools import (
    check_records, legend_labels, new_figure, save_png)
from sr4c_contour.analysis.path_geometry import (
    auto_exaggeration, find_self_crossing, path_normal_deviation, PlotError)
from sr4c_contour.analysis.path_plots import plot_paths
from sr4c_contour.core.experiment.metrics import max_abs, rms_time_integral, UM_PER_M
from sr4c_contour.core.experiment.run_record import RunRecord

__all__ = ['auto_exaggeration', 'find_self_crossing', 'path_normal_deviation',
           'plot_contour_comparison', 'plot_paths', 'plot_tracking_errors', 'PlotError']

_CONTOUR_KINDS = {
    'commanded': ('contour_error_commanded_m', 'distance of the tool from the commanded path'),
    'exact': ('contour_error_exact_m', 'distance of the tool from the exact lemniscate'),
    'estimate': ('contour_estimate_m', "the controller's estimate (Eq. 7)"),
}
_LOG_FLOOR_UM = 1e-3
"""Lower end of a logarithmic error axis (1 nm): errors below it are drawn at it."""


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
    check_records([record])
    t = record.t_s - record.t_s[0]
    error = record.tracking_error_m
    figure = new_figure(10.0, 6.0)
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
    return save_png(figure, out_png)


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
    runs = check_records(records)
    if kind not in _CONTOUR_KINDS:
        raise PlotError(f'kind must be one of {sorted(_CONTOUR_KINDS)}, got {kind!r}')
    names = legend_labels(runs, labels)
    field_name, description = _CONTOUR_KINDS[kind]
    figure = new_figure(10.0, 5.5)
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
    return save_png(figure, out_png)
