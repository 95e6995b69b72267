"""
Scenario files: a name, a description, defaults and the runs, each validated before anything runs.

A *scenario file* (YAML) holds ``name``, ``description``, ``defaults`` (a nested mapping of run
keys) and ``runs``: a list of runs, each ``{name, <keys>}`` (the run's keys beside its name) or
``{name, overrides: {<keys>}}`` (under ``overrides``), or both, as long as no key is given
twice. :func:`load_scenario` validates every key before anything runs and returns one
:class:`~sr4c_contour.core.experiment.run_config.RunConfig` per run. The keys, their types and
ranges are those of :data:`~sr4c_contour.core.experiment.run_config.RUN_SCHEMA`, which this
module re-exports with the adapter's other names.
"""

from dataclasses import dataclass
import pathlib
from typing import Any, Mapping, Optional

from sr4c_contour.core.experiment.run_config import (  # noqa: F401 (the adapter, re-exported)
    flatten, keys_of, make_run_config, RUN_SCHEMA, RunConfig)
from sr4c_contour.core.experiment.settings import ScenarioError, Setting  # noqa: F401
import yaml

RUN_OVERRIDES = 'overrides'
"""The key of a run entry under which its keys may sit (``{name, overrides: {...}}``)."""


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


def file_keys() -> tuple[str, ...]:
    """
    Return the keys that name a file; relative names in a scenario file are relative to it.

    :return: the keys declared with ``names_file`` (``path.file``,
        ``controller.friction_model.file``).
    """
    return tuple(key for key, setting in RUN_SCHEMA.items() if setting.names_file)


def _resolve_files(values: dict[str, Any], base_dir: Optional[pathlib.Path]) -> None:
    if base_dir is None:
        return
    for key in file_keys():
        value = values.get(key)
        if isinstance(value, str) and value and not pathlib.Path(value).is_absolute():
            values[key] = str(base_dir / value)


def scenario_from_mapping(data: Any, source: str = '<mapping>',
                          base_dir: Optional[pathlib.Path] = None) -> Scenario:
    """
    Validate a scenario mapping (the content of a scenario YAML file).

    :param data: the parsed YAML.
    :param source: file name for error messages.
    :param base_dir: directory that relative file names (:func:`file_keys`) are relative to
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
        merged.update(run_entry_settings(run, f'{source}: run {name!r}'))
        _resolve_files(merged, base_dir)
        runs.append(make_run_config(name, merged, f'{source}: run {name!r}'))
    return Scenario(str(data.get('name', pathlib.Path(source).stem)),
                    str(data.get('description', '')), tuple(runs), source)


def run_entry_settings(run: Mapping[str, Any], where: str) -> dict[str, Any]:
    """
    Return the keys of one run entry, beside its name and under ``overrides``, flattened.

    :param run: the entry (``name`` and keys, or ``name`` and ``overrides: {keys}``, or both).
    :param where: context for error messages.
    :return: dotted key -> value.
    :raises ScenarioError: when ``overrides`` is not a mapping or a key is given twice.
    """
    inline = flatten({k: v for k, v in run.items() if k not in ('name', RUN_OVERRIDES)})
    overrides = run.get(RUN_OVERRIDES, {})
    if not isinstance(overrides, Mapping):
        raise ScenarioError(f"{where}: '{RUN_OVERRIDES}' must be a mapping of run keys, got "
                            f'{overrides!r}')
    nested = flatten(overrides)
    twice = sorted(set(inline) & set(nested))
    if twice:
        raise ScenarioError(f"{where}: {twice[0]!r} is given both beside the run's name and "
                            f"under '{RUN_OVERRIDES}'")
    return {**inline, **nested}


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
