"""A sweep's point task in process: the same numbers as the experiment's own path."""

import math
import pathlib
import time

from sr4c_contour.core.experiment import sweep_points
from sr4c_contour.core.experiment.closed_loop import run_closed_loop
from sr4c_contour.core.experiment.error_table import compute_error_table, ROW_CONTOUR_COMMANDED
from sr4c_contour.core.experiment.run_setup import build_setup
from sr4c_contour.core.experiment.scenario import make_run_config
from sr4c_contour.core.experiment.sweep_columns import Status
from sr4c_contour.core.experiment.sweep_points import (check_point_setup, PointTask,
                                                       prepare_sweep, run_point,
                                                       SETUP_KEY_PREFIXES, SETUP_KEYS_EXACT)
from sr4c_contour.core.experiment.sweep_spec import sweep_from_mapping

ROOT = pathlib.Path(__file__).resolve().parents[3]
SHORT = {'time_law': {'type': 'linear', 'duration_s': 0.3}, 'plant': {'preset': 'realistic'}}


class _RecordingSection:
    """A section of a run configuration that remembers which of its keys were read."""

    def __init__(self, section, read):
        self._section, self._read = section, read

    def __getattr__(self, name):
        value = getattr(self._section, name)
        if name in {f.name for f in self._section.declared()}:
            self._read.add(f'{self._section.prefix}.{name}')
        elif hasattr(value, 'declared'):  # a subsection
            return _RecordingSection(value, self._read)
        return value


class _RecordingConfig:
    """A run configuration whose sections remember which keys were read."""

    def __init__(self, config):
        self._config, self.read = config, set()

    def __getattr__(self, name):
        value = getattr(self._config, name)
        if hasattr(value, 'declared'):
            return _RecordingSection(value, self.read)
        if name in ('control_period_s', 'plant_substeps'):
            self.read.update({'rates.control_hz'} if name == 'control_period_s'
                             else {'rates.control_hz', 'rates.plant_hz'})
        return value


def test_build_setup_reads_only_the_setup_keys():
    """Points that agree on SETUP_KEY_PREFIXES may share a setup: it reads nothing else."""
    for overrides in ({}, {'path': {'type': 'quintic_spline'}},
                      {'time_law': {'type': 'constant_feed'}, 'path': {'a_mm': 20.0}}):
        config = make_run_config('probe', {**SHORT, **overrides})
        recording = _RecordingConfig(config)
        build_setup(recording)
        outside = {key for key in recording.read
                   if not key.startswith(SETUP_KEY_PREFIXES) and key not in SETUP_KEYS_EXACT}
        assert recording.read and not outside, outside


def _sweep(axes):
    return prepare_sweep(sweep_from_mapping({'name': 'p', 'base': {'overrides': SHORT},
                                             'axes': axes}, '/tmp/p.yaml'))


def test_a_point_gives_the_error_table_of_the_same_run_done_directly():
    """run_point, with a setup shared between points, equals run_closed_loop + its table."""
    sweep = _sweep([{'key': 'plant.coulomb_friction_nm', 'scale': True,
                     'values': [0.5, 1.5]}])
    sweep_points._SETUPS.clear()
    records = [run_point(PointTask.of(p, time.perf_counter)) for p in sweep.points]
    assert len(sweep_points._SETUPS) == 1  # the second point reused the first's setup
    for point, record in zip(sweep.points, records):
        config = make_run_config(point.name, point.values)
        run = run_closed_loop(config)
        table = compute_error_table(run, t_from_s=run.t_s[0])
        row = table.row(ROW_CONTOUR_COMMANDED)
        assert record['status'] == Status.OK.value and record['error'] is None
        assert record['contour_commanded_max_um'] == row.max_um
        assert record['contour_commanded_rms_um'] == row.rms_um
        assert record['saturated_steps'] == run.metadata['saturated_steps']
        assert record['wall_time_s'] > 0.0
    # the friction made a difference (the records are not one number twice)
    assert records[0]['contour_commanded_rms_um'] != records[1]['contour_commanded_rms_um']


def test_a_point_that_fails_is_recorded_with_its_error():
    """A run whose plant hits a hard stop is a failed record, not an exception."""
    sweep = prepare_sweep(sweep_from_mapping({
        'name': 'f', 'base': {'scenario': str(ROOT / 'config' / 'paper_experiment.yaml'),
                              'run': 'nurbs_realistic_compensated',
                              'overrides': {'time_law': {'type': 'linear',
                                                         'duration_s': 0.3}}},
        'axes': [{'key': 'plant.seed', 'values': [1]}]}, __file__))
    record = run_point(PointTask.of(sweep.points[0], time.perf_counter))
    assert record['status'] == Status.FAILED.value
    assert record['error'].startswith('PlantError: joint_')
    assert 'beyond its hard stops' in record['error']
    assert math.isnan(record['contour_commanded_rms_um'])


def test_an_infeasible_path_is_found_by_the_path_check():
    """A lemniscate out of reach is refused by the check, with the reason."""
    sweep = _sweep([{'key': 'path.x_mm', 'values': [800.0]},
                    {'key': 'path.a_mm', 'values': [400.0]}])
    outcome = check_point_setup(PointTask.of(sweep.points[0], time.perf_counter))
    assert outcome is not None and outcome[0] == Status.INFEASIBLE.value
    assert outcome[1].startswith('PathInfeasibleError: ')
