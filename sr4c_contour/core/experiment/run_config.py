"""
The typed configuration of a run, and the one adapter between it and the flat dotted keys.

A *run* is one combination of path, time law, controller and plant. Its configuration is a
:class:`RunConfig`: one frozen section per group of keys (:mod:`run_sections
<sr4c_contour.core.experiment.run_sections>`, :mod:`controller_section
<sr4c_contour.core.experiment.controller_section>`), validated when it is made. Users see it as
a flat mapping of dotted keys (``controller.local_frame_ccc.contour_bandwidth_hz``), which is
exactly how ROS 2 names nested parameters: scenario files, ``experiment --list-keys``,
``--emit-ros-params`` and the nodes' parameters with their descriptors all come from the
sections' declarations (:data:`RUN_SCHEMA`). This module is where strings become types and back:

- :func:`make_run_config` (flat or nested mapping + run name -> validated :class:`RunConfig`;
  :meth:`RunConfig.with_values` changes some keys of a run, validating only what changed);
- :attr:`RunConfig.values` (-> flat mapping, plain values, in schema order) and
  :meth:`RunConfig.nested`;

nothing else in the package reads a key by its string. The rules that span sections are
checked here, once: every per-joint key has one entry per joint of the arm
(:attr:`~sr4c_contour.core.experiment.run_sections.RobotSection.joint_count`), and a friction
(the plant's, the controller's nominal model, also from its file) is plausible for the arm
(:func:`check_friction`); a G-code path's feeds are its F words, so its time law is the
constant feed (per block). ``path.center_m: auto`` in a file or mapping is read as
``path.placement: auto`` (a ROS parameter holds one type: the centre is a list of numbers).
"""

from dataclasses import dataclass, field, fields, replace
import difflib
from functools import cached_property
from types import MappingProxyType
from typing import Any, Mapping, Optional

from sr4c_contour.core.control.registry import registry_version
from sr4c_contour.core.errors import Sr4cError
from sr4c_contour.core.experiment.config_section import Section
from sr4c_contour.core.experiment.controller_section import ControllerSection
from sr4c_contour.core.experiment.placed_path import read_path_source
from sr4c_contour.core.experiment.run_sections import (
    MetricsSection, PathSection, PathType, PLACED_PATH_TYPES, PlacementMode, PlantSection,
    RatesSection, RobotSection, TimeLawSection, TimeLawType, ToolSection)
from sr4c_contour.core.experiment.settings import check_joint_count, ScenarioError, Setting


@dataclass(frozen=True)
class RunConfig:
    """
    A validated run configuration: its name and one section per group of keys.

    Package code reads the typed sections (``config.rates.control_hz``,
    ``config.controller.gains``); :attr:`values` and ``config['a.b']`` are the flat view of
    the keys, for files, parameters and tools.
    """

    name: str
    path: PathSection = field(default_factory=PathSection)
    time_law: TimeLawSection = field(default_factory=TimeLawSection)
    tool: ToolSection = field(default_factory=ToolSection)
    robot: RobotSection = field(default_factory=RobotSection)
    rates: RatesSection = field(default_factory=RatesSection)
    controller: ControllerSection = field(default_factory=ControllerSection)
    plant: PlantSection = field(default_factory=PlantSection)
    metrics: MetricsSection = field(default_factory=MetricsSection)

    def __post_init__(self) -> None:
        """
        Check the rules that span sections: per-joint lengths, plausible friction.

        :raises ScenarioError: naming the key.
        """
        for item in fields(self)[1:]:
            if not isinstance(getattr(self, item.name), item.default_factory):
                raise ScenarioError(f'{item.name} must be a {item.default_factory.__name__}, '
                                    f'got {type(getattr(self, item.name)).__name__}')
        joints = self.robot.joint_count
        for section in self.sections():
            for setting, value in section.items():
                if setting.per_joint:
                    check_joint_count(repr(setting.key), value, joints)
        check_friction(self, self.plant.coulomb_friction_nm, "'plant.coulomb_friction_nm'")
        static = [c + s for c, s in zip(self.plant.coulomb_friction_nm, self.plant.stribeck_nm)]
        check_friction(self, static,
                       "'plant.coulomb_friction_nm' + 'plant.stribeck_nm' (static friction)")
        for name, excess, speed in zip(self.robot.joint_names, self.plant.stribeck_nm,
                                       self.plant.stribeck_velocity_rad_s):
            if excess > 0.0 and speed <= 0.0:
                raise ScenarioError(f"'plant.stribeck_velocity_rad_s' of {name} must be > 0 "
                                    f"where 'plant.stribeck_nm' is, got {speed!r}")
        if not self.controller.friction_model.file:
            check_friction(self, self.controller.friction_model.coulomb_nm,
                           "'controller.friction_model.coulomb_nm'")
        if self.path.type is PathType.GCODE and self.time_law.type is not (
                TimeLawType.CONSTANT_FEED):
            raise ScenarioError(
                f"'time_law.type' = '{self.time_law.type}': path.type 'gcode' needs "
                "'constant_feed' (the program's F words set the feed of each block)")

    def sections(self) -> tuple[Section, ...]:
        """
        Return the sections, in the order of their keys.

        :return: path, time law, tool, robot, rates, controller, plant, metrics.
        """
        return tuple(getattr(self, item.name) for item in fields(self)[1:])

    @cached_property
    def values(self) -> Mapping[str, Any]:
        """Return every key with its plain value (enums as strings, lists), in schema order."""
        flat: dict[str, Any] = {}
        for section in self.sections():
            flat.update(section.flat())
        return MappingProxyType(flat)

    def __getitem__(self, key: str) -> Any:
        """
        Return the plain value of a dotted key (the flat view; code reads the sections).

        :param key: a key of :data:`RUN_SCHEMA`.
        :return: its value.
        """
        return self.values[key]

    @property
    def control_period_s(self) -> float:
        """Return the control period in s."""
        return self.rates.control_period_s

    @property
    def plant_substeps(self) -> int:
        """Return the number of plant steps per control step."""
        return self.rates.plant_substeps

    def with_values(self, changes: Optional[Mapping[str, Any]] = None, /,
                    **overrides: Any) -> 'RunConfig':
        """
        Return a copy with some keys changed; only the sections they touch are validated again.

        :param changes: dotted (or nested) keys and their new values, e.g.
            ``{'path.a_mm': 90.0}``.
        :param overrides: more, as keywords with ``__`` for the dot, e.g.
            ``controller__local_frame_ccc__contour_bandwidth_hz=30.0``.
        :return: the validated new configuration.
        :raises ScenarioError: for an unknown key or an invalid value.
        """
        merged = dict(flatten(changes or {}))
        merged.update({k.replace('__', '.'): v for k, v in overrides.items()})
        return make_run_config(self.name, merged, base=self)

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


SECTION_TYPES: tuple[type, ...] = tuple(item.default_factory for item in fields(RunConfig)[1:])
"""The section classes of a run, in the order of their keys."""


def check_friction(config: RunConfig, coulomb_nm: Any, what: str) -> None:
    """
    Refuse a friction that the arm's drives could not overcome: Coulomb above the effort limit.

    The bound: the Coulomb friction of each joint at most its rated torque
    (:attr:`~sr4c_contour.core.experiment.run_sections.RobotSection.effort_limits_nm`). A
    joint whose friction exceeds what its drive gives never breaks away; a nominal model beyond
    it makes the controller's feed-forward alone saturate the drive (on a plant without torque
    limits, the run blows up). Real drives have 1-5 % of it (the realistic plant 2 %).

    :param config: the run (its arm).
    :param coulomb_nm: the Coulomb friction per joint, N m.
    :param what: what the values are, for the message (a key or a file).
    :raises ScenarioError: naming the joint, its value and its limit.
    """
    for name, value, limit in zip(config.robot.joint_names, coulomb_nm,
                                  config.robot.effort_limits_nm):
        if value > limit:
            raise ScenarioError(
                f'{what}: Coulomb friction {value!r} N m of {name} is more than its effort '
                f'limit {limit!r} N m (a plausible friction is at most the rated torque; '
                'real drives have 1-5 % of it)')


class _RunSchema(Mapping):
    """
    Every run setting by key, from the sections' declarations and the controller registry.

    A mapping that follows the registry: a law registered later (a user's) brings its
    ``controller.type`` choice and its gain keys with it.
    """

    def __init__(self) -> None:
        self._version = -1
        self._settings: dict[str, Setting] = {}

    def _current(self) -> dict[str, Setting]:
        if self._version != registry_version():
            self._settings = {s.key: s for section in SECTION_TYPES for s in section.settings()}
            self._version = registry_version()
        return self._settings

    def __getitem__(self, key: str) -> Setting:
        return self._current()[key]

    def __iter__(self):
        return iter(self._current())

    def __len__(self) -> int:
        return len(self._current())


#: Every run setting by dotted key (follows the controller registry).
RUN_SCHEMA: Mapping[str, Setting] = _RunSchema()


def keys_of(*sections: str) -> tuple[str, ...]:
    """
    Return the keys of some sections, in schema order (the run settings a node declares).

    :param sections: section names, e.g. ``'rates'``, ``'controller'``.
    :return: their keys.
    """
    return tuple(key for key in RUN_SCHEMA if key.split('.', 1)[0] in sections)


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


def make_run_config(name: str, values: Mapping[str, Any], where: str = '', *,
                    base: Optional[RunConfig] = None, load_files: bool = True) -> RunConfig:
    """
    Validate a flat or nested mapping of run settings; missing keys take their defaults.

    Every key given is checked in schema order first (so the first bad key is the one named),
    then the sections are built and the rules between keys checked. A URDF arm
    (``robot.urdf_file``) gives the per-joint keys whose defaults follow the arm and that are
    not given their values for that arm (:meth:`RobotSection.arm_defaults
    <sr4c_contour.core.experiment.run_sections.RobotSection.arm_defaults>`: armature, plant
    friction), so a run records the numbers it uses. With ``load_files`` the
    controller's friction-model file, when one is named, is read and checked now (a missing,
    malformed or implausible file is refused here, not when the controller starts).

    :param name: run name.
    :param values: the settings given.
    :param where: context for error messages (default ``run '<name>'``).
    :param base: the run whose values the missing keys take (default: the defaults); only the
        sections that a given key belongs to are built again.
    :param load_files: read and check the friction-model file (False for a recorded run,
        whose file may live on another machine).
    :return: the validated configuration.
    :raises ScenarioError: for unknown keys, wrong types, values out of range, rates that do
        not divide, gains that break their law's rules, or a bad friction-model file.
    """
    where = where or f'run {name!r}'
    flat = _auto_centre(flatten(values), where)
    unknown = [key for key in flat if key not in RUN_SCHEMA]
    if unknown:
        raise ScenarioError(_unknown_key_message(unknown[0], where))
    robot = base.robot if base is not None else RobotSection()
    try:
        robot = robot.replaced(flat)
        if _arm_changed(robot, base):
            for key, value in robot.arm_defaults().items():
                flat.setdefault(key, list(value))
            robot = robot.replaced(flat)
    except ScenarioError as error:
        raise ScenarioError(f'{where}: {error}') from None
    joints = robot.joint_count
    checked = {key: RUN_SCHEMA[key].validate(flat[key], where, joints)
               for key in RUN_SCHEMA if key in flat}
    try:
        if base is None:
            config = RunConfig(name, *(section.from_flat(checked) for section in SECTION_TYPES))
        else:
            config = replace(base, name=name, **{
                item.name: getattr(base, item.name).replaced(checked)
                for item in fields(base)[1:]})
        if load_files and config.controller.friction_model.file:
            _check_friction_file(config)
        if load_files and config.path.type in PLACED_PATH_TYPES:
            read_path_source(config.path)
    except ScenarioError as error:
        raise ScenarioError(f'{where}: {error}') from None
    return config


AUTO = PlacementMode.AUTO.value
"""The word ``path.center_m`` may hold in a file: the centre is searched."""


def _auto_centre(flat: dict[str, Any], where: str) -> dict[str, Any]:
    if flat.get('path.center_m') != AUTO:
        return flat
    if flat.get('path.placement', AUTO) != AUTO:
        raise ScenarioError(f"{where}: 'path.center_m' is 'auto' but 'path.placement' is "
                            f"{flat['path.placement']!r}")
    out = {key: value for key, value in flat.items() if key != 'path.center_m'}
    out['path.placement'] = AUTO
    return out


def _arm_changed(robot: RobotSection, base: Optional[RunConfig]) -> bool:
    """Tell whether the per-joint defaults that follow the arm apply (a URDF arm, new here)."""
    if not robot.urdf_file:
        return False
    arm = (robot.urdf_file, robot.tcp_frame)
    return base is None or arm != (base.robot.urdf_file, base.robot.tcp_frame)


def _check_friction_file(config: RunConfig) -> None:
    section = config.controller.friction_model
    what = f"'controller.friction_model.file' = {section.file!r}"
    try:
        model = section.model()
        check_joint_count(what, model.coulomb_nm, config.robot.joint_count)
        # the file's values obey the ranges of the keys they stand for
        replace(section, coulomb_nm=model.coulomb_nm,
                viscous_nm_s_per_rad=model.viscous_nm_s_per_rad, file='')
    except Sr4cError as error:
        raise ScenarioError(f'{what}: {error}') from None
    check_friction(config, model.coulomb_nm, what)
