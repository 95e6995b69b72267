"""
Parameters of the simulated plant: friction, encoder, noise, delay, saturation, hard stops.

The plant's friction is a :class:`~sr4c_contour.core.robot.joint_friction.JointFriction`,
the type of the controller's nominal model too (``smoothing_velocity_rad_s = 0``: exact
stick-slip). The checks are those of :mod:`sr4c_contour.core.checks`, raising
:class:`PlantConfigError`.
"""

from dataclasses import dataclass
import math

from sr4c_contour.core.checks import integer, number, vector
from sr4c_contour.core.errors import SimError
from sr4c_contour.core.robot.joint_friction import JointFriction

Vector6 = tuple[float, ...]  # one entry per joint (six for the SR4C)

ENCODER_SIDES = ('motor', 'joint')


class PlantConfigError(SimError):
    """A plant, friction or encoder parameter is outside its allowed range."""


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
        error = PlantConfigError
        if self.counts_per_revolution is not None:
            integer(self.counts_per_revolution, 'encoder.counts_per_revolution', error, 2, 2**40)
        object.__setattr__(self, 'gear_ratio', number(
            self.gear_ratio, 'encoder.gear_ratio', error, 0.0, 1e4, strictly_positive=True))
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
    friction: JointFriction | None = None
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
        error = PlantConfigError
        object.__setattr__(self, 'rate_hz', number(self.rate_hz, 'rate_hz', error, 0.0, 1e6,
                                                   strictly_positive=True))
        if self.friction is not None and not isinstance(self.friction, JointFriction):
            raise PlantConfigError(f'friction must be a JointFriction or None, '
                                   f'got {self.friction!r}')
        if self.friction is not None and self.friction.joint_count < 6:
            raise PlantConfigError(f"friction must be for 6 joints or more (the arm's), got "
                                   f'{self.friction.joint_count}')
        if self.encoder is not None and not isinstance(self.encoder, EncoderConfig):
            raise PlantConfigError(f'encoder must be an EncoderConfig or None, '
                                   f'got {self.encoder!r}')
        object.__setattr__(self, 'noise_std_rad',
                           number(self.noise_std_rad, 'noise_std_rad', error, 0.0, 0.1))
        integer(self.seed, 'seed', error, 0, 2**63 - 1)
        integer(self.actuator_delay_steps, 'actuator_delay_steps', error, 0, 1000)
        if self.torque_limits_nm is not None:
            object.__setattr__(self, 'torque_limits_nm', vector(
                self.torque_limits_nm, 'torque_limits_nm', error,
                None if self.friction is None else self.friction.joint_count,
                strictly_positive=True))
            if len(self.torque_limits_nm) < 6:
                raise PlantConfigError(f'torque_limits_nm must have 6 entries or more (one per '
                                       f'joint), got {len(self.torque_limits_nm)}')
        object.__setattr__(self, 'joint_limit_margin_rad', number(
            self.joint_limit_margin_rad, 'joint_limit_margin_rad', error, 0.0, 1.0))
        object.__setattr__(self, 'blowup_speed_factor', number(
            self.blowup_speed_factor, 'blowup_speed_factor', error, 1.0, 1e3))

    @property
    def dt_s(self) -> float:
        """
        Return the integration step.

        :return: 1 / rate_hz in s.
        """
        return 1.0 / self.rate_hz
