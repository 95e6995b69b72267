"""Friction adaptation and the Kalman observer in the controller stack, on the simulated arm."""

import math

import numpy as np
import pytest

from sr4c_contour.core.control.kalman import (
    KalmanObserver, measurement_variance, steady_state_kalman)
from sr4c_contour.core.control.observer import observer_gain
from sr4c_contour.core.control.task_space import mass_matrix
from sr4c_contour.core.experiment.controller_stack import ControllerStack
from sr4c_contour.core.experiment.plant_setup import make_plant
from sr4c_contour.core.experiment.run_setup import build_setup
from sr4c_contour.core.experiment.scenario import make_run_config
from sr4c_contour.core.experiment.setpoints import SetpointGenerator, task_reference
from sr4c_contour.core.experiment.settings import ScenarioError
from sr4c_contour.core.robot.joint_friction import JointFriction

LOW_COULOMB = [0.32, 0.32, 0.192, 0.064, 0.064, 0.032]
LOW_VISCOUS = [0.032, 0.032, 0.024, 0.008, 0.008, 0.008]
ADAPTIVE = {
    'plant.preset': 'realistic', 'time_law.type': 'constant_feed',
    'robot.armature_kg_m2': [0.01, 0.01, 0.006, 0.0025, 0.0025, 0.0025],
    'controller.velocity_source': 'observer', 'controller.disturbance_compensation': True,
    'controller.friction_feedforward': True, 'controller.friction_adaptation': True,
    'controller.friction_model.coulomb_nm': LOW_COULOMB,
    'controller.friction_model.viscous_nm_s_per_rad': LOW_VISCOUS}


def _stack(config):
    setup = build_setup(config)
    return ControllerStack(config, setup.commanded_path, setup.tool_rotation,
                           setup.plane_normal, setup.q0), setup


def test_the_adapted_feedforward_finds_the_plants_coulomb_friction():
    """
    In the loop, the Coulomb estimate goes from the prior's 20 % low to the plant's value.

    Realistic plant without noise and quantisation (the estimate's noise is the unit tests'
    subject), the compensated controller, model 20 % low, adaptation on. After 2 s of the
    lemniscate every joint's Coulomb estimate is within 2 % of the plant's: an order of magnitude
    below the prior's error; what is left is the DOB's bias (its lag on a friction torque that
    changes with the velocity, the smooth sign against the exact one). Every command's friction
    term is the adapted model's torque at the desired velocity ahead (the pipeline's own
    extrapolation), the estimate of that step, bit for bit.
    """
    config = make_run_config('adaptive', {**ADAPTIVE, 'plant.noise': 'off',
                                          'plant.quantisation': 'off'})
    stack, setup = _stack(config)
    plant = make_plant(config, setup.q0)
    generator = SetpointGenerator(setup.commanded_path, setup.time_law)
    pipeline = stack.pipeline
    adaptation = pipeline.adaptation
    for k in range(2000):
        sample = generator.sample(k * config.control_period_s)
        q = plant.measure()
        output = stack.step(q, sample)
        if k % 97 == 50:
            model = JointFriction(adaptation.coulomb_nm, adaptation.viscous_nm_s_per_rad,
                                  config['controller.friction_model.smoothing_velocity_rad_s'])
            reference = task_reference(sample, stack.curve, stack.rotation, stack.plane_normal)
            desired = pipeline.desired_joint_velocity(q, reference, pipeline.lead_s)
            np.testing.assert_array_equal(output.terms.friction_nm, model.torque(desired))
        plant.step(output.tau_nm, config.control_period_s)
    plant_coulomb = np.array(config['plant.coulomb_friction_nm'])
    assert np.all(adaptation.samples > 500)
    np.testing.assert_allclose(adaptation.coulomb_nm, plant_coulomb, rtol=0.02)
    # the bound holds: nothing above max_factor x the prior, nothing negative
    assert np.all(adaptation.viscous_nm_s_per_rad >= 0.0)
    assert np.all(adaptation.viscous_nm_s_per_rad <= 3.0 * np.array(LOW_VISCOUS))


def test_adaptation_needs_the_feedforward():
    """Adapting a feed-forward that is off is refused, naming both keys."""
    with pytest.raises(ScenarioError, match='friction_adaptation.*friction_feedforward'):
        make_run_config('r', {**ADAPTIVE, 'controller.friction_feedforward': False})


def test_without_adaptation_the_stack_has_none():
    """The switch off (the default) leaves the pipeline with the nominal model only."""
    config = make_run_config('r', {**ADAPTIVE, 'controller.friction_adaptation': False})
    stack, _ = _stack(config)
    assert stack.pipeline.adaptation is None
    assert stack.pipeline.friction_model.coulomb_nm == tuple(LOW_COULOMB)


def test_the_kalman_source_is_the_filter_of_its_keys():
    """
    The Kalman velocity source is the steady-state filter its keys define.

    velocity_source kalman: the stack's observer (and DOB) has, per joint, the gain of the
    steady-state filter designed from the keys: S = (sigma_d / M_ii)^2 at the first posture,
    var e = sigma^2 + step^2 / 12.
    """
    noise, step, sigma_d = 2e-6, 1e-6, 0.05
    config = make_run_config('k', {**ADAPTIVE, 'controller.friction_adaptation': False,
                                   'controller.velocity_source': 'kalman',
                                   'controller.kalman.noise_std_rad': noise,
                                   'controller.kalman.encoder_step_rad': step,
                                   'controller.kalman.disturbance_noise_nm': sigma_d})
    stack, setup = _stack(config)
    observer = stack.pipeline.observer
    assert isinstance(observer, KalmanObserver)
    assert stack.pipeline.observer_velocity and stack.pipeline.disturbance_compensation
    assert observer.measurement_variance_rad2 == pytest.approx(noise**2 + step**2 / 12.0,
                                                               rel=1e-15)
    inertia = np.diag(mass_matrix(stack.model, setup.q0))
    for joint in range(6):
        design = steady_state_kalman(config.control_period_s, (sigma_d / inertia[joint]) ** 2,
                                     measurement_variance(noise, step))
        np.testing.assert_array_equal(observer.gain[joint], design.gain)
    # a heavier joint gets a slower filter: its disturbance acceleration wanders less
    slowest = [np.min(d.poles_hz(config.control_period_s)) for d in observer.designs]
    assert slowest[0] < slowest[5]
    assert math.isfinite(slowest[0])


def test_a_settled_joint_gets_the_slower_observer():
    """
    With settled_observer_hz, each joint's observer gain changes once, at its settling step.

    Memory 0.5 s: a joint counts as settled at its 500th informative sample. Step by step, the
    joints whose sample count has reached 500 have exactly the gain of three poles at
    ``exp(-2 pi 50 Hz dt)`` (Ackermann's formula, :func:`observer_gain`), the others the
    200 Hz gain they started with; and one observer step of a joint is the predict-correct
    formula with its own row of gains (computed here from the model's forward dynamics).
    """
    config = make_run_config('settled', {
        **ADAPTIVE, 'plant.noise': 'off', 'plant.quantisation': 'off',
        'controller.adaptation.memory_s': 0.5,
        'controller.adaptation.settled_observer_hz': 50.0})
    stack, setup = _stack(config)
    plant = make_plant(config, setup.q0)
    generator = SetpointGenerator(setup.commanded_path, setup.time_law)
    pipeline, dt = stack.pipeline, config.control_period_s
    fast = observer_gain(dt, (math.exp(-2 * math.pi * 200.0 * dt),) * 3)
    slow = observer_gain(dt, (math.exp(-2 * math.pi * 50.0 * dt),) * 3)
    settled_at = np.full(6, -1)
    for k in range(1500):
        output = stack.step(plant.measure(), generator.sample(k * dt))
        plant.step(output.tau_nm, dt)
        reached = pipeline.adaptation.samples >= 500
        settled_at[(settled_at < 0) & reached] = k
        gains = np.atleast_2d(pipeline.observer.gain)
        expected = np.where(reached[:, None], slow, fast)
        np.testing.assert_array_equal(np.broadcast_to(gains, (6, 3)), expected)
    assert np.all(settled_at > 0)
    # one more observer step by hand, with the per-joint rows
    observer = pipeline.observer
    q, v = observer.position_rad, observer.velocity_rad_s
    w = observer.disturbance_acceleration_rad_s2
    u, y = np.full(6, 0.1), q + 1e-6
    a = stack.model.forward_dynamics(q, v, u) + w
    innovation = y - (q + dt * v + 0.5 * dt * dt * a)
    observer.update(y, u)
    np.testing.assert_allclose(observer.velocity_rad_s,
                               v + dt * a + observer.gain[:, 1] * innovation,
                               rtol=1e-14, atol=1e-15)
