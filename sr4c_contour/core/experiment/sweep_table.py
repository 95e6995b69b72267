"""
A sweep's results on disk: what the sweep is, and one row per point as the points finish.

``sweep.json`` says what the sweep is (its digest, axes, map); ``points.csv`` has one row per
point, appended as the points finish.

CSV, not Parquet: a record is appended as one line, written and flushed (and fsynced) as the
point finishes, so an interrupted sweep loses at most the line being written, which
:meth:`SweepTable.open` recognises (no end of line, or the wrong number of cells) and drops. A
Parquet file cannot be appended to (its footer, written last, describes every row group), so
the same guarantee would need one file per point or a rewrite per point; and CSV needs no
further dependency and reads everywhere (``pandas.read_csv``, a spreadsheet, ``column``).
Floats are written with ``repr``, the shortest text that reads back to the same 64 bits, so the
CSV loses nothing.

When the last point is in, the table is rewritten in point order (a new file renamed over the
old one, so a crash leaves one of the two whole): the same sweep then gives the same file,
byte for byte, whatever the number of workers and the order the points finished in, except
for :data:`~sr4c_contour.core.experiment.sweep_columns.MEASURED_COLUMNS` (wall time).
"""

import csv
import io
import json
import os
import pathlib
from typing import Any, Mapping

from sr4c_contour.core.experiment.sweep_columns import parse_cell, row_text, Status
from sr4c_contour.core.experiment.sweep_points import FORMAT, PreparedSweep
from sr4c_contour.core.experiment.sweep_spec import SweepError

MANIFEST = 'sweep.json'
TABLE = 'points.csv'


def manifest_of(sweep: PreparedSweep) -> dict[str, Any]:
    """
    Return what ``sweep.json`` holds: the sweep's identity, axes, map and points.

    :param sweep: the prepared sweep.
    :return: a JSON-ready mapping.
    """
    spec = sweep.spec
    return {
        'format': FORMAT, 'name': spec.name, 'description': spec.description,
        'source': str(pathlib.Path(spec.source).resolve()), 'digest': sweep.digest,
        'base_run': sweep.base_name,
        'scenario': None if spec.scenario is None else str(spec.scenario),
        'n_points': len(sweep.points), 'columns': list(sweep.columns),
        'axes': [{'key': a.key, 'column': a.column, 'scale': a.scale, 'group': a.group,
                  'log': a.log, 'values': list(a.values)} for a in spec.axes],
        'repeats': None if spec.repeats is None else {'key': spec.repeats.key,
                                                      'seeds': list(spec.repeats.seeds)},
        'map': {'metric': spec.map.metric, 'target_um': spec.map.target_um,
                'best': spec.map.best, 'aggregate': spec.map.aggregate.value},
    }


def read_manifest(out_dir: 'str | pathlib.Path') -> dict[str, Any]:
    """
    Read a sweep directory's ``sweep.json``.

    :param out_dir: the directory.
    :return: the manifest.
    :raises SweepError: when there is none or it is not a sweep's.
    """
    path = pathlib.Path(out_dir) / MANIFEST
    try:
        manifest = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as error:
        raise SweepError(f'{out_dir} is not a sweep directory: cannot read {path}: '
                         f'{error}') from error
    if not isinstance(manifest, dict) or manifest.get('format') != FORMAT:
        raise SweepError(f'{path} is not a sweep manifest of format {FORMAT}')
    return manifest


def _read_rows(path: pathlib.Path, columns: list[str]) -> tuple[list[list[str]], int]:
    """Return the whole rows of a table file and the number of torn lines dropped."""
    text = path.read_text()
    lines = list(csv.reader(io.StringIO(text)))
    if not lines or lines[0] != columns:
        raise SweepError(f'{path} does not have the columns of this sweep (header '
                         f'{lines[0][:4] if lines else "missing"}...)')
    rows, torn = lines[1:], 0
    if rows and not text.endswith('\n'):
        rows, torn = rows[:-1], 1  # the line a crash interrupted
    whole = [row for row in rows if len(row) == len(columns)]
    return whole, torn + len(rows) - len(whole)


def read_table(out_dir: 'str | pathlib.Path') -> list[dict[str, Any]]:
    """
    Read a sweep's table as one mapping per point (values parsed back).

    :param out_dir: the sweep directory.
    :return: the rows, in file order.
    :raises SweepError: when the directory holds no sweep table.
    """
    manifest = read_manifest(out_dir)
    path = pathlib.Path(out_dir) / TABLE
    if not path.exists():
        return []
    rows, _ = _read_rows(path, manifest['columns'])
    return [{c: parse_cell(v) for c, v in zip(manifest['columns'], row)} for row in rows]


class SweepTable:
    """The results table of one sweep, open for appending."""

    def __init__(self, out_dir: pathlib.Path, sweep: PreparedSweep,
                 rows: dict[int, list[str]], dropped: int) -> None:
        """
        Hold the rows found on disk (use :meth:`check` and :meth:`start`).

        :param out_dir: the sweep directory.
        :param sweep: the sweep.
        :param rows: point index -> cells already on disk.
        :param dropped: torn lines found on disk.
        """
        self.out_dir, self.sweep = out_dir, sweep
        self.path = out_dir / TABLE
        self.rows = rows
        self.dropped = dropped
        self._file = None

    @classmethod
    def check(cls, out_dir: 'str | pathlib.Path', sweep: PreparedSweep,
              resume: bool) -> 'SweepTable':
        """
        Look at the output directory without writing to it.

        :param out_dir: the directory (it may not exist yet).
        :param sweep: the sweep.
        :param resume: continue a table of this sweep found there.
        :return: the table (the done points in :attr:`rows`).
        :raises SweepError: when the directory holds another sweep's table, or this sweep's
            without ``resume``.
        """
        out = pathlib.Path(out_dir)
        if out.exists() and not out.is_dir():
            raise SweepError(f'output {out} exists and is not a directory')
        if not (out / MANIFEST).exists():
            if (out / TABLE).exists():
                raise SweepError(f'{out} holds a {TABLE} without {MANIFEST}; refusing to '
                                 'overwrite it (choose another --out)')
            return cls(out, sweep, {}, 0)
        manifest = read_manifest(out)
        if manifest.get('digest') != sweep.digest:
            raise SweepError(
                f'{out} holds the table of another sweep ({manifest.get("name")!r} from '
                f'{manifest.get("source")}, {manifest.get("n_points")} points); choose '
                'another --out or remove it')
        rows, dropped = ({}, 0)
        if (out / TABLE).exists():
            whole, dropped = _read_rows(out / TABLE, list(sweep.columns))
            rows = {int(row[0]): row for row in whole}
        if rows and not resume:
            raise SweepError(f'{out} already holds {len(rows)} of {len(sweep.points)} points of '
                             'this sweep; add --resume to continue it (or choose another --out)')
        return cls(out, sweep, rows, dropped)

    @property
    def done(self) -> set[int]:
        """Return the indices of the points that have a record."""
        return set(self.rows)

    def failures(self) -> int:
        """
        Return the number of recorded points whose status is not ok.

        :return: the count.
        """
        at = self.sweep.columns.index('status')
        return sum(row[at] != Status.OK.value for row in self.rows.values())

    def start(self) -> None:
        """Write the manifest and open the table for appending (dropping a torn last line)."""
        self.out_dir.mkdir(parents=True, exist_ok=True)
        manifest = self.out_dir / MANIFEST
        if not manifest.exists():
            _replace(manifest, json.dumps(manifest_of(self.sweep), indent=1) + '\n')
        if not self.path.exists() or self.dropped:
            self._rewrite(sorted(self.rows))
        self._file = open(self.path, 'a', newline='')

    def append(self, record: Mapping[str, Any]) -> None:
        """
        Append one point's record and make it durable before returning.

        :param record: column -> value (``point`` required).
        """
        cells = row_text(self.sweep.columns, record)
        self._file.write(_line(cells))
        self._file.flush()
        os.fsync(self._file.fileno())
        self.rows[int(record['point'])] = cells

    def finish(self) -> None:
        """Close the table; once every point is in, rewrite it in point order."""
        if self._file is not None:
            self._file.close()
            self._file = None
        if len(self.rows) == len(self.sweep.points):
            self._rewrite(sorted(self.rows))

    def _rewrite(self, order: list[int]) -> None:
        text = _line(list(self.sweep.columns)) + ''.join(_line(self.rows[i]) for i in order)
        _replace(self.path, text)


def _line(cells: list[str]) -> str:
    buffer = io.StringIO()
    csv.writer(buffer, lineterminator='\n').writerow(cells)
    return buffer.getvalue()


def _replace(path: pathlib.Path, text: str) -> None:
    """Write a file whole: a new file, synced, renamed over the old one."""
    tmp = path.with_name(path.name + '.tmp')
    with open(tmp, 'w', newline='') as handle:
        handle.write(text)
        handle.flush()
        os.fsync(handle.fileno())
    os.replace(tmp, path)
