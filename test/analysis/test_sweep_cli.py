"""``experiment sweep`` and ``analyze --sweep``: refusals, one real sweep, the map and the best."""

import csv
import math
import pathlib
import re
import socket

import pytest
from sr4c_contour.analysis import cli as analyze_cli
from sr4c_contour.analysis import experiment_cli
from sr4c_contour.analysis.sweep_maps import map_cells, write_sweep_report
from sr4c_contour.core.experiment.sweep_columns import METRIC_COLUMNS
from sr4c_contour.core.experiment.sweep_points import prepare_sweep
from sr4c_contour.core.experiment.sweep_spec import sweep_from_mapping
from sr4c_contour.core.experiment.sweep_table import read_manifest, read_table, SweepTable
import yaml

SHORT = {'time_law': {'type': 'linear', 'duration_s': 0.3}, 'plant': {'preset': 'realistic'},
         'path': {'a_mm': 20.0}}
GRID = {'name': 'cli', 'base': {'overrides': SHORT},
        'axes': [{'key': 'plant.coulomb_friction_nm', 'scale': True, 'values': [0.5, 1.5]},
                 {'key': 'controller.local_frame_ccc.contour_bandwidth_hz',
                  'values': [10.0, 20.0]}],
        'map': {'target_um': 600.0, 'best': 3}}


def _write(path: pathlib.Path, data) -> pathlib.Path:
    path.write_text(yaml.safe_dump(data) if not isinstance(data, str) else data)
    return path


def _snapshot(directory: pathlib.Path) -> dict:
    return {p.name: p.read_bytes() for p in directory.iterdir()} if directory.exists() else {}


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(('127.0.0.1', 0))
        return probe.getsockname()[1]


@pytest.mark.parametrize(('content', 'message'), [
    ('axes: [\n  - key: {\n', r'is not valid YAML'),
    ({**GRID, 'axes': [{'key': 'path.a_mm', 'values': []}]}, r"'values' is empty"),
    ({**GRID, 'axes': [{'key': 'plant.coulomb_frction_nm', 'values': [0.1]}]},
     r"unknown key 'plant.coulomb_frction_nm'; did you mean plant.coulomb_friction_nm"),
    ({**GRID, 'axes': [{'key': 'path.a_mm', 'values': [20.0, 4000.0]}]},
     r'point 1 \(path.a_mm = 4000.0\).*out of range \[1.0, 400.0\]'),
])
def test_bad_sweep_files_exit_2_with_one_line_and_write_nothing(tmp_path, capsys, content,
                                                                message):
    """Each refusal is one line on stderr naming the problem; the output does not appear."""
    sweep = _write(tmp_path / 'bad.yaml', content)
    out = tmp_path / 'out'
    assert experiment_cli.main(['sweep', str(sweep), '--out', str(out), '--quiet']) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith('experiment sweep: ')
    assert re.search(message, err[0]), err[0]
    assert not out.exists()


def test_a_directory_of_another_sweep_is_refused_and_kept(tmp_path, capsys):
    """The table of another sweep stays byte for byte as it was."""
    out = tmp_path / 'out'
    other = prepare_sweep(sweep_from_mapping({**GRID, 'name': 'other'}, str(tmp_path / 'o')))
    table = SweepTable.check(out, other, resume=False)
    table.start()
    table.finish()
    before = _snapshot(out)
    sweep = _write(tmp_path / 'cli.yaml', GRID)
    for extra in ([], ['--resume']):
        assert experiment_cli.main(['sweep', str(sweep), '--out', str(out), *extra]) == 2
        assert "holds the table of another sweep ('other'" in capsys.readouterr().err
    assert _snapshot(out) == before


def test_a_scheduler_that_does_not_answer_exits_2(tmp_path, capsys):
    """--scheduler at an address nobody listens on: refused before anything is written."""
    sweep = _write(tmp_path / 'cli.yaml', GRID)
    address = f'tcp://127.0.0.1:{_free_port()}'
    out = tmp_path / 'out'
    assert experiment_cli.main(['sweep', str(sweep), '--out', str(out), '--scheduler',
                                address, '--quiet']) == 2
    assert f"the Dask scheduler '{address}' does not answer" in capsys.readouterr().err
    assert not out.exists()


def _csv_rows(path: pathlib.Path) -> list[dict]:
    with open(path, newline='') as handle:
        return list(csv.DictReader(handle))


def test_a_sweep_on_the_embedded_cluster_from_the_command_line(tmp_path, capsys):
    """One worker process: progress, dashboard, table, map and best points; resume is a no-op."""
    sweep = _write(tmp_path / 'cli.yaml', GRID)
    out = tmp_path / 'out'
    assert experiment_cli.main(['sweep', str(sweep), '--out', str(out), '--workers', '1']) == 0
    captured = capsys.readouterr()
    assert 'Dask dashboard: http://127.0.0.1:' in captured.err
    assert '4/4 points, 0 failed, ' in captured.err and ' elapsed, ETA 00:00' in captured.err
    rows = _csv_rows(out / 'points.csv')
    assert [r['point'] for r in rows] == ['0', '1', '2', '3'] and \
        {r['status'] for r in rows} == {'ok'}
    # the best point named is the smallest RMS of the table, read here with the csv module
    best = min(rows, key=lambda r: float(r['contour_commanded_rms_um']))
    assert f"{float(best['contour_commanded_rms_um']):.4g}" in \
        captured.out.split('rank', 1)[1].splitlines()[1]
    assert (out / 'map.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    before = _snapshot(out)
    assert experiment_cli.main(['sweep', str(sweep), '--out', str(out), '--quiet']) == 2
    assert 'already holds 4 of 4 points of this sweep; add --resume' in capsys.readouterr().err
    assert experiment_cli.main(['sweep', str(sweep), '--out', str(out), '--resume',
                                '--no-map', '--quiet']) == 0
    assert '0 point(s) run, 4 found done' in capsys.readouterr().out
    assert _snapshot(out) == before
    assert analyze_cli.main(['--sweep', str(out)]) == 0
    assert 'best 3 of 4 points by contour_commanded_rms_um' in capsys.readouterr().out


def _synthetic(tmp_path, spec, value_of):
    """Write a sweep directory whose metrics are value_of(point), without running anything."""
    sweep = prepare_sweep(sweep_from_mapping(spec, str(tmp_path / 's.yaml')))
    table = SweepTable.check(tmp_path / 'out', sweep, resume=False)
    table.start()
    for point in sweep.points:
        value = value_of(point)
        table.append({'point': point.index, **point.coordinates, 'seed': point.seed,
                      'status': 'ok' if math.isfinite(value) else 'failed',
                      'error': None if math.isfinite(value) else 'PlantError: x',
                      **{c: value for c in METRIC_COLUMNS}, 'wall_time_s': 1.0})
    table.finish()
    return sweep, tmp_path / 'out'


def test_the_map_reduces_repeats_to_their_worst_and_names_the_best(tmp_path):
    """Max over the seeds, failed cells out of the ranking, the target counted."""
    spec = {'name': 'm', 'base': {'overrides': SHORT}, 'repeats': {'count': 3},
            'axes': [{'key': 'controller.local_frame_ccc.contour_bandwidth_hz',
                      'values': [10.0, 20.0, 30.0, 40.0]},
                     {'key': 'controller.observer.bandwidth_hz', 'values': [50.0, 100.0],
                      'group': 'g'}],
            'map': {'target_um': 2.5, 'best': 2}}

    def value(point):
        bandwidth = point.coordinates['controller.local_frame_ccc.contour_bandwidth_hz']
        observer = point.coordinates['controller.observer.bandwidth_hz']
        if (bandwidth, observer) == (40.0, 100.0):
            return math.nan
        return abs(bandwidth - 22.0) / 5.0 + observer / 100.0 + point.seed / 10.0
    sweep, out = _synthetic(tmp_path, spec, value)
    report = write_sweep_report(out)
    expected = {}
    for point in sweep.points:
        key = tuple(point.coordinates.values())
        expected[key] = max(expected.get(key, -math.inf), value(point))
    finite = {k: v for k, v in expected.items() if math.isfinite(v)}
    best_key = min(finite, key=finite.get)
    cells = {c.coordinates: c.value for c in map_cells(read_manifest(out), read_table(out))}
    assert {k: v for k, v in cells.items() if math.isfinite(v)} == finite
    lines = report.text.splitlines()
    assert lines[0] == 'best 2 of 8 points by contour_commanded_rms_um (max over 3 repeat(s))'
    assert lines[1] == (f'target 2.5 um holds at {sum(v <= 2.5 for v in finite.values())} of '
                        '8 points; 1 failed')
    assert lines[3].split() == ['1', f'{best_key[0]:.4g}', f'{best_key[1]:.4g}',
                                *[f'{finite[best_key]:.4g}'] * 3]
    assert (out / 'map.png').exists() and (out / 'best.txt').read_text() == report.text + '\n'


def test_one_axis_draws_lines(tmp_path):
    """A sweep over one key gets a line plot, its best the minimum."""
    spec = {'name': 'l', 'base': {'overrides': SHORT},
            'axes': [{'key': 'controller.observer.bandwidth_hz',
                      'range': {'from': 50.0, 'to': 800.0, 'count': 5, 'spacing': 'log'}}]}
    _, out = _synthetic(tmp_path, spec, lambda p: (
        math.log(p.coordinates['controller.observer.bandwidth_hz'] / 200.0)) ** 2 + 1.0)
    report = write_sweep_report(out)
    assert (out / 'map.png') in report.files
    assert report.text.splitlines()[3].split()[1] == f'{200.0:.4g}'
