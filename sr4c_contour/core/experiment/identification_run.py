"""
One identification lap: drive a run's path with the disturbance observer and fit the friction.

:func:`identification_config` turns any run into its identification lap: one lap, the
model-based observer as velocity source with its disturbance estimate fed back (DOB), no
friction feed-forward (so the observer's disturbance torque d is minus the friction the joint
took, plus what the rigid-body model misses) and no learning. :func:`identify_friction` runs
that lap in process and fits Coulomb and viscous friction per joint on the observer's velocity
and ``-d`` (:mod:`sr4c_contour.core.control.identification`). Only what the controller knows
enters the fit: its observer's estimates from measured positions and its own commands.
"""

from dataclasses import dataclass
import math
from typing import Callable, Optional

import numpy as np

from sr4c_contour.core.control.friction import FrictionModel
from sr4c_contour.core.control.identification import fit_friction, JointFrictionFit
from sr4c_contour.core.experiment.closed_loop import (
    build_setup, ControllerStack, make_plant, SetpointGenerator)
from sr4c_contour.core.experiment.scenario import make_run_config, RunConfig


@dataclass(frozen=True)
class FrictionIdentification:
    """
    The result of an identification lap.

    :param config: the identification lap's configuration.
    :param fits: one fit per joint.
    :param velocity_rad_s: (K, 6) the observer's velocity per control step.
    :param friction_nm: (K, 6) minus the observer's disturbance torque per step.
    """

    config: RunConfig
    fits: tuple[JointFrictionFit, ...]
    velocity_rad_s: np.ndarray
    friction_nm: np.ndarray

    def model(self, smoothing_velocity_rad_s: Optional[float] = None) -> FrictionModel:
        """
        Return the identified model, with the standard errors, for the controller.

        :param smoothing_velocity_rad_s: v_s of its smooth sign (default: the run's).
        :return: the model.
        """
        if smoothing_velocity_rad_s is None:
            smoothing_velocity_rad_s = self.config[
                'controller.friction_model.smoothing_velocity_rad_s']
        return FrictionModel(tuple(f.coulomb_nm for f in self.fits),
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
    bandwidth = (config['controller.observer.bandwidth_hz'] if observer_bandwidth_hz is None
                 else observer_bandwidth_hz)
    values = dict(config.values)
    values.update({'time_law.laps': 1, 'controller.velocity_source': 'observer',
                   'controller.observer.bandwidth_hz': bandwidth,
                   'controller.disturbance_compensation': True,
                   'controller.friction_feedforward': False, 'controller.learning.gain': 0.0})
    return make_run_config(f'{config.name}_identification', values)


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
    observer = stack.pipeline.observer
    n, period = setup.n_steps, lap.control_period_s
    velocity, friction = np.empty((n, 6)), np.empty((n, 6))
    report_every = max(1, n // 50)
    for k in range(n):
        if k:
            q_measured = plant.measure()
        output = stack.step(q_measured, generator.sample(float(k) * period))
        velocity[k] = observer.velocity_rad_s
        friction[k] = -observer.disturbance_nm
        plant.step(output.tau_nm, period)
        if progress is not None and (k % report_every == 0 or k == n - 1):
            progress((k + 1) / n)
    # The lag of the disturbance estimate is searched up to five observer time constants.
    options = {'smoothing_velocity_rad_s':
               lap['controller.friction_model.smoothing_velocity_rad_s'],
               'max_lag_s': 5.0 / (2.0 * math.pi * lap['controller.observer.bandwidth_hz']),
               **fit_options}
    return FrictionIdentification(lap, fit_friction(velocity, friction, period, **options),
                                  velocity, friction)
