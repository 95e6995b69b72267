"""
Text and JSON reports of error tables, shaped like the paper's Tables 3 and 4 (values in um).

The paper's tables have one "Contour error" row and do not say what it is measured against; it
is set next to our ``paper_contour_row`` (default: distance to the commanded path) and the
choice is printed with every comparison.
"""

import json
import os
import pathlib
from typing import Any, Mapping, Optional, Union

from sr4c_contour.analysis.errors import ReportError
from sr4c_contour.core.experiment.error_table import (
    ErrorRow, ErrorTable, ROW_CONTOUR_COMMANDED, ROW_CONTOUR_ESTIMATE, ROW_CONTOUR_EXACT,
    ROW_ESTIMATE_ERROR, ROW_NAMES, ROW_TRACKING_Y, ROW_TRACKING_Z)
from sr4c_contour.core.experiment.paper_tables import (
    PAPER_NOTE, PAPER_ROW_CONTOUR, paper_table_for, PAPER_TABLES, PaperTable)
from sr4c_contour.core.experiment.run_record import json_default

RESULTS_SCHEMA = 'sr4c_contour.results/1'
_NAME_WIDTH = 34
_COL_WIDTH = 13


def _fmt(value: Optional[float]) -> str:
    """
    Format a value in um with five significant digits, as the paper prints them.

    :param value: the value, or None for a missing one.
    :return: the text, '-' if missing.
    """
    return '-' if value is None else f'{value:.5g}'


def _ratio(ours: float, paper: float) -> Optional[float]:
    """
    Return ours / paper, or None when the paper's value is zero.

    :param ours: our value.
    :param paper: the published value.
    :return: the ratio or None.
    """
    return None if paper == 0.0 else ours / paper


def _fmt_ratio(value: Optional[float]) -> str:
    """
    Format a ratio with three significant digits.

    :param value: the ratio or None.
    :return: the text, '-' if missing.
    """
    return '-' if value is None else f'{value:.3g}'


def _line(name: str, cells: list[str]) -> str:
    """
    Lay out one table line: the row name left-aligned, the cells right-aligned.

    :param name: first column.
    :param cells: the other columns.
    :return: the line without trailing spaces.
    """
    return (name.ljust(_NAME_WIDTH) + ''.join(c.rjust(_COL_WIDTH) for c in cells)).rstrip()


def _run_line(table: ErrorTable) -> str:
    """
    Describe the run and the evaluation window of a table.

    :param table: the table.
    :return: one line of text.
    """
    return (f'run {table.label!r}: path {table.path_name}, controller {table.controller_name}, '
            f'plant {table.plant_name}; window t = {table.t_start_s:.6g} .. {table.t_end_s:.6g} s '
            f'(requested t >= {table.t_from_s:.6g} s), {table.n_samples} samples')


def format_paper_table(table: Union[ErrorTable, PaperTable], title: str) -> str:
    """
    Format one table like the paper's Tables 3/4: rows, then max(|e|)/um and |e|_rms/um.

    :param table: our table (the run and window are printed under it) or a published one.
    :param title: the caption.
    :return: the text, lines separated by newlines, ending with a newline.
    """
    header = _line('Error value', ['max(|e|)/um', '|e|_rms/um'])
    lines = [title, header, '-' * len(header)]
    lines += [_line(row.name, [_fmt(row.max_um), _fmt(row.rms_um)]) for row in table.rows]
    if isinstance(table, ErrorTable):
        lines.append(_run_line(table))
    else:
        lines.append(f'published values ({table.key})')
    return '\n'.join(lines) + '\n'


def _paper_row(paper: PaperTable, our_row: str, paper_contour_row: str) -> Optional[ErrorRow]:
    """
    Return the published row that corresponds to one of our rows, if any.

    :param paper: the published table.
    :param our_row: one of our row names.
    :param paper_contour_row: our row the paper's 'Contour error' is set against.
    :return: the published row or None.
    """
    name = PAPER_ROW_CONTOUR if our_row == paper_contour_row else our_row
    try:
        return paper.row(name)
    except KeyError:
        return None


def _check_inputs(tables: Mapping[str, ErrorTable], paper_contour_row: str) -> None:
    """
    Validate the common report arguments.

    :param tables: label -> table.
    :param paper_contour_row: one of our row names.
    :raises ReportError: on an empty mapping, a non-table value or an unknown row name.
    """
    if not tables:
        raise ReportError('tables must contain at least one ErrorTable, got none')
    for label, table in tables.items():
        if not isinstance(table, ErrorTable):
            raise ReportError(f'tables[{label!r}] must be an ErrorTable, got '
                              f'{type(table).__name__}')
    if paper_contour_row not in ROW_NAMES:
        raise ReportError(f'paper_contour_row must be one of {ROW_NAMES}, got '
                          f'{paper_contour_row!r}')


def _paper_for(label: str, table: ErrorTable,
               paper_tables: Optional[Mapping[str, Optional[PaperTable]]]) -> Optional[PaperTable]:
    """
    Choose the published table for a run: explicit mapping first, else by path name.

    :param label: the run's label.
    :param table: the run's table.
    :param paper_tables: optional label -> published table (None: no comparison).
    :return: the published table or None.
    """
    if paper_tables is not None and label in paper_tables:
        return paper_tables[label]
    return paper_table_for(table.path_name)


def format_comparison(tables: Mapping[str, ErrorTable], paper: bool = True,
                      paper_tables: Optional[Mapping[str, Optional[PaperTable]]] = None,
                      paper_contour_row: str = ROW_CONTOUR_COMMANDED) -> str:
    """
    Format our tables next to the paper's values and the ratio ours / paper.

    Each run gets a block; with ``paper`` the published table is chosen by
    :func:`~sr4c_contour.core.experiment.paper_tables.paper_table_for` from the path name unless
    ``paper_tables`` names one (or None) for the label. With two or more runs a side-by-side
    table of our values follows. Values are in um.

    :param tables: label -> our table.
    :param paper: add the published values, the ratios and the note on the paper.
    :param paper_tables: optional label -> published table overriding the choice by path name.
    :param paper_contour_row: our row that the paper's single 'Contour error' row is set against.
    :return: the text, ending with a newline.
    :raises ReportError: on empty input or an unknown row name.
    """
    _check_inputs(tables, paper_contour_row)
    blocks = []
    for label, table in tables.items():
        published = _paper_for(label, table, paper_tables) if paper else None
        lines = [f'== {label} ==', _run_line(table)]
        if published is None:
            header = _line('Error value', ['max/um', 'rms/um'])
            if paper:
                lines.append('no published table for this path')
            lines += [header, '-' * len(header)]
            lines += [_line(r.name, [_fmt(r.max_um), _fmt(r.rms_um)]) for r in table.rows]
        else:
            lines.append(f'paper: {published.title} (its {PAPER_ROW_CONTOUR!r} is set against '
                         f'{paper_contour_row!r})')
            header = _line('Error value', ['max/um', 'paper max', 'ratio', 'rms/um',
                                           'paper rms', 'ratio'])
            lines += [header, '-' * len(header)]
            for row in table.rows:
                ref = _paper_row(published, row.name, paper_contour_row)
                cells = [_fmt(row.max_um), _fmt(None if ref is None else ref.max_um),
                         _fmt_ratio(None if ref is None else _ratio(row.max_um, ref.max_um)),
                         _fmt(row.rms_um), _fmt(None if ref is None else ref.rms_um),
                         _fmt_ratio(None if ref is None else _ratio(row.rms_um, ref.rms_um))]
                lines.append(_line(row.name, cells))
        blocks.append('\n'.join(lines))
    if len(tables) > 1:
        blocks.append(_side_by_side(tables))
    if paper:
        blocks.append(PAPER_NOTE)
    return '\n\n'.join(blocks) + '\n'


_SHORT_ROW_NAMES = {ROW_TRACKING_Y: 'track Y', ROW_TRACKING_Z: 'track Z',
                    ROW_CONTOUR_COMMANDED: 'contour cmd', ROW_CONTOUR_EXACT: 'contour exact',
                    ROW_CONTOUR_ESTIMATE: 'Eq.7 est', ROW_ESTIMATE_ERROR: 'est error'}


def _side_by_side(tables: Mapping[str, ErrorTable]) -> str:
    """
    Lay out one line per run with the max and RMS of every row, in um.

    :param tables: label -> our table.
    :return: the block of text.
    """
    width = max(len('run'), *(len(label) for label in tables)) + 2
    width_cell = 11
    names = [n for n in ROW_NAMES if any(n in t.row_names for t in tables.values())]
    top = ''.ljust(width) + ''.join(_SHORT_ROW_NAMES.get(n, n).center(2 * width_cell)
                                    for n in names)
    sub = 'run'.ljust(width) + ''.join(f'{"max":>{width_cell}}{"rms":>{width_cell}}'
                                       for _ in names)
    lines = ['== side by side (um) ==', top.rstrip(), sub, '-' * len(sub)]
    for label, table in tables.items():
        cells = []
        for name in names:
            row = next((r for r in table.rows if r.name == name), None)
            cells += [_fmt(None if row is None else row.max_um),
                      _fmt(None if row is None else row.rms_um)]
        lines.append(label.ljust(width) + ''.join(c.rjust(width_cell) for c in cells))
    return '\n'.join(lines)


def _jsonable(value: Any) -> Any:
    """
    Turn a mapping with numpy values into plain JSON types.

    :param value: the value.
    :return: the equivalent made of dict, list, str, int, float, bool and None.
    :raises ReportError: if it cannot be serialised or contains NaN/inf.
    """
    try:
        return json.loads(json.dumps(value, default=json_default, allow_nan=False))
    except (TypeError, ValueError) as exc:
        raise ReportError(f'scenario metadata is not JSON-serialisable: {exc}') from exc


def results_to_json(tables: Mapping[str, ErrorTable], scenario_metadata: Mapping[str, Any],
                    paper_tables: Optional[Mapping[str, Optional[PaperTable]]] = None,
                    paper_contour_row: str = ROW_CONTOUR_COMMANDED) -> dict[str, Any]:
    """
    Collect tables, the scenario and the published values in one JSON-ready dictionary.

    Layout: ``schema``, ``units``, ``scenario`` (the metadata), ``runs`` (label -> ``table``
    as :meth:`ErrorTable.to_dict`, ``paper_table`` key or None, ``ratios`` row -> ours / paper
    for max and RMS), ``paper`` (key -> published table), ``paper_contour_row``, ``paper_note``.

    :param tables: label -> our table.
    :param scenario_metadata: the scenario's parameters (numpy values are converted).
    :param paper_tables: optional label -> published table overriding the choice by path name.
    :param paper_contour_row: our row that the paper's 'Contour error' is set against.
    :return: the dictionary.
    :raises ReportError: on empty tables, an unknown row or non-serialisable metadata.
    """
    _check_inputs(tables, paper_contour_row)
    runs: dict[str, Any] = {}
    for label, table in tables.items():
        published = _paper_for(label, table, paper_tables)
        ratios: dict[str, Any] = {}
        if published is not None:
            for row in table.rows:
                ref = _paper_row(published, row.name, paper_contour_row)
                if ref is not None:
                    ratios[row.name] = {'paper_row': ref.name,
                                        'max': _ratio(row.max_um, ref.max_um),
                                        'rms': _ratio(row.rms_um, ref.rms_um)}
        runs[label] = {'table': table.to_dict(),
                       'paper_table': None if published is None else published.key,
                       'ratios': ratios}
    return {
        'schema': RESULTS_SCHEMA,
        'units': {'errors': 'um', 'time': 's'},
        'scenario': _jsonable(dict(scenario_metadata)),
        'runs': runs,
        'paper': {p.key: p.to_dict() for p in PAPER_TABLES},
        'paper_contour_row': paper_contour_row,
        'paper_note': PAPER_NOTE,
    }


def tables_from_json(data: Mapping[str, Any]) -> dict[str, ErrorTable]:
    """
    Read the tables back from :func:`results_to_json` output.

    :param data: the dictionary (e.g. ``json.load`` of a file written by :func:`write_json`).
    :return: label -> table.
    :raises ReportError: if the schema is not ours.
    """
    if data.get('schema') != RESULTS_SCHEMA:
        raise ReportError(f'schema is {data.get("schema")!r}, expected {RESULTS_SCHEMA!r}')
    return {label: ErrorTable.from_dict(run['table']) for label, run in data['runs'].items()}


def write_json(path: 'str | os.PathLike[str]', tables: Mapping[str, ErrorTable],
               scenario_metadata: Mapping[str, Any],
               paper_tables: Optional[Mapping[str, Optional[PaperTable]]] = None,
               paper_contour_row: str = ROW_CONTOUR_COMMANDED) -> pathlib.Path:
    """
    Write :func:`results_to_json` to a file (strict JSON: no NaN), creating parent folders.

    :param path: output file.
    :param tables: label -> our table.
    :param scenario_metadata: the scenario's parameters.
    :param paper_tables: optional label -> published table overriding the choice by path name.
    :param paper_contour_row: our row that the paper's 'Contour error' is set against.
    :return: the path written.
    :raises ReportError: as :func:`results_to_json`.
    """
    data = results_to_json(tables, scenario_metadata, paper_tables, paper_contour_row)
    out = pathlib.Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(data, indent=2, allow_nan=False) + '\n', encoding='utf-8')
    return out
