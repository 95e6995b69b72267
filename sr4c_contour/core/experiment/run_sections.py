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
import functools
from typing import ClassVar

from sr4c_contour.core.errors import RobotError
from sr4c_contour.core.experiment.config_section import Section
from sr4c_contour.core.experiment.settings import flat_value, ScenarioError, setting
from sr4c_contour.core.geometry.laps import MAX_LAPS
from sr4c_contour.core.geometry.lemniscate import Parametrisation
from sr4c_contour.core.geometry.placement import (
    Placement, PlacementError, SR4C_CENTER_M, SR4C_NORMAL, SR4C_X_AXIS)
from sr4c_contour.core.geometry.via_points import ViaPointSource
from sr4c_contour.core.robot.description import load_description, RobotDescription
from sr4c_contour.core.robot.model import RobotModel
from sr4c_contour.core.sim.plant_presets import (
    REALISTIC_COULOMB_NM, REALISTIC_VISCOUS_NM_S_RAD, urdf_joint_friction)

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
    GCODE = 'gcode'
    POINTS = 'points'


#: The path types read from a file in their own frame and placed in the base frame
#: (``path.center_m``, ``path.normal``, ``path.x_axis``, ``path.placement``, ``path.anchor``).
PLACED_PATH_TYPES = frozenset({PathType.GCODE, PathType.POINTS})


class PlacementMode(enum.StrEnum):
    """Where a placed path lands (``path.placement``)."""

    FIXED = 'fixed'
    AUTO = 'auto'


class PathAnchor(enum.StrEnum):
    """The point of a placed path's own frame that lands on ``path.center_m``."""

    CENTER = 'center'
    ORIGIN = 'origin'


class ClosedPath(enum.StrEnum):
    """Whether a point list is fitted as a closed curve (``path.closed``)."""

    AUTO = 'auto'
    CLOSED = 'closed'
    OPEN = 'open'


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
    """
    The commanded path (``path.*``).

    The lemniscate and the quintics lie in the SR4C's plane x = ``path.x_mm``; a G-code
    program or a point list (:data:`PLACED_PATH_TYPES`) is read in its own frame and placed by
    ``path.center_m``, ``path.normal`` and ``path.x_axis``
    (:class:`~sr4c_contour.core.geometry.placement.Placement`), whose defaults are the SR4C's
    plane of the lemniscate.
    """

    prefix: ClassVar[str] = 'path'
    type: PathType = setting(
        PathType.NURBS, 'Commanded path: the NURBS lemniscate, a five-order polynomial '
        'comparison path through via points, a NURBS from a YAML file, a G-code program or a '
        'list of points (CSV or YAML) fitted by a NURBS')
    file: str = setting('', 'The path file: a NURBS path file (path.type file, see README, '
                        '"Path files"), a G-code program (gcode) or a point list (points); '
                        'relative to the scenario file', names_file=True)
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
    center_m: tuple[float, ...] = setting(
        SR4C_CENTER_M, 'Where the anchor of a G-code or points path lands, in the base frame '
        "(with path.placement auto: the centre the search starts from; 'path.center_m: auto' "
        'in a scenario file is path.placement auto)', 'm', minimum=-10.0, maximum=10.0)
    placement: PlacementMode = setting(
        PlacementMode.FIXED, 'Placement of a G-code or points path: at path.center_m, or the '
        'feasible centre of a grid about it (5 cm steps, +-10 cm in the plane, +-5 cm along '
        'the normal) furthest from a singularity')
    anchor: PathAnchor = setting(
        PathAnchor.CENTER, 'The point of a G-code or points path placed on path.center_m: the '
        "centre of the path's bounding box, or the origin of its own frame (program zero)")
    normal: tuple[float, ...] = setting(
        SR4C_NORMAL, "Normal of the path plane in the base frame: the path frame's z axis "
        '(program +Z, out of the workpiece, towards the tool); the tool axis is -normal '
        'tilted by tool.pitch_deg', minimum=-1e3, maximum=1e3)
    x_axis: tuple[float, ...] = setting(
        SR4C_X_AXIS, "The path frame's x axis (program +X) in the base frame, orthogonal to "
        'path.normal', minimum=-1e3, maximum=1e3)
    corner_tolerance_um: float = setting(
        20.0, 'G-code: how far a rounded corner may pass from the programmed corner; 0 keeps '
        'every corner (the motion stops there)', 'um', minimum=0.0, maximum=10000.0)
    normal_accel_mm_s2: float = setting(
        100.0, 'G-code: bound of the centripetal acceleration v^2 kappa that caps the feed on '
        'arcs and rounded corners', 'mm/s^2', minimum=1.0, maximum=1e5)
    fit_tolerance_um: float = setting(
        5.0, 'Points: largest distance a point may keep from the fitted curve (the smoothest '
        'spline within it); 0 interpolates', 'um', minimum=0.0, maximum=10000.0)
    closed: ClosedPath = setting(
        ClosedPath.AUTO, "Points: fit a closed curve, an open one, or as the file's 'closed' "
        'says (auto: closed when the end gap is at most two median spacings)')

    def __post_init__(self) -> None:
        """
        Validate the fields; a file for the types that read one, a placement that is one.

        :raises ScenarioError: naming the key.
        """
        super().__post_init__()
        if self.type in (PathType.FILE, *PLACED_PATH_TYPES) and not self.file:
            raise ScenarioError(f"'path.file' must name a file when path.type is "
                                f"'{self.type}'")
        for name in ('center_m', 'normal', 'x_axis'):
            if len(getattr(self, name)) != 3:
                raise ScenarioError(f"'path.{name}' must have 3 entries (x, y, z), got "
                                    f'{list(getattr(self, name))}')
        try:
            Placement(self.center_m, self.normal, self.x_axis)
        except PlacementError as error:
            raise ScenarioError(f"'path.normal' = {list(self.normal)}, 'path.x_axis' = "
                                f'{list(self.x_axis)}: {error}') from None
        if self.type not in PLACED_PATH_TYPES:
            moved = [f'path.{item.name}' for item in self.declared()
                     if item.name in ('center_m', 'placement', 'anchor', 'normal', 'x_axis')
                     and flat_value(getattr(self, item.name)) != item.setting.default]
            if moved:
                raise ScenarioError(
                    f"{', '.join(repr(key) for key in moved)}: place a G-code or points path "
                    f"(path.type gcode or points), not path.type '{self.type}', which lies in "
                    "the SR4C's plane x = path.x_mm (path.center_z_mm)")

    @property
    def placement_frame(self) -> Placement:
        """Return the placement of a G-code or points path (its centre and plane)."""
        return Placement(self.center_m, self.normal, self.x_axis)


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
        45.0, 'Tool pitch: the tilt of the tool axis from -path.normal towards the path '
        "frame's +y (on the SR4C's plane: about world y; 0 = tool axis along +x, singular at "
        "the lemniscate's crossing; 45 keeps cond(J) small)", 'deg', minimum=-90.0,
        maximum=90.0)
    yaw_deg: float = setting(
        0.0, "Direction of the tool tilt, turned about path.normal from the path frame's +y",
        'deg', minimum=-180.0, maximum=180.0)
    spin_deg: float = setting(0.0, 'Rotation of the tool about its own axis', 'deg',
                              minimum=-180.0, maximum=180.0)
    ik_seed_rad: tuple[float, ...] = setting(
        (0.0, 0.0, 0.0, 0.0, 0.6, 0.0), 'Seed of the inverse kinematics of the path start '
        '(q = 0 is singular)', 'rad', minimum=-7.0, maximum=7.0, per_joint=True)


@dataclass(frozen=True)
class RobotSection(Section):
    """
    The arm (``robot.*``), known to plant and controller alike.

    It says how many joints the arm has (:attr:`joint_count`): every per-joint key of the run
    must have that many entries (checked once, by the run configuration). The arm is the SR4C
    generated from the paper (``robot.urdf_file`` empty) or the chain of a URDF from its root
    to ``robot.tcp_frame`` (:func:`~sr4c_contour.core.robot.description.load_description`).
    """

    prefix: ClassVar[str] = 'robot'
    urdf_file: str = setting(
        '', "URDF of the arm (empty: the SR4C generated from the paper's tables); a file, or "
        "example-robot-data:<path> under that package's robots directory, e.g. "
        'example-robot-data:ur_description/urdf/ur5_robot.urdf. Its per-joint defaults '
        '(armature, plant friction) follow the arm: README, "Your arm"', names_file=True)
    tcp_frame: str = setting(
        '', "Tool frame of the arm: a link of the URDF (empty: tcp, the SR4C's; for a URDF its "
        'last link, the tip of the last branch); the joints are the movable joints of the '
        'chain from the root to it')
    armature_kg_m2: tuple[float, ...] = setting(
        DRIVE_ARMATURE_KG_M2, 'Reflected rotor inertia of each drive on the joint side (gear '
        "ratio^2 x rotor inertia); not in Table 2 (zeros give the paper's bare links), known "
        'to plant and controller alike; default for a URDF arm: zeros (a URDF has none)',
        'kg m^2', minimum=0.0, maximum=10.0, per_joint=True)

    def __post_init__(self) -> None:
        """
        Validate the fields; the arm must load (six joints or more, see load_description).

        :raises ScenarioError: naming the key and the reason.
        """
        super().__post_init__()
        try:
            self.description
        except RobotError as error:
            raise ScenarioError(f"'robot.urdf_file' = {self.urdf_file!r}, 'robot.tcp_frame' = "
                                f'{self.tcp_frame!r}: {error}') from None

    @functools.cached_property
    def description(self) -> RobotDescription:
        """Return the arm: its URDF, tool frame, joints and limits (read once per section)."""
        return load_description(self.urdf_file, self.tcp_frame)

    def model(self, mass_scale: float = 1.0) -> RobotModel:
        """
        Build a new Pinocchio model of the arm with its drives' armature.

        :param mass_scale: factor on every link mass and inertia (a controller's model error).
        :return: the model (its own data).
        """
        return RobotModel.from_description(self.description, mass_scale=mass_scale,
                                           armature_kg_m2=self.armature_kg_m2)

    def arm_defaults(self) -> dict[str, tuple[float, ...]]:
        """
        Return the per-joint keys whose defaults follow the arm, with this arm's values.

        Empty for the SR4C (its defaults are the declared ones). For a URDF arm: no armature
        (zeros), no Stribeck friction, the middle of each joint's range as the rest posture
        of the null-space task (``controller.null_space.rest_posture_rad``) and the plant
        friction of
        :func:`~sr4c_contour.core.sim.plant_presets.urdf_joint_friction` (the URDF's
        ``<dynamics>`` where given, else the documented rule).

        :return: dotted key -> value.
        """
        arm = self.description
        if arm.sr4c:
            return {}
        friction = urdf_joint_friction(arm)
        return {'robot.armature_kg_m2': (0.0,) * arm.joint_count,
                'plant.coulomb_friction_nm': friction.coulomb_nm,
                'plant.viscous_friction_nm_s_per_rad': friction.viscous_nm_s_per_rad,
                'plant.stribeck_nm': (0.0,) * arm.joint_count,
                'plant.stribeck_velocity_rad_s': (0.01,) * arm.joint_count,
                'controller.null_space.rest_posture_rad': tuple(
                    0.5 * (lo + hi) for lo, hi in zip(arm.lower_limits_rad, arm.upper_limits_rad))}

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Return the names of the arm's joints (the URDF's, in chain order)."""
        return self.description.joint_names

    @property
    def joint_count(self) -> int:
        """Return the number of joints, the length of every per-joint key."""
        return len(self.joint_names)

    @property
    def effort_limits_nm(self) -> tuple[float, ...]:
        """Return the rated torque of each joint, N m (the bound of a plausible friction)."""
        return self.description.effort_limits_nm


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
        (0.0,) * len(REALISTIC_COULOMB_NM), 'Stribeck friction of each joint of the simulated '
        'plant, '
        'when its friction is on: the static friction above Coulomb, which decays as '
        'exp(-(v / v_St)^2) (0: none; the controller models know nothing of it)', 'N m',
        minimum=0.0, maximum=100.0, per_joint=True)
    stribeck_velocity_rad_s: tuple[float, ...] = setting(
        (0.01,) * len(REALISTIC_COULOMB_NM), 'Stribeck velocity v_St of each joint of the '
        'simulated '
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
