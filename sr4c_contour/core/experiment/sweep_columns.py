"""
The columns of a sweep's results table, and one point's record turned into a row.

One row per point: ``point`` (its index), one column per axis (the value, or the factor of a
scale axis), ``seed`` (the noise seed), ``status`` (:class:`Status`), ``error`` (the refusal or
failure, one line), ``saturated_steps``, then max and RMS in um of every row of the run's error
table (:data:`METRIC_COLUMNS`, ``<kind>_max_um`` / ``<kind>_rms_um``: tracking Y and Z,
contour error to the commanded path and to the exact curve, the Eq. 7 estimate and its
error), and last ``wall_time_s``, the only column that depends on the machine.
"""

import enum
import json
import math
from typing import Any, Mapping

from sr4c_contour.core.experiment.error_table import (
    ErrorTable, ROW_CONTOUR_COMMANDED, ROW_CONTOUR_ESTIMATE, ROW_CONTOUR_EXACT,
    ROW_ESTIMATE_ERROR, ROW_TRACKING_Y, ROW_TRACKING_Z)


class Status(enum.StrEnum):
    """The outcome of one point."""

    OK = 'ok'
    FAILED = 'failed'            # the run raised (a solver error, a plant blow-up, ...)
    INFEASIBLE = 'infeasible'    # the path check refused the point's path; it did not run
    LOST = 'lost'                # the worker running it died more often than allowed


#: Error kinds of a run's table and their column stems.
METRIC_KINDS: tuple[tuple[str, str], ...] = (
    (ROW_TRACKING_Y, 'tracking_y'), (ROW_TRACKING_Z, 'tracking_z'),
    (ROW_CONTOUR_COMMANDED, 'contour_commanded'), (ROW_CONTOUR_EXACT, 'contour_exact'),
    (ROW_CONTOUR_ESTIMATE, 'contour_estimate'), (ROW_ESTIMATE_ERROR, 'estimate_error'))
#: Metric columns of the results table, um.
METRIC_COLUMNS: tuple[str, ...] = tuple(f'{stem}_{measure}_um' for _, stem in METRIC_KINDS
                                        for measure in ('max', 'rms'))
LEADING_COLUMNS = ('point',)
TRAILING_COLUMNS = ('seed', 'status', 'error', 'saturated_steps', *METRIC_COLUMNS,
                    'wall_time_s')
#: The columns whose value depends on the machine, not on the sweep.
MEASURED_COLUMNS = ('wall_time_s',)


def table_columns(axis_columns: tuple[str, ...]) -> tuple[str, ...]:
    """
    Return every column of a sweep's table.

    :param axis_columns: one per axis, in axis order.
    :return: the columns, in table order.
    """
    return LEADING_COLUMNS + tuple(axis_columns) + TRAILING_COLUMNS


def metric_values(table: ErrorTable | None) -> dict[str, float]:
    """
    Return the metric columns of one run's error table (NaN for a row the table lacks).

    :param table: the table, or None for a point that did not complete.
    :return: column -> value in um.
    """
    values = {column: math.nan for column in METRIC_COLUMNS}
    for row in () if table is None else table.rows:
        stem = dict(METRIC_KINDS).get(row.name)
        if stem is not None:
            values[f'{stem}_max_um'] = row.max_um
            values[f'{stem}_rms_um'] = row.rms_um
    return values


def format_cell(value: Any) -> str:
    """
    Write one value of the table as text that reads back to the same value.

    Floats use ``repr`` (the shortest text that parses to the same 64 bits); NaN and None are
    empty; lists are JSON.

    :param value: a number, string, list, None or bool.
    :return: the cell's text.
    """
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return ''
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, (list, tuple)):
        return json.dumps(list(value))
    return ' '.join(str(value).split())  # one line, so a torn line is the last one


def parse_cell(text: str) -> Any:
    """
    Read one cell back (the inverse of :func:`format_cell` for numbers and lists).

    :param text: the cell's text.
    :return: int, float, list, None (empty) or the string itself.
    """
    if text == '':
        return None
    if text in ('true', 'false'):
        return text == 'true'
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        pass
    if text.startswith('['):
        try:
            return json.loads(text)
        except json.JSONDecodeError:
            return text
    return text


def row_text(columns: tuple[str, ...], record: Mapping[str, Any]) -> list[str]:
    """
    Return one record as the cells of a row.

    :param columns: the table's columns.
    :param record: column -> value (a missing column is empty).
    :return: the cells, in column order.
    """
    return [format_cell(record.get(column)) for column in columns]
