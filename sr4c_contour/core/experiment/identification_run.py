"""
Friction identification: one lap (or a recorded one) through the observer, then the fit.

:func:`identification_config` turns any run into its identification lap: one lap, the
model-based observer as velocity source with its disturbance estimate fed back (DOB), no
friction feed-forward and no learning. :func:`identify_friction` runs that lap in process;
:func:`identify_from_measurements` takes a lap that was recorded instead (measured positions
and the controller's torque commands, e.g. from a bag, any controller). Both replay the
controller's observer (:func:`replay_observer`) over the measured positions and the torques
the drives applied, so its disturbance torque d is minus the friction the joint took, plus
what the rigid-body model misses, and fit Coulomb and viscous friction per joint on the
observer's velocity and ``-d`` (:mod:`sr4c_contour.core.control.identification`). Only what
the controller knows enters the fit: measured positions and its own commands.
"""

from dataclasses import dataclass, replace
import math
from typing import Callable, Optional

import numpy as np

from sr4c_contour.core.control.identification import (
    fit_friction, IdentificationError, JointFrictionFit)
from sr4c_contour.core.control.observer import JointObserver
from sr4c_contour.core.control.pipeline import DelayLine
from sr4c_contour.core.experiment.controller_section import VelocitySource
from sr4c_contour.core.experiment.controller_stack import controller_model, ControllerStack
from sr4c_contour.core.experiment.plant_setup import make_plant
from sr4c_contour.core.experiment.run_config import RunConfig
from sr4c_contour.core.experiment.run_setup import build_setup
from sr4c_contour.core.experiment.setpoints import SetpointGenerator
from sr4c_contour.core.robot.joint_friction import JointFriction


@dataclass(frozen=True)
class FrictionIdentification:
    """
    The result of an identification lap.

    :param config: the identification lap's configuration.
    :param fits: one fit per joint.
    :param velocity_rad_s: (K, 6) the observer's velocity per control step.
    :param friction_nm: (K, 6) minus the observer's disturbance torque per step.
    :param q_measured_rad: (K, 6) the measured positions the observer ran on, rad.
    :param command_nm: (K, 6) the torque commands of the lap, N m.
    """

    config: RunConfig
    fits: tuple[JointFrictionFit, ...]
    velocity_rad_s: np.ndarray
    friction_nm: np.ndarray
    q_measured_rad: np.ndarray
    command_nm: np.ndarray

    def model(self, smoothing_velocity_rad_s: Optional[float] = None) -> JointFriction:
        """
        Return the identified model, with the standard errors, for the controller.

        :param smoothing_velocity_rad_s: v_s of its smooth sign (default: the run's).
        :return: the model.
        """
        if smoothing_velocity_rad_s is None:
            smoothing_velocity_rad_s = self.config.controller.friction_model.\
                smoothing_velocity_rad_s
        return JointFriction(tuple(f.coulomb_nm for f in self.fits),
                             tuple(f.viscous_nm_s_per_rad for f in self.fits),
                             smoothing_velocity_rad_s,
                             tuple(f.coulomb_std_nm for f in self.fits),
                             tuple(f.viscous_std_nm_s_per_rad for f in self.fits))


def identification_config(config: RunConfig, observer_bandwidth_hz: Optional[float] = None
                          ) -> RunConfig:
    """
    Return the identification lap of a run: one lap with the DOB, no friction feed-forward.

    :param config: any run (its path, time law, plant and law are kept).
    :param observer_bandwidth_hz: observer pole, Hz (default: the run's).
    :return: the lap's configuration, named ``<run>_identification``.
    """
    controller = config.controller
    bandwidth = (controller.observer.bandwidth_hz if observer_bandwidth_hz is None
                 else observer_bandwidth_hz)
    lap = replace(config, name=f'{config.name}_identification',
                  time_law=replace(config.time_law, laps=1),
                  controller=replace(
                      controller, velocity_source=VelocitySource.OBSERVER,
                      observer=replace(controller.observer, bandwidth_hz=bandwidth),
                      disturbance_compensation=True, friction_feedforward=False,
                      learning=replace(controller.learning, gain=0.0)))
    return lap


def replay_observer(config: RunConfig, q_measured_rad: np.ndarray, command_nm: np.ndarray,
                    observer_bandwidth_hz: Optional[float] = None
                    ) -> tuple[np.ndarray, np.ndarray]:
    """
    Run the controller's observer over a recorded lap: velocity and friction per step.

    The same arithmetic as the live observer of
    :class:`~sr4c_contour.core.control.pipeline.ControlPipeline` without feed-forward (and its
    :class:`~sr4c_contour.core.control.pipeline.DelayLine`): the
    controller's model (``controller.model_mass_scale``, ``robot.armature_kg_m2``), started at
    rest at the first measurement, and at step k the torque applied over the last period, the
    command of step ``k - 1 - controller.actuator_delay_steps`` (gravity at q_0 before the
    first). The whole command is the input, whatever the recorded controller fed forward or
    compensated, so ``-d`` is all the friction the joints took.

    :param config: the recorded run (period, model, delay, observer pole).
    :param q_measured_rad: (K, 6) measured positions of consecutive control steps, rad.
    :param command_nm: (K, 6) the torque commands of the same steps, N m.
    :param observer_bandwidth_hz: observer pole, Hz (default: the run's).
    :return: (velocity (K, 6) rad/s, friction torque ``-d`` (K, 6) N m).
    :raises IdentificationError: for arrays of other shapes or non-finite values.
    """
    q = np.asarray(q_measured_rad, dtype=float)
    tau = np.asarray(command_nm, dtype=float)
    if q.ndim != 2 or q.shape[1] != 6 or q.shape != tau.shape or len(q) < 2:
        raise IdentificationError(f'a recorded lap needs (K, 6) positions and commands of '
                                  f'the same K >= 2 steps, got {q.shape} and {tau.shape}')
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(tau))):
        raise IdentificationError('a recorded lap has non-finite positions or commands')
    bandwidth = (config.controller.observer.bandwidth_hz if observer_bandwidth_hz is None
                 else observer_bandwidth_hz)
    model = controller_model(config)
    observer = JointObserver(model, config.control_period_s, bandwidth, q[0])
    delay_line = DelayLine(model.gravity(q[0]), config.controller.actuator_delay_steps)
    velocity, friction = np.empty_like(q), np.empty_like(q)
    velocity[0], friction[0] = observer.velocity_rad_s, -observer.disturbance_nm
    for k in range(1, len(q)):
        observer.update(q[k], delay_line.push(tau[k - 1]))
        velocity[k], friction[k] = observer.velocity_rad_s, -observer.disturbance_nm
    return velocity, friction


def identify_from_measurements(config: RunConfig, q_measured_rad: np.ndarray,
                               command_nm: np.ndarray,
                               observer_bandwidth_hz: Optional[float] = None,
                               **fit_options: float) -> FrictionIdentification:
    """
    Fit the friction of every joint on a recorded lap (see :func:`replay_observer`).

    :param config: the recorded run.
    :param q_measured_rad: (K, 6) measured positions of consecutive control steps, rad.
    :param command_nm: (K, 6) the torque commands of the same steps, N m.
    :param observer_bandwidth_hz: observer pole, Hz (default: the run's).
    :param fit_options: ``min_speed_rad_s``, ``guard_s``, ``max_lag_s`` for the fit.
    :return: the fits and the data they came from (``config`` with the pole used).
    :raises IdentificationError: for malformed arrays or a joint that does not slide enough.
    """
    if observer_bandwidth_hz is not None:
        config = config.with_values(controller__observer__bandwidth_hz=observer_bandwidth_hz)
    velocity, friction = replay_observer(config, q_measured_rad, command_nm)
    controller = config.controller
    # The lag of the disturbance estimate is searched up to five observer time constants.
    options = {'smoothing_velocity_rad_s': controller.friction_model.smoothing_velocity_rad_s,
               'max_lag_s': 5.0 / (2.0 * math.pi * controller.observer.bandwidth_hz),
               **fit_options}
    fits = fit_friction(velocity, friction, config.control_period_s, **options)
    return FrictionIdentification(config, fits, velocity, friction,
                                  np.asarray(q_measured_rad, dtype=float),
                                  np.asarray(command_nm, dtype=float))


def identify_friction(config: RunConfig, progress: Optional[Callable[[float], None]] = None,
                      observer_bandwidth_hz: Optional[float] = None,
                      **fit_options: float) -> FrictionIdentification:
    """
    Run the identification lap of a run in process and fit the friction of every joint.

    :param config: the run (see :func:`identification_config`, applied here).
    :param progress: called with the fraction done, about every 2 % of the lap.
    :param observer_bandwidth_hz: observer pole for the lap, Hz (default: the run's).
    :param fit_options: ``min_speed_rad_s``, ``guard_s``, ``max_lag_s`` for the fit.
    :return: the fits and the data they came from.
    :raises IdentificationError: when a joint does not slide enough to be identified.
    """
    lap = identification_config(config, observer_bandwidth_hz)
    setup = build_setup(lap)
    generator = SetpointGenerator(setup.commanded_path, setup.time_law)
    plant = make_plant(lap, setup.q0)
    q_measured = plant.measure()
    stack = ControllerStack(lap, setup.commanded_path, setup.tool_rotation, setup.plane_normal,
                            q_measured)
    n, period = setup.n_steps, lap.control_period_s
    positions, commands = np.empty((n, 6)), np.empty((n, 6))
    report_every = max(1, n // 50)
    for k in range(n):
        if k:
            q_measured = plant.measure()
        output = stack.step(q_measured, generator.sample(float(k) * period))
        positions[k], commands[k] = q_measured, output.tau_nm
        plant.step(output.tau_nm, period)
        if progress is not None and (k % report_every == 0 or k == n - 1):
            progress((k + 1) / n)
    return identify_from_measurements(lap, positions, commands, **fit_options)
