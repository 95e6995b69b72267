"""
Per-lap metrics of a run over several laps of a closed path (``time_law.laps``).

A lap starts where the desired path parameter jumps back from the end of the path to its
start (:mod:`sr4c_contour.core.geometry.laps`: every lap runs the same time law from u_start
to u_end). :func:`split_laps` cuts a record there, so the offline experiment and a bag read
back give the same laps without any extra bookkeeping; the last lap keeps the settle time at
the end of the run. :func:`lap_rows` turns the laps into rows of contour error (max and RMS,
to the commanded path and to the exact curve).
"""

from dataclasses import asdict, dataclass, replace
import math
from typing import Optional

import numpy as np

from sr4c_contour.core.experiment.error_table import (
    compute_error_table, ROW_CONTOUR_COMMANDED, ROW_CONTOUR_EXACT)
from sr4c_contour.core.experiment.run_record import RunRecord


def lap_starts(u_desired: np.ndarray) -> np.ndarray:
    """
    Return the sample indices where a new lap starts (after the first).

    :param u_desired: desired path parameter per sample.
    :return: indices k where u drops by more than half its range from k - 1 to k.
    """
    u = np.asarray(u_desired, dtype=float)
    span = float(u.max() - u.min()) if u.size else 0.0
    if not span > 0.0:
        return np.zeros(0, dtype=int)
    return np.flatnonzero(np.diff(u) < -0.5 * span) + 1


def _slice(record: RunRecord, start: int, stop: int, lap: int) -> RunRecord:
    def cut(array: Optional[np.ndarray]) -> Optional[np.ndarray]:
        return None if array is None else array[start:stop]
    return replace(record, label=f'{record.label}_lap{lap:02d}', t_s=cut(record.t_s),
                   x_desired_m=cut(record.x_desired_m), x_actual_m=cut(record.x_actual_m),
                   u_desired=cut(record.u_desired),
                   contour_error_commanded_m=cut(record.contour_error_commanded_m),
                   contour_error_exact_m=cut(record.contour_error_exact_m),
                   contour_estimate_m=cut(record.contour_estimate_m),
                   eps_local_m=cut(record.eps_local_m), tau_nm=cut(record.tau_nm),
                   metadata={**record.metadata, 'lap': lap})


def split_laps(record: RunRecord) -> list[RunRecord]:
    """
    Cut a record into its laps (one record when the run has one lap).

    :param record: the run.
    :return: the laps, labelled ``<label>_lap01``, ``<label>_lap02``, ...
    """
    starts = lap_starts(record.u_desired)
    if not starts.size:
        return [record]
    bounds = [0, *starts.tolist(), record.n_samples]
    return [_slice(record, a, b, j + 1) for j, (a, b) in enumerate(zip(bounds, bounds[1:]))]


@dataclass(frozen=True)
class LapRow:
    """Contour error of one lap, um (exact: NaN when the run has no exact curve)."""

    lap: int
    t_start_s: float
    max_um: float
    rms_um: float
    exact_max_um: float
    exact_rms_um: float

    def to_dict(self) -> dict:
        """
        Return the row as a JSON-safe mapping (None for a missing exact curve).

        :return: the fields by name.
        """
        return {key: (None if isinstance(value, float) and math.isnan(value) else value)
                for key, value in asdict(self).items()}


def lap_rows(record: RunRecord) -> list[LapRow]:
    """
    Return the contour error of every lap of a run.

    :param record: the run.
    :return: one row per lap (empty when the run has one lap).
    """
    laps = split_laps(record)
    if len(laps) < 2:
        return []
    rows = []
    for j, lap in enumerate(laps, start=1):
        table = compute_error_table(lap, t_from_s=float(lap.t_s[0]))
        commanded = table.row(ROW_CONTOUR_COMMANDED)
        exact = (table.row(ROW_CONTOUR_EXACT) if ROW_CONTOUR_EXACT in table.row_names
                 else None)
        rows.append(LapRow(j, float(lap.t_s[0]), commanded.max_um, commanded.rms_um,
                           float('nan') if exact is None else exact.max_um,
                           float('nan') if exact is None else exact.rms_um))
    return rows


def format_lap_rows(label: str, rows: list[LapRow]) -> str:
    """
    Return a small table of the laps of one run.

    :param label: the run.
    :param rows: its laps.
    :return: text.
    """
    lines = [f'Laps of {label}: contour error to the commanded path (and to the exact curve), um',
             f'{"lap":>4} {"t0 s":>8} {"max":>9} {"RMS":>9} {"exact max":>10} {"exact RMS":>10}']
    for row in rows:
        lines.append(f'{row.lap:>4d} {row.t_start_s:>8.2f} {row.max_um:>9.3f} {row.rms_um:>9.3f}'
                     f' {row.exact_max_um:>10.3f} {row.exact_rms_um:>10.3f}')
    return '\n'.join(lines)
