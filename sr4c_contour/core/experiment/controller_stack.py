"""
The controller of a run built from its configuration: what the ``controller`` node wraps.

:class:`ControllerStack` holds the law (from the registry), the velocity source, the friction
feed-forward (adapted online or not) and the disturbance observer in a
:class:`~sr4c_contour.core.control.pipeline.ControlPipeline`, and the learning feed-forward
over laps; measured q + setpoint -> torques. It is given the controller's own models only,
never the plant's.
"""

import math
import time

import numpy as np
from sr4c_contour.core.control.estimation import VelocityEstimator
from sr4c_contour.core.control.friction_adaptation import FrictionAdaptation
from sr4c_contour.core.control.kalman import KalmanObserver
from sr4c_contour.core.control.lap_feedforward import LapFeedforward
from sr4c_contour.core.control.observer import JointObserver, observer_gain
from sr4c_contour.core.control.pipeline import ControlPipeline
from sr4c_contour.core.control.references import ControlOutput, TaskReference
from sr4c_contour.core.control.registry import controller_class
from sr4c_contour.core.experiment.controller_section import VelocitySource
from sr4c_contour.core.experiment.run_config import RunConfig
from sr4c_contour.core.experiment.setpoints import SetpointSample, task_reference
from sr4c_contour.core.geometry.curve import ParametricCurve
from sr4c_contour.core.geometry.local_frame import readonly_vector
from sr4c_contour.core.robot.joint_friction import JointFriction
from sr4c_contour.core.robot.model import RobotModel


def controller_model(config: RunConfig) -> RobotModel:
    """
    Return the controller's own rigid-body model of a run (never the plant's).

    :param config: the run (``controller.model_mass_scale``, ``robot.armature_kg_m2``).
    :return: the model the law, the observer and the feed-forward use.
    """
    return config.robot.model(mass_scale=config.controller.model_mass_scale)


def controller_friction_model(config: RunConfig) -> JointFriction:
    """
    Return the controller's own nominal friction model of a run (never the plant's).

    :param config: the run (``controller.friction_model.*``).
    :return: the model from the file if one is named, else from the two vectors.
    :raises FrictionModelError: when the file cannot be read or is invalid.
    """
    return config.controller.friction_model.model()


def make_observer(config: RunConfig, model: RobotModel, q0: np.ndarray) -> JointObserver:
    """
    Return the run's joint observer: poles placed, or gains of a steady-state Kalman filter.

    :param config: the run (``controller.velocity_source``, ``controller.observer.*``,
        ``controller.kalman.*``).
    :param model: the controller's own robot model.
    :param q0: the first measured position, rad.
    :return: a :class:`~sr4c_contour.core.control.observer.JointObserver` (the Kalman one is
        its subclass).
    """
    settings = config.controller
    period = config.control_period_s
    if settings.velocity_source is VelocitySource.KALMAN:
        kalman = settings.kalman
        return KalmanObserver(model, period, q0, noise_std_rad=kalman.noise_std_rad,
                              encoder_step_rad=kalman.encoder_step_rad,
                              disturbance_noise_nm=kalman.disturbance_noise_nm)
    return JointObserver(model, period, settings.observer.bandwidth_hz, q0)


def lap_feedforward(config: RunConfig, curve: ParametricCurve,
                    plane_normal: np.ndarray | None) -> LapFeedforward | None:
    """
    Return the learning over laps of a run, or None when ``controller.learning.gain`` is 0.

    The learning inverts the nominal loop of the law in use, which its gains give
    (:meth:`~sr4c_contour.core.control.gains.Gains.learning_loop`; a run whose law has none
    is refused when its configuration is made).

    :param config: the run.
    :param curve: the commanded path.
    :param plane_normal: its plane normal, or None.
    :return: the learned feed-forward, or None.
    """
    controller = config.controller
    if not controller.learning.on:
        return None
    return LapFeedforward(controller.learning.gains(), controller.gains.learning_loop(),
                          config.control_period_s, curve.u_end - curve.u_start, plane_normal)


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
        # A read-only copy: the checked and the packed references see the same normal.
        self.plane_normal = None if plane_normal is None else readonly_vector(plane_normal)
        self.model = controller_model(config)
        self.q0 = np.asarray(q0, dtype=float)
        self.config = config
        period = config.control_period_s
        settings = config.controller
        self.estimator = VelocityEstimator(period, settings.velocity_filter_hz, q0=self.q0)
        self.controller = controller_class(settings.type)(self.model, settings.gains)
        self.controller.reset(self.q0, 0.0)
        use_observer = settings.velocity_source.model_based
        compensate = settings.disturbance_compensation
        friction = controller_friction_model(config) if settings.friction_feedforward else None
        adaptation = (FrictionAdaptation(friction, period,
                                         settings.adaptation.estimator_settings())
                      if settings.friction_adaptation else None)
        observer = (make_observer(config, self.model, self.q0)
                    if use_observer or compensate or adaptation is not None else None)
        settled = settings.adaptation.settled_observer_hz
        settled_gain = None
        if adaptation is not None and settled > 0.0:
            pole = math.exp(-2.0 * math.pi * settled * period)
            settled_gain = observer_gain(period, (pole, pole, pole))
        self.pipeline = ControlPipeline(
            self.controller, self.model, period, self.q0, estimator=self.estimator,
            observer=observer, observer_velocity=use_observer, friction_model=friction,
            disturbance_compensation=compensate, delay_steps=settings.actuator_delay_steps,
            adaptation=adaptation, settled_gain=settled_gain,
            settle_samples=math.ceil(settings.adaptation.memory_s / period - 1e-9))
        self.learning = lap_feedforward(config, curve, plane_normal)

    def update_gains(self, config: RunConfig) -> None:
        """
        Apply new gains of the law in use; it keeps its integral and frame state.

        :param config: the run with the new gains (of the same law).
        :raises GainError: when the law refuses them (the old gains stay).
        """
        self.controller.gains = config.controller.gains
        self.config = config

    def step(self, q_measured: np.ndarray, setpoint: 'SetpointSample | np.ndarray'
             ) -> ControlOutput:
        """
        Compute the torque command for one control step.

        The setpoint is a :class:`SetpointSample` (what the controller node gets from its
        messages: every field is checked, and the run's rotation and plane normal with it), or
        a row of :meth:`SetpointGenerator.packed_references
        <sr4c_contour.core.experiment.setpoints.SetpointGenerator.packed_references>` of this
        run's own setpoints (the in-process loop's, packed for many steps at once: the same
        values as the sample of its step, bit for bit). A row must be finite and must follow a
        first step with a sample, which checked the run's rotation and normal; it is wrapped
        without checking them again (:meth:`TaskReference.from_packed`).

        :param q_measured: measured joint positions (6,), rad.
        :param setpoint: the setpoint for the same time.
        :return: the controller output (torques and the errors it estimated).
        """
        if type(setpoint) is np.ndarray:
            reference = TaskReference.from_packed(setpoint, self.plane_normal)
        else:
            reference = task_reference(setpoint, self.curve, self.rotation, self.plane_normal)
        if self.learning is None:
            return self.pipeline.step(q_measured, reference)
        k = int(round(reference.t_s / self.config.control_period_s))
        learned = self.learning.before_step(k, reference.path_u, reference.path_derivatives)
        output = self.pipeline.step(q_measured, reference, learned)
        self.learning.after_step(output.tracking_error_m)
        return output


def load_compiled_code(config: RunConfig, curve: ParametricCurve, rotation: np.ndarray,
                       plane_normal: np.ndarray | None) -> float:
    """
    Step a throwaway stack of this run, so that every kernel a control step calls is loaded.

    numba loads a kernel from its cache (or compiles it) at the kernel's first call, and the
    first call in a process also sets up numba itself: a fraction of a second to seconds on
    a busy machine. A controller that meets its first joint state unprepared answers it that
    much late. This pays the cost before: it builds a stack like the run's, at the run's IK
    seed ``tool.ik_seed_rad``, and steps it twice (the checked :meth:`ControllerStack.step`
    the node uses; the observer's update starts at the second step) on a setpoint at rest at
    the start of the path. Nothing of it is kept.

    :param config: the run.
    :param curve: the commanded path.
    :param rotation: desired tool orientation.
    :param plane_normal: path plane normal, or None.
    :return: wall time taken, s.
    :raises Sr4cError: when the throwaway stack refuses the run (as the real one would).
    """
    start = time.perf_counter()
    q = np.asarray(config.tool.ik_seed_rad, dtype=float)
    stack = ControllerStack(config, curve, rotation, plane_normal, q)
    u = float(curve.u_start)
    at_rest = np.zeros(3)
    position = np.array(curve.derivatives(u, 0)[0], dtype=float)
    for k in range(2):
        stack.step(q, SetpointSample(t_s=k * config.control_period_s, u=u, du_dt=0.0,
                                     d2u_dt2=0.0, position_m=position, velocity_m_s=at_rest,
                                     acceleration_m_s2=at_rest))
    return time.perf_counter() - start
