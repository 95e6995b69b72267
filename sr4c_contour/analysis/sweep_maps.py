"""
The map of a sweep and its best points, from the sweep directory alone.

The map shows the sweep file's metric (``map.metric``, e.g. the RMS contour error to the
commanded path) over the varied axes: a heat map for two axes of a grid (log colour scale when
the values span more than a decade, the target's contour drawn on it), lines for one axis (or
for zipped axes, over the first), the best point named in both. Repeats over noise seeds are
reduced per point by ``map.aggregate`` (the worst seed by default: a map of what holds); a
point of which any repeat did not finish is drawn as failed (grey, hatched). ``best.txt``
lists the best ``map.best`` points with their errors.
"""

from dataclasses import dataclass
import math
import pathlib
from typing import Any, Sequence

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import LogNorm, Normalize
from matplotlib.figure import Figure
import numpy as np

from sr4c_contour.core.experiment.sweep_table import read_manifest, read_table

DPI = 120
MAP_FILE = 'map.png'
BEST_FILE = 'best.txt'
#: Errors the table of best points shows beside the map's metric.
EXTRA_COLUMNS = ('contour_commanded_max_um', 'contour_exact_rms_um')


@dataclass(frozen=True)
class Cell:
    """One point of the map: its coordinates and the metric over its repeats (NaN: failed)."""

    coordinates: tuple[Any, ...]
    value: float
    repeats: int
    failed: int
    others: tuple[float, ...] = ()  # EXTRA_COLUMNS, reduced the same way


@dataclass(frozen=True)
class SweepReport:
    """What :func:`write_sweep_report` wrote."""

    text: str
    files: tuple[pathlib.Path, ...]


def map_cells(manifest: dict, rows: Sequence[dict]) -> list[Cell]:
    """
    Reduce the table to one value per point of the axes (over its noise-seed repeats).

    :param manifest: the sweep's ``sweep.json``.
    :param rows: its table.
    :return: the cells, in point order of their first repeat.
    """
    metric, aggregate = manifest['map']['metric'], manifest['map']['aggregate']
    columns = [axis['column'] for axis in manifest['axes']]
    groups: dict[tuple, list[dict]] = {}
    for row in sorted(rows, key=lambda r: r['point']):
        key = tuple(_hashable(row[c]) for c in columns)
        groups.setdefault(key, []).append(row)
    return [Cell(key, _reduce(members, metric, aggregate), len(members),
                 sum(r['status'] != 'ok' for r in members),
                 tuple(_reduce(members, c, aggregate) for c in EXTRA_COLUMNS))
            for key, members in groups.items()]


def _reduce(members: Sequence[dict], column: str, aggregate: str) -> float:
    """Return the max or mean of a column over repeats; NaN if any repeat did not finish."""
    values = [r[column] for r in members]
    if any(r['status'] != 'ok' for r in members) or any(v is None for v in values):
        return math.nan
    return max(values) if aggregate == 'max' else float(np.mean(values))


def _hashable(value: Any) -> Any:
    return tuple(value) if isinstance(value, list) else value


def _label(axis: dict) -> str:
    return f"{axis['key']} (x base run's value)" if axis['scale'] else axis['key']


def _coordinate_text(manifest: dict, cell: Cell) -> str:
    return ', '.join(f"{axis['column']} = {value:.4g}" if isinstance(value, float) else
                     f"{axis['column']} = {value}"
                     for axis, value in zip(manifest['axes'], cell.coordinates))


def best_table(manifest: dict, cells: Sequence[Cell]) -> str:
    """
    Return the table of the best points (lowest metric) as text.

    :param manifest: the sweep's manifest.
    :param cells: the map's cells.
    :return: a text table, one line per point.
    """
    spec = manifest['map']
    metric, target = spec['metric'], spec['target_um']
    finite = sorted((c for c in cells if math.isfinite(c.value)), key=lambda c: c.value)
    columns = [axis['column'] for axis in manifest['axes']]
    lines = [f"best {min(spec['best'], len(finite))} of {len(cells)} points by {metric} "
             f"({spec['aggregate']} over {cells[0].repeats if cells else 0} repeat(s))"]
    if target is not None:
        holds = sum(c.value <= target for c in finite)
        lines.append(f'target {target:g} um holds at {holds} of {len(cells)} points; '
                     f'{sum(not math.isfinite(c.value) for c in cells)} failed')
    header = ['rank', *columns, metric, *EXTRA_COLUMNS]
    table = [header]
    for rank, cell in enumerate(finite[:spec['best']], 1):
        table.append([str(rank), *(f'{v:.4g}' if isinstance(v, float) else str(v)
                                   for v in cell.coordinates), f'{cell.value:.4g}',
                      *('' if math.isnan(v) else f'{v:.4g}' for v in cell.others)])
    widths = [max(len(row[i]) for row in table) for i in range(len(header))]
    lines += ['  '.join(cell.rjust(w) for cell, w in zip(row, widths)) for row in table]
    return '\n'.join(lines)


def _varying(manifest: dict) -> list[int]:
    return [i for i, axis in enumerate(manifest['axes']) if len(axis['values']) > 1]


def _edges(values: np.ndarray, log: bool) -> np.ndarray:
    """Return cell edges around sorted centres (midpoints, in log space for a log axis)."""
    v = np.log(values) if log else values
    if v.size == 1:
        e = np.array([v[0] - 0.5, v[0] + 0.5])
    else:
        mid = 0.5 * (v[1:] + v[:-1])
        e = np.concatenate(([v[0] - (mid[0] - v[0])], mid, [v[-1] + (v[-1] - mid[-1])]))
    return np.exp(e) if log else e


def _norm(values: np.ndarray):
    finite = values[np.isfinite(values)]
    if finite.size and finite.min() > 0 and finite.max() / finite.min() > 10.0:
        return LogNorm(finite.min(), finite.max())
    return Normalize(finite.min() if finite.size else 0.0, finite.max() if finite.size else 1.0)


def _heat_map(ax, manifest: dict, cells: Sequence[Cell], ix: int, iy: int, figure) -> Cell:
    axes, spec = manifest['axes'], manifest['map']
    xs = np.array(sorted({c.coordinates[ix] for c in cells}), dtype=float)
    ys = np.array(sorted({c.coordinates[iy] for c in cells}), dtype=float)
    grid = np.full((ys.size, xs.size), np.nan)
    for cell in cells:
        grid[np.searchsorted(ys, cell.coordinates[iy]),
             np.searchsorted(xs, cell.coordinates[ix])] = cell.value
    masked = np.ma.masked_invalid(grid)
    mesh = ax.pcolormesh(_edges(xs, axes[ix]['log']), _edges(ys, axes[iy]['log']), masked,
                         norm=_norm(grid), cmap='viridis', shading='flat')
    ax.set_facecolor('0.8')
    if np.isnan(grid).any():
        ax.pcolormesh(_edges(xs, axes[ix]['log']), _edges(ys, axes[iy]['log']),
                      np.ma.masked_array(np.zeros_like(grid), ~np.isnan(grid)),
                      cmap='Greys', vmin=0, vmax=4, hatch='//', shading='flat')
    bar = figure.colorbar(mesh, ax=ax)
    bar.set_label(f"{spec['metric']} / um")
    target = spec['target_um']
    finite = grid[np.isfinite(grid)]
    if target is not None and finite.size and finite.min() < target < finite.max() \
            and xs.size > 1 and ys.size > 1:
        filled = np.where(np.isfinite(grid), grid, finite.max())
        lines = ax.contour(xs, ys, filled, levels=[target], colors='white', linewidths=2.0)
        ax.clabel(lines, fmt=lambda v: f'{v:g} um', fontsize=8)
    for index, log in ((ix, 'x'), (iy, 'y')):
        if axes[index]['log']:
            getattr(ax, f'set_{log}scale')('log')
    ax.set_xlabel(_label(axes[ix]))
    ax.set_ylabel(_label(axes[iy]))
    return min((c for c in cells if math.isfinite(c.value)), key=lambda c: c.value,
               default=None)


def _lines(ax, manifest: dict, cells: Sequence[Cell], ix: int) -> Cell:
    axes, spec = manifest['axes'], manifest['map']
    ordered = sorted(cells, key=lambda c: c.coordinates[ix])
    x = np.array([c.coordinates[ix] for c in ordered], dtype=float)
    y = np.array([c.value for c in ordered])
    ax.plot(x, y, 'o-', color='C0', label=f"{spec['metric']} ({spec['aggregate']} over "
            'repeats)')
    bad = ~np.isfinite(y)
    if bad.any():
        ax.plot(x[bad], np.full(bad.sum(), np.nanmin(y) if (~bad).any() else 1.0), 'x',
                color='C3', label='failed')
    if spec['target_um'] is not None:
        ax.axhline(spec['target_um'], color='C2', linestyle='--',
                   label=f"target {spec['target_um']:g} um")
    if (~bad).any() and np.nanmax(y) / max(np.nanmin(y), 1e-12) > 10.0:
        ax.set_yscale('log')
    if axes[ix]['log']:
        ax.set_xscale('log')
    ax.set_xlabel(_label(axes[ix]))
    ax.set_ylabel(f"{spec['metric']} / um")
    ax.grid(True, alpha=0.3)
    ax.legend(loc='best', fontsize=8)
    return min((c for c in ordered if math.isfinite(c.value)), key=lambda c: c.value,
               default=None)


def draw_map(manifest: dict, cells: Sequence[Cell], target: pathlib.Path) -> pathlib.Path | None:
    """
    Draw the map: a heat map for two grid axes, lines for one (or zipped ones).

    :param manifest: the sweep's manifest.
    :param cells: the cells.
    :param target: the PNG to write.
    :return: the file, or None when the sweep varies more than two independent axes.
    """
    varying = _varying(manifest)
    groups = list(dict.fromkeys(manifest['axes'][i]['group'] for i in varying))
    numeric = all(isinstance(c.coordinates[i], (int, float)) for c in cells for i in varying)
    if not varying or len(groups) > 2 or not numeric:
        return None
    figure = Figure(figsize=(7.0, 5.2), dpi=DPI)
    FigureCanvasAgg(figure)
    ax = figure.add_subplot()
    if len(groups) == 2:
        first = [i for i in varying if manifest['axes'][i]['group'] == groups[0]][0]
        second = [i for i in varying if manifest['axes'][i]['group'] == groups[1]][0]
        best = _heat_map(ax, manifest, cells, first, second, figure)
    else:
        first = second = varying[0]
        best = _lines(ax, manifest, cells, first)
    if best is not None:
        x = best.coordinates[first]
        y = best.coordinates[second] if len(groups) == 2 else best.value
        ax.plot([x], [y], marker='*', markersize=16, color='C3', markeredgecolor='white')
        ax.annotate(f'best: {best.value:.3g} um', (x, y), textcoords='offset points',
                    xytext=(8, 8), color='C3', fontsize=9, fontweight='bold')
    title = manifest['name'] + (f" (base run {manifest['base_run']})"
                                if manifest.get('base_run') else '')
    ax.set_title(title, fontsize=10)
    figure.tight_layout()
    figure.savefig(target)
    return target


def write_sweep_report(out_dir: 'str | pathlib.Path') -> SweepReport:
    """
    Draw a sweep directory's map and write its table of best points.

    :param out_dir: the sweep directory (``sweep.json``, ``points.csv``).
    :return: the text of the best points and the files written.
    :raises SweepError: when the directory holds no sweep.
    """
    out = pathlib.Path(out_dir)
    manifest = read_manifest(out)
    rows = read_table(out)
    cells = map_cells(manifest, rows)
    text = best_table(manifest, cells)
    if len(rows) < manifest['n_points']:
        text = f"(partial: {len(rows)} of {manifest['n_points']} points)\n" + text
    (out / BEST_FILE).write_text(text + '\n')
    files = [out / BEST_FILE]
    drawn = draw_map(manifest, cells, out / MAP_FILE) if cells else None
    if drawn is not None:
        files.append(drawn)
    return SweepReport(text, tuple(files))
