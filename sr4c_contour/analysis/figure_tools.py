"""
What every figure of the analysis shares: the record and label checks, the Agg figure, saving.

Figures are built as ``matplotlib.figure.Figure`` objects on a ``FigureCanvasAgg``, never through
``pyplot``: nothing needs a display and no figure stays registered after a call.
"""

import math
import os
import pathlib
from typing import Optional, Sequence

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
import numpy as np

from sr4c_contour.analysis.errors import PlotError
from sr4c_contour.core.experiment.run_record import RunRecord

DPI = 120
MM_PER_M = 1e3
MAX_MAIN_POINTS = 4000
"""The most points a path curve of a figure draws (longer ones are subsampled)."""


def check_records(records: Sequence[RunRecord]) -> list[RunRecord]:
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


def legend_labels(runs: list[RunRecord], labels: Optional[Sequence[str]]) -> list[str]:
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


def new_figure(width_in: float, height_in: float) -> Figure:
    """
    Create an off-screen figure on an Agg canvas.

    :param width_in: width in inches.
    :param height_in: height in inches.
    :return: the figure.
    """
    figure = Figure(figsize=(width_in, height_in), dpi=DPI, layout='constrained')
    FigureCanvasAgg(figure)
    return figure


def save_png(figure: Figure, out_png: 'str | os.PathLike[str]') -> pathlib.Path:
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


def yz_mm(points_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """
    Project points on the Y-Z plane in mm.

    :param points_m: (K, 3) in m.
    :return: (y_mm, z_mm).
    """
    return points_m[:, 1] * MM_PER_M, points_m[:, 2] * MM_PER_M


def stride(n: int, limit: int = MAX_MAIN_POINTS) -> int:
    """
    Return a subsampling stride keeping at most about ``limit`` points.

    :param n: number of points.
    :param limit: target.
    :return: the stride >= 1.
    """
    return max(1, math.ceil(n / limit))


def near_points(points_yz: np.ndarray, centre: np.ndarray, radius: float) -> np.ndarray:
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
