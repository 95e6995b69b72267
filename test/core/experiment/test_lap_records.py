"""Per-lap metrics: laps found from the path parameter, each lap's max and RMS."""

import math

import numpy as np
import pytest
from sr4c_contour.core.experiment.lap_records import (
    format_lap_rows, lap_rows, lap_starts, split_laps)
from sr4c_contour.core.experiment.run_record import RunRecord

H = 1e-3
N = 500                       # samples per lap


def _record(laps: int, amplitudes: list[float]) -> RunRecord:
    """Laps of u = 0 -> 1 with a contour error sin(2 pi k / N) * amplitude of that lap."""
    k = np.arange(laps * N + 20)                # 20 settle samples at the end, u held at 1
    u = np.minimum((k % N) / (N - 1), 1.0)
    u[laps * N:] = 1.0
    lap = np.minimum(k // N, laps - 1)
    error = np.abs(np.sin(2 * math.pi * k / N)) * np.asarray(amplitudes)[lap]
    x = np.zeros((k.size, 3))
    return RunRecord('run', 'nurbs', 'local_frame_ccc', 'realistic', t_s=k * H,
                     x_desired_m=x, x_actual_m=x + error[:, None] * [0, 1, 0], u_desired=u,
                     contour_error_commanded_m=error, contour_error_exact_m=2 * error,
                     contour_estimate_m=error, metadata={'config': {}})


def test_laps_are_cut_where_the_path_parameter_starts_again():
    """The cut points are the first sample of every lap; lap labels are numbered."""
    record = _record(3, [4e-6, 2e-6, 1e-6])
    np.testing.assert_array_equal(lap_starts(record.u_desired), [N, 2 * N])
    laps = split_laps(record)
    assert [lap.label for lap in laps] == ['run_lap01', 'run_lap02', 'run_lap03']
    assert [lap.n_samples for lap in laps] == [N, N, N + 20]
    assert laps[1].t_s[0] == pytest.approx(N * H) and laps[1].metadata['lap'] == 2
    assert split_laps(_record(1, [1e-6]))[0].label == 'run'


def test_each_lap_has_its_own_max_and_rms():
    """|sin| over whole periods: max = amplitude, time RMS = amplitude / sqrt(2) (to 0.5 %)."""
    amplitudes = [4e-6, 2e-6, 1e-6]
    rows = lap_rows(_record(3, amplitudes))
    assert [row.lap for row in rows] == [1, 2, 3]
    for row, amplitude in zip(rows, amplitudes):
        assert row.max_um == pytest.approx(amplitude * 1e6, rel=1e-4)
        assert row.exact_max_um == pytest.approx(2 * row.max_um, rel=1e-12)
    for row, amplitude in zip(rows[:2], amplitudes):
        assert row.rms_um == pytest.approx(amplitude * 1e6 / math.sqrt(2), rel=5e-3)
    # The last lap also holds the 20 settle samples (|sin| small there): its RMS is that of
    # its 520 samples, 0.4 % ... 2 % below amplitude / sqrt(2).
    assert 0.97 < rows[2].rms_um / (amplitudes[2] * 1e6 / math.sqrt(2)) < 0.99
    text = format_lap_rows('run', rows)
    assert text.count('\n') == 4 and '4.000' in text
    assert lap_rows(_record(1, [1e-6])) == []


def test_rows_are_json_safe():
    """A run without an exact curve has NaN there; the JSON mapping says None instead."""
    record = _record(2, [1e-6, 1e-6])
    rows = lap_rows(type(record)(**{**record.__dict__, 'contour_error_exact_m': None}))
    assert math.isnan(rows[0].exact_max_um)
    assert rows[0].to_dict()['exact_max_um'] is None and rows[0].to_dict()['lap'] == 1
