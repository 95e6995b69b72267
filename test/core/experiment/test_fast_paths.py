"""
Tests of the private fast paths of the closed loop against the public code they stand in for.

The in-process loop takes one shortcut the node graph does not: after a fully checked first
step, the setpoints of many steps packed at once and wrapped as ``TaskReference`` rows without
the checks again. It must give what the public, checked code gives, bit for bit. (The geometry
has no fast paths any more: NURBS, lemniscate, arc length and time laws are one compiled
implementation each, for scalars and arrays alike.)
"""

import dataclasses
import math

import numpy as np
import pytest

from sr4c_contour.core.control.references import (
    packed_rows, TaskReference, TorqueTerms, ZERO6)
from sr4c_contour.core.control.task_space_kernels import REF_SIZE
from sr4c_contour.core.experiment import closed_loop
from sr4c_contour.core.experiment.closed_loop import run_closed_loop
from sr4c_contour.core.experiment.controller_stack import ControllerStack
from sr4c_contour.core.experiment.plant_setup import make_plant
from sr4c_contour.core.experiment.run_path import path_definition
from sr4c_contour.core.experiment.run_setup import build_setup, reference_geometry
from sr4c_contour.core.experiment.scenario import make_run_config
from sr4c_contour.core.experiment.setpoints import SetpointGenerator, task_reference
from sr4c_contour.core.geometry.arc_length import ArcLengthMap
from sr4c_contour.core.geometry.constant_feed_law import ConstantFeedTimeLaw
from sr4c_contour.core.geometry.time_law import LinearTimeLaw
from sr4c_contour.core.records import frozen_record
from sr4c_contour.core.robot.model import RobotModel


def _bits(value) -> np.ndarray:
    """Return the IEEE bit patterns of a float array (tells -0.0 from 0.0 and NaNs apart)."""
    return np.ascontiguousarray(value, dtype=np.float64).view(np.int64)


def _assert_bitwise_equal(actual, expected, what: str) -> None:
    """Assert same type, shape and bits (an array or a scalar of any float type)."""
    assert type(actual) is type(expected), f'{what}: {type(actual)} != {type(expected)}'
    assert np.shape(actual) == np.shape(expected), what
    assert np.array_equal(_bits(actual), _bits(expected)), f'{what}: {actual!r} != {expected!r}'


# ---------------------------------------------------------------- (a) packed references


@pytest.fixture(scope='module')
def reference_geometry_of_run():
    """Return the paper's NURBS with its tool rotation and plane normal."""
    config = make_run_config('ref', {})
    return reference_geometry(config, path_definition(config))


def _assert_same_reference(packed: TaskReference, public: TaskReference) -> None:
    """Assert every field of the two references has the same type, bits and read-only flag."""
    for item in dataclasses.fields(TaskReference):
        a, b = getattr(packed, item.name), getattr(public, item.name)
        if b is None:
            assert a is None, item.name
            continue
        _assert_bitwise_equal(a, b, item.name)
        if isinstance(b, np.ndarray):
            assert a.dtype == b.dtype and not a.flags.writeable and not b.flags.writeable


@pytest.mark.parametrize('time_law', ['constant_feed', 'linear'])
@pytest.mark.parametrize('with_normal', [True, False])
def test_packed_references_equal_the_public_ones_field_by_field(
        reference_geometry_of_run, time_law, with_normal):
    """Each packed row, wrapped, is the reference of sample() + task_reference(), bit for bit."""
    curve, rotation, normal = reference_geometry_of_run
    normal = normal if with_normal else None
    law = (LinearTimeLaw(2.0) if time_law == 'linear'
           else ConstantFeedTimeLaw(ArcLengthMap(curve), 0.5, 2.0, 20.0))
    generator = SetpointGenerator(curve, law)
    # Rest, the ramp, cruise and the end (held beyond it).
    t = np.array([0.0, 1e-3, 0.0137, 0.25, 0.737, law.duration_s, law.duration_s + 0.5])
    rows, finite = generator.packed_references(t, rotation)
    assert rows.shape == (len(t), REF_SIZE) and finite.all() and not rows.flags.writeable
    shared_normal = None if normal is None else np.array(normal)
    if shared_normal is not None:
        shared_normal.setflags(write=False)
    for k, t_k in enumerate(t):
        public = task_reference(generator.sample(t_k), curve, rotation, normal)
        packed = TaskReference.from_packed(rows[k], shared_normal)
        _assert_same_reference(packed, public)
    # The setpoints differ from row to row: the comparison is not of one value with itself.
    assert len({row.tobytes() for row in rows[:-1]}) == len(t) - 1


def test_packed_rows_flag_each_non_finite_row(reference_geometry_of_run):
    """A NaN or inf anywhere in a step's values marks that row, and only it, not finite."""
    _, rotation, _ = reference_geometry_of_run
    n = 5
    values = dict(t_s=np.arange(n) * 1e-3, path_u=np.linspace(0.0, 0.1, n),
                  position_m=np.ones((n, 3)), velocity_m_s=np.ones((n, 3)),
                  acceleration_m_s2=np.ones((n, 3)), path_derivatives=np.ones((n, 3, 3)))
    values['velocity_m_s'][1, 2] = math.nan
    values['path_derivatives'][3, 2, 0] = math.inf
    rows, finite = packed_rows(rotation=rotation, **values)
    assert finite.tolist() == [True, False, True, False, True]
    # A finite row wrapped is what the public constructor makes of the same values.
    public = TaskReference(t_s=values['t_s'][2], path_u=values['path_u'][2],
                           position_m=values['position_m'][2],
                           velocity_m_s=values['velocity_m_s'][2],
                           acceleration_m_s2=values['acceleration_m_s2'][2], rotation=rotation,
                           path_derivatives=values['path_derivatives'][2])
    _assert_same_reference(TaskReference.from_packed(rows[2]), public)


def test_frozen_record_equals_the_constructor_and_is_frozen():
    """frozen_record: the constructor's fields, frozen; wrong field names are refused."""
    fields = dict(feedback_nm=np.arange(6.0), feedforward_nm=np.ones(6), friction_nm=ZERO6,
                  disturbance_nm=ZERO6, learned_nm=np.full(6, 2.0))
    record, public = frozen_record(TorqueTerms, **fields), TorqueTerms(**fields)
    assert type(record) is TorqueTerms and vars(record) == vars(public)
    np.testing.assert_array_equal(record.total(), public.total())
    with pytest.raises(dataclasses.FrozenInstanceError):
        record.feedback_nm = np.zeros(6)
    with pytest.raises(TypeError, match='learned_nm'):
        frozen_record(TorqueTerms, **{k: v for k, v in fields.items() if k != 'learned_nm'})
    with pytest.raises(TypeError, match='extra'):
        frozen_record(TorqueTerms, **fields, extra=1.0)


def test_reference_fields_are_views_of_the_packed_row_made_at_first_use(
        reference_geometry_of_run):
    """The public constructor and from_packed keep the row; each field is read from it once."""
    _, rotation, normal = reference_geometry_of_run
    rng = np.random.default_rng(2)
    given = dict(t_s=0.25, path_u=1.5, position_m=rng.normal(size=3),
                 velocity_m_s=rng.normal(size=3), acceleration_m_s2=rng.normal(size=3),
                 rotation=np.array(rotation), path_derivatives=rng.normal(size=(3, 3)),
                 angular_velocity_rad_s=rng.normal(size=3),
                 angular_acceleration_rad_s2=rng.normal(size=3))
    public = TaskReference(**given, plane_normal=normal)
    assert 'position_m' not in public.__dict__  # not made yet
    for name, value in given.items():
        _assert_bitwise_equal(getattr(public, name), value, name)
        field_value = getattr(public, name)
        assert field_value is getattr(public, name)  # made once, then kept
        if isinstance(field_value, np.ndarray):
            assert field_value.base is public.packed and not field_value.flags.writeable
    wrapped = TaskReference.from_packed(public.packed, public.plane_normal)
    _assert_same_reference(wrapped, public)
    assert 'path_derivatives=' in repr(wrapped)
    with pytest.raises(AttributeError, match="no attribute 'jerk'"):
        wrapped.jerk  # noqa: B018
    with pytest.raises(dataclasses.FrozenInstanceError):
        wrapped.position_m = np.zeros(3)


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
    """run_closed_loop (packed steps after the first) == public steps, torques and positions."""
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


def test_closed_loop_across_setpoint_chunks_equals_public_steps(monkeypatch):
    """Setpoints packed a few steps at a time: the same run as one public step per sample."""
    config = make_run_config('chunks', {
        'path': {'a_mm': 20.0},
        'time_law': {'type': 'linear', 'duration_s': 0.05, 'settle_s': 0.0},
        'plant': {'preset': 'realistic'}})
    setup = build_setup(config)
    tau, x, eps = _public_loop(config, setup)
    # 51 steps in chunks of 7: seven boundaries, and a last chunk of two steps.
    monkeypatch.setattr(closed_loop, 'SETPOINT_CHUNK_STEPS', 7)
    record = closed_loop.run_closed_loop(config, setup=setup)
    assert record.n_samples == 51
    np.testing.assert_array_equal(record.tau_nm, tau)
    np.testing.assert_array_equal(record.x_actual_m, x)
    np.testing.assert_array_equal(record.eps_local_m, eps)
    generator = SetpointGenerator(setup.commanded_path, setup.time_law)
    expected = np.array([generator.sample(t).position_m for t in record.t_s])
    np.testing.assert_array_equal(record.x_desired_m, expected)
