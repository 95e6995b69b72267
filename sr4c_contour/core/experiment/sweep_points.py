"""
The points of a sweep: expanded, validated against the run schema, and run one at a time.

:func:`prepare_sweep` turns a :class:`~sr4c_contour.core.experiment.sweep_spec.SweepSpec` into
its points, each a validated run configuration (unknown keys with "did you mean", values out of
range and rates that do not divide are refused here, before any task runs), and groups them by
the keys that decide their path (:data:`SETUP_KEYS`), whose feasibility check is then done once
per distinct path (:func:`check_point_setup`). :func:`run_point` is the task a worker runs: it
builds (or reuses) the setup, runs the closed loop and returns the point's record.

Everything this module knows of the run configuration goes through the adapter functions
below (:func:`base_values`, :func:`point_config`, :func:`settle_window_s`): the flat dotted keys
are the user's surface and ``make_run_config`` the one function that validates them.
"""

from collections import OrderedDict
import dataclasses
from dataclasses import dataclass
import hashlib
import itertools
import json
import pathlib
from typing import Any, Callable, Mapping

from sr4c_contour.core.experiment.closed_loop import run_closed_loop
from sr4c_contour.core.experiment.error_table import compute_error_table
from sr4c_contour.core.experiment.run_setup import build_setup, RunSetup
from sr4c_contour.core.experiment.scenario import (file_keys, flatten, load_scenario,
                                                   make_run_config, RunConfig)
from sr4c_contour.core.experiment.sweep_columns import metric_values, Status, table_columns
from sr4c_contour.core.experiment.sweep_spec import SweepError, SweepSpec
from sr4c_contour.core.robot.path_feasibility import PathInfeasibleError

#: The keys build_setup reads: points that agree on them share one path check and one setup
#: (test/core/experiment/test_sweep_points.py records what build_setup reads).
SETUP_KEY_PREFIXES = ('path.', 'time_law.', 'tool.')
SETUP_KEYS_EXACT = ('rates.control_hz',)
NOISE_SEED_KEY = 'plant.seed'
#: Setups a worker keeps (a sweep over paths would otherwise keep one per path).
SETUP_CACHE_SIZE = 4
FORMAT = 'sr4c_contour.sweep/1'


# --- the adapter: the only place that knows how a run configuration is made and read -------

def base_values(spec: SweepSpec) -> tuple[str, dict[str, Any]]:
    """
    Return the base run of a sweep: its name and every key's value.

    :param spec: the sweep.
    :return: (run name, flat dotted values, validated).
    :raises ScenarioError: when the scenario, the run or an override is refused.
    """
    name, values = spec.name, {}
    if spec.scenario is not None:
        scenario = load_scenario(spec.scenario)
        if spec.run is None and len(scenario.runs) != 1:
            raise SweepError(f'{spec.source}: base: scenario {str(spec.scenario)!r} has '
                             f'{len(scenario.runs)} runs; name one with base.run')
        run = scenario.runs[0] if spec.run is None else scenario.run(spec.run)
        name, values = run.name, dict(run.values)
    values.update(resolve_files(flatten(spec.overrides), spec.base_dir))
    return name, dict(point_config(name, values, f'{spec.source}: base').values)


def point_config(name: str, values: Mapping[str, Any], where: str) -> RunConfig:
    """
    Validate one point's flat values into a run configuration.

    :param name: run name.
    :param values: every dotted key's value.
    :param where: context of an error message.
    :return: the configuration.
    :raises ScenarioError: naming the key and what is allowed.
    """
    return make_run_config(name, values, where)


def settle_window_s(config: RunConfig) -> float:
    """
    Return the initial time a run's error table leaves out.

    :param config: the run.
    :return: the settle window, s.
    """
    return config.metrics.settle_window_s


# --- expansion and validation -----------------------------------------------------------------

def resolve_files(values: Mapping[str, Any], base_dir: pathlib.Path) -> dict[str, Any]:
    """
    Make the relative file names of a sweep file relative to its directory.

    :param values: flat values.
    :param base_dir: the sweep file's directory.
    :return: a copy with the keys of :func:`file_keys` resolved.
    """
    out = dict(values)
    for key in file_keys():
        value = out.get(key)
        if isinstance(value, str) and value and not pathlib.Path(value).is_absolute():
            out[key] = str(base_dir / value)
    return out


@dataclass(frozen=True)
class SweepPoint:
    """
    One point: where it lies on the axes and the run it is.

    :param index: its place in the sweep (the table's ``point``).
    :param coordinates: axis column -> value (the factor for a scale axis).
    :param seed: its noise seed.
    :param name: its run name.
    :param values: every key's validated value.
    :param setup_key: digest of the keys that decide its path (:data:`SETUP_KEY_PREFIXES`).
    """

    index: int
    coordinates: Mapping[str, Any]
    seed: Any
    name: str
    values: Mapping[str, Any]
    setup_key: str


@dataclass(frozen=True)
class PreparedSweep:
    """A sweep whose every point passed the schema."""

    spec: SweepSpec
    base_name: str
    points: tuple[SweepPoint, ...]
    columns: tuple[str, ...]
    digest: str


def _digest(payload: Any) -> str:
    text = json.dumps(payload, sort_keys=True, separators=(',', ':'))
    return hashlib.sha256(text.encode()).hexdigest()


def setup_key(values: Mapping[str, Any]) -> str:
    """
    Return the digest of the values that decide a run's setup (path, time law, start pose).

    :param values: a point's flat values.
    :return: hex digest.
    """
    return _digest({key: value for key, value in values.items()
                    if key.startswith(SETUP_KEY_PREFIXES) or key in SETUP_KEYS_EXACT})


def _axis_value(key: str, raw: Any, scale: bool, base: Any, where: str) -> Any:
    if scale:
        numbers = base if isinstance(base, list) else [base]
        if isinstance(raw, bool) or not isinstance(raw, (int, float)) or any(
                isinstance(b, bool) or not isinstance(b, (int, float)) for b in numbers):
            raise SweepError(f'{where}: a scale axis multiplies a number or a list of numbers '
                             f'by a number; base value {base!r}, factor {raw!r}')
        scaled = [b * raw for b in numbers]
        if isinstance(base, int) and not float(scaled[0]).is_integer():
            raise SweepError(f'{where}: {key!r} takes integers; {base!r} x {raw!r} is not one')
        scaled = [int(s) if isinstance(base, int) else float(s) for s in scaled]
        return scaled if isinstance(base, list) else scaled[0]
    if isinstance(base, int) and not isinstance(base, bool) and isinstance(raw, float) \
            and raw.is_integer():
        return int(raw)  # a range or a draw over an integer key
    return raw


def _grid(spec: SweepSpec) -> list[list[tuple[int, Any]]]:
    """Return, per point, the (axis index, raw value) pairs, in sweep order."""
    groups: dict[str, list[int]] = {}
    for index, axis in enumerate(spec.axes):
        groups.setdefault(axis.group, []).append(index)
    factors = []
    for members in groups.values():
        lengths = {spec.axes[i].key: len(spec.axes[i].values) for i in members}
        if len(set(lengths.values())) != 1:
            raise SweepError(f'{spec.source}: zipped axes must have the same number of values, '
                             f'got {lengths}')
        factors.append([[(i, spec.axes[i].values[k]) for i in members]
                        for k in range(len(spec.axes[members[0]].values))])
    points = [sum(combo, []) for combo in itertools.product(*factors)]
    return [sorted(p) for p in points]


def prepare_sweep(spec: SweepSpec) -> PreparedSweep:
    """
    Expand a sweep into its points and validate every one against the run schema.

    :param spec: the sweep.
    :return: the points, the table's columns and the sweep's digest (its identity).
    :raises SweepError: for an axis over a key no run knows, a scale axis over a key that is
        not numeric, or zipped axes of different lengths.
    :raises ScenarioError: for a point whose value is out of range or of the wrong type.
    """
    base_name, base = base_values(spec)
    for axis in spec.axes + ((spec.repeats,) if spec.repeats else ()):
        if axis.key not in base:
            # make_run_config words the refusal (did you mean, the keys of its group)
            point_config(base_name, {**base, axis.key: 0}, f'{spec.source}: axis {axis.key!r}')
    seeds = spec.repeats.seeds if spec.repeats else (None,)
    points = []
    for raw_values in _grid(spec):
        for seed in seeds:
            index = len(points)
            coordinates, values = {}, dict(base)
            for axis_index, raw in raw_values:
                axis = spec.axes[axis_index]
                where = f'{spec.source}: point {index}, axis {axis.key!r}'
                coordinates[axis.column] = raw
                values[axis.key] = _axis_value(axis.key, raw, axis.scale, base[axis.key], where)
            if spec.repeats:
                values[spec.repeats.key] = seed
            values = resolve_files(values, spec.base_dir)
            name = f'{spec.name}#{index}'
            where = f'{spec.source}: point {index} (' + ', '.join(
                f'{c} = {v!r}' for c, v in coordinates.items()) + ')'
            config = point_config(name, values, where)
            checked = dict(config.values)
            points.append(SweepPoint(index, coordinates, checked.get(
                spec.repeats.key if spec.repeats else NOISE_SEED_KEY), name, checked,
                setup_key(checked)))
    columns = table_columns(tuple(axis.column for axis in spec.axes))
    digest = _digest({'format': FORMAT, 'columns': columns, 'points': [
        [p.index, p.name, p.coordinates, p.values] for p in points]})
    return PreparedSweep(spec, base_name, tuple(points), columns, digest)


def distinct_setups(points: 'tuple[SweepPoint, ...] | list[SweepPoint]'
                    ) -> dict[str, SweepPoint]:
    """
    Return the first point of each distinct path (setup key), in point order.

    :param points: the points.
    :return: setup key -> the point whose setup stands for all of them.
    """
    first: dict[str, SweepPoint] = {}
    for point in points:
        first.setdefault(point.setup_key, point)
    return first


# --- what a worker runs -----------------------------------------------------------------------

@dataclass(frozen=True)
class PointTask:
    """
    What a worker needs to run one point (small, picklable).

    :param index: the point's index.
    :param name: its run name.
    :param values: its flat values.
    :param setup_key: the digest of its path's keys.
    :param clock: a monotonic clock in s, for the point's wall time (``time.perf_counter``).
    """

    index: int
    name: str
    values: Mapping[str, Any]
    setup_key: str
    clock: Callable[[], float]

    @classmethod
    def of(cls, point: SweepPoint, clock: Callable[[], float]) -> 'PointTask':
        """
        Return the task of a point.

        :param point: the point.
        :param clock: the clock the worker times the point with.
        :return: the task.
        """
        return cls(point.index, point.name, dict(point.values), point.setup_key, clock)


_SETUPS: 'OrderedDict[str, RunSetup]' = OrderedDict()


def _setup(task: PointTask, config: RunConfig) -> RunSetup:
    """Return the point's setup, built once per distinct path in this process."""
    setup = _SETUPS.get(task.setup_key)
    if setup is None:
        setup = build_setup(config)
        _SETUPS[task.setup_key] = setup
        while len(_SETUPS) > SETUP_CACHE_SIZE:
            _SETUPS.popitem(last=False)
    _SETUPS.move_to_end(task.setup_key)
    # the setup of another point on the same path, with this point's configuration
    return dataclasses.replace(setup, config=config)


def _error_text(error: BaseException) -> str:
    return f'{type(error).__name__}: {error}'


def check_point_setup(task: PointTask) -> tuple[str, str] | None:
    """
    Check the path of a point (the feasibility check, once per distinct path) and keep it.

    :param task: the first point of that path.
    :return: None when it is feasible, else (status, error text).
    """
    try:
        _setup(task, point_config(task.name, task.values, f'run {task.name!r}'))
    except PathInfeasibleError as error:
        return Status.INFEASIBLE.value, _error_text(error)
    except Exception as error:  # noqa: B902 - any failure of one path is recorded, not fatal
        return Status.FAILED.value, _error_text(error)
    return None


def run_point(task: PointTask) -> dict[str, Any]:
    """
    Run one point and return its record (the task a worker runs).

    Any exception of the run is recorded as the point's error (its type and message), so one
    point that breaks (a plant blow-up, a solver error, a bug) costs that point only.

    :param task: the point.
    :return: ``point``, ``status``, ``error``, ``saturated_steps``, the metric columns and
        ``wall_time_s``.
    """
    start = task.clock()
    record: dict[str, Any] = {'point': task.index, 'status': Status.OK.value, 'error': None}
    try:
        config = point_config(task.name, task.values, f'run {task.name!r}')
        run = run_closed_loop(config, None, _setup(task, config))
        table = compute_error_table(run, t_from_s=run.t_s[0] + settle_window_s(config))
        record['saturated_steps'] = int(run.metadata['saturated_steps'])
        record.update(metric_values(table))
    except Exception as error:  # noqa: B902 - recorded as the point's failure, sweep goes on
        record.update(status=Status.FAILED.value, error=_error_text(error),
                      **metric_values(None))
    record['wall_time_s'] = task.clock() - start
    return record
