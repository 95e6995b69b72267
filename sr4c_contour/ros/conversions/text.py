"""std_msgs/String and Bool: path_definition, experiment_config (YAML), robot_description, done."""

from typing import Any, Mapping

from sr4c_contour.core.experiment.run_config import make_run_config, RunConfig
from sr4c_contour.core.experiment.scenario import run_entry_settings, ScenarioError
from sr4c_contour.ros.conversions.base import MessageError
from sr4c_contour.ros.errors import DefinitionRoundTripError
from std_msgs.msg import Bool, String
import yaml


_YAML_LOADER = getattr(yaml, 'CSafeLoader', yaml.SafeLoader)  # same float constructor


def path_definition_yaml(definition: Mapping[str, Any]) -> str:
    """
    Write a path definition as YAML and check that it reads back to exactly the same values.

    PyYAML writes floats with ``repr`` (shortest round-tripping form, '.0' inserted before an
    exponent so the reader still sees a float), so the check is an equality, not a tolerance.

    :param definition: the mapping of
        :func:`sr4c_contour.core.experiment.run_path.path_definition`.
    :return: the YAML text.
    :raises DefinitionRoundTripError: if the text does not read back equal (e.g. a type that
        YAML cannot represent exactly).
    """
    try:
        text = yaml.safe_dump(dict(definition), sort_keys=False)
    except yaml.YAMLError as error:
        raise DefinitionRoundTripError(f'path definition cannot be written as YAML: '
                                       f'{error}') from error
    if parse_path_definition(text) != dict(definition):
        raise DefinitionRoundTripError('the YAML of the path definition does not read back to '
                                       'the same values; refusing to publish an inexact path')
    return text


def path_definition_msg(definition: Mapping[str, Any]) -> String:
    """
    Build the ``path_definition`` message (YAML that reads back exactly).

    :param definition: the path definition mapping.
    :return: the message.
    :raises DefinitionRoundTripError: see :func:`path_definition_yaml`.
    """
    return String(data=path_definition_yaml(definition))


def parse_path_definition(text: str) -> dict[str, Any]:
    """
    Read the YAML of a ``path_definition`` message.

    :param text: the message data.
    :return: the definition mapping (for :func:`~sr4c_contour.core.experiment.closed_loop.
        reference_geometry`).
    :raises MessageError: if the text is not YAML or not a mapping with a 'type'.
    """
    try:
        definition = yaml.load(text, Loader=_YAML_LOADER)
    except yaml.YAMLError as error:
        raise MessageError(f'path_definition is not valid YAML: {error}') from None
    if not isinstance(definition, dict) or 'type' not in definition:
        raise MessageError(f"path_definition must be a YAML mapping with a 'type', got "
                           f'{type(definition).__name__}')
    return definition


def experiment_config_yaml(config: RunConfig) -> str:
    """
    Write a run as YAML: its name and nested settings, i.e. one run entry of a scenario file.

    :param config: the run.
    :return: the YAML text of the ``experiment_config`` message.
    """
    return yaml.safe_dump({'name': config.name, **config.nested()}, sort_keys=False)


def experiment_config_msg(config: RunConfig) -> String:
    """
    Build the ``experiment_config`` message of a run.

    :param config: the run.
    :return: the message (see :func:`experiment_config_yaml`).
    """
    return String(data=experiment_config_yaml(config))


def parse_experiment_config(text: str) -> RunConfig:
    """
    Rebuild the run configuration from an ``experiment_config`` message.

    :param text: YAML of one run entry of a scenario file (``name`` and the nested or dotted
        run settings); the settings may also sit under a ``config`` key.
    :return: the validated configuration.
    :raises MessageError: if the text is not such a mapping or a setting is invalid.
    """
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as error:
        raise MessageError(f'experiment_config is not valid YAML: {error}') from None
    if not isinstance(data, Mapping):
        raise MessageError(f'experiment_config must be a mapping with a run name and its '
                           f'settings, got {type(data).__name__}: {str(text)[:80]!r}')
    name = data.get('name')
    if not isinstance(name, str) or not name:
        raise MessageError("experiment_config must hold the run name under 'name'; got keys "
                           f'{sorted(str(k) for k in data)}')
    settings = {k: v for k, v in data.items() if k != 'name'}
    if set(settings) == {'config'} and isinstance(settings['config'], Mapping):
        settings = settings['config']
    where = f'experiment_config of run {name!r}'
    try:
        # A recorded run's friction-model file may be on another machine: not read here.
        return make_run_config(name, run_entry_settings(settings, where), where=where,
                               load_files=False)
    except ScenarioError as error:
        raise MessageError(str(error)) from None


def done_msg(done: bool) -> Bool:
    """
    Build the ``trajectory_done`` message.

    :param done: whether the setpoint of the last step was published.
    :return: the message.
    """
    return Bool(data=bool(done))


def robot_description_msg(urdf: str) -> String:
    """
    Build the latched ``robot_description`` message.

    :param urdf: the URDF text (:func:`sr4c_contour.core.robot.urdf.generate_urdf`).
    :return: the message.
    :raises MessageError: if the text does not look like a URDF (no ``<robot`` element).
    """
    if not isinstance(urdf, str) or '<robot' not in urdf:
        raise MessageError('robot_description must be URDF text with a <robot> element, got '
                           f'{urdf!r:.60}')
    return String(data=urdf)
