"""
One run of the closed loop: path, time law, controller stack and plant built from a RunConfig.

The three pieces that the ROS nodes wrap are built here, so that the offline experiment and
the node graph compute the same numbers with the same code:

- :class:`SetpointGenerator` (the ``trajectory`` node): time -> :class:`SetpointSample`;
- :class:`ControllerStack` (the ``controller`` node): measured q + setpoint -> torques, with the
  velocity estimate from measured positions and the local frame from the path;
- :func:`make_plant` (the ``robot_sim`` node): the simulated arm.

One control step k at t_k = k / control_hz is, in this order: measure q (encoder, noise), sample
the setpoint at t_k, compute the torque, integrate the plant over one control period. The
lockstep node graph runs exactly this sequence across processes.

The commanded path is always rebuilt from its *path definition* (the mapping the trajectory
node publishes and the logger stores), so a bag alone defines the path and the offline run uses
bit-for-bit the same curve as the nodes.
"""

import dataclasses
from dataclasses import dataclass
import math
from typing import Any, Callable, Mapping

import numpy as np

from sr4c_contour.core.control.estimation import VelocityEstimator
from sr4c_contour.core.control.friction import FrictionModel, load_friction_model
from sr4c_contour.core.control.lap_feedforward import LapFeedforward
from sr4c_contour.core.control.learning import LearningGains, LoopModel
from sr4c_contour.core.control.observer import JointObserver
from sr4c_contour.core.control.pipeline import ControlPipeline
from sr4c_contour.core.control.references import ControlOutput, TaskReference
from sr4c_contour.core.control.registry import controller_class, gains_from_values
from sr4c_contour.core.errors import ExperimentError
from sr4c_contour.core.experiment.controller_schema import gain_values
from sr4c_contour.core.experiment.run_record import RunRecord
from sr4c_contour.core.experiment.scenario import RunConfig, ScenarioError
from sr4c_contour.core.geometry.arc_length import ArcLengthMap
from sr4c_contour.core.geometry.curve import ParametricCurve
from sr4c_contour.core.geometry.foot_point_tracker import FootPointTracker
from sr4c_contour.core.geometry.laps import lap_period_for, LapTimeLaw
from sr4c_contour.core.geometry.lemniscate import (
    exact_lemniscate, lemniscate_nurbs, LemniscateSpec)
from sr4c_contour.core.geometry.path_file import load_nurbs_path, nurbs_to_mapping, PathFileError
from sr4c_contour.core.geometry.plane_normal import plane_normal_of
from sr4c_contour.core.geometry.projection import project_point
from sr4c_contour.core.geometry.quintic_paths import QuinticSplinePath, RestToRestQuinticPath
from sr4c_contour.core.geometry.time_law import (
    ConstantFeedTimeLaw, LinearTimeLaw, TimeLaw, TimeLawError)
from sr4c_contour.core.geometry.via_points import via_points
from sr4c_contour.core.robot.inverse_kinematics import InverseKinematicsError, solve_ik
from sr4c_contour.core.robot.model import RobotModel
from sr4c_contour.core.robot.path_feasibility import (
    check_path_feasibility, FeasibilityReport, PathInfeasibleError)
from sr4c_contour.core.robot.tool_orientation import tool_orientation
from sr4c_contour.core.sim.plant import SimulatedPlant
from sr4c_contour.core.sim.plant_config import FrictionConfig, PlantConfig
from sr4c_contour.core.sim.plant_presets import ideal_plant_config, realistic_plant_config
from sr4c_contour.core.sim.step_time import step_times_s

FEASIBILITY_SAMPLES = 1000


class PathDefinitionError(ExperimentError):
    """A path definition mapping (from a bag or the path_definition topic) is invalid."""


# ----------------------------------------------------------------------------- paths


def lemniscate_spec(config: RunConfig) -> LemniscateSpec:
    """
    Return the lemniscate parameters of a run (mm in the config, m here).

    :param config: the run.
    :return: the spec.
    """
    return LemniscateSpec(
        x_m=config['path.x_mm'] * 1e-3, center_z_m=config['path.center_z_mm'] * 1e-3,
        a_m=config['path.a_mm'] * 1e-3, n_points=config['path.n_points'],
        degree=config['path.degree'], parametrisation=config['path.parametrisation'])


def path_definition(config: RunConfig) -> dict[str, Any]:
    """
    Return the commanded path of a run as a plain mapping (YAML-safe, metres).

    :param config: the run.
    :return: ``{'type': 'nurbs', ...path-file keys...}`` or
        ``{'type': 'quintic_rest_to_rest' | 'quintic_spline', 'units': 'm', 'via_points': ...}``.
    :raises PathDefinitionError: when the path file of ``path.type: file`` cannot be read or
        is invalid (the message names ``path.file``).
    """
    kind = config['path.type']
    if kind == 'file':
        try:
            curve = load_nurbs_path(config['path.file'])
        except PathFileError as error:
            raise PathDefinitionError(f"'path.file' = {config['path.file']!r} (path.type is "
                                      f"'file'): {error}") from error
        return nurbs_to_mapping(curve, units='m')
    spec = lemniscate_spec(config)
    if kind == 'nurbs':
        return nurbs_to_mapping(lemniscate_nurbs(spec), units='m')
    points = via_points(config['path.via_points'], spec)
    return {'type': kind, 'units': 'm', 'via_points': points.tolist()}


def path_from_definition(definition: Mapping[str, Any]) -> ParametricCurve:
    """
    Build the commanded path from its definition mapping.

    :param definition: the output of :func:`path_definition` (possibly read back from YAML).
    :return: the curve.
    :raises PathDefinitionError: for an unknown type or malformed via points.
    """
    if not isinstance(definition, Mapping) or 'type' not in definition:
        raise PathDefinitionError(f"a path definition must be a mapping with a 'type', got "
                                  f'{type(definition).__name__}')
    kind = definition['type']
    if kind == 'nurbs':
        return load_nurbs_path(definition)
    if kind in ('quintic_rest_to_rest', 'quintic_spline'):
        if definition.get('units') != 'm':
            raise PathDefinitionError(
                f"via points must be in 'm', got {definition.get('units')!r}")
        points = np.asarray(definition.get('via_points'), dtype=float)
        if points.ndim != 2 or points.shape[1] != 3 or len(points) < 2:
            raise PathDefinitionError(f'via_points must be an (N >= 2, 3) list, got shape '
                                      f'{points.shape}')
        if kind == 'quintic_rest_to_rest':
            return RestToRestQuinticPath(points)
        closed = bool(np.linalg.norm(points[0] - points[-1]) <= 1e-12)
        return QuinticSplinePath(points, periodic=closed)
    raise PathDefinitionError(f'unknown path type {kind!r}; allowed: nurbs, '
                              'quintic_rest_to_rest, quintic_spline')


def definition_points(definition: Mapping[str, Any]) -> np.ndarray:
    """
    Return the control points or via points of a path definition, in metres.

    :param definition: a path definition.
    :return: (N, 3) array.
    """
    if definition['type'] == 'nurbs':
        scale = 1e-3 if definition.get('units') == 'mm' else 1.0
        return np.asarray(definition['control_points'], dtype=float) * scale
    return np.asarray(definition['via_points'], dtype=float)


def build_time_law(config: RunConfig, curve: ParametricCurve) -> TimeLaw:
    """
    Return the time law of a run on its commanded path.

    :param config: the run.
    :param curve: the commanded path.
    :return: the time law.
    """
    if config['time_law.type'] == 'linear':
        law = LinearTimeLaw(config['time_law.duration_s'], curve.u_start, curve.u_end)
    else:
        law = ConstantFeedTimeLaw(ArcLengthMap(curve), config['time_law.feed_mm_s'] * 1e-3,
                                  config['time_law.accel_mm_s2'] * 1e-3,
                                  config['time_law.jerk_mm_s3'] * 1e-3)
    laps = config['time_law.laps']
    if laps == 1:
        return law
    try:
        return LapTimeLaw(law, laps, lap_period_for(law.duration_s, config.control_period_s),
                          curve)
    except TimeLawError as error:
        raise ScenarioError(f"run {config.name!r}: 'time_law.laps' = {laps}: {error}") from error


# ----------------------------------------------------------------------------- run setup


@dataclass(frozen=True)
class RunPlan:
    """Everything a run needs that does not change while it runs, before the path check."""

    config: RunConfig
    definition: Mapping[str, Any]
    commanded_path: ParametricCurve
    exact_path: ParametricCurve | None
    time_law: TimeLaw
    tool_rotation: np.ndarray
    plane_normal: np.ndarray | None
    q0: np.ndarray
    n_steps: int

    @property
    def end_time_s(self) -> float:
        """Return the time of the last control step, s."""
        return (self.n_steps - 1) * self.config.control_period_s


@dataclass(frozen=True)
class RunSetup(RunPlan):
    """A :class:`RunPlan` whose whole path passed the feasibility check."""

    feasibility: FeasibilityReport


def reference_geometry(config: RunConfig, definition: Mapping[str, Any]
                       ) -> tuple[ParametricCurve, np.ndarray, np.ndarray | None]:
    """
    Return what the controller needs of the path: the curve, tool orientation, plane normal.

    :param config: the run (tool.pitch_deg).
    :param definition: the path definition.
    :return: (commanded path, desired tool rotation, unit plane normal or None if not planar).
    """
    curve = path_from_definition(definition)
    rotation = tool_orientation(math.radians(config['tool.pitch_deg']))
    # plane_normal_of fixes the sign (largest component positive), so every path of a
    # scenario gets the same binormal.
    normal = plane_normal_of(definition_points(definition))
    return curve, rotation, normal


def _plan(config: RunConfig, definition: Mapping[str, Any] | None,
          check: bool) -> RunPlan | RunSetup:
    definition = path_definition(config) if definition is None else definition
    curve, rotation, normal = reference_geometry(config, definition)
    exact = None if config['path.type'] == 'file' else exact_lemniscate(lemniscate_spec(config))
    law = build_time_law(config, curve)
    model = RobotModel()
    times = np.linspace(0.0, law.duration_s, FEASIBILITY_SAMPLES)
    u = law.evaluate(times).u
    positions = curve.derivatives(u, 0)[0]
    seed = np.asarray(config['tool.ik_seed_rad'])
    period = config.control_period_s
    n_steps = int(round((law.duration_s + config['time_law.settle_s']) / period)) + 1
    report = None
    try:
        if check:
            report = check_path_feasibility(model, positions, rotation, seed, parameters=u)
            first = report.q[0]
        else:
            # the solve check_path_feasibility starts the path with (same arguments), so q0
            # is the same whether or not the whole path is checked
            first = solve_ik(model, positions[0], rotation, seed, joint_limits='ignore').q
        q0 = solve_ik(model, positions[0], rotation, first).q
    except InverseKinematicsError as error:
        raise PathInfeasibleError(
            f'the start point of the path {np.round(positions[0] * 1e3, 3).tolist()} mm has no '
            f'joint solution within the limits: {error}', index=0, parameter=float(u[0]),
            point_m=positions[0], reason=error.reason, offending_indices=[0]) from error
    if check:
        return RunSetup(config, definition, curve, exact, law, rotation, normal, q0, n_steps,
                        report)
    return RunPlan(config, definition, curve, exact, law, rotation, normal, q0, n_steps)


def plan_run(config: RunConfig, definition: Mapping[str, Any] | None = None) -> RunPlan:
    """
    Build the path, time law, start configuration and step count, without the path check.

    For the simulator, which needs q0 and the number of steps: the whole path is checked once,
    by whoever publishes it (:func:`build_setup`: the trajectory node, the offline run). q0 is
    bit for bit the one :func:`build_setup` returns.

    :param config: the run.
    :param definition: a path definition to use instead of the one the config describes.
    :return: the plan.
    :raises PathInfeasibleError: when the start point has no inverse kinematics solution, or
        none within the joint limits (the message says which).
    """
    return _plan(config, definition, check=False)


def build_setup(config: RunConfig, definition: Mapping[str, Any] | None = None) -> RunSetup:
    """
    Build the path, time law, start configuration and check the whole path before any motion.

    :param config: the run.
    :param definition: a path definition to use instead of the one the config describes (the
        analysis rebuilds a recorded run from it).
    :return: the setup.
    :raises PathInfeasibleError: when the path leaves the workspace, passes a joint limit or
        comes too close to a singularity (the message says where and why).
    """
    return _plan(config, definition, check=True)


# ----------------------------------------------------------------------------- setpoints

@dataclass(frozen=True)
class SetpointSample:
    """The setpoint of one control step, as the trajectory node publishes it (SI units)."""

    t_s: float
    u: float
    du_dt: float
    d2u_dt2: float
    position_m: np.ndarray
    velocity_m_s: np.ndarray
    acceleration_m_s2: np.ndarray


class SetpointGenerator:
    """Time -> setpoint on the commanded path (the trajectory node's core)."""

    def __init__(self, curve: ParametricCurve, time_law: TimeLaw) -> None:
        """
        Create the generator.

        :param curve: the commanded path.
        :param time_law: its time law.
        """
        self.curve = curve
        self.time_law = time_law

    def sample(self, t_s: float) -> SetpointSample:
        """
        Return the setpoint at time t (held at the end after the time law finishes).

        :param t_s: time in s.
        :return: the setpoint.
        """
        law = self.time_law.evaluate(float(t_s))
        u, u1, u2 = float(law.u), float(law.du_dt), float(law.d2u_dt2)
        d = self.curve.derivatives(u, 2)
        return SetpointSample(float(t_s), u, u1, u2, d[0], d[1] * u1, d[2] * u1 * u1 + d[1] * u2)


def task_reference(sample: SetpointSample, curve: ParametricCurve, rotation: np.ndarray,
                   plane_normal: np.ndarray | None) -> TaskReference:
    """
    Turn a setpoint into the controller's reference, with the path geometry at its u.

    :param sample: the setpoint (possibly received in a message).
    :param curve: the commanded path.
    :param rotation: desired tool orientation.
    :param plane_normal: path plane normal, or None.
    :return: the reference.
    """
    d = curve.derivatives(sample.u, 3)
    return TaskReference(t_s=sample.t_s, path_u=sample.u, position_m=sample.position_m,
                         velocity_m_s=sample.velocity_m_s,
                         acceleration_m_s2=sample.acceleration_m_s2, rotation=rotation,
                         path_derivatives=d[1:4], plane_normal=plane_normal)


def _trusted_task_reference(sample: SetpointSample, curve: ParametricCurve,
                            rotation: np.ndarray, plane_normal: np.ndarray | None
                            ) -> TaskReference:
    """
    Do what :func:`task_reference` does for a setpoint this process made itself.

    Same values bit for bit; only the checks of shapes and of the rotation and normal (already
    passed at the first step) are left out (``TaskReference._trusted``).

    :param sample: a setpoint from this process's :class:`SetpointGenerator`.
    :param curve: the commanded path.
    :param rotation: desired tool orientation, accepted by :class:`TaskReference` before.
    :param plane_normal: path plane normal (accepted before), or None.
    :return: the reference.
    """
    d = curve.derivatives(sample.u, 3)
    return TaskReference._trusted(t_s=sample.t_s, path_u=sample.u, position_m=sample.position_m,
                                  velocity_m_s=sample.velocity_m_s,
                                  acceleration_m_s2=sample.acceleration_m_s2, rotation=rotation,
                                  path_derivatives=d[1:4], plane_normal=plane_normal)


# ----------------------------------------------------------------------------- controller


def controller_friction_model(config: RunConfig) -> FrictionModel:
    """
    Return the controller's own nominal friction model of a run (never the plant's).

    :param config: the run (``controller.friction_model.*``).
    :return: the model from the file if one is named, else from the two vectors.
    :raises FrictionModelError: when the file cannot be read or is invalid.
    """
    smoothing = config['controller.friction_model.smoothing_velocity_rad_s']
    if config['controller.friction_model.file']:
        return load_friction_model(config['controller.friction_model.file'], smoothing)
    return FrictionModel(config['controller.friction_model.coulomb_nm'],
                         config['controller.friction_model.viscous_nm_s_per_rad'], smoothing)


def lap_feedforward(config: RunConfig, curve: ParametricCurve,
                    plane_normal: np.ndarray | None) -> LapFeedforward | None:
    """
    Return the learning over laps of a run, or None when ``controller.learning.gain`` is 0.

    The learning inverts the nominal loop of the law in use: the contour and tangent gains of
    ``local_frame_ccc``, the isotropic gains of ``cartesian_ct``.

    :param config: the run.
    :param curve: the commanded path.
    :param plane_normal: its plane normal, or None.
    :return: the learned feed-forward, or None.
    :raises ScenarioError: when learning is asked of another law.
    """
    gain = config['controller.learning.gain']
    if gain == 0.0:
        return None
    kind = config['controller.type']
    if kind == 'local_frame_ccc':
        prefix = 'controller.local_frame_ccc.'
        model = LoopModel.from_bandwidths(config[prefix + 'contour_bandwidth_hz'],
                                          config[prefix + 'tangent_bandwidth_hz'],
                                          config[prefix + 'damping_ratio'])
    elif kind == 'cartesian_ct':
        prefix = 'controller.cartesian_ct.'
        model = LoopModel.from_bandwidths(config[prefix + 'bandwidth_hz'],
                                          config[prefix + 'bandwidth_hz'],
                                          config[prefix + 'damping_ratio'])
    else:
        raise ScenarioError(f"run {config.name!r}: 'controller.learning.gain' = {gain} needs "
                            'controller.type local_frame_ccc or cartesian_ct, got '
                            f'{kind!r}')
    gains = LearningGains(learning_gain=gain, cutoff_hz=config['controller.learning.cutoff_hz'],
                          filter_order=config['controller.learning.filter_order'])
    return LapFeedforward(gains, model, config.control_period_s, curve.u_end - curve.u_start,
                          plane_normal)


class ControllerStack:
    """
    The controller of a run built from its configuration (the controller node's core).

    Law (``controller.type`` from the registry, with its gains ``controller.<type>.*``),
    velocity source, friction feed-forward and disturbance observer in a
    :class:`~sr4c_contour.core.control.pipeline.ControlPipeline`; the reference geometry of
    the path turns each setpoint into a :class:`TaskReference`.
    """

    def __init__(self, config: RunConfig, curve: ParametricCurve, rotation: np.ndarray,
                 plane_normal: np.ndarray | None, q0: np.ndarray) -> None:
        """
        Build the controller with its own (possibly wrong) robot and friction model.

        :param config: the run.
        :param curve: the commanded path (for the local frame at the setpoint's u).
        :param rotation: desired tool orientation.
        :param plane_normal: path plane normal, or None.
        :param q0: joint positions at the start (first measurement).
        """
        self.curve = curve
        self.rotation = rotation
        self.plane_normal = plane_normal
        self.model = RobotModel(mass_scale=config['controller.model_mass_scale'],
                                armature_kg_m2=config['robot.armature_kg_m2'])
        self.q0 = np.asarray(q0, dtype=float)
        self.config = config
        period = config.control_period_s
        self.estimator = VelocityEstimator(period, config['controller.velocity_filter_hz'],
                                           q0=self.q0)
        kind = config['controller.type']
        gains = gains_from_values(kind, gain_values(config, kind))
        self.controller = controller_class(kind)(self.model, gains)
        self.controller.reset(self.q0, 0.0)
        use_observer = config['controller.velocity_source'] == 'observer'
        compensate = config['controller.disturbance_compensation']
        observer = (JointObserver(self.model, period, config['controller.observer.bandwidth_hz'],
                                  self.q0) if use_observer or compensate else None)
        friction = (controller_friction_model(config) if config['controller.friction_feedforward']
                    else None)
        self.pipeline = ControlPipeline(
            self.controller, self.model, period, self.q0, estimator=self.estimator,
            observer=observer, observer_velocity=use_observer, friction_model=friction,
            disturbance_compensation=compensate,
            delay_steps=config['controller.actuator_delay_steps'])
        self.learning = lap_feedforward(config, curve, plane_normal)

    def update_gains(self, config: RunConfig) -> None:
        """
        Apply new gains of the law in use; it keeps its integral and frame state.

        :param config: the run with the new gains.
        :raises GainError: when the law refuses them (the old gains stay).
        """
        kind = self.config['controller.type']
        self.controller.gains = gains_from_values(kind, gain_values(config, kind))
        self.config = config

    def step(self, q_measured: np.ndarray, sample: SetpointSample) -> ControlOutput:
        """
        Compute the torque command for one control step.

        :param q_measured: measured joint positions (6,), rad.
        :param sample: the setpoint for the same time.
        :return: the controller output (torques and the errors it estimated).
        """
        reference = task_reference(sample, self.curve, self.rotation, self.plane_normal)
        return self._step_reference(q_measured, reference)

    def _step_reference(self, q_measured: np.ndarray, reference: TaskReference
                        ) -> ControlOutput:
        if self.learning is None:
            return self.pipeline.step(q_measured, reference)
        k = int(round(reference.t_s / self.config.control_period_s))
        learned = self.learning.before_step(k, reference.path_u, reference.path_derivatives)
        output = self.pipeline.step(q_measured, reference, learned)
        self.learning.after_step(output.tracking_error_m)
        return output

    def _step_trusted(self, q_measured: np.ndarray, sample: SetpointSample) -> ControlOutput:
        """
        Do :meth:`step` for a setpoint this process made itself, after one :meth:`step`.

        The in-process loop's shortcut (:func:`_trusted_task_reference`): the same output bit
        for bit, without re-checking the run's rotation and normal and the setpoint's shapes
        every step. The node, whose setpoints arrive in messages, uses :meth:`step`.

        :param q_measured: measured joint positions (6,), rad.
        :param sample: a setpoint from this process's :class:`SetpointGenerator`.
        :return: the controller output.
        """
        reference = _trusted_task_reference(sample, self.curve, self.rotation,
                                            self.plane_normal)
        return self._step_reference(q_measured, reference)


# ----------------------------------------------------------------------------- plant


# Each plant switch of the scenario and the PlantConfig fields it sets.
PLANT_SWITCHES = {
    'friction': ('friction',),
    'quantisation': ('encoder',),
    'noise': ('noise_std_rad',),
    'actuator_delay': ('actuator_delay_steps',),
    'torque_limits': ('torque_limits_nm',),
}


def plant_config(config: RunConfig) -> PlantConfig:
    """
    Return the plant preset of a run with its switches (plant.friction, ...) applied.

    :param config: the run.
    :return: the plant configuration.
    """
    rate, seed = float(config['rates.plant_hz']), config['plant.seed']
    preset = (ideal_plant_config if config['plant.preset'] == 'ideal'
              else realistic_plant_config)(rate, seed)
    realistic, ideal = realistic_plant_config(rate, seed), ideal_plant_config(rate, seed)
    changes = {}
    for part, fields in PLANT_SWITCHES.items():
        switch = config[f'plant.{part}']
        if switch != 'preset':
            source = realistic if switch == 'on' else ideal
            changes.update({name: getattr(source, name) for name in fields})
    plant = dataclasses.replace(preset, **changes)
    if plant.friction is None:
        return plant
    friction = FrictionConfig(config['plant.viscous_friction_nm_s_per_rad'],
                              config['plant.coulomb_friction_nm'],
                              plant.friction.smoothing_velocity_rad_s)
    return dataclasses.replace(plant, friction=friction)


def make_plant(config: RunConfig, q0: np.ndarray) -> SimulatedPlant:
    """
    Build the simulated arm of a run, at rest at q0 (drives holding it against gravity).

    :param config: the run.
    :param q0: initial joint positions.
    :return: the plant.
    """
    model = RobotModel(armature_kg_m2=config['robot.armature_kg_m2'])
    return SimulatedPlant(model, plant_config(config), q0)


# ----------------------------------------------------------------------------- evaluation


class ContourEvaluator:
    """True contour error of the actual TCP: to the commanded path and to the exact curve."""

    def __init__(self, setup: RunSetup) -> None:
        """
        Start the foot-point trackers at the start of the path.

        :param setup: the run.
        """
        self.model = RobotModel()
        start = setup.commanded_path.derivatives(setup.commanded_path.u_start, 0)[0]
        self.commanded = FootPointTracker(setup.commanded_path, setup.commanded_path.u_start)
        self.exact = None
        if setup.exact_path is not None:
            u0 = project_point(setup.exact_path, start).u
            self.exact = FootPointTracker(setup.exact_path, u0)

    def tcp_position(self, q: np.ndarray) -> np.ndarray:
        """
        Return the TCP position for joint positions q.

        :param q: joint positions (6,).
        :return: position (3,), m.
        """
        return self.model.tcp_pose(q)[0]

    def errors(self, x_actual: np.ndarray) -> tuple[float, float]:
        """
        Return the distances from x to the commanded path and to the exact curve.

        :param x_actual: TCP position (3,), m.
        :return: (to commanded path, to exact curve or NaN), m.
        """
        commanded = self.commanded.update(x_actual).distance_m
        exact = math.nan if self.exact is None else self.exact.update(x_actual).distance_m
        return commanded, exact


def run_closed_loop(config: RunConfig, progress: Callable[[float], None] | None = None,
                    setup: RunSetup | None = None) -> RunRecord:
    """
    Run one closed-loop experiment in process and record it.

    :param config: the run.
    :param progress: called with the fraction done, about every 2 % of the run.
    :param setup: a prebuilt setup (default: built from the config).
    :return: the recorded time series (true TCP position from the simulator's state).
    """
    setup = build_setup(config) if setup is None else setup
    generator = SetpointGenerator(setup.commanded_path, setup.time_law)
    plant = make_plant(config, setup.q0)
    q_measured = plant.measure()
    # The controller starts from its first measurement, as the controller node does.
    stack = ControllerStack(config, setup.commanded_path, setup.tool_rotation,
                            setup.plane_normal, q_measured)
    evaluator = ContourEvaluator(setup)
    n, period = setup.n_steps, config.control_period_s
    t = step_times_s(n, period)
    x_desired, x_actual = np.empty((n, 3)), np.empty((n, 3))
    u_desired, commanded, exact = np.empty(n), np.empty(n), np.empty(n)
    estimate, eps, tau = np.empty(n), np.empty((n, 3)), np.empty((n, 6))
    report_every = max(1, n // 50)
    for k in range(n):
        if k:
            q_measured = plant.measure()
        sample = generator.sample(t[k])
        # The first step checks everything (rotation, normal); later ones only what changes.
        output = stack._step_trusted(q_measured, sample) if k else stack.step(q_measured, sample)
        x = evaluator.tcp_position(plant.q)
        x_desired[k], x_actual[k], u_desired[k] = sample.position_m, x, sample.u
        commanded[k], exact[k] = evaluator.errors(x)
        eps[k] = output.contour_components_m
        estimate[k] = math.hypot(eps[k, 0], eps[k, 1])
        tau[k] = output.tau_nm
        plant.step(output.tau_nm, period)
        if progress is not None and (k % report_every == 0 or k == n - 1):
            progress((k + 1) / n)
    return RunRecord(
        label=config.name, path_name=config['path.type'],
        controller_name=config['controller.type'], plant_name=config['plant.preset'],
        t_s=t, x_desired_m=x_desired, x_actual_m=x_actual, u_desired=u_desired,
        contour_error_commanded_m=commanded,
        contour_error_exact_m=None if setup.exact_path is None else exact,
        contour_estimate_m=estimate, eps_local_m=eps, tau_nm=tau,
        metadata={'config': config.nested(), 'saturated_steps': plant.saturated_steps,
                  'max_condition_number': setup.feasibility.max_condition_number})
