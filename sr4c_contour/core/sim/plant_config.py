"""Parameters of the simulated plant: friction, encoder, noise, delay, saturation, hard stops."""

from dataclasses import dataclass
import math
from typing import Sequence

import numpy as np
from sr4c_contour.core.errors import SimError

Vector6 = tuple[float, float, float, float, float, float]

ENCODER_SIDES = ('motor', 'joint')


class PlantConfigError(SimError):
    """A plant, friction or encoder parameter is outside its allowed range."""


def _vector6(name: str, value: Sequence[float], minimum: float = 0.0,
             strictly_positive: bool = False) -> Vector6:
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as error:
        raise PlantConfigError(f'{name} must be 6 numbers, got {value!r}') from error
    if array.shape != (6,):
        raise PlantConfigError(f'{name} must have 6 entries, got shape {array.shape}')
    bad = ~np.isfinite(array) | (array <= minimum if strictly_positive else array < minimum)
    if bad.any():
        relation = '>' if strictly_positive else '>='
        raise PlantConfigError(
            f'{name} must be finite and {relation} {minimum}, got {array.tolist()}')
    return tuple(float(x) for x in array)


def _number(name: str, value: float, minimum: float, maximum: float = math.inf,
            strictly_positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise PlantConfigError(f'{name} must be a number, got {value!r}')
    value = float(value)
    low_ok = value > minimum if strictly_positive else value >= minimum
    if not (math.isfinite(value) and low_ok and value <= maximum):
        bracket = '(' if strictly_positive else '['
        raise PlantConfigError(f'{name} = {value!r} is outside {bracket}{minimum}, {maximum}]')
    return value


def _integer(name: str, value: int, minimum: int, maximum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise PlantConfigError(f'{name} must be an integer, got {value!r}')
    if not minimum <= value <= maximum:
        raise PlantConfigError(f'{name} = {value} is outside [{minimum}, {maximum}]')
    return int(value)


@dataclass(frozen=True)
class FrictionConfig:
    """
    Joint friction ``f_i = B_i v_i + F_c,i sat(v_i / v_s)`` at the joint (output) side.

    ``sat`` is the unit saturation; ``smoothing_velocity_rad_s = 0`` gives exact set-valued
    Coulomb friction (stiction: a joint sticks while the other torques on it are below
    ``F_c``), a positive value replaces the jump by a linear ramp of width ``2 v_s``.
    """

    viscous_nm_s_rad: Vector6
    coulomb_nm: Vector6
    smoothing_velocity_rad_s: float = 0.0

    def __post_init__(self) -> None:
        """
        Validate and normalise the fields.

        :raises PlantConfigError: on negative or non-finite values or a wrong length.
        """
        object.__setattr__(self, 'viscous_nm_s_rad',
                           _vector6('friction.viscous_nm_s_rad', self.viscous_nm_s_rad))
        object.__setattr__(self, 'coulomb_nm', _vector6('friction.coulomb_nm', self.coulomb_nm))
        object.__setattr__(self, 'smoothing_velocity_rad_s',
                           _number('friction.smoothing_velocity_rad_s',
                                   self.smoothing_velocity_rad_s, 0.0, 10.0))


@dataclass(frozen=True)
class EncoderConfig:
    """
    Incremental or absolute position encoder.

    ``counts_per_revolution`` counts per revolution of the shaft it sits on; on the motor side
    the joint step is ``2 pi / (counts * gear_ratio)``, on the joint side ``2 pi / counts``
    (the gear ratio is then irrelevant). ``None`` counts means an unquantised reading.
    """

    counts_per_revolution: int | None
    gear_ratio: float = 1.0
    side: str = 'motor'

    def __post_init__(self) -> None:
        """
        Validate the fields.

        :raises PlantConfigError: on a count below 2, a non-positive gear ratio or an unknown
            side.
        """
        if self.counts_per_revolution is not None:
            _integer('encoder.counts_per_revolution', self.counts_per_revolution, 2, 2**40)
        object.__setattr__(self, 'gear_ratio',
                           _number('encoder.gear_ratio', self.gear_ratio, 0.0, 1e4,
                                   strictly_positive=True))
        if self.side not in ENCODER_SIDES:
            raise PlantConfigError(
                f'encoder.side must be one of {ENCODER_SIDES}, got {self.side!r}')

    @property
    def joint_step_rad(self) -> float:
        """
        Return the quantisation step on the joint angle (0 when unquantised).

        :return: step in rad.
        """
        if self.counts_per_revolution is None:
            return 0.0
        gear = self.gear_ratio if self.side == 'motor' else 1.0
        return 2.0 * math.pi / (self.counts_per_revolution * gear)


@dataclass(frozen=True)
class PlantConfig:
    """
    Simulated plant parameters.

    ``actuator_delay_steps`` counts control steps (calls of
    :meth:`~sr4c_contour.core.sim.plant.SimulatedPlant.step`). ``joint_limit_margin_rad`` is
    how far beyond the joint limits the hard stops sit: the plant raises
    :class:`~sr4c_contour.core.sim.plant.PlantError` when a joint passes its stop.
    ``blowup_speed_factor`` times a joint's velocity limit is the speed taken as a numerical
    blow-up.
    """

    rate_hz: float
    friction: FrictionConfig | None = None
    encoder: EncoderConfig | None = None
    noise_std_rad: float = 0.0
    seed: int = 0
    actuator_delay_steps: int = 0
    torque_limits_nm: Vector6 | None = None
    joint_limit_margin_rad: float = 0.05
    blowup_speed_factor: float = 10.0

    def __post_init__(self) -> None:
        """
        Validate and normalise the fields.

        :raises PlantConfigError: naming the field and its allowed range.
        """
        object.__setattr__(self, 'rate_hz', _number('rate_hz', self.rate_hz, 0.0, 1e6,
                                                    strictly_positive=True))
        if self.friction is not None and not isinstance(self.friction, FrictionConfig):
            raise PlantConfigError(f'friction must be a FrictionConfig or None, '
                                   f'got {self.friction!r}')
        if self.encoder is not None and not isinstance(self.encoder, EncoderConfig):
            raise PlantConfigError(f'encoder must be an EncoderConfig or None, '
                                   f'got {self.encoder!r}')
        object.__setattr__(self, 'noise_std_rad',
                           _number('noise_std_rad', self.noise_std_rad, 0.0, 0.1))
        _integer('seed', self.seed, 0, 2**63 - 1)
        _integer('actuator_delay_steps', self.actuator_delay_steps, 0, 1000)
        if self.torque_limits_nm is not None:
            object.__setattr__(self, 'torque_limits_nm',
                               _vector6('torque_limits_nm', self.torque_limits_nm,
                                        strictly_positive=True))
        object.__setattr__(self, 'joint_limit_margin_rad',
                           _number('joint_limit_margin_rad', self.joint_limit_margin_rad,
                                   0.0, 1.0))
        object.__setattr__(self, 'blowup_speed_factor',
                           _number('blowup_speed_factor', self.blowup_speed_factor, 1.0, 1e3))

    @property
    def dt_s(self) -> float:
        """
        Return the integration step.

        :return: 1 / rate_hz in s.
        """
        return 1.0 / self.rate_hz
