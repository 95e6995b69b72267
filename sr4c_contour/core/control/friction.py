"""
The file of the controller's nominal joint friction model.

The model is a :class:`~sr4c_contour.core.robot.joint_friction.JointFriction` (the one
friction type; the controller feeds forward its smooth ``F_c tanh(v / v_s) + B v``). It is the
controller's own: it comes from the ``controller.friction_model.*`` keys or from a file that
friction identification writes, never from the simulated plant.

File format (YAML, SI units; :func:`write_friction_model` writes it, :func:`load_friction_model`
reads it)::

    type: joint_friction
    joints:
      joint_1: {coulomb_nm: 0.40, viscous_nm_s_per_rad: 0.040,
                coulomb_nm_std: 0.0008, viscous_nm_s_per_rad_std: 0.0004}
      ...                       # all six joints; the *_std entries (standard errors) optional
"""

import pathlib
from typing import Any, Mapping

from sr4c_contour.core.control.validation import ControlError
from sr4c_contour.core.errors import Sr4cError
from sr4c_contour.core.robot.joint_friction import (
    DEFAULT_SMOOTHING_VELOCITY_RAD_S, JointFriction)
from sr4c_contour.core.robot.tables import JOINT_NAMES
import yaml

FILE_TYPE = 'joint_friction'
_FIELDS = ('coulomb_nm', 'viscous_nm_s_per_rad')


class FrictionModelError(ControlError):
    """A friction model value or file is invalid; the message names the entry."""


def friction_model_to_mapping(model: JointFriction) -> dict[str, Any]:
    """
    Return the file mapping of a model (the module docstring's format).

    :param model: the model.
    :return: a YAML-safe mapping.
    """
    joints = {}
    for i, name in enumerate(JOINT_NAMES):
        entry = {'coulomb_nm': model.coulomb_nm[i],
                 'viscous_nm_s_per_rad': model.viscous_nm_s_per_rad[i]}
        if model.coulomb_std_nm is not None:
            entry['coulomb_nm_std'] = model.coulomb_std_nm[i]
        if model.viscous_std_nm_s_per_rad is not None:
            entry['viscous_nm_s_per_rad_std'] = model.viscous_std_nm_s_per_rad[i]
        joints[name] = entry
    return {'type': FILE_TYPE, 'joints': joints}


def friction_model_from_mapping(
        data: Any, smoothing_velocity_rad_s: float = DEFAULT_SMOOTHING_VELOCITY_RAD_S,
        source: str = '<mapping>') -> JointFriction:
    """
    Build a model from a file mapping.

    :param data: the parsed YAML.
    :param smoothing_velocity_rad_s: v_s (not part of the file: a controller choice).
    :param source: file name for messages.
    :return: the model.
    :raises FrictionModelError: naming the missing or invalid entry.
    """
    if not isinstance(data, Mapping) or data.get('type') != FILE_TYPE:
        raise FrictionModelError(f'{source}: a friction model file is a mapping with '
                                 f'type: {FILE_TYPE}, got {str(data)[:80]!r}')
    joints = data.get('joints')
    if not isinstance(joints, Mapping) or set(joints) != set(JOINT_NAMES):
        got = sorted(joints) if isinstance(joints, Mapping) else joints
        raise FrictionModelError(f'{source}: joints must map each of {", ".join(JOINT_NAMES)} '
                                 f'to its values, got {got!r}')
    values: dict[str, list] = {}
    for key in (*_FIELDS, *(f'{f}_std' for f in _FIELDS)):
        column = []
        for name in JOINT_NAMES:
            entry = joints[name]
            if not isinstance(entry, Mapping):
                raise FrictionModelError(f'{source}: joints.{name} must be a mapping')
            unknown = set(entry) - set(_FIELDS) - {f'{f}_std' for f in _FIELDS}
            if unknown:
                raise FrictionModelError(f'{source}: joints.{name}: unknown key(s) '
                                         f'{sorted(unknown)}; allowed: coulomb_nm, '
                                         'viscous_nm_s_per_rad and their *_std')
            if key in _FIELDS and key not in entry:
                raise FrictionModelError(f'{source}: joints.{name} has no {key}')
            column.append(entry.get(key))
        values[key] = column
    std = {key: (None if any(v is None for v in values[f'{key}_std']) else values[f'{key}_std'])
           for key in _FIELDS}
    try:
        return JointFriction(values['coulomb_nm'], values['viscous_nm_s_per_rad'],
                             smoothing_velocity_rad_s, std['coulomb_nm'],
                             std['viscous_nm_s_per_rad'])
    except Sr4cError as error:
        raise FrictionModelError(f'{source}: {error}') from error


def load_friction_model(
        path: 'str | pathlib.Path',
        smoothing_velocity_rad_s: float = DEFAULT_SMOOTHING_VELOCITY_RAD_S) -> JointFriction:
    """
    Read a friction model file.

    :param path: the YAML file.
    :param smoothing_velocity_rad_s: v_s of the smooth sign.
    :return: the model.
    :raises FrictionModelError: when the file is missing, not YAML, or invalid.
    """
    path = pathlib.Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except OSError as error:
        raise FrictionModelError(f'cannot read friction model file {path}: {error}') from error
    except yaml.YAMLError as error:
        where = ' '.join(str(error).split())  # one line: the parser's text has several
        raise FrictionModelError(f'{path} is not valid YAML: {where}') from error
    return friction_model_from_mapping(data, smoothing_velocity_rad_s, str(path))


def write_friction_model(path: 'str | pathlib.Path', model: JointFriction) -> None:
    """
    Write a model in the file format that :func:`load_friction_model` reads.

    :param path: the YAML file to write.
    :param model: the model (with standard errors if identified).
    """
    text = '# Joint friction model (SI units), read by controller.friction_model.file\n'
    text += yaml.safe_dump(friction_model_to_mapping(model), sort_keys=False)
    pathlib.Path(path).write_text(text)
