"""The closed loop shared by the offline experiment and the nodes."""

import math

import numpy as np
import pytest
from sr4c_contour.core.control.estimation import VelocityEstimator
from sr4c_contour.core.experiment.closed_loop import run_closed_loop
from sr4c_contour.core.experiment.plant_setup import plant_config
from sr4c_contour.core.experiment.run_path import path_definition, path_from_definition
from sr4c_contour.core.experiment.run_setup import build_setup, plan_run
from sr4c_contour.core.experiment.scenario import make_run_config
from sr4c_contour.core.experiment.setpoints import SetpointGenerator
from sr4c_contour.core.geometry.time_law import TimeLawError
from sr4c_contour.core.robot.path_feasibility import PathInfeasibleError
import yaml

SHORT = {'time_law': {'type': 'linear', 'duration_s': 0.25, 'settle_s': 0.0}}


def _config(**overrides):
    values = {**SHORT, **overrides}
    return make_run_config('test', values)


@pytest.mark.parametrize('path_type', ['nurbs', 'quintic_rest_to_rest', 'quintic_spline'])
def test_path_definition_round_trips_through_yaml_bit_for_bit(path_type):
    """The definition the trajectory node publishes rebuilds exactly the same curve."""
    config = _config(path={'type': path_type})
    definition = path_definition(config)
    direct = path_from_definition(definition)
    rebuilt = path_from_definition(yaml.safe_load(yaml.safe_dump(definition)))
    u = np.linspace(0.0, 1.0, 997)
    np.testing.assert_array_equal(direct.derivatives(u, 3), rebuilt.derivatives(u, 3))


def test_plant_switches_override_the_preset():
    """Each switch adds the realistic value to the ideal preset, or removes it."""
    ideal = plant_config(_config())
    realistic = plant_config(_config(plant={'preset': 'realistic'}))
    assert ideal.friction is None and realistic.friction is not None
    only_friction = plant_config(_config(plant={'friction': 'on'}))
    assert only_friction.friction == realistic.friction and only_friction.encoder is None
    no_friction = plant_config(_config(plant={'preset': 'realistic', 'friction': 'off'}))
    assert no_friction.friction is None
    assert no_friction.encoder == realistic.encoder
    assert no_friction.actuator_delay_steps == realistic.actuator_delay_steps == 1


def test_runs_are_deterministic_for_a_seed_and_differ_across_seeds():
    """Two runs of the same realistic configuration are identical; another seed is not."""
    config = _config(plant={'preset': 'realistic', 'seed': 3})
    first, second = run_closed_loop(config), run_closed_loop(config)
    np.testing.assert_array_equal(first.x_actual_m, second.x_actual_m)
    np.testing.assert_array_equal(first.tau_nm, second.tau_nm)
    other = run_closed_loop(config.with_values(plant__seed=4))
    assert np.abs(other.x_actual_m - first.x_actual_m).max() > 0.0


@pytest.mark.parametrize('cutoff_hz', [200.0, 1000.0])
def test_ideal_loop_contour_error_is_the_velocity_estimate_lag(cutoff_hz):
    """
    With an exact model and the ideal plant, the contour error is the estimator's lag.

    The controller differentiates measured positions; the estimate lags by the filter's group
    delay d, so the damping term sees an error rate of -d a and the loop settles at
    e = (k_d / k_p) d a_n = (2 zeta / w_c) d a_n normal to the path (a_n: the setpoint's normal
    acceleration). The plant's integrator and the 1 kHz hold contribute well under 1 um here
    (test_controllers.py); the prediction must match the measured maximum within 5 %.
    """
    config = make_run_config('ideal', {
        'time_law': {'type': 'constant_feed', 'feed_mm_s': 200.0, 'accel_mm_s2': 2000.0,
                     'jerk_mm_s3': 40000.0, 'settle_s': 0.0},
        'controller': {'velocity_filter_hz': cutoff_hz}})
    setup = build_setup(config)
    generator = SetpointGenerator(setup.commanded_path, setup.time_law)
    normal_acceleration = []
    for k in range(setup.n_steps):
        sample = generator.sample(k * config.control_period_s)
        v, a = sample.velocity_m_s, sample.acceleration_m_s2
        speed = np.linalg.norm(v)
        normal_acceleration.append(np.linalg.norm(np.cross(v, a)) / speed if speed else 0.0)
    delay = VelocityEstimator(config.control_period_s, cutoff_hz).group_delay_s
    omega = 2.0 * math.pi * config['controller.local_frame_ccc.contour_bandwidth_hz']
    zeta = config['controller.local_frame_ccc.damping_ratio']
    predicted = 2.0 * zeta / omega * delay * np.array(normal_acceleration)
    record = run_closed_loop(config, setup=setup)
    assert record.n_samples == setup.n_steps
    measured = record.contour_error_commanded_m
    assert abs(measured.max() - predicted.max()) <= 0.05 * predicted.max()
    # The true error agrees with the controller's tangent estimate (Eq. 7) to second order.
    assert np.abs(measured - record.contour_estimate_m).max() < 0.02 * measured.max()


def test_infeasible_path_is_refused_before_anything_moves():
    """A lemniscate outside the workspace is refused with where and why."""
    config = _config(path={'x_mm': 800.0, 'a_mm': 400.0})
    with pytest.raises(PathInfeasibleError, match=r'index \d+ .*mm'):
        build_setup(config)


def test_rest_to_rest_quintic_has_no_constant_feed_law():
    """The rest-to-rest quintic stops at every via point: no arc-length time law exists."""
    config = make_run_config('rr', {'path': {'type': 'quintic_rest_to_rest'},
                                    'time_law': {'type': 'constant_feed'}})
    with pytest.raises(TimeLawError, match='rest-to-rest'):
        build_setup(config)


@pytest.mark.parametrize('path_type', ['nurbs', 'quintic_spline'])
def test_plan_without_the_path_check_has_the_checked_setups_start(path_type):
    """plan_run (the simulator's) gives bitwise the q0 and step count build_setup checks."""
    config = _config(path={'type': path_type})
    plan, setup = plan_run(config), build_setup(config)
    assert plan.q0.tobytes() == setup.q0.tobytes()
    assert plan.n_steps == setup.n_steps and plan.end_time_s == setup.end_time_s
    assert not hasattr(plan, 'feasibility')  # the path was not checked: nothing to report


def test_the_path_is_checked_by_build_setup_only():
    """A path that leaves the workspace after its start: the plan is made, the setup refused."""
    config = _config(path={'a_mm': 400.0})
    assert plan_run(config).n_steps == build_setup(_config()).n_steps
    with pytest.raises(PathInfeasibleError, match=r'path infeasible at index 21 .*unreachable'):
        build_setup(config)


@pytest.mark.parametrize('overrides, reason', [
    ({'path': {'x_mm': 800.0, 'a_mm': 400.0}}, 'unreachable'),
    ({'tool': {'pitch_deg': -60.0}}, 'joint_limit'),
])
def test_plan_refuses_a_start_point_without_a_joint_solution(overrides, reason):
    """No IK solution (within the limits) at the start: refused naming the point."""
    with pytest.raises(PathInfeasibleError, match=r'the start point of the path \[') as info:
        plan_run(_config(**overrides))
    assert info.value.reason == reason and info.value.index == 0
