"""
Tests of the private fast paths of the closed loop against the public code they stand in for.

The in-process loop takes one shortcut the node graph does not: a trusted ``TaskReference``
after a fully checked first step. It must give what the public, checked code gives, bit for
bit. (The geometry has no fast paths any more: NURBS, lemniscate, arc length and time laws are
one compiled implementation each, for scalars and arrays alike.)
"""

import dataclasses
import math

import numpy as np
import pytest

from sr4c_contour.core.control.references import TaskReference
from sr4c_contour.core.control.validation import ControllerInputError
from sr4c_contour.core.experiment.closed_loop import run_closed_loop
from sr4c_contour.core.experiment.controller_stack import ControllerStack
from sr4c_contour.core.experiment.plant_setup import make_plant
from sr4c_contour.core.experiment.run_path import path_definition
from sr4c_contour.core.experiment.run_setup import build_setup, reference_geometry
from sr4c_contour.core.experiment.scenario import make_run_config
from sr4c_contour.core.experiment.setpoints import SetpointGenerator
from sr4c_contour.core.geometry.time_law import LinearTimeLaw
from sr4c_contour.core.robot.model import RobotModel


def _bits(value) -> np.ndarray:
    """Return the IEEE bit patterns of a float array (tells -0.0 from 0.0 and NaNs apart)."""
    return np.ascontiguousarray(value, dtype=np.float64).view(np.int64)


def _assert_bitwise_equal(actual, expected, what: str) -> None:
    """Assert same type, shape and bits (an array or a scalar of any float type)."""
    assert type(actual) is type(expected), f'{what}: {type(actual)} != {type(expected)}'
    assert np.shape(actual) == np.shape(expected), what
    assert np.array_equal(_bits(actual), _bits(expected)), f'{what}: {actual!r} != {expected!r}'


# ---------------------------------------------------------------- (a) trusted TaskReference


@pytest.fixture(scope='module')
def reference_inputs():
    """Keyword arguments of a reference at a real setpoint of the paper's NURBS."""
    config = make_run_config('ref', {})
    curve, rotation, normal = reference_geometry(config, path_definition(config))
    sample = SetpointGenerator(curve, LinearTimeLaw(2.0)).sample(0.737)
    d = curve.derivatives(sample.u, 3)
    return dict(t_s=sample.t_s, path_u=sample.u, position_m=sample.position_m,
                velocity_m_s=sample.velocity_m_s, acceleration_m_s2=sample.acceleration_m_s2,
                rotation=rotation, path_derivatives=d[1:4], plane_normal=normal)


def _assert_same_reference(trusted: TaskReference, public: TaskReference) -> None:
    """Assert every field of the two references has the same type, bits and read-only flag."""
    for item in dataclasses.fields(TaskReference):
        a, b = getattr(trusted, item.name), getattr(public, item.name)
        if b is None:
            assert a is None, item.name
            continue
        _assert_bitwise_equal(a, b, item.name)
        if isinstance(b, np.ndarray):
            assert a.dtype == b.dtype and not a.flags.writeable and not b.flags.writeable


@pytest.mark.parametrize('with_normal', [True, False])
def test_trusted_reference_equals_the_public_one_field_by_field(reference_inputs, with_normal):
    """_trusted stores the same values, read-only, as copies of the caller's arrays."""
    inputs = {key: (np.array(value) if isinstance(value, np.ndarray) else value)
              for key, value in reference_inputs.items()}
    if not with_normal:
        inputs['plane_normal'] = None
    trusted = TaskReference._trusted(**inputs)
    public = TaskReference(**inputs)
    _assert_same_reference(trusted, public)
    np.testing.assert_array_equal(trusted.angular_velocity_rad_s, np.zeros(3))
    # Copies: changing the caller's arrays afterwards changes neither reference.
    before = {key: np.array(value) for key, value in inputs.items()
              if isinstance(value, np.ndarray)}
    for key in before:
        inputs[key][...] = 7.0
    for key, value in before.items():
        np.testing.assert_array_equal(getattr(trusted, key), value)
        np.testing.assert_array_equal(getattr(public, key), value)


@pytest.mark.parametrize('name, index', [
    ('t_s', None), ('path_u', None), ('position_m', 1), ('velocity_m_s', 2),
    ('acceleration_m_s2', 0), ('rotation', (2, 1)), ('path_derivatives', (1, 2)),
    ('plane_normal', 0)])
@pytest.mark.parametrize('bad', [math.nan, math.inf, -math.inf])
def test_trusted_reference_raises_like_the_public_one(reference_inputs, name, index, bad):
    """A NaN or inf anywhere raises ControllerInputError with the public constructor's message."""
    inputs = dict(reference_inputs)
    if index is None:
        inputs[name] = bad
    else:
        array = np.array(inputs[name])
        array[index] = bad
        inputs[name] = array
    with pytest.raises(ControllerInputError) as public:
        TaskReference(**inputs)
    with pytest.raises(ControllerInputError) as trusted:
        TaskReference._trusted(**inputs)
    assert str(trusted.value) == str(public.value)


def test_trusted_reference_checks_inf_minus_inf_and_accepts_overflowing_sums(reference_inputs):
    """The one-sum check: inf - inf (NaN sum) still raises; huge finite terms are accepted."""
    inputs = dict(reference_inputs, velocity_m_s=np.array([math.inf, -math.inf, 0.0]))
    with pytest.raises(ControllerInputError, match='velocity_m_s has non-finite entries'):
        TaskReference._trusted(**inputs)
    # 1e308 + 1e308 overflows the sum to inf although every entry is finite: not an error.
    inputs = dict(reference_inputs, acceleration_m_s2=np.array([1e308, 1e308, 0.0]))
    _assert_same_reference(TaskReference._trusted(**inputs), TaskReference(**inputs))


# ---------------------------------------------------------------- (b) trusted closed loop


def _public_loop(config, setup):
    """Run the closed loop by hand with the public ControllerStack.step at every step."""
    generator = SetpointGenerator(setup.commanded_path, setup.time_law)
    plant = make_plant(config, setup.q0)
    q_measured = plant.measure()
    stack = ControllerStack(config, setup.commanded_path, setup.tool_rotation,
                            setup.plane_normal, q_measured)
    model = RobotModel()
    period = config.control_period_s
    t = np.arange(setup.n_steps) * period
    tau, x, eps = [], [], []
    for k in range(setup.n_steps):
        if k:
            q_measured = plant.measure()
        output = stack.step(q_measured, generator.sample(t[k]))
        x.append(model.tcp_pose(plant.q)[0])
        tau.append(output.tau_nm)
        eps.append(output.contour_components_m)
        plant.step(output.tau_nm, period)
    return np.array(tau), np.array(x), np.array(eps)


@pytest.mark.parametrize('preset, controller', [
    ('ideal', 'local_frame_ccc'), ('realistic', 'local_frame_ccc'),
    ('realistic', 'cartesian_ct'), ('realistic', 'classic_ccc'), ('realistic', 'joint_pd')])
def test_trusted_closed_loop_equals_public_steps(preset, controller):
    """run_closed_loop (trusted steps after the first) == public steps, torques and positions."""
    # A 20 mm lemniscate: 0.15 s for the whole figure is then ~0.7 m/s, which every
    # controller follows on the realistic plant (at the paper's 100 mm the arm runs away).
    config = make_run_config('fast', {
        'path': {'a_mm': 20.0},
        'time_law': {'type': 'linear', 'duration_s': 0.15, 'settle_s': 0.0},
        'plant': {'preset': preset}, 'controller': {'type': controller}})
    setup = build_setup(config)
    tau, x, eps = _public_loop(config, setup)
    record = run_closed_loop(config, setup=setup)
    assert record.n_samples == setup.n_steps == 151
    np.testing.assert_array_equal(record.tau_nm, tau)
    np.testing.assert_array_equal(record.x_actual_m, x)
    np.testing.assert_array_equal(record.eps_local_m, eps)
    # The comparison means something: the arm moved and the torques changed step by step.
    assert np.ptp(x, axis=0).max() > 1e-3 and np.all(np.ptp(tau, axis=0) > 0.0)
