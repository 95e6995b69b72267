"""
Sweep files: a base run and axes over its dotted keys (the format, read and checked).

A sweep file (YAML) says which run to start from and which keys to vary::

    name: friction_robustness
    base:
      scenario: ../paper_experiment.yaml     # relative to this file; optional
      run: nurbs_realistic_compensated       # one of its runs
      overrides: {time_law: {laps: 1}}       # optional, nested or dotted keys
    axes:
      - key: plant.coulomb_friction_nm
        scale: true                          # factors on the base run's value (a vector here)
        range: {from: 0.5, to: 1.5, count: 11}
      - key: controller.observer.bandwidth_hz
        values: [100.0, 200.0, 400.0]
    combine: grid                            # or zip
    repeats: {key: plant.seed, count: 3, first: 1}
    map: {metric: contour_commanded_rms_um, target_um: 1.5, best: 10, aggregate: max}

An axis gives its values in exactly one way: ``values`` (a list), ``range`` (``from``, ``to``,
``count``, ``spacing: linear | log``) or ``random`` (``count``, ``seed``, ``distribution:
uniform | log_uniform | normal`` with ``low``/``high`` or ``mean``/``std``). Axes are combined
as a grid (the product, the last axis varying fastest) unless they share a ``group`` (or
``combine: zip`` puts them all in one): the axes of a group are zipped and must be equally
long. ``repeats`` runs every point again for each noise seed (innermost). Without
``base.scenario`` the base is the schema's defaults plus ``base.overrides``.

This module only reads the structure; the values are checked against the run schema by
:mod:`~sr4c_contour.core.experiment.sweep_points`, which knows the base run.
"""

from dataclasses import dataclass
import difflib
import enum
import pathlib
from typing import Any, Mapping

import numpy as np

from sr4c_contour.core.errors import ExperimentError
from sr4c_contour.core.experiment.sweep_columns import METRIC_COLUMNS
import yaml


class SweepError(ExperimentError):
    """A sweep file, its output directory or its scheduler is refused; the message names it."""


class Combine(enum.StrEnum):
    """How the axes of a sweep are combined when they have no explicit group."""

    GRID = 'grid'
    ZIP = 'zip'


class Aggregate(enum.StrEnum):
    """How a map reduces the repeats (noise seeds) of one point to one value."""

    MAX = 'max'
    MEAN = 'mean'


@dataclass(frozen=True)
class Axis:
    """
    One varied key and its values.

    :param key: dotted run key.
    :param values: the values in sweep order (numbers, strings, lists), or the factors.
    :param scale: the values multiply the base run's value of the key (number or vector).
    :param group: axes of the same group are zipped; groups are combined as a grid.
    :param log: the values were drawn or spaced logarithmically (maps draw a log axis).
    """

    key: str
    values: tuple[Any, ...]
    scale: bool = False
    group: str = ''
    log: bool = False

    @property
    def column(self) -> str:
        """Return the name of this axis' column in the results table."""
        return f'{self.key} (scale)' if self.scale else self.key


@dataclass(frozen=True)
class Repeats:
    """Every point is run once per seed of ``key`` (a noise seed)."""

    key: str
    seeds: tuple[int, ...]


@dataclass(frozen=True)
class MapSpec:
    """What the sweep's map and table of best points show."""

    metric: str = 'contour_commanded_rms_um'
    target_um: float | None = 1.5
    best: int = 10
    aggregate: Aggregate = Aggregate.MAX


@dataclass(frozen=True)
class SweepSpec:
    """
    A parsed sweep file.

    :param name: sweep name.
    :param description: free text.
    :param source: the file it was read from.
    :param scenario: base scenario file (resolved), or None for the schema's defaults.
    :param run: the run of that scenario.
    :param overrides: flat dotted overrides of the base run.
    :param axes: the axes, in file order.
    :param repeats: noise seeds, or None.
    :param map: what the map shows.
    """

    name: str
    description: str
    source: str
    scenario: pathlib.Path | None
    run: str | None
    overrides: Mapping[str, Any]
    axes: tuple[Axis, ...]
    repeats: Repeats | None
    map: MapSpec

    @property
    def base_dir(self) -> pathlib.Path:
        """Return the directory relative file names of the sweep file are relative to."""
        return pathlib.Path(self.source).resolve().parent


def _mapping(value: Any, where: str) -> Mapping:
    if not isinstance(value, Mapping):
        raise SweepError(f'{where} must be a mapping, got {value!r}')
    return value


def _only(mapping: Mapping, allowed: tuple[str, ...], where: str) -> None:
    for key in mapping:
        if key not in allowed:
            close = difflib.get_close_matches(str(key), allowed, n=1)
            hint = f'; did you mean {close[0]!r}?' if close else ''
            raise SweepError(f'{where}: unknown key {key!r}{hint} (allowed: '
                             f'{", ".join(allowed)})')


def _number(mapping: Mapping, key: str, where: str) -> float:
    value = mapping.get(key)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value):
        raise SweepError(f'{where}: {key!r} must be a finite number, got {value!r}')
    return float(value)


def _count(mapping: Mapping, where: str) -> int:
    count = mapping.get('count')
    if isinstance(count, bool) or not isinstance(count, int) or count < 1:
        raise SweepError(f"{where}: 'count' must be an integer >= 1, got {count!r} (an axis "
                         'needs at least one value)')
    return count


def _range_values(spec: Any, where: str) -> tuple[tuple[float, ...], bool]:
    spec = _mapping(spec, f'{where}: range')
    _only(spec, ('from', 'to', 'count', 'spacing'), f'{where}: range')
    low, high, count = _number(spec, 'from', where), _number(spec, 'to', where), \
        _count(spec, where)
    spacing = spec.get('spacing', 'linear')
    if spacing == 'linear':
        return tuple(np.linspace(low, high, count).tolist()), False
    if spacing != 'log':
        raise SweepError(f"{where}: 'spacing' is {spacing!r}; allowed: linear, log")
    if low <= 0.0 or high <= 0.0:
        raise SweepError(f'{where}: a log range needs from > 0 and to > 0, got {low!r}, {high!r}')
    return tuple(np.geomspace(low, high, count).tolist()), True


def _random_values(spec: Any, where: str) -> tuple[tuple[float, ...], bool]:
    spec = _mapping(spec, f'{where}: random')
    _only(spec, ('count', 'seed', 'distribution', 'low', 'high', 'mean', 'std'),
          f'{where}: random')
    count = _count(spec, where)
    seed = spec.get('seed')
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise SweepError(f"{where}: random draws need 'seed', an integer >= 0, got {seed!r}")
    rng = np.random.default_rng(seed)
    kind = spec.get('distribution', 'uniform')
    if kind in ('uniform', 'log_uniform'):
        low, high = _number(spec, 'low', where), _number(spec, 'high', where)
        if not low < high:
            raise SweepError(f'{where}: random draws need low < high, got {low!r}, {high!r}')
        if kind == 'uniform':
            return tuple(rng.uniform(low, high, count).tolist()), False
        if low <= 0.0:
            raise SweepError(f'{where}: log_uniform draws need low > 0, got {low!r}')
        return tuple(np.exp(rng.uniform(np.log(low), np.log(high), count)).tolist()), True
    if kind == 'normal':
        mean, std = _number(spec, 'mean', where), _number(spec, 'std', where)
        if std <= 0.0:
            raise SweepError(f'{where}: normal draws need std > 0, got {std!r}')
        return tuple(rng.normal(mean, std, count).tolist()), False
    raise SweepError(f"{where}: 'distribution' is {kind!r}; allowed: uniform, log_uniform, "
                     'normal')


def _axis(data: Any, index: int, combine: Combine, source: str) -> Axis:
    where = f'{source}: axes[{index}]'
    data = _mapping(data, where)
    _only(data, ('key', 'values', 'range', 'random', 'scale', 'group'), where)
    key = data.get('key')
    if not isinstance(key, str) or not key:
        raise SweepError(f"{where}: 'key' must name a run key (dotted, as in scenario files)")
    where = f'{source}: axis {key!r}'
    given = [kind for kind in ('values', 'range', 'random') if kind in data]
    if len(given) != 1:
        raise SweepError(f'{where}: give exactly one of values, range, random (got '
                         f'{", ".join(given) or "none"})')
    log = False
    if given[0] == 'values':
        values = data['values']
        if not isinstance(values, list) or not values:
            raise SweepError(f"{where}: 'values' is empty or not a list ({values!r}); an axis "
                             'needs at least one value')
        values = tuple(values)
    elif given[0] == 'range':
        values, log = _range_values(data['range'], where)
    else:
        values, log = _random_values(data['random'], where)
    scale = data.get('scale', False)
    if not isinstance(scale, bool):
        raise SweepError(f"{where}: 'scale' must be true or false, got {scale!r}")
    group = data.get('group', 'zip' if combine is Combine.ZIP else f'#{index}')
    return Axis(key, values, scale, str(group), log)


def _repeats(data: Any, source: str) -> Repeats | None:
    if data is None:
        return None
    where = f'{source}: repeats'
    data = _mapping(data, where)
    _only(data, ('key', 'count', 'first', 'seeds'), where)
    key = data.get('key', 'plant.seed')
    if 'seeds' in data:
        seeds = data['seeds']
        if not isinstance(seeds, list) or not seeds or not all(
                isinstance(s, int) and not isinstance(s, bool) for s in seeds):
            raise SweepError(f"{where}: 'seeds' must be a non-empty list of integers, got "
                             f'{seeds!r}')
        return Repeats(str(key), tuple(seeds))
    count = _count(data, where)
    first = data.get('first', 1)
    if isinstance(first, bool) or not isinstance(first, int):
        raise SweepError(f"{where}: 'first' must be an integer, got {first!r}")
    return Repeats(str(key), tuple(range(first, first + count)))


def _map_spec(data: Any, source: str) -> MapSpec:
    where = f'{source}: map'
    data = _mapping(data or {}, where)
    _only(data, ('metric', 'target_um', 'best', 'aggregate'), where)
    default = MapSpec()
    metric = data.get('metric', default.metric)
    if metric not in METRIC_COLUMNS:
        close = difflib.get_close_matches(str(metric), METRIC_COLUMNS, n=2)
        hint = f'; did you mean {", ".join(close)}?' if close else ''
        raise SweepError(f'{where}: unknown metric {metric!r}{hint} (metrics: '
                         f'{", ".join(METRIC_COLUMNS)})')
    target = data.get('target_um', default.target_um)
    if target is not None and (isinstance(target, bool) or not isinstance(target, (int, float))
                               or not target > 0.0):
        raise SweepError(f"{where}: 'target_um' must be a number > 0 or null, got {target!r}")
    best = data.get('best', default.best)
    if isinstance(best, bool) or not isinstance(best, int) or best < 1:
        raise SweepError(f"{where}: 'best' must be an integer >= 1, got {best!r}")
    aggregate = data.get('aggregate', default.aggregate.value)
    if aggregate not in tuple(Aggregate):
        raise SweepError(f"{where}: 'aggregate' is {aggregate!r}; allowed: max, mean")
    return MapSpec(metric, None if target is None else float(target), best,
                   Aggregate(aggregate))


def sweep_from_mapping(data: Any, source: str = '<mapping>') -> SweepSpec:
    """
    Read a sweep from its parsed YAML.

    :param data: the mapping.
    :param source: the file it came from (relative file names are relative to its directory).
    :return: the sweep.
    :raises SweepError: naming the key that is wrong and what is allowed.
    """
    data = _mapping(data, f'{source}: a sweep file')
    _only(data, ('name', 'description', 'base', 'axes', 'combine', 'repeats', 'map'), source)
    combine = data.get('combine', 'grid')
    if combine not in tuple(Combine):
        raise SweepError(f"{source}: 'combine' is {combine!r}; allowed: grid, zip")
    base = _mapping(data.get('base') or {}, f'{source}: base')
    _only(base, ('scenario', 'run', 'overrides'), f'{source}: base')
    base_dir = pathlib.Path(source).resolve().parent
    scenario = base.get('scenario')
    if scenario is not None and not isinstance(scenario, str):
        raise SweepError(f"{source}: base: 'scenario' must be a file name, got {scenario!r}")
    run = base.get('run')
    if run is not None and (scenario is None or not isinstance(run, str)):
        raise SweepError(f"{source}: base: 'run' names a run of base.scenario, got {run!r}")
    overrides = _mapping(base.get('overrides') or {}, f'{source}: base: overrides')
    axes_data = data.get('axes')
    if not isinstance(axes_data, list) or not axes_data:
        raise SweepError(f"{source}: 'axes' must be a non-empty list of axes")
    axes = tuple(_axis(a, i, Combine(combine), source) for i, a in enumerate(axes_data))
    keys = [axis.key for axis in axes]
    repeats = _repeats(data.get('repeats'), source)
    for key in set(keys + ([repeats.key] if repeats else [])):
        if keys.count(key) + (repeats is not None and repeats.key == key) > 1:
            raise SweepError(f'{source}: key {key!r} is varied twice (axes and repeats must '
                             'vary different keys)')
    return SweepSpec(
        name=str(data.get('name', pathlib.Path(source).stem)),
        description=str(data.get('description', '')), source=str(source),
        scenario=None if scenario is None else (base_dir / scenario).resolve(), run=run,
        overrides=dict(overrides), axes=axes, repeats=repeats,
        map=_map_spec(data.get('map'), source))


def load_sweep(path: 'str | pathlib.Path') -> SweepSpec:
    """
    Read and check a sweep file (structure only; the values are checked against the schema later).

    :param path: the YAML file.
    :return: the sweep.
    :raises SweepError: when the file is missing, is not YAML or its structure is wrong.
    """
    path = pathlib.Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except OSError as error:
        raise SweepError(f'cannot read sweep file {path}: {error}') from error
    except yaml.YAMLError as error:
        first = str(error).splitlines()[0] if str(error) else type(error).__name__
        raise SweepError(f'sweep file {path} is not valid YAML: {first}') from error
    return sweep_from_mapping(data, str(path))
