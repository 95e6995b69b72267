"""
The time series of one run (:class:`RunRecord`), validated, and its ``.npz`` file.

Everything is SI, positions in the world (robot base) frame; the conventions of the error
signals are those of :mod:`~sr4c_contour.core.experiment.metrics`.
"""

from dataclasses import dataclass, field
import json
import os
import pathlib
from typing import Any, Mapping, Optional

import numpy as np

from sr4c_contour.core.errors import format_value
from sr4c_contour.core.experiment.metrics import MetricsError

NPZ_FORMAT = 'sr4c_contour.run_record/1'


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


# name -> number of columns (None: 1-D; JOINTS: one per joint of the arm, six or more); the
# optional fields may be None.
JOINTS = -1
_ARRAY_FIELDS: dict[str, Optional[int]] = {
    't_s': None,
    'x_desired_m': 3,
    'x_actual_m': 3,
    'u_desired': None,
    'contour_error_commanded_m': None,
    'contour_error_exact_m': None,
    'contour_estimate_m': None,
    'eps_local_m': 3,
    'tau_nm': JOINTS,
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
    :param tau_nm: joint torques in N m, shape (K, joints) (six or more), or None.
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
            if columns == JOINTS:
                columns = array.shape[1] if array.ndim == 2 and array.shape[1] >= 6 else 6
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
