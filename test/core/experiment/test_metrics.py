"""Tests of core.metrics: Eq. 37 against analytic integrals, tables, RunRecord and its files."""

import json
import math

import numpy as np
import pytest

from sr4c_contour.core.experiment.error_table import (
    compute_error_table, ErrorTable, ROW_CONTOUR_COMMANDED, ROW_CONTOUR_ESTIMATE,
    ROW_CONTOUR_EXACT, ROW_ESTIMATE_ERROR, ROW_NAMES, ROW_PATH_FIT, ROW_TRACKING_Y,
    ROW_TRACKING_Z)
from sr4c_contour.core.experiment.metrics import max_abs, MetricsError, rms_time_integral
from sr4c_contour.core.experiment.paper_tables import (
    PAPER_ROW_CONTOUR, PAPER_TABLE_3_NURBS, PAPER_TABLE_4_QUINTIC, paper_table_for)
from sr4c_contour.core.experiment.run_record import RecordError, RunRecord


def _trapezoid_bound(t: np.ndarray, f2_max: float) -> float:
    """
    Return the trapezoidal-rule error bound sum_i h_i^3 max|f''| / 12 on an integral.

    :param t: the grid.
    :param f2_max: bound on |f''| over the interval.
    :return: the bound.
    """
    return float(np.sum(np.diff(t) ** 3)) * f2_max / 12.0


def _rms_tolerance(t: np.ndarray, f2_max: float, rms_exact: float) -> float:
    """
    Turn the integral bound into a bound on the RMS.

    |sqrt(I/T) - sqrt(I0/T)| = |I - I0| / (T (sqrt(I/T) + sqrt(I0/T))) <= |I - I0| / (T r0);
    1e-12 absorbs summation round-off (K <= 1e4 terms of order 1).

    :param t: the grid.
    :param f2_max: bound on |f''| of the squared signal.
    :param rms_exact: the analytic RMS r0.
    :return: the tolerance on the RMS.
    """
    return _trapezoid_bound(t, f2_max) / ((t[-1] - t[0]) * rms_exact) + 1e-12


def _grids(t0: float, duration: float) -> dict[str, np.ndarray]:
    """
    Return a uniform, a quadratically clustered and a random grid on [t0, t0 + duration].

    :param t0: start time in s.
    :param duration: length in s.
    :return: name -> strictly increasing grid including both ends.
    """
    s = np.linspace(0.0, 1.0, 201)
    rng = np.random.default_rng(7)
    random = np.sort(np.concatenate(([0.0, 1.0], rng.uniform(0.0, 1.0, 300))))
    return {'uniform': t0 + duration * s, 'clustered': t0 + duration * s ** 2,
            'random': t0 + duration * random}


@pytest.mark.parametrize('grid_name', ['uniform', 'clustered', 'random'])
def test_rms_of_sine_over_a_full_period_is_one_over_sqrt2(grid_name):
    """Integral of sin^2 over a period is T/2; f = sin^2(w t) has |f''| <= 2 w^2."""
    period = 0.8
    t = _grids(3.0, period)[grid_name]
    omega = 2.0 * math.pi / period
    amplitude = 2.5
    values = amplitude * np.sin(omega * (t - 3.0))
    rms = rms_time_integral(t, values)
    tol = _rms_tolerance(t, 2.0 * omega ** 2 * amplitude ** 2, amplitude / math.sqrt(2.0))
    assert abs(rms - amplitude / math.sqrt(2.0)) <= tol
    if grid_name == 'clustered':
        # The grid is uneven enough that a plain sample RMS misses by more than the bound:
        # the test distinguishes a time integral from a sample mean.
        naive = math.sqrt(float(np.mean(values ** 2)))
        assert abs(naive - amplitude / math.sqrt(2.0)) > 10.0 * tol


@pytest.mark.parametrize('grid_name', ['uniform', 'clustered', 'random'])
def test_rms_of_linear_ramp_is_amplitude_over_sqrt3(grid_name):
    """Ramp v = A (t - t0) / T: int v^2 = A^2 T / 3, and f'' = 2 A^2 / T^2 is constant."""
    duration = 2.0
    t = _grids(-1.0, duration)[grid_name]
    amplitude = 4.0
    values = amplitude * (t + 1.0) / duration
    rms = rms_time_integral(t, values)
    f2 = 2.0 * amplitude ** 2 / duration ** 2
    assert abs(rms - amplitude / math.sqrt(3.0)) <= _rms_tolerance(
        t, f2, amplitude / math.sqrt(3.0))
    # For a quadratic integrand the trapezoidal error is exactly sum h^3 f'' / 12; this second
    # oracle pins the implementation down to round-off (relative 1e-12).
    integral = amplitude ** 2 * duration / 3.0 + _trapezoid_bound(t, f2)
    assert rms ** 2 * duration == pytest.approx(integral, rel=1e-12)


def test_rms_of_vector_uses_the_euclidean_norm():
    """(sin, cos) has unit norm everywhere, so the RMS is 1 up to round-off on any grid."""
    t = _grids(0.0, 1.3)['random']
    values = np.column_stack((np.sin(5.0 * t), np.cos(5.0 * t)))
    assert rms_time_integral(t, values) == pytest.approx(1.0, abs=1e-12)


def test_rms_of_constant_is_exact_and_scales_linearly():
    """A constant c has RMS |c|; RMS is homogeneous of degree 1."""
    t = _grids(0.0, 1.0)['clustered']
    assert rms_time_integral(t, np.full(t.size, -3.0)) == pytest.approx(3.0, rel=1e-14)
    values = np.sin(t) + t
    assert rms_time_integral(t, 7.0 * values) == pytest.approx(
        7.0 * rms_time_integral(t, values), rel=1e-14)


@pytest.mark.parametrize('t, values, match', [
    ([0.0], [1.0], 'K >= 2'),
    ([0.0, 1.0, 1.0], [1.0, 2.0, 3.0], 'increase strictly'),
    ([0.0, 2.0, 1.0], [1.0, 2.0, 3.0], 'increase strictly'),
    ([0.0, 1.0], [1.0, 2.0, 3.0], 'values must have shape'),
    ([0.0, 1.0], [1.0, float('nan')], 'finite'),
    ([0.0, float('inf')], [1.0, 2.0], 'finite'),
    ([0.0, 1.0], np.zeros((2, 2, 2)), 'values must have shape'),
])
def test_rms_rejects_bad_input(t, values, match):
    """Bad grids and values raise MetricsError naming the problem."""
    with pytest.raises(MetricsError, match=match):
        rms_time_integral(t, values)


def test_max_abs_scalars_and_vectors():
    """max_abs takes |v| for 1-D input and the row norm for 2-D input."""
    assert max_abs([1.0, -4.5, 3.0]) == 4.5
    assert max_abs([[3.0, -4.0], [1.0, 1.0]]) == pytest.approx(5.0, rel=1e-15)
    with pytest.raises(MetricsError, match='K >= 1'):
        max_abs([])
    with pytest.raises(MetricsError, match='finite'):
        max_abs([1.0, float('nan')])


# A synthetic run with known errors: uniform 1 kHz grid over two seconds.
T_S = np.linspace(0.0, 2.0, 2001)
AMP_Y_M = 20e-6
AMP_Z_M = 10e-6
CONTOUR_M = 3e-6
EXACT_RAMP_M = 30e-6
DELTA_M = 1e-6


def _make_record(**overrides) -> RunRecord:
    """
    Build the synthetic record, with fields replaced by ``overrides``.

    :param overrides: RunRecord fields to replace.
    :return: the record.
    """
    t = T_S
    x_desired = np.column_stack((np.full(t.size, 0.42), 0.1 * np.cos(t), 0.715 + 0.05 * t))
    offset = np.column_stack((np.zeros(t.size), AMP_Y_M * np.sin(2.0 * math.pi * t),
                              AMP_Z_M * np.sin(4.0 * math.pi * t)))
    fields = dict(
        label='synthetic', path_name='nurbs', controller_name='ccc_local', plant_name='ideal',
        t_s=t, x_desired_m=x_desired, x_actual_m=x_desired + offset, u_desired=t / 2.0,
        contour_error_commanded_m=np.full(t.size, CONTOUR_M),
        contour_error_exact_m=EXACT_RAMP_M * t / 2.0,
        contour_estimate_m=CONTOUR_M + DELTA_M * np.sin(2.0 * math.pi * t),
        eps_local_m=np.zeros((t.size, 3)), tau_nm=np.ones((t.size, 6)),
        metadata={'feed_mm_s': 50.0, 'gains': {'k_b': 1.0}})
    fields.update(overrides)
    return RunRecord(**fields)


def test_error_table_matches_analytic_values():
    """Max and RMS of sines, a constant and a ramp, in um, with trapezoidal bounds."""
    table = compute_error_table(_make_record())
    # every row but the fit error, which only a path fitted through points has
    assert table.row_names == tuple(name for name in ROW_NAMES if name != ROW_PATH_FIT)
    h = T_S[1] - T_S[0]
    duration = T_S[-1] - T_S[0]

    def tol(f2_max_m2: float, rms_m: float) -> float:
        # RMS bound in um from the integral bound duration * h^2 * max|f''| / 12.
        return duration * h ** 2 * f2_max_m2 / 12.0 / (duration * rms_m) * 1e6 + 1e-9

    w = 2.0 * math.pi
    # Tracking errors are differences of positions ~0.7 m: a few ulps (1.1e-16 m each) of
    # round-off, so 1e-9 um absolute.
    y = table.row(ROW_TRACKING_Y)
    # The grid hits the peaks of sin(2 pi t) and sin(4 pi t) (t = 0.25, 0.125 s) exactly.
    assert y.max_um == pytest.approx(20.0, abs=1e-9)
    assert abs(y.rms_um - 20.0 / math.sqrt(2.0)) <= tol(
        2 * w ** 2 * AMP_Y_M ** 2, AMP_Y_M / 2 ** .5)
    z = table.row(ROW_TRACKING_Z)
    assert z.max_um == pytest.approx(10.0, abs=1e-9)
    assert abs(z.rms_um - 10.0 / math.sqrt(2.0)) <= tol(
        2 * (2 * w) ** 2 * AMP_Z_M ** 2, AMP_Z_M / 2 ** .5)
    commanded = table.row(ROW_CONTOUR_COMMANDED)
    assert (commanded.max_um, commanded.rms_um) == pytest.approx((3.0, 3.0), rel=1e-12)
    exact = table.row(ROW_CONTOUR_EXACT)
    assert exact.max_um == pytest.approx(30.0, rel=1e-12)
    assert abs(exact.rms_um - 30.0 / math.sqrt(3.0)) <= tol(
        2 * EXACT_RAMP_M ** 2 / duration ** 2, EXACT_RAMP_M / 3 ** .5)
    estimate = table.row(ROW_CONTOUR_ESTIMATE)
    assert estimate.max_um == pytest.approx(4.0, rel=1e-12)
    # (c + d sin)^2 = c^2 + 2 c d sin + d^2 sin^2: mean over whole periods c^2 + d^2 / 2;
    # |f''| <= 2 c d w^2 + 2 d^2 w^2.
    rms_est = math.sqrt(CONTOUR_M ** 2 + DELTA_M ** 2 / 2)
    assert abs(estimate.rms_um - rms_est * 1e6) <= tol(
        2 * CONTOUR_M * DELTA_M * w ** 2 + 2 * DELTA_M ** 2 * w ** 2, rms_est)
    difference = table.row(ROW_ESTIMATE_ERROR)
    assert difference.max_um == pytest.approx(1.0, rel=1e-9)
    assert abs(difference.rms_um - 1.0 / math.sqrt(2.0)) <= tol(
        2 * w ** 2 * DELTA_M ** 2, DELTA_M / 2 ** .5) + 1e-9
    assert (table.t_from_s, table.t_start_s, table.t_end_s, table.n_samples) == (
        0.0, 0.0, 2.0, 2001)
    assert (table.label, table.path_name, table.controller_name, table.plant_name) == (
        'synthetic', 'nurbs', 'ccc_local', 'ideal')


def test_error_table_skips_the_settling_window():
    """A 1 mm transient before t = 0.25 s is excluded with t_from_s = 0.5 and reported."""
    record = _make_record()
    transient = record.x_actual_m.copy()
    transient[T_S < 0.25, 1] += 1e-3
    record = _make_record(x_actual_m=transient)
    assert compute_error_table(record).row(ROW_TRACKING_Y).max_um > 1000.0
    table = compute_error_table(record, t_from_s=0.5)
    assert table.row(ROW_TRACKING_Y).max_um == pytest.approx(20.0, abs=1e-9)
    assert table.t_from_s == 0.5
    assert table.t_start_s >= 0.5 and table.t_start_s - 0.5 < 1.5e-3
    assert table.n_samples == int(np.count_nonzero(T_S >= 0.5))
    with pytest.raises(MetricsError, match='leaves 1 sample') as info:
        compute_error_table(record, t_from_s=2.0)
    # numbers written plainly (issue 9 bug 8), not as numpy reprs
    assert f't from {float(T_S[0])!r} to {float(T_S[-1])!r} s' in str(info.value)
    assert 'np.float64' not in str(info.value)
    with pytest.raises(MetricsError, match='finite, got nan'):
        compute_error_table(record, t_from_s=np.float64('nan'))


def test_error_table_without_exact_lemniscate_omits_the_row():
    """contour_error_exact_m = None drops that row; asking for it raises KeyError."""
    table = compute_error_table(_make_record(contour_error_exact_m=None))
    assert ROW_CONTOUR_EXACT not in table.row_names
    assert len(table.rows) == len(ROW_NAMES) - 2  # neither the exact row nor the fit row
    with pytest.raises(KeyError, match='exact lemniscate'):
        table.row(ROW_CONTOUR_EXACT)


def test_error_table_dict_round_trip():
    """to_dict survives JSON and from_dict rebuilds an equal table."""
    table = compute_error_table(_make_record(), t_from_s=0.1)
    again = ErrorTable.from_dict(json.loads(json.dumps(table.to_dict(), allow_nan=False)))
    assert again == table
    with pytest.raises(MetricsError, match='rows'):
        ErrorTable.from_dict({k: v for k, v in table.to_dict().items() if k != 'rows'})


def test_tracking_error_sign_is_actual_minus_desired():
    """tracking_error_m = x_actual - x_desired."""
    record = _make_record()
    np.testing.assert_array_equal(record.tracking_error_m,
                                  record.x_actual_m - record.x_desired_m)
    k = 250  # sin(2 pi 0.25) = 1: actual is +20 um in y
    assert record.tracking_error_m[k, 1] == pytest.approx(AMP_Y_M, rel=1e-12)


@pytest.mark.parametrize('overrides, match', [
    ({'label': ''}, "'label' must not be empty"),
    ({'path_name': 3}, "'path_name' must be a str"),
    ({'t_s': T_S[:1]}, "'t_s' must have shape"),
    ({'t_s': T_S[::-1].copy()}, "'t_s' must increase strictly"),
    ({'x_desired_m': np.zeros((T_S.size, 2))}, "'x_desired_m' has shape"),
    ({'x_actual_m': np.zeros((T_S.size - 1, 3))}, "'x_actual_m' has shape"),
    ({'u_desired': np.zeros(T_S.size + 1)}, "'u_desired' has shape"),
    ({'contour_error_commanded_m': None}, "'contour_error_commanded_m' is required"),
    ({'contour_estimate_m': np.full(T_S.size, np.nan)}, "'contour_estimate_m' must be finite"),
    ({'contour_error_exact_m': np.full(T_S.size, 'a')}, "'contour_error_exact_m' must be numer"),
    ({'eps_local_m': np.zeros((T_S.size, 2))}, "'eps_local_m' has shape"),
    ({'tau_nm': np.zeros((T_S.size, 3))}, "'tau_nm' has shape"),
    ({'metadata': {'f': object()}}, "'metadata' is not JSON-serialisable"),
    ({'metadata': {'f': float('inf')}}, "'metadata' is not JSON-serialisable"),
    ({'metadata': [1, 2]}, "'metadata' must be a mapping"),
])
def test_record_validation_names_the_field(overrides, match):
    """Each invalid field raises RecordError (a ValueError) naming it."""
    with pytest.raises(RecordError, match=match):
        _make_record(**overrides)
    assert issubclass(RecordError, ValueError)


def test_record_arrays_are_read_only_copies():
    """The record copies its inputs and freezes them."""
    x_actual = _make_record().x_actual_m.copy()
    record = _make_record(x_actual_m=x_actual)
    x_actual[0, 0] = 99.0
    assert record.x_actual_m[0, 0] == pytest.approx(0.42)
    with pytest.raises(ValueError):
        record.t_s[0] = 1.0


def _assert_records_equal(a: RunRecord, b: RunRecord) -> None:
    """
    Assert field-by-field equality of two records.

    :param a: first record.
    :param b: second record.
    """
    for name in ('label', 'path_name', 'controller_name', 'plant_name', 'metadata'):
        assert getattr(a, name) == getattr(b, name), name
    for name in ('t_s', 'x_desired_m', 'x_actual_m', 'u_desired', 'contour_error_commanded_m',
                 'contour_error_exact_m', 'contour_estimate_m', 'eps_local_m', 'tau_nm'):
        left, right = getattr(a, name), getattr(b, name)
        if left is None or right is None:
            assert left is None and right is None, name
        else:
            np.testing.assert_array_equal(left, right, err_msg=name)


@pytest.mark.parametrize('optional', [True, False])
def test_npz_round_trip(tmp_path, optional):
    """to_npz / from_npz reproduce every field bit for bit, with and without optional ones."""
    extra = {} if optional else {'contour_error_exact_m': None, 'eps_local_m': None,
                                 'tau_nm': None}
    record = _make_record(metadata={'feed_mm_s': np.float64(50.0), 'n': np.int64(3),
                                    'gains': {'k_b': [1.0, 2.0]}, 'name': 'x'}, **extra)
    path = record.to_npz(tmp_path / 'run.record')
    assert path == tmp_path / 'run.record' and path.stat().st_size > 0
    again = RunRecord.from_npz(path)
    assert again.metadata == {'feed_mm_s': 50.0, 'n': 3, 'gains': {'k_b': [1.0, 2.0]},
                              'name': 'x'}
    _assert_records_equal(RunRecord(**{**record.__dict__, 'metadata': again.metadata}), again)


def test_npz_rejects_foreign_and_incomplete_files(tmp_path):
    """A missing required field or a foreign file raises RecordError."""
    record = _make_record()
    record.to_npz(tmp_path / 'ok.npz')
    with np.load(tmp_path / 'ok.npz') as data:
        arrays = {k: data[k] for k in data.files if k != 'x_actual_m'}
    np.savez(tmp_path / 'missing.npz', **arrays)
    with pytest.raises(RecordError, match="'x_actual_m' is missing"):
        RunRecord.from_npz(tmp_path / 'missing.npz')
    np.savez(tmp_path / 'foreign.npz', t=T_S)
    with pytest.raises(RecordError, match='format is None'):
        RunRecord.from_npz(tmp_path / 'foreign.npz')


def test_paper_constants_and_table_choice():
    """The published values (Tables 3 and 4) and the path-name mapping."""
    assert [(r.name, r.max_um, r.rms_um) for r in PAPER_TABLE_3_NURBS.rows] == [
        (ROW_TRACKING_Y, 27.792, 4.721), (ROW_TRACKING_Z, 24.231, 3.134),
        (PAPER_ROW_CONTOUR, 9.922, 1.536)]
    assert [(r.name, r.max_um, r.rms_um) for r in PAPER_TABLE_4_QUINTIC.rows] == [
        (ROW_TRACKING_Y, 142.72, 76.03), (ROW_TRACKING_Z, 117.13, 53.14),
        (PAPER_ROW_CONTOUR, 39.72, 24.06)]
    assert paper_table_for('NURBS_lemniscate') is PAPER_TABLE_3_NURBS
    assert paper_table_for('quintic_rest_to_rest') is PAPER_TABLE_4_QUINTIC
    assert paper_table_for('polynomial5') is PAPER_TABLE_4_QUINTIC
    assert paper_table_for('circle') is None
