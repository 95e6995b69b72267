"""
Tests of the private fast paths of the closed loop against the public code they stand in for.

The in-process loop takes shortcuts the node graph does not: a trusted ``TaskReference``, a
NURBS scalar path that remembers its last result, and float paths for a scalar time law and the
exact lemniscate. Each must give what the public, checked or vectorised code gives: the same
numbers bit for bit where both run the same operations, else within a stated rounding bound.
"""

import dataclasses
import math

import numpy as np
import pytest

from sr4c_contour.core.control.controllers import ControllerInputError, TaskReference
from sr4c_contour.core.experiment.closed_loop import (
    build_setup, ControllerStack, make_plant, path_definition, reference_geometry,
    run_closed_loop, SetpointGenerator)
from sr4c_contour.core.experiment.scenario import make_run_config
from sr4c_contour.core.geometry.arc_length import ArcLengthMap
from sr4c_contour.core.geometry.nurbs import NurbsCurve
from sr4c_contour.core.geometry.paths import (
    exact_lemniscate, ExactLemniscate, lemniscate_nurbs, LemniscateSpec)
from sr4c_contour.core.geometry.time_law import ConstantFeedTimeLaw, LinearTimeLaw
from sr4c_contour.core.robot.model import RobotModel

SAMPLE_FIELDS = ('u', 'du_dt', 'd2u_dt2', 'd3u_dt3')


def _bits(value) -> np.ndarray:
    """Return the IEEE bit patterns of a float array (tells -0.0 from 0.0 and NaNs apart)."""
    return np.ascontiguousarray(value, dtype=np.float64).view(np.int64)


def _assert_bitwise_equal(actual, expected, what: str) -> None:
    """Assert same type, shape and bits (an array or a scalar of any float type)."""
    assert type(actual) is type(expected), f'{what}: {type(actual)} != {type(expected)}'
    assert np.shape(actual) == np.shape(expected), what
    assert np.array_equal(_bits(actual), _bits(expected)), f'{what}: {actual!r} != {expected!r}'


def _outcome(function, *args):
    """Return ('raised', exception type) or ('value', result) of a call."""
    try:
        return 'value', function(*args)
    except ValueError as error:
        return 'raised', type(error)


def _neighbours(values) -> np.ndarray:
    """Return each value with its two floating-point neighbours."""
    values = np.asarray(values, dtype=float)
    return np.concatenate((values, np.nextafter(values, -np.inf), np.nextafter(values, np.inf)))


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


# ---------------------------------------------------------------- (b) NURBS scalar cache


def _random_quartic() -> NurbsCurve:
    """Return a rational quartic with a double interior knot (the general-degree path)."""
    rng = np.random.default_rng(11)
    interior = np.sort(np.concatenate((rng.uniform(0.0, 1.0, 6), [0.5, 0.5])))
    knots = np.concatenate((np.zeros(5), interior, np.ones(5)))
    n = knots.size - 5
    return NurbsCurve(4, knots, rng.uniform(-1.0, 1.0, (n, 3)), rng.uniform(0.5, 2.0, n))


CACHE_CURVES = {
    'paper_cubic': lemniscate_nurbs,
    'circle_quadratic': lambda: NurbsCurve.circle([0.42, 0.0, 0.715], 0.1, [1.0, 0.0, 0.0]),
    'rational_quartic': _random_quartic,
}


def _cache_parameters(curve: NurbsCurve, n: int = 400) -> list[float]:
    """Return random u, every distinct knot with its neighbours, the ends and -0.0."""
    knots = np.unique(curve.knots)
    u = np.concatenate((np.random.default_rng(2).uniform(curve.u_start, curve.u_end, n),
                        _neighbours(knots), [curve.u_start, curve.u_end]))
    u = np.clip(u, curve.u_start, curve.u_end).tolist()
    return u + ([-0.0] if curve.u_start == 0.0 else [])


@pytest.mark.parametrize('name', sorted(CACHE_CURVES))
def test_nurbs_scalar_results_are_copies(name):
    """Mutating a returned array (memo miss or hit) never changes a later result."""
    curve = CACHE_CURVES[name]()
    u = 0.5 * (curve.u_start + curve.u_end) + 0.0123
    first = curve.derivatives(u, 3)  # a miss: this result becomes the memo's entry
    expected = first.copy()
    first[...] = 99.0
    for order in (3, 2, 0, 3):  # hits
        result = curve.derivatives(u, order)
        _assert_bitwise_equal(result, expected[:order + 1], f'order {order}')
        result[...] = 99.0
    _assert_bitwise_equal(curve.derivatives(np.float64(u), 3), expected, 'np.float64 u')
    # Against the array path (another algorithm, test below): the memo did not keep the 99s.
    vector = curve.derivatives(np.array([u]), 3)[:, 0]
    for k in range(4):
        np.testing.assert_allclose(expected[k], vector[k], rtol=0.0,
                                   atol=1e-14 * np.linalg.norm(vector[k]))


@pytest.mark.parametrize('name', sorted(CACHE_CURVES))
def test_nurbs_lower_orders_are_a_prefix_of_higher_ones(name):
    """derivatives(u, k)[:j + 1] == derivatives(u, j) bit for bit, from the memo or computed."""
    curve = CACHE_CURVES[name]()
    parameters = _cache_parameters(curve, 150)
    elsewhere = 0.5 * (curve.u_start + curve.u_end) + 1e-3
    for u in parameters:
        full = curve.derivatives(u, 3)
        for order in (2, 1, 0):  # memo hits: the entry was asked with order 3
            _assert_bitwise_equal(curve.derivatives(u, order), full[:order + 1], f'hit {u}')
        for order in (0, 1, 2):  # computed afresh: another u evaluated in between
            curve.derivatives(elsewhere, 0)
            _assert_bitwise_equal(curve.derivatives(u, order), full[:order + 1], f'miss {u}')
        # A lower order in the memo must not answer a higher one.
        curve.derivatives(elsewhere, 0)
        curve.derivatives(u, 1)
        _assert_bitwise_equal(curve.derivatives(u, 3), full, f'order up {u}')


def test_nurbs_zero_and_negative_zero_share_a_memo_entry_correctly():
    """-0.0 == 0.0 hits the memo of 0.0; the answer is what -0.0 computes on its own."""
    curve = lemniscate_nurbs()
    curve.derivatives(0.3, 3)
    fresh = curve.derivatives(-0.0, 3)
    curve.derivatives(0.0, 3)
    _assert_bitwise_equal(curve.derivatives(-0.0, 3), fresh, '-0.0 after 0.0')


@pytest.mark.parametrize('n_points', [316, 3160])
def test_nurbs_scalar_path_equals_the_array_path(n_points):
    """
    Scalar (span Taylor polynomial, Horner) and array (scipy de Boor) results agree.

    Both are backward stable sums of a few products of the order's magnitude: their difference
    is a few rounding errors of it. Measured 3.9e-16 of max |r^(k)| on the paper's curve (knots,
    their neighbours and the ends included); 1e-15 = 4.5 eps leaves room and fails at 5 eps.
    """
    curve = lemniscate_nurbs(LemniscateSpec(n_points=n_points))
    u = _cache_parameters(curve, 2000)
    vector = curve.derivatives(np.array(u), 3)
    scalar = np.stack([curve.derivatives(x, 3) for x in u], axis=1)
    scale = np.max(np.linalg.norm(vector, axis=2), axis=1)[:, None, None]
    assert np.max(np.abs(scalar - vector) / scale) <= 1e-15


# ---------------------------------------------------------------- (c) trusted closed loop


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


# ---------------------------------------------------------------- (d) float paths


def _law_times(law) -> list[float]:
    """Dense times over [-0.2, T + 0.2] s, every phase boundary with its neighbours, -0.0."""
    dense = np.linspace(-0.2, law.duration_s + 0.2, 1501)
    edges = [0.0, law.duration_s]
    if isinstance(law, ConstantFeedTimeLaw):
        ramp = law.ramp_duration_s
        ramp_edges = np.array([law._t_jerk_s, law._t2_s, ramp])
        edges += ramp_edges.tolist() + (law.duration_s - ramp_edges).tolist()
        dense = np.concatenate((dense, np.linspace(0.0, ramp, 500),
                                np.linspace(law.duration_s - ramp, law.duration_s, 500)))
    extra = [-0.0, 5e-324, -5e-324, 1e-300, -1e300, 1e300]
    return np.concatenate((dense, _neighbours(edges), extra)).tolist()


def _time_laws():
    """Linear laws and constant-feed plans: accel bound reached, not reached, feed reduced."""
    nurbs_arc, exact_arc = ArcLengthMap(lemniscate_nurbs()), ArcLengthMap(exact_lemniscate())
    return {
        'linear': LinearTimeLaw(3.0),
        'linear_reversed': LinearTimeLaw(0.25, u_start=0.9, u_end=-0.3),
        'feed_nurbs_accel_reached': ConstantFeedTimeLaw(nurbs_arc, 0.05, 0.5, 10.0),
        'feed_nurbs_accel_not_reached': ConstantFeedTimeLaw(nurbs_arc, 0.02, 0.5, 5.0),
        'feed_exact_reduced': ConstantFeedTimeLaw(exact_arc, 2.0, 0.5, 5.0, reduce_feed=True),
    }


@pytest.fixture(scope='module')
def time_laws():
    """Build the time laws of :func:`_time_laws` once per module."""
    return _time_laws()


@pytest.mark.parametrize('name', sorted(_time_laws()))
def test_float_time_law_equals_the_numpy_path_bit_for_bit(time_laws, name):
    """evaluate(float t) == evaluate(0-d array t): same types, bits (signed zeros too)."""
    law = time_laws[name]
    for t in _law_times(law):
        fast, numpy_path = law.evaluate(t), law.evaluate(np.asarray(t))
        for item in SAMPLE_FIELDS:
            _assert_bitwise_equal(getattr(fast, item), getattr(numpy_path, item),
                                  f'{name} t={t!r} {item}')
        from_numpy_float = law.evaluate(np.float64(t))
        for item in SAMPLE_FIELDS:
            _assert_bitwise_equal(getattr(from_numpy_float, item), getattr(fast, item),
                                  f'{name} np.float64 t={t!r} {item}')


@pytest.mark.parametrize('name', sorted(_time_laws()))
def test_float_time_law_agrees_with_an_array_of_times(time_laws, name):
    """
    One float t at a time against one array of all of them.

    The S-curve is the same operations on arrays, so s(t) and its derivatives are bit for bit
    equal; so is the linear law. The chain rule is not: on arrays ``x ** 2`` is a product and
    ``x ** 3`` numpy's power loop, on numpy scalars (the float path's reference) libm's pow,
    and a NURBS array evaluation is scipy's de Boor, not the scalar path's Horner (1e-15 of
    each order, test above). Measured 1.5e-15 of max |d^k u / dt^k| on the NURBS; 4e-15 allows
    the amplification through 1 / |r'|^k and fails at 18 eps.
    """
    law = time_laws[name]
    t = np.array(_law_times(law))
    vector = law.evaluate(t)
    samples = [law.evaluate(x) for x in t.tolist()]
    if isinstance(law, ConstantFeedTimeLaw):
        path = law.arc_length_sample(t)
        for i, item in enumerate(('s_m', 's_dot_m_s', 's_ddot_m_s2', 's_dddot_m_s3')):
            floats = np.array([law._float_arc_length(x)[i] for x in t.tolist()])
            np.testing.assert_array_equal(_bits(floats), _bits(getattr(path, item)))
    for item in SAMPLE_FIELDS:
        expected = getattr(vector, item)
        actual = np.array([getattr(sample, item) for sample in samples])
        if isinstance(law, LinearTimeLaw):
            np.testing.assert_array_equal(_bits(actual), _bits(expected), err_msg=item)
        else:
            bound = 4e-15 * np.max(np.abs(expected))
            np.testing.assert_allclose(actual, expected, rtol=0.0, atol=bound, err_msg=item)


def test_float_time_law_non_finite_t_goes_the_numpy_way(time_laws):
    """Non-finite t (NaN, inf) gives what the numpy path gives: a value or the same error."""
    for name, law in time_laws.items():
        for t in (math.nan, math.inf, -math.inf):
            fast, numpy_path = _outcome(law.evaluate, t), _outcome(law.evaluate, np.asarray(t))
            assert fast[0] == numpy_path[0], (name, t)
            if fast[0] == 'raised':
                assert fast[1] is numpy_path[1]
            else:
                for item in SAMPLE_FIELDS:
                    _assert_bitwise_equal(getattr(fast[1], item), getattr(numpy_path[1], item),
                                          f'{name} {t} {item}')


class _ScaledDerivatives:
    """The exact lemniscate with r', r'', r''' multiplied by ``factor`` (set after planning)."""

    def __init__(self) -> None:
        self._curve = exact_lemniscate()
        self.factor = 1.0
        self.u_start, self.u_end, self.is_closed = 0.0, 1.0, True

    def derivatives(self, u, max_order=2):
        """Return the lemniscate's derivatives, orders >= 1 scaled."""
        d = self._curve.derivatives(u, max_order)
        d[1:] *= self.factor
        return d


@pytest.mark.parametrize('factor', [0.0, 1e110])
def test_float_time_law_falls_back_where_floats_would_raise(factor):
    """
    Zero speed (1 / 0) and overflowing |r'|^6 raise in Python floats: numpy's inf/NaN instead.

    numpy warns there; the warnings are silenced so that the values can be compared.
    """
    curve = _ScaledDerivatives()
    law = ConstantFeedTimeLaw(ArcLengthMap(curve), 0.05, 0.5, 10.0)
    curve.factor = factor
    with np.errstate(all='ignore'):
        for t in (0.05, 3.0):
            fast, numpy_path = law.evaluate(t), law.evaluate(np.asarray(t))
            for item in SAMPLE_FIELDS:
                _assert_bitwise_equal(getattr(fast, item), getattr(numpy_path, item), item)
            assert not np.all(np.isfinite([fast.du_dt, fast.d2u_dt2, fast.d3u_dt3]))


def _lemniscate_parameters() -> list[float]:
    """Dense u over [-0.1, 1.1], the crossing, the ends with neighbours, signed zeros."""
    dense = np.linspace(-0.1, 1.1, 3001)
    special = _neighbours([0.0, 0.125, 0.25, 0.5, 0.75, 1.0])
    return np.concatenate((dense, special, [-0.0, 5e-324, -5e-324, 1e300, -1e300])).tolist()


LEMNISCATES = [ExactLemniscate(0.42, 0.715, 0.1), ExactLemniscate(-1.3, 2.2, 0.037),
               ExactLemniscate(0.0, 0.0, 1.0)]


@pytest.mark.parametrize('curve', LEMNISCATES, ids=['paper', 'offset', 'unit'])
def test_float_lemniscate_equals_the_numpy_path_bit_for_bit(curve):
    """derivatives(float u, k) == derivatives(0-d array u, k) for k = 0..3, bit for bit."""
    for u in _lemniscate_parameters():
        for order in range(4):
            fast = curve.derivatives(u, order)
            _assert_bitwise_equal(fast, curve.derivatives(np.asarray(u), order),
                                  f'u={u!r} order {order}')
            assert fast.dtype == np.float64 and fast.shape == (order + 1, 3)
    for u in (math.nan, math.inf, -math.inf):
        _assert_bitwise_equal(curve.derivatives(u, 3), curve.derivatives(np.asarray(u), 3),
                              f'u={u!r}')


@pytest.mark.parametrize('curve', LEMNISCATES, ids=['paper', 'offset', 'unit'])
def test_float_lemniscate_agrees_with_an_array_of_parameters(curve):
    """
    One float u at a time against one array: r bit for bit, r^(k) to 3 k + 2 ulp of its scale.

    Only the powers differ: on arrays D ** 2 is D * D and D ** 3, D ** 4 numpy's power loop;
    on numpy scalars (the float path's reference) each is libm's pow, within 1 ulp of each
    other. g_k = d^k (1 / D) has k of them, and each of the 2 k + 2 roundings after them (the
    products and sums of Leibniz's rule, at most the order's magnitude) may then round the
    other way: at most 3 k + 2 ulp of max |r^(k)|. Measured on 300k random u: 2, 3, 4 ulp.
    """
    u = np.array(_lemniscate_parameters())
    vector = curve.derivatives(u, 3)
    scalar = np.stack([curve.derivatives(x, 3) for x in u.tolist()], axis=1)
    np.testing.assert_array_equal(_bits(scalar[0]), _bits(vector[0]))
    scale = np.max(np.linalg.norm(vector, axis=2), axis=1)
    for k in (1, 2, 3):
        bound = (3 * k + 2) * np.spacing(scale[k])
        assert np.max(np.abs(scalar[k] - vector[k])) <= bound, k
