"""The control pipeline: what the controller knows, feed-forward ahead, no double compensation."""

import dataclasses

import numpy as np
import pytest

from sr4c_contour.core.control.pipeline import ControlPipeline, PipelineError
from sr4c_contour.core.experiment.controller_stack import ControllerStack
from sr4c_contour.core.experiment.plant_setup import make_plant, plant_config
from sr4c_contour.core.experiment.run_setup import build_setup
from sr4c_contour.core.experiment.scenario import make_run_config
from sr4c_contour.core.experiment.setpoints import SetpointGenerator, task_reference
from sr4c_contour.core.robot.inverse_kinematics import solve_ik
from sr4c_contour.core.robot.joint_friction import JointFriction
from sr4c_contour.core.sim.plant import SimulatedPlant
from sr4c_contour.core.sim.plant_config import PlantConfig

REALISTIC = {'plant.preset': 'realistic', 'time_law.type': 'constant_feed'}


def _stack(config, setup=None):
    setup = build_setup(config) if setup is None else setup
    return ControllerStack(config, setup.commanded_path, setup.tool_rotation,
                           setup.plane_normal, setup.q0), setup


def _reachable_objects(root, depth=6):
    """Yield every object reachable through attributes, containers and closures."""
    seen, stack = set(), [(root, 0)]
    while stack:
        obj, level = stack.pop()
        if id(obj) in seen or level > depth:
            continue
        seen.add(id(obj))
        yield obj
        children = []
        if isinstance(obj, dict):
            children = list(obj.values())
        elif isinstance(obj, (list, tuple, set, frozenset)) or type(obj).__name__ == 'deque':
            children = list(obj)
        elif hasattr(obj, '__dict__') and not isinstance(obj, type):
            children = list(vars(obj).values())
        if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
            children += [getattr(obj, f.name) for f in dataclasses.fields(obj)]
        stack.extend((child, level + 1) for child in children)


def test_the_controller_cannot_see_the_plant_friction():
    """
    The stack gets its own friction model; changing the plant's changes nothing it holds.

    Two runs differ only in the plant's friction (x1.3 Coulomb, x0.7 viscous): the controller
    stacks built from them hold equal friction models (from controller.friction_model.*),
    and nothing reachable from a stack is a plant, a plant configuration or its friction.
    """
    base = make_run_config('a', {**REALISTIC, 'controller.friction_feedforward': True})
    other = base.with_values(
        plant__coulomb_friction_nm=[1.3 * x for x in base['plant.coulomb_friction_nm']],
        plant__viscous_friction_nm_s_per_rad=[
            0.7 * x for x in base['plant.viscous_friction_nm_s_per_rad']])
    assert plant_config(base).friction != plant_config(other).friction
    np.testing.assert_allclose(plant_config(other).friction.coulomb_nm,
                               1.3 * np.array(plant_config(base).friction.coulomb_nm))
    stack_a, setup = _stack(base)
    stack_b, _ = _stack(other, setup)
    assert stack_a.pipeline.friction_model == stack_b.pipeline.friction_model
    assert stack_a.pipeline.friction_model is not stack_b.pipeline.friction_model
    forbidden = (SimulatedPlant, PlantConfig)
    reachable = list(_reachable_objects(stack_a))
    found = [type(obj).__name__ for obj in reachable if isinstance(obj, forbidden)]
    assert found == []
    # The plant's friction is of the controller's type: the one reachable is the stack's own.
    frictions = [obj for obj in reachable if isinstance(obj, JointFriction)]
    assert frictions and all(obj is stack_a.pipeline.friction_model for obj in frictions)
    # and a different nominal model is what the controller's own keys say
    low = base.with_values(controller__friction_model__coulomb_nm=[0.0] * 6)
    assert _stack(low, setup)[0].pipeline.friction_model.coulomb_nm == (0.0,) * 6


def test_feedforward_is_evaluated_ahead_by_the_delay():
    """
    The friction term is the model at the desired joint velocity (delay + 1/2) periods ahead.

    Oracle: central differences of the inverse kinematics of the setpoint around
    t + lead; with a viscous-only model of B = 1 the term *is* that velocity. The pipeline
    extrapolates to second order (q_d' + lead q_d''), so it misses by O(lead^2 |q_d'''|)
    while evaluating without the lead misses by lead |q_d''|: at lead <= 3.5 ms the ratio is
    far below 1/20, and the finite differences (h = 1e-4 s, O(h^2 |q'''|)) below both.
    """
    for delay in (0, 1, 3):
        config = make_run_config('ff', {
            **REALISTIC, 'controller.friction_feedforward': True,
            'controller.actuator_delay_steps': delay,
            'controller.friction_model.coulomb_nm': [0.0] * 6,
            'controller.friction_model.viscous_nm_s_per_rad': [1.0] * 6})
        stack, setup = _stack(config)
        generator = SetpointGenerator(setup.commanded_path, setup.time_law)
        model = stack.model
        period = config.control_period_s

        def q_desired(t, seed):
            sample = generator.sample(t)
            return solve_ik(model, sample.position_m, setup.tool_rotation, seed).q

        t = 3.0
        q = q_desired(t, setup.q0)
        output = stack.step(q, generator.sample(t))
        h = 1e-4
        lead = (delay + 0.5) * period
        ahead = (q_desired(t + lead + h, q) - q_desired(t + lead - h, q)) / (2 * h)
        now = (q_desired(t + h, q) - q_desired(t - h, q)) / (2 * h)
        error = np.abs(output.terms.friction_nm - ahead).max()
        without_lead = np.abs(now - ahead).max()
        assert error < 0.05 * without_lead, (delay, error, without_lead)


def _friction_torque(config, v):
    coulomb = np.array(config['plant.coulomb_friction_nm'])
    viscous = np.array(config['plant.viscous_friction_nm_s_per_rad'])
    return coulomb * np.sign(v) + viscous * v


@pytest.mark.parametrize('feedforward', [False, True])
def test_friction_is_compensated_once(feedforward):
    """
    Feed-forward plus DOB together give the plant's friction, not twice it.

    Realistic plant without noise and quantisation (so the estimate is clean), exact nominal
    friction. On joints 1-3 while they slide fast (|v| > 0.05 rad/s, away from reversals),
    friction + disturbance terms must equal the plant's friction at the true velocity: with
    the feed-forward the DOB only has the small remainder, without it the DOB carries it all.
    The 10 % tolerance covers the observer's lag at 200 Hz on a torque that changes with the
    velocity, and the smooth against the exact sign.
    """
    config = make_run_config('once', {
        **REALISTIC, 'plant.noise': 'off', 'plant.quantisation': 'off',
        'controller.velocity_source': 'observer', 'controller.disturbance_compensation': True,
        'controller.friction_feedforward': feedforward})
    setup = build_setup(config)
    plant = make_plant(config, setup.q0)
    stack, _ = _stack(config, setup)
    generator = SetpointGenerator(setup.commanded_path, setup.time_law)
    checked = 0
    for k in range(1500):
        sample = generator.sample(k * config.control_period_s)
        v_true = plant.v
        output = stack.step(plant.measure(), sample)
        compensation = output.terms.friction_nm + output.terms.disturbance_nm
        if k > 300:
            friction = _friction_torque(config, v_true)
            for joint in range(3):
                if abs(v_true[joint]) > 0.05:
                    assert compensation[joint] == pytest.approx(friction[joint], rel=0.1), \
                        (k, joint)
                    checked += 1
            if feedforward:
                sliding = np.abs(v_true[:3]) > 0.05
                share = np.abs(output.terms.disturbance_nm[:3][sliding]) / np.abs(
                    friction[:3][sliding])
                assert np.all(share < 0.1), (k, share)
        plant.step(output.tau_nm, config.control_period_s)
    assert checked > 500


def test_pipeline_refuses_missing_parts():
    """Observer velocity or DOB without an observer, or a bad delay, are refused."""
    config = make_run_config('r', {'plant.preset': 'ideal'})
    stack, _ = _stack(config)
    law, model = stack.controller, stack.model
    with pytest.raises(PipelineError, match='need an observer'):
        ControlPipeline(law, model, 1e-3, stack.q0, disturbance_compensation=True)
    with pytest.raises(PipelineError, match='estimator'):
        ControlPipeline(law, model, 1e-3, stack.q0)
    with pytest.raises(PipelineError, match='delay_steps'):
        ControlPipeline(law, model, 1e-3, stack.q0, estimator=stack.estimator, delay_steps=-1)
    assert JointFriction((0,) * 6, (0,) * 6).torque(np.ones(6)).tolist() == [0.0] * 6
    assert task_reference  # the public path the node uses stays importable
