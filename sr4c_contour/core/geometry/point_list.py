"""
Point lists from files: a measured or digitised path as CSV or YAML, units required.

YAML::

    units: mm            # mm | m, required
    closed: true         # optional: true | false (default: detected, see point_fit)
    points: [[x, y, z], ...]     # or [x, y] rows: z = 0

CSV: ``#`` starts a comment (a header comment saying what the points are is welcome), the first
other line names the columns with their unit, ``x_mm,y_mm,z_mm`` or ``x_m,y_m,z_m`` (or only
the x and y columns: z = 0), then one point per line. ``units`` is required for the reason the
NURBS path files require it: 420 means 0.42 m or 420 m.
"""

import csv
import io
import os
from typing import Mapping

import numpy as np
from sr4c_contour.core.errors import GeometryError
from sr4c_contour.core.geometry.path_file import UNITS_PER_M
import yaml

YAML_KEYS = ('units', 'points', 'closed')


class PointListError(GeometryError):
    """A point list (file or mapping) is malformed: units, columns, values, keys."""


def _rows_to_points(source: str, rows: list, units: str) -> np.ndarray:
    """
    Check rows of 2 or 3 numbers and return them as (N, 3) points in metres.

    :param source: name for messages.
    :param rows: the rows (lists of numbers).
    :param units: 'mm' or 'm'.
    :return: (N, 3) float array, m.
    :raises PointListError: for a row of another length or a value that is not a finite number.
    """
    width = len(rows[0]) if rows and isinstance(rows[0], (list, tuple)) else 0
    if width not in (2, 3):
        raise PointListError(f'{source}: points must be rows of 2 or 3 numbers, got '
                             f'{rows[0] if rows else "no rows"!r:.60}')
    points = np.zeros((len(rows), 3))
    for i, row in enumerate(rows):
        if not isinstance(row, (list, tuple)) or len(row) != width:
            raise PointListError(f'{source}: point {i} must have {width} numbers like the '
                                 f'first, got {row!r:.60}')
        for j, value in enumerate(row):
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
                    np.isfinite(value)):
                raise PointListError(f'{source}: point {i}, column {j + 1}: expected a finite '
                                     f'number, got {value!r:.40}')
            points[i, j] = value
    return points / UNITS_PER_M[units]


def points_from_mapping(data: Mapping,
                        source: str = '<mapping>') -> 'tuple[np.ndarray, bool | None]':
    """
    Read a point list mapping (the YAML form).

    :param data: the mapping.
    :param source: name for messages.
    :return: ((N, 3) points in m, the ``closed`` key or None).
    :raises PointListError: for unknown or missing keys, bad units, rows or ``closed``.
    """
    unknown = sorted(str(key) for key in data if key not in YAML_KEYS)
    if unknown:
        raise PointListError(f'{source}: unknown key(s) {", ".join(unknown)}; allowed: '
                             f'{", ".join(YAML_KEYS)}')
    units = data.get('units')
    if units not in UNITS_PER_M:
        raise PointListError(f'{source}: units is required, one of {", ".join(UNITS_PER_M)}; '
                             f'got {units!r}')
    rows = data.get('points')
    if not isinstance(rows, (list, tuple)) or not rows:
        raise PointListError(f'{source}: points must be a non-empty list of rows')
    closed = data.get('closed')
    if closed is not None and not isinstance(closed, bool):
        raise PointListError(f'{source}: closed must be true or false, got {closed!r}')
    return _rows_to_points(source, list(rows), units), closed


def points_from_csv(text: str, source: str = '<csv>') -> np.ndarray:
    """
    Read a point list in CSV.

    :param text: the file's text.
    :param source: name for messages.
    :return: (N, 3) points, m.
    :raises PointListError: for a missing or unknown header, mixed units, a bad value.
    """
    lines = [(number, line) for number, line in enumerate(text.splitlines(), start=1)
             if line.strip() and not line.lstrip().startswith('#')]
    if not lines:
        raise PointListError(f'{source}: no header line (x_mm,y_mm,z_mm or x_m,y_m,z_m)')
    header_line, header = lines[0]
    names = [name.strip() for name in next(csv.reader(io.StringIO(header)))]
    units = {name.rpartition('_')[2] for name in names}
    axes = [name.rpartition('_')[0] for name in names]
    if axes not in (['x', 'y'], ['x', 'y', 'z']) or len(units) != 1 or not (
            units <= set(UNITS_PER_M)):
        raise PointListError(f'{source}:{header_line}: the header must name the columns with '
                             f'one unit, x_mm,y_mm,z_mm or x_m,y_m,z_m (z optional), got '
                             f'{header.strip()!r}')
    rows = []
    for number, line in lines[1:]:
        fields = next(csv.reader(io.StringIO(line)))
        if len(fields) != len(names):
            raise PointListError(f'{source}:{number}: expected {len(names)} values, got '
                                 f'{len(fields)}')
        try:
            rows.append([float(field) for field in fields])
        except ValueError as error:
            raise PointListError(f'{source}:{number}: {error}') from error
    if not rows:
        raise PointListError(f'{source}: no points after the header')
    return _rows_to_points(source, rows, units.pop())


def load_points(path: 'str | os.PathLike') -> 'tuple[np.ndarray, bool | None]':
    """
    Read a point list file: ``.csv`` as CSV, anything else as YAML.

    :param path: the file.
    :return: ((N, 3) points in m, the file's ``closed`` key or None).
    :raises PointListError: for a file that cannot be read or is malformed.
    """
    source = os.fspath(path)
    try:
        with open(source, encoding='utf-8') as stream:
            text = stream.read()
    except (OSError, UnicodeDecodeError) as error:
        raise PointListError(f'cannot read point list {source!r}: {error}') from error
    if source.lower().endswith('.csv'):
        return points_from_csv(text, source), None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as error:
        raise PointListError(f'{source}: invalid YAML: {error}') from error
    if not isinstance(data, Mapping):
        raise PointListError(f'{source}: top level must be a mapping of {", ".join(YAML_KEYS)}')
    return points_from_mapping(data, source)
