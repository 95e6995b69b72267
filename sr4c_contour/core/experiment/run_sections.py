"""
The sections of a run's configuration other than the controller's: one frozen dataclass each.

Each field is one key ``<section>.<field>`` (declared with
:func:`~sr4c_contour.core.experiment.settings.setting`: default, description, unit, range; the
choices of an enum field are its enum's values). Units are part of every key name (``_mm``,
``_hz``, ``_s``, ``_deg``); a value given under a key without the unit is an unknown key. The
controller's section is :mod:`sr4c_contour.core.experiment.controller_section`; the run that
holds them all is :class:`~sr4c_contour.core.experiment.run_config.RunConfig`.
"""

from dataclasses import dataclass
import enum
from typing import ClassVar

from sr4c_contour.core.experiment.config_section import Section
from sr4c_contour.core.experiment.settings import ScenarioError, setting
from sr4c_contour.core.geometry.laps import MAX_LAPS
from sr4c_contour.core.geometry.lemniscate import Parametrisation
from sr4c_contour.core.geometry.via_points import ViaPointSource
from sr4c_contour.core.robot.tables import EFFORT_LIMIT_NM, JOINT_NAMES
from sr4c_contour.core.sim.plant_presets import REALISTIC_COULOMB_NM, REALISTIC_VISCOUS_NM_S_RAD

# Not in the paper: 50:1 drives with small servo motors (rotor inertia 1e-6..4e-6 kg m^2, times
# 50^2). Without it the wrist links (~1e-4 kg m^2) have almost no inertia, and friction plus a
# one-step actuator delay make the realistic loop unstable (a joint_4 blow-up was observed).
DRIVE_ARMATURE_KG_M2 = (0.01, 0.01, 0.006, 0.0025, 0.0025, 0.0025)


class PathType(enum.StrEnum):
    """The commanded path of a run (``path.type``)."""

    NURBS = 'nurbs'
    QUINTIC_REST_TO_REST = 'quintic_rest_to_rest'
    QUINTIC_SPLINE = 'quintic_spline'
    FILE = 'file'


class TimeLawType(enum.StrEnum):
    """The time law of a run (``time_law.type``)."""

    LINEAR = 'linear'
    CONSTANT_FEED = 'constant_feed'


class PlantPreset(enum.StrEnum):
    """The simulated plant a run starts from (``plant.preset``)."""

    IDEAL = 'ideal'
    REALISTIC = 'realistic'


class PlantSwitch(enum.StrEnum):
    """One non-ideality of the plant: as the preset says, or switched on or off on top of it."""

    PRESET = 'preset'
    ON = 'on'
    OFF = 'off'


@dataclass(frozen=True)
class PathSection(Section):
    """The commanded path (``path.*``)."""

    prefix: ClassVar[str] = 'path'
    type: PathType = setting(
        PathType.NURBS, 'Commanded path: the NURBS lemniscate, a five-order polynomial '
        'comparison path through via points, or a NURBS from a YAML file')
    file: str = setting('', 'NURBS path file (see README, "Path files"), for path.type = file',
                        names_file=True)
    parametrisation: Parametrisation = setting(
        Parametrisation.RATIONAL, 'Reading of Eq. 36: the rational parametrisation of '
        "Bernoulli's lemniscate (default, PAPER-NOTES.md), the literal Eq. 36 (undefined where "
        'cos 2 theta < 0, clipped), or its two valid lobes')
    n_points: int = setting(316, 'Number of control points (NURBS) or via points (quintics)',
                            minimum=8, maximum=200000)
    degree: int = setting(3, 'NURBS degree', minimum=1, maximum=7)
    x_mm: float = setting(420.0, 'Plane of the lemniscate, x', 'mm', minimum=100.0,
                          maximum=800.0)
    center_z_mm: float = setting(715.0, 'Centre of the lemniscate, z', 'mm', minimum=100.0,
                                 maximum=1200.0)
    a_mm: float = setting(100.0, 'Lemniscate half-width a', 'mm', minimum=1.0, maximum=400.0)
    via_points: ViaPointSource = setting(
        ViaPointSource.CONTROL_POINTS, 'Via points of the quintic paths: the lemniscate '
        'control points (on the exact lemniscate) or points sampled on the NURBS')

    def __post_init__(self) -> None:
        """
        Validate the fields; a path file must be named for ``path.type: file``.

        :raises ScenarioError: naming the key.
        """
        super().__post_init__()
        if self.type is PathType.FILE and not self.file:
            raise ScenarioError("'path.file' must name a file when path.type is 'file'")


@dataclass(frozen=True)
class TimeLawSection(Section):
    """The time law along the path (``time_law.*``)."""

    prefix: ClassVar[str] = 'time_law'
    type: TimeLawType = setting(
        TimeLawType.LINEAR, "Time law: the paper's u = t / T, or constant feed along arc "
        'length with jerk-limited start and stop')
    duration_s: float = setting(10.0, 'Duration T of the linear time law', 's', minimum=0.01,
                                maximum=3600.0)
    feed_mm_s: float = setting(50.0, 'Feed rate of the constant-feed law', 'mm/s', minimum=0.1,
                               maximum=2000.0)
    accel_mm_s2: float = setting(500.0, 'Acceleration bound of the constant-feed law',
                                 'mm/s^2', minimum=1.0, maximum=1e5)
    jerk_mm_s3: float = setting(10000.0, 'Jerk bound of the constant-feed law', 'mm/s^3',
                                minimum=1.0, maximum=1e8)
    settle_s: float = setting(0.1, 'Time the setpoint is held at the end before the run stops',
                              's', minimum=0.0, maximum=60.0)
    laps: int = setting(1, 'Laps of a closed path, each the time law from rest to rest, one '
                        'after the other (a lap lasts a whole number of control periods)',
                        'laps', minimum=1, maximum=MAX_LAPS)


@dataclass(frozen=True)
class ToolSection(Section):
    """The tool orientation and the start pose (``tool.*``)."""

    prefix: ClassVar[str] = 'tool'
    pitch_deg: float = setting(
        45.0, 'Tool pitch about world y (0 = tool axis along +x, normal to the path plane, '
        'singular at the crossing; 45 keeps cond(J) small)', 'deg', minimum=-90.0,
        maximum=90.0)
    ik_seed_rad: tuple[float, ...] = setting(
        (0.0, 0.0, 0.0, 0.0, 0.6, 0.0), 'Seed of the inverse kinematics of the path start '
        '(q = 0 is singular)', 'rad', minimum=-7.0, maximum=7.0, per_joint=True)


@dataclass(frozen=True)
class RobotSection(Section):
    """
    The arm (``robot.*``), known to plant and controller alike.

    It says how many joints the arm has (:attr:`joint_count`): every per-joint key of the run
    must have that many entries (checked once, by the run configuration).
    """

    prefix: ClassVar[str] = 'robot'
    armature_kg_m2: tuple[float, ...] = setting(
        DRIVE_ARMATURE_KG_M2, 'Reflected rotor inertia of each drive on the joint side (gear '
        "ratio^2 x rotor inertia); not in Table 2 (zeros give the paper's bare links), known "
        'to plant and controller alike', 'kg m^2', minimum=0.0, maximum=10.0, per_joint=True)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Return the names of the arm's joints (the SR4C's six)."""
        return JOINT_NAMES

    @property
    def joint_count(self) -> int:
        """Return the number of joints, the length of every per-joint key."""
        return len(self.joint_names)

    @property
    def effort_limits_nm(self) -> tuple[float, ...]:
        """Return the rated torque of each joint, N m (the bound of a plausible friction)."""
        return EFFORT_LIMIT_NM


@dataclass(frozen=True)
class RatesSection(Section):
    """Control and integration rates (``rates.*``)."""

    prefix: ClassVar[str] = 'rates'
    control_hz: int = setting(1000, 'Control rate (one setpoint, one measurement, one torque '
                              'command per period)', 'Hz', minimum=10, maximum=20000)
    plant_hz: int = setting(5000, 'Integration rate of the simulated plant; an integer multiple '
                            'of rates.control_hz', 'Hz', minimum=10, maximum=200000)
    clock_period_steps: int = setting(
        1, 'The node graph publishes /clock every this many control steps (at the steps k that '
        'are multiples of it; 1 = every step, as a simulator stepping its clock); the joint '
        'states still come every step', 'control steps', minimum=1, maximum=1000)

    def __post_init__(self) -> None:
        """
        Validate the fields; the plant rate must be a multiple of the control rate.

        :raises ScenarioError: naming both keys.
        """
        super().__post_init__()
        if self.plant_hz % self.control_hz:
            raise ScenarioError(
                f"'rates.plant_hz' = {self.plant_hz} must be an integer multiple of "
                f"'rates.control_hz' = {self.control_hz}")

    @property
    def control_period_s(self) -> float:
        """Return the control period in s."""
        return 1.0 / self.control_hz

    @property
    def plant_substeps(self) -> int:
        """Return the number of plant steps per control step."""
        return self.plant_hz // self.control_hz


def _switch(what: str) -> PlantSwitch:
    return setting(PlantSwitch.PRESET, f'{what} of the simulated plant: as the preset says, or '
                   'switched on (with the realistic value) or off on top of it')


@dataclass(frozen=True)
class PlantSection(Section):
    """The simulated plant (``plant.*``): a preset, switches on top of it, its friction."""

    prefix: ClassVar[str] = 'plant'
    preset: PlantPreset = setting(
        PlantPreset.IDEAL, 'Simulated plant: ideal (no non-idealities) or realistic (friction, '
        'encoder quantisation, noise, actuator delay, torque limits)')
    friction: PlantSwitch = _switch('Joint viscous and Coulomb friction')
    quantisation: PlantSwitch = _switch('Encoder quantisation')
    noise: PlantSwitch = _switch('Measurement noise')
    actuator_delay: PlantSwitch = _switch('One-step actuator delay')
    torque_limits: PlantSwitch = _switch('Torque saturation')
    coulomb_friction_nm: tuple[float, ...] = setting(
        REALISTIC_COULOMB_NM, 'Coulomb friction of each joint of the simulated plant, when its '
        'friction is on (exact stick-slip)', 'N m', minimum=0.0, maximum=100.0, per_joint=True)
    viscous_friction_nm_s_per_rad: tuple[float, ...] = setting(
        REALISTIC_VISCOUS_NM_S_RAD, 'Viscous friction of each joint of the simulated plant, '
        'when its friction is on', 'N m s/rad', minimum=0.0, maximum=100.0, per_joint=True)
    stribeck_nm: tuple[float, ...] = setting(
        (0.0,) * len(JOINT_NAMES), 'Stribeck friction of each joint of the simulated plant, '
        'when its friction is on: the static friction above Coulomb, which decays as '
        'exp(-(v / v_St)^2) (0: none; the controller models know nothing of it)', 'N m',
        minimum=0.0, maximum=100.0, per_joint=True)
    stribeck_velocity_rad_s: tuple[float, ...] = setting(
        (0.01,) * len(JOINT_NAMES), 'Stribeck velocity v_St of each joint of the simulated '
        'plant (read where plant.stribeck_nm > 0; a smaller one makes the friction fall faster '
        'than the implicit step allows, which the plant refuses; > 0 where the Stribeck '
        'friction is)', 'rad/s', minimum=0.0, maximum=10.0, per_joint=True)
    seed: int = setting(1, 'Seed of the measurement noise', minimum=0, maximum=2**31 - 1)

    #: The switches of the plant, by field name (the PlantConfig fields each one sets are in
    #: :data:`~sr4c_contour.core.experiment.plant_setup.PLANT_SWITCHES`).
    SWITCHES: ClassVar[tuple[str, ...]] = ('friction', 'quantisation', 'noise',
                                           'actuator_delay', 'torque_limits')

    def switch(self, part: str) -> PlantSwitch:
        """
        Return the switch of one non-ideality.

        :param part: one of :attr:`SWITCHES`.
        :return: its switch.
        """
        if part not in self.SWITCHES:
            raise ScenarioError(f'no plant switch {part!r}; switches: {", ".join(self.SWITCHES)}')
        return getattr(self, part)


@dataclass(frozen=True)
class MetricsSection(Section):
    """What the error tables count (``metrics.*``)."""

    prefix: ClassVar[str] = 'metrics'
    settle_window_s: float = setting(0.0, 'Initial time excluded from the error tables', 's',
                                     minimum=0.0, maximum=3600.0)
