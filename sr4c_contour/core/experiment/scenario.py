"""
Experiment configuration: one schema for the offline experiment and the ROS parameters.

A *run* is one combination of path, time law, controller and plant. Its configuration is a
flat mapping of dotted keys (``controller.local_frame_ccc.contour_bandwidth_hz``), which is
exactly how ROS 2 names nested parameters, so the nodes declare the same keys with the same
descriptions, units and ranges (:data:`RUN_SCHEMA`). Units are part of every key name
(``_mm``, ``_hz``, ``_s``, ``_deg``); a value given under a key without the unit is an
unknown key and is refused. The controller's keys are generated from the controller registry
(:mod:`sr4c_contour.core.experiment.controller_schema`).

A *scenario file* (YAML) holds ``name``, ``description``, ``defaults`` (a nested mapping of run
keys) and ``runs`` (a list of ``{name, <overrides>}``); :func:`load_scenario` validates every
key before anything runs and returns one :class:`RunConfig` per run.
"""

from dataclasses import dataclass, field
import difflib
import pathlib
from types import MappingProxyType
from typing import Any, Mapping, Optional

from sr4c_contour.core.control.registry import gains_from_values, registry_version
from sr4c_contour.core.errors import ControlError
from sr4c_contour.core.experiment.controller_schema import controller_settings, learning_law_error
from sr4c_contour.core.experiment.settings import _s, ScenarioError, Setting
from sr4c_contour.core.geometry.laps import MAX_LAPS
from sr4c_contour.core.sim.plant_presets import REALISTIC_COULOMB_NM, REALISTIC_VISCOUS_NM_S_RAD
import yaml


# Not in the paper: 50:1 drives with small servo motors (rotor inertia 1e-6..4e-6 kg m^2, times
# 50^2). Without it the wrist links (~1e-4 kg m^2) have almost no inertia, and friction plus a
# one-step actuator delay make the realistic loop unstable (a joint_4 blow-up was observed).
DRIVE_ARMATURE_KG_M2 = (0.01, 0.01, 0.006, 0.0025, 0.0025, 0.0025)

PATH_TYPES = ('nurbs', 'quintic_rest_to_rest', 'quintic_spline', 'file')
PLANT_PRESETS = ('ideal', 'realistic')

_BASE_SETTINGS: tuple[Setting, ...] = (
    # path
    _s('path.type', 'nurbs', 'Commanded path: the NURBS lemniscate, a five-order polynomial '
       'comparison path through via points, or a NURBS from a YAML file', choices=PATH_TYPES),
    _s('path.file', '', 'NURBS path file (see README, "Path files"), for path.type = file'),
    _s('path.parametrisation', 'rational', 'Reading of Eq. 36: the rational parametrisation of '
       "Bernoulli's lemniscate (default, PAPER-NOTES.md), the literal Eq. 36 (undefined where "
       'cos 2 theta < 0, clipped), or its two valid lobes',
       choices=('rational', 'paper_literal', 'paper_lobes')),
    _s('path.n_points', 316, 'Number of control points (NURBS) or via points (quintics)',
       minimum=8, maximum=200000),
    _s('path.degree', 3, 'NURBS degree', minimum=1, maximum=7),
    _s('path.x_mm', 420.0, 'Plane of the lemniscate, x', 'mm', minimum=100.0, maximum=800.0),
    _s('path.center_z_mm', 715.0, 'Centre of the lemniscate, z', 'mm', minimum=100.0,
       maximum=1200.0),
    _s('path.a_mm', 100.0, 'Lemniscate half-width a', 'mm', minimum=1.0, maximum=400.0),
    _s('path.via_points', 'control_points', 'Via points of the quintic paths: the lemniscate '
       'control points (on the exact lemniscate) or points sampled on the NURBS',
       choices=('control_points', 'nurbs_samples')),
    # time law
    _s('time_law.type', 'linear', "Time law: the paper's u = t / T, or constant feed along arc "
       'length with jerk-limited start and stop', choices=('linear', 'constant_feed')),
    _s('time_law.duration_s', 10.0, 'Duration T of the linear time law', 's', minimum=0.01,
       maximum=3600.0),
    _s('time_law.feed_mm_s', 50.0, 'Feed rate of the constant-feed law', 'mm/s', minimum=0.1,
       maximum=2000.0),
    _s('time_law.accel_mm_s2', 500.0, 'Acceleration bound of the constant-feed law', 'mm/s^2',
       minimum=1.0, maximum=1e5),
    _s('time_law.jerk_mm_s3', 10000.0, 'Jerk bound of the constant-feed law', 'mm/s^3',
       minimum=1.0, maximum=1e8),
    _s('time_law.settle_s', 0.1, 'Time the setpoint is held at the end before the run stops',
       's', minimum=0.0, maximum=60.0),
    _s('time_law.laps', 1, 'Laps of a closed path, each the time law from rest to rest, one '
       'after the other (a lap lasts a whole number of control periods)', 'laps', minimum=1,
       maximum=MAX_LAPS),
    # tool and start
    _s('tool.pitch_deg', 45.0, 'Tool pitch about world y (0 = tool axis along +x, normal to the '
       'path plane, singular at the crossing; 45 keeps cond(J) small)', 'deg', minimum=-90.0,
       maximum=90.0),
    _s('tool.ik_seed_rad', [0.0, 0.0, 0.0, 0.0, 0.6, 0.0], 'Seed of the inverse kinematics of '
       'the path start (q = 0 is singular)', 'rad', length=6, minimum=-7.0, maximum=7.0),
    # robot
    _s('robot.armature_kg_m2', list(DRIVE_ARMATURE_KG_M2), 'Reflected rotor inertia of each '
       'drive on the joint side (gear ratio^2 x rotor inertia); not in Table 2 (zeros give the '
       "paper's bare links), known to plant and controller alike", 'kg m^2', length=6,
       minimum=0.0, maximum=10.0),
    # rates
    _s('rates.control_hz', 1000, 'Control rate (one setpoint, one measurement, one torque '
       'command per period)', 'Hz', minimum=10, maximum=20000),
    _s('rates.plant_hz', 5000, 'Integration rate of the simulated plant; an integer multiple '
       'of rates.control_hz', 'Hz', minimum=10, maximum=200000),
    _s('rates.clock_period_steps', 1, 'The node graph publishes /clock every this many control '
       'steps (at the steps k that are multiples of it; 1 = every step, as a simulator stepping '
       'its clock); the joint states still come every step', 'control steps', minimum=1,
       maximum=1000),
    # plant
    _s('plant.preset', 'ideal', 'Simulated plant: ideal (no non-idealities) or realistic '
       '(friction, encoder quantisation, noise, actuator delay, torque limits)',
       choices=PLANT_PRESETS),
    *(_s(f'plant.{part}', 'preset', f'{what} of the simulated plant: as the preset says, or '
         'switched on (with the realistic value) or off on top of it',
         choices=('preset', 'on', 'off'))
      for part, what in (('friction', 'Joint viscous and Coulomb friction'),
                         ('quantisation', 'Encoder quantisation'),
                         ('noise', 'Measurement noise'),
                         ('actuator_delay', 'One-step actuator delay'),
                         ('torque_limits', 'Torque saturation'))),
    _s('plant.coulomb_friction_nm', list(REALISTIC_COULOMB_NM), 'Coulomb friction of each '
       'joint of the simulated plant, when its friction is on (exact stick-slip)', 'N m',
       length=6, minimum=0.0, maximum=100.0),
    _s('plant.viscous_friction_nm_s_per_rad', list(REALISTIC_VISCOUS_NM_S_RAD), 'Viscous '
       'friction of each joint of the simulated plant, when its friction is on', 'N m s/rad',
       length=6, minimum=0.0, maximum=100.0),
    _s('plant.seed', 1, 'Seed of the measurement noise', minimum=0, maximum=2**31 - 1),
    # metrics
    _s('metrics.settle_window_s', 0.0, 'Initial time excluded from the error tables', 's',
       minimum=0.0, maximum=3600.0),
)


class _RunSchema(Mapping):
    """
    Every run setting by key: the fixed ones and those generated from the controller registry.

    A mapping that follows the registry: a law registered later (a user's) brings its
    ``controller.type`` choice and its gain keys with it.
    """

    def __init__(self) -> None:
        self._version = -1
        self._settings: dict[str, Setting] = {}

    def _current(self) -> dict[str, Setting]:
        if self._version != registry_version():
            settings = _BASE_SETTINGS[:_CONTROLLER_AT] + controller_settings() \
                + _BASE_SETTINGS[_CONTROLLER_AT:]
            self._settings = {s.key: s for s in settings}
            self._version = registry_version()
        return self._settings

    def __getitem__(self, key: str) -> Setting:
        return self._current()[key]

    def __iter__(self):
        return iter(self._current())

    def __len__(self) -> int:
        return len(self._current())


_CONTROLLER_AT = next(i for i, s in enumerate(_BASE_SETTINGS) if s.key.startswith('plant.'))
#: Every run setting by dotted key (follows the controller registry).
RUN_SCHEMA: Mapping[str, Setting] = _RunSchema()


def flatten(mapping: Mapping[str, Any], prefix: str = '') -> dict[str, Any]:
    """
    Flatten a nested mapping into dotted keys (``{'a': {'b': 1}} -> {'a.b': 1}``).

    :param mapping: nested mapping from YAML.
    :param prefix: key prefix used by the recursion.
    :return: flat dictionary.
    :raises ScenarioError: when a key is not a string.
    """
    flat: dict[str, Any] = {}
    for key, value in mapping.items():
        if not isinstance(key, str):
            raise ScenarioError(f'keys must be strings, got {key!r} under {prefix or "top"}')
        dotted = f'{prefix}{key}'
        if isinstance(value, Mapping):
            flat.update(flatten(value, dotted + '.'))
        else:
            flat[dotted] = value
    return flat


def _unknown_key_message(key: str, where: str) -> str:
    close = difflib.get_close_matches(key, RUN_SCHEMA.keys(), n=3)
    hint = f'; did you mean {", ".join(close)}?' if close else ''
    group = key.split('.')[0]
    same_group = [k for k in RUN_SCHEMA if k.startswith(group + '.')]
    allowed = ', '.join(same_group) if same_group else ', '.join(sorted(
        {k.split('.')[0] for k in RUN_SCHEMA}))
    return f'{where}: unknown key {key!r}{hint} (allowed: {allowed})'


@dataclass(frozen=True)
class RunConfig:
    """A validated run configuration: every key of :data:`RUN_SCHEMA` with a value."""

    name: str
    values: Mapping[str, Any] = field(repr=False)

    def __getitem__(self, key: str) -> Any:
        """
        Return the value of a dotted key.

        :param key: a key of :data:`RUN_SCHEMA`.
        :return: its value.
        """
        return self.values[key]

    @property
    def control_period_s(self) -> float:
        """Return the control period in s."""
        return 1.0 / self['rates.control_hz']

    @property
    def plant_substeps(self) -> int:
        """Return the number of plant steps per control step."""
        return self['rates.plant_hz'] // self['rates.control_hz']

    def with_values(self, **overrides: Any) -> 'RunConfig':
        """
        Return a copy with some dotted keys changed (use ``__`` for the dot in keywords).

        :param overrides: new values, e.g.
            ``controller__local_frame_ccc__contour_bandwidth_hz=30.0``.
        :return: the validated new configuration.
        """
        changed = dict(self.values)
        changed.update({k.replace('__', '.'): v for k, v in overrides.items()})
        return make_run_config(self.name, changed)

    def nested(self) -> dict[str, Any]:
        """
        Return the configuration as a nested mapping (for YAML and the bag).

        :return: nested dictionary.
        """
        out: dict[str, Any] = {}
        for key, value in self.values.items():
            node = out
            *parents, leaf = key.split('.')
            for parent in parents:
                node = node.setdefault(parent, {})
            node[leaf] = value
        return out


def make_run_config(name: str, values: Mapping[str, Any], where: str = '') -> RunConfig:
    """
    Validate a flat or nested mapping of run settings; missing keys take their defaults.

    :param name: run name.
    :param values: the settings given.
    :param where: context for error messages.
    :return: the validated configuration.
    :raises ScenarioError: for unknown keys, wrong types, values out of range, or rates that
        do not divide.
    """
    where = where or f'run {name!r}'
    flat = flatten(values)
    unknown = [key for key in flat if key not in RUN_SCHEMA]
    if unknown:
        raise ScenarioError(_unknown_key_message(unknown[0], where))
    checked = {key: setting.validate(flat.get(key, setting.default), where)
               for key, setting in RUN_SCHEMA.items()}
    control_hz, plant_hz = checked['rates.control_hz'], checked['rates.plant_hz']
    if plant_hz % control_hz:
        raise ScenarioError(
            f"{where}: 'rates.plant_hz' = {plant_hz} must be an integer multiple of "
            f"'rates.control_hz' = {control_hz}")
    kind = checked['controller.type']
    try:
        gains_from_values(kind, {key[len(f'controller.{kind}.'):]: value
                                 for key, value in checked.items()
                                 if key.startswith(f'controller.{kind}.')})
    except ControlError as error:
        raise ScenarioError(f'{where}: controller.{kind}: {error}') from error
    if checked['path.type'] == 'file' and not checked['path.file']:
        raise ScenarioError(f"{where}: 'path.file' must name a file when path.type is 'file'")
    learning = learning_law_error(checked)
    if learning is not None:  # found when the run is loaded, not when its laps begin
        raise ScenarioError(f'{where}: {learning}')
    return RunConfig(name, MappingProxyType(checked))


@dataclass(frozen=True)
class Scenario:
    """A validated scenario: a name, a description and its runs."""

    name: str
    description: str
    runs: tuple[RunConfig, ...]
    source: str = ''

    def run(self, name: str) -> RunConfig:
        """
        Return the run with the given name.

        :param name: run name.
        :return: the run configuration.
        :raises ScenarioError: when there is no such run.
        """
        for run in self.runs:
            if run.name == name:
                return run
        raise ScenarioError(f'scenario {self.name!r} has no run {name!r}; runs: '
                            + ', '.join(r.name for r in self.runs))


FILE_KEYS = ('path.file', 'controller.friction_model.file')
"""Keys that name a file; relative names in a scenario file are relative to that file."""


def _resolve_files(values: dict[str, Any], base_dir: Optional[pathlib.Path]) -> None:
    if base_dir is None:
        return
    for key in FILE_KEYS:
        value = values.get(key)
        if isinstance(value, str) and value and not pathlib.Path(value).is_absolute():
            values[key] = str(base_dir / value)


def scenario_from_mapping(data: Any, source: str = '<mapping>',
                          base_dir: Optional[pathlib.Path] = None) -> Scenario:
    """
    Validate a scenario mapping (the content of a scenario YAML file).

    :param data: the parsed YAML.
    :param source: file name for error messages.
    :param base_dir: directory that relative file names (:data:`FILE_KEYS`) are relative to
        (the scenario file's; None: left as given, relative to the working directory).
    :return: the scenario.
    :raises ScenarioError: naming the key and the allowed values.
    """
    if not isinstance(data, Mapping):
        raise ScenarioError(f'{source}: a scenario must be a mapping, got {type(data).__name__}')
    allowed_top = {'name', 'description', 'defaults', 'runs'}
    for key in data:
        if key not in allowed_top:
            raise ScenarioError(f'{source}: unknown top-level key {key!r} (allowed: '
                                + ', '.join(sorted(allowed_top)) + ')')
    defaults = flatten(data.get('defaults') or {})
    runs_data = data.get('runs')
    if not isinstance(runs_data, list) or not runs_data:
        raise ScenarioError(f"{source}: 'runs' must be a non-empty list of runs")
    runs, names = [], set()
    for index, run in enumerate(runs_data):
        if not isinstance(run, Mapping) or not isinstance(run.get('name'), str):
            raise ScenarioError(f"{source}: runs[{index}] must be a mapping with a 'name'")
        name = run['name']
        if name in names:
            raise ScenarioError(f'{source}: duplicate run name {name!r}')
        names.add(name)
        merged = dict(defaults)
        merged.update(flatten({k: v for k, v in run.items() if k != 'name'}))
        _resolve_files(merged, base_dir)
        runs.append(make_run_config(name, merged, f'{source}: run {name!r}'))
    return Scenario(str(data.get('name', pathlib.Path(source).stem)),
                    str(data.get('description', '')), tuple(runs), source)


def load_scenario(path: 'str | pathlib.Path') -> Scenario:
    """
    Read and validate a scenario YAML file.

    File names in it (``path.file``, ``controller.friction_model.file``) that are relative are
    relative to the scenario file's directory, so a scenario and its files move together.

    :param path: scenario file.
    :return: the scenario.
    :raises ScenarioError: when the file is missing, is not YAML, or any key is invalid.
    """
    path = pathlib.Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except OSError as error:
        raise ScenarioError(f'cannot read scenario file {path}: {error}') from error
    except yaml.YAMLError as error:
        raise ScenarioError(f'{path} is not valid YAML: {error}') from error
    return scenario_from_mapping(data, str(path), path.resolve().parent)
