"""
Write the results of a set of runs: tables (text, JSON), records (npz) and figures (PNG).

Used by both the offline ``experiment`` command and the bag ``analyze`` command, so both
produce the same files from the same kind of input (:class:`RunRecord` time series).
"""

from dataclasses import dataclass
import pathlib
from typing import Any, Mapping, Sequence

import numpy as np

from sr4c_contour.analysis.figure_plan import describe, plan_figures, run_settings
from sr4c_contour.analysis.plots import (
    plot_contour_comparison, plot_paths, plot_tracking_errors)
from sr4c_contour.analysis.report import format_comparison, write_json
from sr4c_contour.core.experiment.error_table import compute_error_table, ErrorTable
from sr4c_contour.core.experiment.lap_records import format_lap_rows, lap_rows
from sr4c_contour.core.experiment.run_record import RunRecord

PATH_SAMPLES = 4000


@dataclass(frozen=True)
class ResultFiles:
    """What :func:`write_results` wrote."""

    tables_txt: pathlib.Path
    results_json: pathlib.Path
    records: tuple[pathlib.Path, ...]
    figures: tuple[pathlib.Path, ...]


def sample_curve(curve, count: int = PATH_SAMPLES) -> np.ndarray:
    """
    Sample a curve at equally spaced parameters.

    :param curve: a ParametricCurve.
    :param count: number of samples.
    :return: (count, 3) positions in m.
    """
    return curve.derivatives(np.linspace(curve.u_start, curve.u_end, count), 0)[0]


def error_tables(records: Sequence[RunRecord]) -> dict[str, ErrorTable]:
    """
    Compute the Table 3/4 shaped error table of every record, skipping its settle window.

    :param records: the runs; ``metadata['config']['metrics']['settle_window_s']`` is used.
    :return: tables by run label.
    """
    tables = {}
    for record in records:
        settle = record.metadata.get('config', {}).get('metrics', {}).get('settle_window_s', 0.0)
        tables[record.label] = compute_error_table(record, t_from_s=record.t_s[0] + settle)
    return tables


def write_results(records: Sequence[RunRecord], out_dir: 'str | pathlib.Path',
                  commanded_samples: Mapping[str, np.ndarray],
                  exact_samples: np.ndarray | None, metadata: Mapping[str, Any]
                  ) -> tuple[str, ResultFiles]:
    """
    Write tables, JSON, records and figures for a set of runs.

    :param records: the runs.
    :param out_dir: output directory (created).
    :param commanded_samples: samples of each run's commanded path, by run label.
    :param exact_samples: samples of the exact lemniscate, or None.
    :param metadata: scenario information stored in the JSON.
    :return: (the printed comparison text, the files written).
    """
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    tables = error_tables(records)
    text = format_comparison(tables)
    # Runs over several laps get a row per lap (text and JSON), the learning's progress.
    laps = {record.label: lap_rows(record) for record in records}
    laps = {label: rows for label, rows in laps.items() if rows}
    for label, rows in laps.items():
        text += '\n\n' + format_lap_rows(label, rows)
    if laps:
        metadata = {**metadata, 'laps': {label: [row.to_dict() for row in rows]
                                         for label, rows in laps.items()}}
    tables_txt = out / 'tables.txt'
    tables_txt.write_text(text + '\n')
    results_json = write_json(out / 'results.json', tables, metadata)
    saved = tuple(record.to_npz(out / f'{record.label}.npz') for record in records)
    figures = [plot_tracking_errors(r, out / f'tracking_error_{r.label}.png', label=describe(
        run_settings(r), ('path', 'controller', 'plant'))) for r in records]
    # One figure per question, each with the few runs it needs (analysis.figure_plan).
    exact = exact_samples if exact_samples is not None else next(iter(commanded_samples.values()))
    for planned in plan_figures(records):
        target = out / planned.filename
        if planned.kind == 'path':
            figures.append(plot_paths(planned.records,
                                      commanded_samples[planned.records[0].label], exact,
                                      target, labels=planned.labels, title=planned.title))
        else:
            figures.append(plot_contour_comparison(
                planned.records, target, labels=planned.labels, title=planned.title,
                log_scale=planned.log_scale))
    return text, ResultFiles(tables_txt, results_json, saved, tuple(figures))
