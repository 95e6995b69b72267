"""
Error metrics of a contouring run: the recorded time series, Eq. 37 and Tables 3/4.

Input is plain numpy time series in SI units (a :class:`RunRecord`), so the offline experiment
and the bag analysis share this code without depending on paths, controllers or nodes.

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
"""

from dataclasses import dataclass, field
import json
import math
import os
import pathlib
from typing import Any, Mapping, Optional, Sequence

import numpy as np

from sr4c_contour.core.errors import ExperimentError, format_value

UM_PER_M = 1e6
NPZ_FORMAT = 'sr4c_contour.run_record/1'

ROW_TRACKING_Y = 'Tracking error-Y'
ROW_TRACKING_Z = 'Tracking error-Z'
ROW_CONTOUR_COMMANDED = 'Contour error (commanded path)'
ROW_CONTOUR_EXACT = 'Contour error (exact lemniscate)'
ROW_CONTOUR_ESTIMATE = 'Contour estimate Eq. 7'
ROW_ESTIMATE_ERROR = 'Estimate error (Eq. 7 - true)'
ROW_NAMES: tuple[str, ...] = (ROW_TRACKING_Y, ROW_TRACKING_Z, ROW_CONTOUR_COMMANDED,
                              ROW_CONTOUR_EXACT, ROW_CONTOUR_ESTIMATE, ROW_ESTIMATE_ERROR)

# The paper's tables have a single "Contour error" row; which of ours it corresponds to is not
# stated. Reports set it against the commanded-path row by default (see report.py).
PAPER_ROW_CONTOUR = 'Contour error'


class MetricsError(ExperimentError):
    """Input to a metric (time stamps, values, evaluation window) is invalid."""


class RecordError(MetricsError):
    """A :class:`RunRecord` field is missing, wrongly shaped, non-finite or inconsistent."""


def json_default(value: Any) -> Any:
    """
    Convert numpy scalars and arrays for ``json.dumps(default=...)``.

    :param value: an object ``json`` cannot serialise by itself.
    :return: a plain Python equivalent (float, int, bool or list).
    :raises TypeError: for anything else, as ``json`` expects.
    """
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, pathlib.PurePath):
        return str(value)
    raise TypeError(f'{type(value).__name__} is not JSON serialisable: {value!r:.80}')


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


# name -> number of columns (None: 1-D); the optional fields may be None.
_ARRAY_FIELDS: dict[str, Optional[int]] = {
    't_s': None,
    'x_desired_m': 3,
    'x_actual_m': 3,
    'u_desired': None,
    'contour_error_commanded_m': None,
    'contour_error_exact_m': None,
    'contour_estimate_m': None,
    'eps_local_m': 3,
    'tau_nm': 6,
}
_OPTIONAL_FIELDS = frozenset({'contour_error_exact_m', 'eps_local_m', 'tau_nm'})
_STRING_FIELDS = ('label', 'path_name', 'controller_name', 'plant_name')


@dataclass(frozen=True, eq=False)
class RunRecord:
    """
    The time series of one run, in SI units, positions in the world (robot base) frame.

    Arrays are copied to read-only float64 on construction. ``eq=False``: records hold arrays,
    compare their fields with numpy.

    :param label: short unique name of the run, used in tables and legends.
    :param path_name: the commanded path (e.g. 'nurbs', 'quintic_rest_to_rest').
    :param controller_name: the controller.
    :param plant_name: the simulated or real plant.
    :param t_s: time stamps, strictly increasing, shape (K,).
    :param x_desired_m: desired TCP position on the commanded path, shape (K, 3).
    :param x_actual_m: actual TCP position, shape (K, 3).
    :param u_desired: path parameter of the desired point, shape (K,).
    :param contour_error_commanded_m: distance to the commanded path (foot point), shape (K,).
    :param contour_error_exact_m: distance to the exact lemniscate, shape (K,), or None.
    :param contour_estimate_m: Eq. 7 tangent estimate of the contour error, shape (K,).
    :param eps_local_m: error in the local frame (b, n, t components), shape (K, 3), or None.
    :param tau_nm: joint torques in N m, shape (K, 6), or None.
    :param metadata: the scenario's parameters; must be JSON-serialisable (numpy scalars and
        arrays are converted; after a file round trip they come back as Python values).
    :raises RecordError: naming the offending field.
    """

    label: str
    path_name: str
    controller_name: str
    plant_name: str
    t_s: np.ndarray
    x_desired_m: np.ndarray
    x_actual_m: np.ndarray
    u_desired: np.ndarray
    contour_error_commanded_m: np.ndarray
    contour_error_exact_m: Optional[np.ndarray]
    contour_estimate_m: np.ndarray
    eps_local_m: Optional[np.ndarray] = None
    tau_nm: Optional[np.ndarray] = None
    metadata: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        """Validate and freeze every field; see the class docstring."""
        for name in _STRING_FIELDS:
            value = getattr(self, name)
            if not isinstance(value, str):
                raise RecordError(f'RunRecord field {name!r} must be a str, got {value!r:.80}')
        if not self.label:
            raise RecordError("RunRecord field 'label' must not be empty")
        where = f'RunRecord {self.label!r}'
        k_samples = None
        for name, columns in _ARRAY_FIELDS.items():
            value = getattr(self, name)
            if value is None:
                if name in _OPTIONAL_FIELDS:
                    continue
                raise RecordError(f'{where}: field {name!r} is required, got None')
            try:
                array = np.array(value, dtype=float)
            except (TypeError, ValueError) as exc:
                raise RecordError(f'{where}: field {name!r} must be numeric: {exc}') from exc
            if k_samples is None:
                if array.ndim != 1 or array.size < 2:
                    raise RecordError(
                        f'{where}: field {name!r} must have shape (K,) with K >= 2, '
                        f'got {array.shape}')
                k_samples = array.size
            expected = (k_samples,) if columns is None else (k_samples, columns)
            if array.shape != expected:
                raise RecordError(
                    f'{where}: field {name!r} has shape {array.shape}, expected {expected}')
            bad = np.argwhere(~np.isfinite(array))
            if bad.size:
                raise RecordError(
                    f'{where}: field {name!r} must be finite, got {array[tuple(bad[0])]!r} '
                    f'at index {tuple(int(i) for i in bad[0])}')
            array.setflags(write=False)
            object.__setattr__(self, name, array)
        steps = np.diff(self.t_s)
        if np.any(steps <= 0.0):
            k = int(np.argmax(steps <= 0.0))
            raise RecordError(
                f"{where}: field 't_s' must increase strictly, got t_s[{k}] = "
                f'{format_value(self.t_s[k])}, t_s[{k + 1}] = {format_value(self.t_s[k + 1])}')
        if not isinstance(self.metadata, Mapping):
            raise RecordError(
                f"{where}: field 'metadata' must be a mapping, got {type(self.metadata).__name__}")
        try:
            json.dumps(self.metadata, default=json_default, allow_nan=False)
        except (TypeError, ValueError) as exc:
            raise RecordError(
                f"{where}: field 'metadata' is not JSON-serialisable: {exc}") from exc
        object.__setattr__(self, 'metadata', dict(self.metadata))

    @property
    def n_samples(self) -> int:
        """Return the number of samples K."""
        return int(self.t_s.size)

    @property
    def duration_s(self) -> float:
        """Return the recorded duration ``t_s[-1] - t_s[0]`` in s."""
        return float(self.t_s[-1] - self.t_s[0])

    @property
    def tracking_error_m(self) -> np.ndarray:
        """Return the tracking error ``x_actual - x_desired`` in m, shape (K, 3)."""
        return self.x_actual_m - self.x_desired_m

    def to_npz(self, path: 'str | os.PathLike[str]') -> pathlib.Path:
        """
        Write the record to a compressed ``.npz`` file (metadata as JSON inside).

        Absent optional fields are not written. The file is written at ``path`` exactly
        (numpy would otherwise append ``.npz``).

        :param path: output file.
        :return: the path written.
        """
        out = pathlib.Path(path)
        arrays: dict[str, np.ndarray] = {'format': np.array(NPZ_FORMAT)}
        for name in _STRING_FIELDS:
            arrays[name] = np.array(getattr(self, name))
        for name in _ARRAY_FIELDS:
            value = getattr(self, name)
            if value is not None:
                arrays[name] = value
        arrays['metadata_json'] = np.array(
            json.dumps(self.metadata, default=json_default, allow_nan=False, sort_keys=True))
        with out.open('wb') as stream:
            np.savez_compressed(stream, **arrays)
        return out

    @classmethod
    def from_npz(cls, path: 'str | os.PathLike[str]') -> 'RunRecord':
        """
        Read a record written by :meth:`to_npz`.

        :param path: input file.
        :return: the record, validated again.
        :raises RecordError: if the file is not a run record or a required field is missing.
        """
        with np.load(pathlib.Path(path), allow_pickle=False) as data:
            names = set(data.files)
            fmt = str(data['format'][()]) if 'format' in names else None
            if fmt != NPZ_FORMAT:
                raise RecordError(f'{path}: format is {fmt!r}, expected {NPZ_FORMAT!r}')
            kwargs: dict[str, Any] = {}
            for name in (*_STRING_FIELDS, *_ARRAY_FIELDS, 'metadata_json'):
                if name not in names:
                    if name in _OPTIONAL_FIELDS:
                        kwargs[name] = None
                        continue
                    raise RecordError(f'{path}: required field {name!r} is missing')
                value = data[name]
                kwargs[name] = str(value[()]) if value.dtype.kind == 'U' else np.array(value)
        kwargs['metadata'] = json.loads(kwargs.pop('metadata_json'))
        return cls(**kwargs)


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


def _find_row(rows: Sequence[ErrorRow], name: str, owner: str) -> ErrorRow:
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
        the record has no exact contour error.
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
        return _find_row(self.rows, name, f'ErrorTable {self.label!r}')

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
    return ErrorTable(
        label=record.label, path_name=record.path_name,
        controller_name=record.controller_name, plant_name=record.plant_name, rows=rows,
        t_from_s=float(t_from_s), t_start_s=float(t[0]), t_end_s=float(t[-1]),
        n_samples=int(t.size))


@dataclass(frozen=True)
class PaperTable:
    """
    A table as published (Wang et al., Symmetry 2022, 14, 2533), values in um.

    :param key: short identifier ('table3_nurbs', 'table4_quintic').
    :param title: the paper's caption.
    :param path_kind: 'nurbs' or 'quintic': which of our paths it is compared with.
    :param rows: the published rows, named as in the paper.
    """

    key: str
    title: str
    path_kind: str
    rows: tuple[ErrorRow, ...]

    def row(self, name: str) -> ErrorRow:
        """
        Return the row called ``name``.

        :param name: 'Tracking error-Y', 'Tracking error-Z' or 'Contour error'.
        :return: the row.
        :raises KeyError: if the table has no such row.
        """
        return _find_row(self.rows, name, f'PaperTable {self.key!r}')

    def to_dict(self) -> dict[str, Any]:
        """
        Return a JSON-ready dictionary.

        :return: the table as plain Python types.
        """
        return {'key': self.key, 'title': self.title, 'path_kind': self.path_kind,
                'rows': [{'name': r.name, 'max_um': r.max_um, 'rms_um': r.rms_um}
                         for r in self.rows]}


PAPER_TABLE_3_NURBS = PaperTable(
    key='table3_nurbs', title='Table 3. Error value of the NURBS curve.', path_kind='nurbs',
    rows=(ErrorRow(ROW_TRACKING_Y, 27.792, 4.721), ErrorRow(ROW_TRACKING_Z, 24.231, 3.134),
          ErrorRow(PAPER_ROW_CONTOUR, 9.922, 1.536)))
PAPER_TABLE_4_QUINTIC = PaperTable(
    key='table4_quintic', title='Table 4. Error value of the five-order polynomial curve.',
    path_kind='quintic',
    rows=(ErrorRow(ROW_TRACKING_Y, 142.72, 76.03), ErrorRow(ROW_TRACKING_Z, 117.13, 53.14),
          ErrorRow(PAPER_ROW_CONTOUR, 39.72, 24.06)))
PAPER_TABLES: tuple[PaperTable, ...] = (PAPER_TABLE_3_NURBS, PAPER_TABLE_4_QUINTIC)
PAPER_NOTE = (
    'Paper values: Wang et al., Symmetry 2022, 14, 2533, Tables 3 and 4. Its conclusions say the '
    'contour error RMS "decreases from 39.72 um to 9.922 um": those are the maxima; the RMS '
    'values of the tables are 24.06 um and 1.536 um. The paper does not say whether its contour '
    'error is measured to the commanded curve or to the exact lemniscate, nor its duration, '
    'time law, gains or plant non-idealities.')


def paper_table_for(path_name: str) -> Optional[PaperTable]:
    """
    Pick the published table to compare a run with, from its path name.

    A name containing 'nurbs' maps to Table 3; one containing 'quintic' or 'poly' to Table 4
    (case-insensitive, 'nurbs' first).

    :param path_name: the run's path name.
    :return: the table, or None if the name matches neither.
    """
    name = path_name.lower()
    if 'nurbs' in name:
        return PAPER_TABLE_3_NURBS
    if 'quintic' in name or 'poly' in name:
        return PAPER_TABLE_4_QUINTIC
    return None
