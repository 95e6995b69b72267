"""
Our counterpart of the paper's Tables 3/4 for one run: max |e| and |e|_rms (Eq. 37) in um.

A run along a path fitted through points has one more row, the fit error (the distance of the
points to the fitted path, max and RMS over the points, from the record's ``path_fit``): the
contour error is to the commanded (fitted) path, the fit error says how far that is from the
points it was made of.
"""

from dataclasses import dataclass
import math
from typing import Any, Mapping, Sequence

import numpy as np

from sr4c_contour.core.errors import format_value
from sr4c_contour.core.experiment.metrics import (max_abs, MetricsError, rms_time_integral,
                                                  UM_PER_M)
from sr4c_contour.core.experiment.run_record import RunRecord

ROW_TRACKING_Y = 'Tracking error-Y'
ROW_TRACKING_Z = 'Tracking error-Z'
ROW_CONTOUR_COMMANDED = 'Contour error (commanded path)'
ROW_CONTOUR_EXACT = 'Contour error (exact lemniscate)'
ROW_CONTOUR_ESTIMATE = 'Contour estimate Eq. 7'
ROW_ESTIMATE_ERROR = 'Estimate error (Eq. 7 - true)'
ROW_PATH_FIT = 'Path fit error (points to path)'
ROW_NAMES: tuple[str, ...] = (ROW_TRACKING_Y, ROW_TRACKING_Z, ROW_CONTOUR_COMMANDED,
                              ROW_CONTOUR_EXACT, ROW_CONTOUR_ESTIMATE, ROW_ESTIMATE_ERROR,
                              ROW_PATH_FIT)


@dataclass(frozen=True)
class ErrorRow:
    """
    One row of an error table.

    :param name: row name, one of :data:`ROW_NAMES` (or the paper's names for paper tables).
    :param max_um: max |e| in um.
    :param rms_um: |e|_rms (Eq. 37) in um.
    """

    name: str
    max_um: float
    rms_um: float


def find_row(rows: Sequence[ErrorRow], name: str, owner: str) -> ErrorRow:
    """
    Look a row up by name.

    :param rows: rows to search.
    :param name: row name.
    :param owner: table name for the message.
    :return: the row.
    :raises KeyError: if there is no such row.
    """
    for row in rows:
        if row.name == name:
            return row
    raise KeyError(f'{owner} has no row {name!r}; rows: {[r.name for r in rows]}')


@dataclass(frozen=True)
class ErrorTable:
    """
    Our counterpart of the paper's Tables 3/4 for one run, values in um.

    :param label: the run's label.
    :param path_name: commanded path of the run.
    :param controller_name: controller of the run.
    :param plant_name: plant of the run.
    :param rows: the rows, in :data:`ROW_NAMES` order; the exact-lemniscate row is absent when
        the record has no exact contour error, the fit row unless the path was fitted.
    :param t_from_s: requested start of the evaluation window (settling time skipped).
    :param t_start_s: first time stamp used.
    :param t_end_s: last time stamp used.
    :param n_samples: number of samples used.
    """

    label: str
    path_name: str
    controller_name: str
    plant_name: str
    rows: tuple[ErrorRow, ...]
    t_from_s: float
    t_start_s: float
    t_end_s: float
    n_samples: int

    @property
    def row_names(self) -> tuple[str, ...]:
        """Return the names of the rows present."""
        return tuple(row.name for row in self.rows)

    def row(self, name: str) -> ErrorRow:
        """
        Return the row called ``name``.

        :param name: one of :data:`ROW_NAMES`.
        :return: the row.
        :raises KeyError: if the table has no such row.
        """
        return find_row(self.rows, name, f'ErrorTable {self.label!r}')

    def to_dict(self) -> dict[str, Any]:
        """
        Return a JSON-ready dictionary (values in um, times in s).

        :return: the table as plain Python types.
        """
        return {
            'label': self.label,
            'path_name': self.path_name,
            'controller_name': self.controller_name,
            'plant_name': self.plant_name,
            'window_s': {'t_from_s': self.t_from_s, 't_start_s': self.t_start_s,
                         't_end_s': self.t_end_s},
            'n_samples': self.n_samples,
            'rows': [{'name': r.name, 'max_um': r.max_um, 'rms_um': r.rms_um} for r in self.rows],
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> 'ErrorTable':
        """
        Rebuild a table from :meth:`to_dict` output.

        :param data: the dictionary.
        :return: the table.
        :raises MetricsError: if a key is missing.
        """
        try:
            window = data['window_s']
            return cls(
                label=str(data['label']), path_name=str(data['path_name']),
                controller_name=str(data['controller_name']),
                plant_name=str(data['plant_name']),
                rows=tuple(ErrorRow(str(r['name']), float(r['max_um']), float(r['rms_um']))
                           for r in data['rows']),
                t_from_s=float(window['t_from_s']), t_start_s=float(window['t_start_s']),
                t_end_s=float(window['t_end_s']), n_samples=int(data['n_samples']))
        except KeyError as exc:
            raise MetricsError(f'error table dictionary lacks key {exc}') from exc


def compute_error_table(record: RunRecord, t_from_s: float = 0.0) -> ErrorTable:
    """
    Compute max |e| and |e|_rms (Eq. 37) in um for every row of :data:`ROW_NAMES`.

    Samples with ``t_s >= t_from_s`` are used (``t_from_s`` is on the record's own clock; the
    default 0 keeps everything for records starting at t >= 0), so an initial settling window
    can be skipped; the window used is stored in the table.

    :param record: the run.
    :param t_from_s: start of the evaluation window in s.
    :return: the table.
    :raises MetricsError: if ``t_from_s`` is not finite or leaves fewer than two samples.
    """
    if not math.isfinite(t_from_s):
        raise MetricsError(f't_from_s must be finite, got {format_value(t_from_s)}')
    keep = record.t_s >= t_from_s
    if np.count_nonzero(keep) < 2:
        raise MetricsError(
            f't_from_s = {format_value(t_from_s)} s leaves {np.count_nonzero(keep)} sample(s) of '
            f'record {record.label!r} (t from {format_value(record.t_s[0])} to '
            f'{format_value(record.t_s[-1])} s); need 2')
    t = record.t_s[keep]
    tracking = record.tracking_error_m[keep]
    series: list[tuple[str, np.ndarray]] = [
        (ROW_TRACKING_Y, tracking[:, 1]),
        (ROW_TRACKING_Z, tracking[:, 2]),
        (ROW_CONTOUR_COMMANDED, record.contour_error_commanded_m[keep]),
    ]
    if record.contour_error_exact_m is not None:
        series.append((ROW_CONTOUR_EXACT, record.contour_error_exact_m[keep]))
    series.append((ROW_CONTOUR_ESTIMATE, record.contour_estimate_m[keep]))
    series.append((ROW_ESTIMATE_ERROR, np.abs(record.contour_estimate_m[keep])
                   - np.abs(record.contour_error_commanded_m[keep])))
    rows = tuple(ErrorRow(name, max_abs(values) * UM_PER_M,
                          rms_time_integral(t, values) * UM_PER_M)
                 for name, values in series)
    fit = record.metadata.get('path_fit')
    if fit:
        # over the points, not over time: the fit does not change while the run goes
        rows += (ErrorRow(ROW_PATH_FIT, float(fit['max_distance_m']) * UM_PER_M,
                          float(fit['rms_distance_m']) * UM_PER_M),)
    return ErrorTable(
        label=record.label, path_name=record.path_name,
        controller_name=record.controller_name, plant_name=record.plant_name, rows=rows,
        t_from_s=float(t_from_s), t_start_s=float(t[0]), t_end_s=float(t[-1]),
        n_samples=int(t.size))
