"""
The controller's nominal joint friction model and its file format.

``f_i(v) = F_c,i tanh(v / v_s) + B_i v``: Coulomb friction with a smooth sign (the
feed-forward is evaluated at the *desired* velocity, which passes through zero at every joint
reversal; a hard sign would step the torque there), plus viscous friction. The model is the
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

from dataclasses import dataclass, field
import math
import pathlib
from typing import Any, Mapping, Optional, Sequence

import numpy as np

from sr4c_contour.core.control.validation import ControlError
from sr4c_contour.core.robot.tables import JOINT_NAMES
import yaml

FILE_TYPE = 'joint_friction'
# v_s of the smooth sign. A joint that reverses slowly (joint 2 of the lemniscate: ~0.05
# rad/s^2) spends 2 v_s / a inside the band, where the feed-forward gives less than the
# Coulomb step the plant needs: 40 ms at 1e-3 rad/s (a 9 um contour spike at each such
# reversal), 4 ms at 1e-4 (README, "Friction compensation").
DEFAULT_SMOOTHING_VELOCITY_RAD_S = 1e-4
_FIELDS = ('coulomb_nm', 'viscous_nm_s_per_rad')


class FrictionModelError(ControlError):
    """A friction model value or file is invalid; the message names the entry."""


def _six(name: str, values: Any, allow_none: bool = False) -> Optional[tuple[float, ...]]:
    if values is None and allow_none:
        return None
    try:
        array = np.asarray(values, dtype=float)
    except (TypeError, ValueError) as error:
        raise FrictionModelError(f'{name} must be 6 numbers, got {values!r}') from error
    if array.shape != (6,) or not np.all(np.isfinite(array)) or np.any(array < 0.0):
        raise FrictionModelError(f'{name} must be 6 finite numbers >= 0, got {values!r}')
    return tuple(float(x) for x in array)


@dataclass(frozen=True)
class FrictionModel:
    """
    Nominal per-joint friction ``F_c tanh(v / v_s) + B v``.

    :param coulomb_nm: F_c per joint (6,), N m, >= 0.
    :param viscous_nm_s_per_rad: B per joint (6,), N m s/rad, >= 0.
    :param smoothing_velocity_rad_s: v_s of the smooth sign, rad/s, > 0.
    :param coulomb_std_nm: standard errors of F_c (6,) when identified, else None.
    :param viscous_std_nm_s_per_rad: standard errors of B (6,) when identified, else None.
    :raises FrictionModelError: on a wrong length, a negative or non-finite value.
    """

    coulomb_nm: Sequence[float]
    viscous_nm_s_per_rad: Sequence[float]
    smoothing_velocity_rad_s: float = DEFAULT_SMOOTHING_VELOCITY_RAD_S
    coulomb_std_nm: Optional[Sequence[float]] = None
    viscous_std_nm_s_per_rad: Optional[Sequence[float]] = None
    _arrays: Any = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        """Validate and store every vector as a tuple of floats."""
        for name in ('coulomb_nm', 'viscous_nm_s_per_rad'):
            object.__setattr__(self, name, _six(name, getattr(self, name)))
        for name in ('coulomb_std_nm', 'viscous_std_nm_s_per_rad'):
            object.__setattr__(self, name, _six(name, getattr(self, name), allow_none=True))
        v_s = self.smoothing_velocity_rad_s
        if isinstance(v_s, bool) or not isinstance(v_s, (int, float)) or not (
                math.isfinite(v_s) and v_s > 0.0):
            raise FrictionModelError(f'smoothing_velocity_rad_s must be a number > 0, got '
                                     f'{v_s!r}')
        object.__setattr__(self, 'smoothing_velocity_rad_s', float(v_s))
        object.__setattr__(self, '_arrays', (np.array(self.coulomb_nm),
                                             np.array(self.viscous_nm_s_per_rad)))

    def torque(self, v_rad_s: np.ndarray) -> np.ndarray:
        """
        Return the friction torque the model predicts at joint velocities v.

        :param v_rad_s: joint velocities (6,), rad/s.
        :return: ``F_c tanh(v / v_s) + B v`` (6,), N m (opposes motion as a friction force
            does when subtracted; add it to a command to compensate).
        """
        coulomb, viscous = self._arrays
        return coulomb * np.tanh(v_rad_s / self.smoothing_velocity_rad_s) + viscous * v_rad_s

    def scaled(self, coulomb_factor: float, viscous_factor: float) -> 'FrictionModel':
        """
        Return the model with every Coulomb and viscous value multiplied by a factor.

        :param coulomb_factor: factor on F_c, >= 0.
        :param viscous_factor: factor on B, >= 0.
        :return: the scaled model (standard errors dropped).
        """
        return FrictionModel(tuple(coulomb_factor * x for x in self.coulomb_nm),
                             tuple(viscous_factor * x for x in self.viscous_nm_s_per_rad),
                             self.smoothing_velocity_rad_s)


def friction_model_to_mapping(model: FrictionModel) -> dict[str, Any]:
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
        source: str = '<mapping>') -> FrictionModel:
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
        return FrictionModel(values['coulomb_nm'], values['viscous_nm_s_per_rad'],
                             smoothing_velocity_rad_s, std['coulomb_nm'],
                             std['viscous_nm_s_per_rad'])
    except FrictionModelError as error:
        raise FrictionModelError(f'{source}: {error}') from error


def load_friction_model(
        path: 'str | pathlib.Path',
        smoothing_velocity_rad_s: float = DEFAULT_SMOOTHING_VELOCITY_RAD_S) -> FrictionModel:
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
        raise FrictionModelError(f'{path} is not valid YAML: {error}') from error
    return friction_model_from_mapping(data, smoothing_velocity_rad_s, str(path))


def write_friction_model(path: 'str | pathlib.Path', model: FrictionModel) -> None:
    """
    Write a model in the file format that :func:`load_friction_model` reads.

    :param path: the YAML file to write.
    :param model: the model (with standard errors if identified).
    """
    text = '# Joint friction model (SI units), read by controller.friction_model.file\n'
    text += yaml.safe_dump(friction_model_to_mapping(model), sort_keys=False)
    pathlib.Path(path).write_text(text)
