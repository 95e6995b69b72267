"""The sweep table on disk: lossless floats, torn lines, and what it refuses to overwrite."""

import csv
import math
import struct

import numpy as np
import pytest
from sr4c_contour.core.experiment.sweep_columns import (format_cell, METRIC_COLUMNS, parse_cell,
                                                        Status)
from sr4c_contour.core.experiment.sweep_points import prepare_sweep
from sr4c_contour.core.experiment.sweep_spec import sweep_from_mapping, SweepError
from sr4c_contour.core.experiment.sweep_table import (MANIFEST, read_table, SweepTable,
                                                      TABLE)


def _sweep(values=(10.0, 20.0, 30.0), name='t'):
    return prepare_sweep(sweep_from_mapping({
        'name': name, 'base': {'overrides': {'time_law': {'type': 'linear', 'duration_s': 0.3}}},
        'axes': [{'key': 'controller.local_frame_ccc.contour_bandwidth_hz',
                  'values': list(values)}]}, '/tmp/t.yaml'))


def _record(point, value):
    return {'point': point.index, **point.coordinates, 'seed': point.seed, 'status': 'ok',
            'error': None, 'saturated_steps': 0, **{c: value for c in METRIC_COLUMNS},
            'wall_time_s': 0.25}


def test_floats_read_back_to_the_same_64_bits():
    """Python's repr round-trips: random bit patterns, subnormals, extremes, -0."""
    rng = np.random.default_rng(5)
    bits = rng.integers(0, 2**63, 20000, dtype=np.uint64)
    values = [v for v in bits.view(np.float64).tolist() if math.isfinite(v)]
    values += [5e-324, 2.2250738585072014e-308, 1.7976931348623157e308, -0.0, 0.1 + 0.2]
    for value in values:
        back = parse_cell(format_cell(value))
        assert struct.pack('<d', back) == struct.pack('<d', value), value
    assert parse_cell(format_cell(math.nan)) is None
    assert parse_cell(format_cell([0.4, 0.05])) == [0.4, 0.05]
    assert format_cell('line one\nline two') == 'line one line two'


def test_records_are_appended_then_rewritten_in_point_order(tmp_path):
    """Whatever order they come in, the finished file lists the points in order."""
    sweep = _sweep()
    table = SweepTable.check(tmp_path, sweep, resume=False)
    table.start()
    for point in reversed(sweep.points):
        table.append(_record(point, 1.0 + point.index))
    with open(tmp_path / TABLE) as handle:
        assert [row['point'] for row in csv.DictReader(handle)] == ['2', '1', '0']
    table.finish()
    rows = read_table(tmp_path)
    assert [r['point'] for r in rows] == [0, 1, 2]
    assert [r['contour_commanded_rms_um'] for r in rows] == [1.0, 2.0, 3.0]
    assert [r['controller.local_frame_ccc.contour_bandwidth_hz'] for r in rows] == \
        [10.0, 20.0, 30.0]


def test_a_torn_last_line_is_dropped_and_the_rest_kept(tmp_path):
    """A crash in the middle of a write leaves a line without its end: it is not a record."""
    sweep = _sweep()
    table = SweepTable.check(tmp_path, sweep, resume=False)
    table.start()
    table.append(_record(sweep.points[0], 1.5))
    table.finish()
    text = (tmp_path / TABLE).read_text()
    (tmp_path / TABLE).write_text(text + '1,20.0,1,ok,,0,3.25')  # torn in the middle
    again = SweepTable.check(tmp_path, sweep, resume=True)
    assert again.done == {0} and again.dropped == 1
    again.start()
    assert (tmp_path / TABLE).read_text() == text
    again.finish()


def test_another_sweeps_directory_is_refused_and_left_as_it_was(tmp_path):
    """A table of another sweep, or of this one without --resume, is never overwritten."""
    first = _sweep()
    table = SweepTable.check(tmp_path, first, resume=False)
    table.start()
    table.append(_record(first.points[0], 2.0))
    table.finish()
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    other = _sweep(values=(10.0, 25.0), name='other')
    with pytest.raises(SweepError, match=r"holds the table of another sweep \('t' from "):
        SweepTable.check(tmp_path, other, resume=True)
    with pytest.raises(SweepError, match=r'already holds 1 of 3 points of this sweep; add '
                       r'--resume'):
        SweepTable.check(tmp_path, first, resume=False)
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before
    # a points.csv without its manifest is not ours to overwrite either
    (tmp_path / MANIFEST).unlink()
    with pytest.raises(SweepError, match=r'without sweep.json; refusing to overwrite'):
        SweepTable.check(tmp_path, first, resume=True)


def test_failures_count_every_status_but_ok(tmp_path):
    """Failed, infeasible and lost points are failures."""
    sweep = _sweep()
    table = SweepTable.check(tmp_path, sweep, resume=False)
    table.start()
    for point, status in zip(sweep.points, (Status.OK, Status.INFEASIBLE, Status.LOST)):
        table.append({**_record(point, 1.0), 'status': status.value})
    table.finish()
    assert table.failures() == 2
