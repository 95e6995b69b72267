"""
Sweeps on real Dask LocalClusters of worker processes: bit for bit, resumed, lost workers.

Two clusters start once for this module (one worker, two workers; each worker a process of
its own, as on a real cluster), with ``allowed-failures`` 1 so a task whose worker dies is
retried once and a second death costs one worker restart, not three.
"""

import functools
import os
import pathlib
import shutil
import socket
import sys
import time

import cloudpickle
import dask
from distributed import Client, LocalCluster
import pytest
from sr4c_contour.core.experiment.sweep_columns import MEASURED_COLUMNS, Status
from sr4c_contour.core.experiment.sweep_engine import run_sweep
from sr4c_contour.core.experiment.sweep_points import prepare_sweep, run_point
from sr4c_contour.core.experiment.sweep_spec import sweep_from_mapping, SweepError
from sr4c_contour.core.experiment.sweep_table import read_table, TABLE

# the fault-injecting tasks below travel to the workers by value (no import of this file there)
cloudpickle.register_pickle_by_value(sys.modules[__name__])

SHORT = {'time_law': {'type': 'linear', 'duration_s': 0.3}, 'plant': {'preset': 'realistic'}}
# 12 points: 4 run (two noise seeds each), 2 fail (the plant blows up at 100 Hz), 6 have a
# path out of reach (a = 390 mm: refused by the path check, not run)
SWEEP = {'name': 'engine', 'base': {'overrides': SHORT},
         'axes': [{'key': 'path.a_mm', 'values': [20.0, 390.0]},
                  {'key': 'controller.local_frame_ccc.contour_bandwidth_hz',
                   'values': [10.0, 20.0, 100.0]}],
         'repeats': {'count': 2, 'first': 1}}


def _cluster(workers):
    with dask.config.set({'distributed.scheduler.allowed-failures': 1}):
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               host='127.0.0.1', dashboard_address='127.0.0.1:0')
    return cluster, Client(cluster)


@pytest.fixture(scope='module')
def clients():
    """One client per cluster size, {1: client, 2: client}; closed after the module."""
    made = {n: _cluster(n) for n in (1, 2)}
    yield {n: client for n, (_, client) in made.items()}
    for cluster, client in made.values():
        client.close()
        cluster.close()


@pytest.fixture(scope='module')
def sweep():
    """Return the module's sweep, validated."""
    return prepare_sweep(sweep_from_mapping(SWEEP, '/tmp/engine.yaml'))


@pytest.fixture(scope='module')
def reference(clients, sweep, tmp_path_factory):
    """Run the sweep on one worker and return its directory."""
    out = tmp_path_factory.mktemp('one_worker')
    run_sweep(sweep, out, clock=time.monotonic, client=clients[1])
    return out


def _without_measured(path: pathlib.Path) -> str:
    """Return the table's text without its measured columns (wall time)."""
    lines = path.read_text().splitlines()
    header = lines[0].split(',')
    drop = {header.index(c) for c in MEASURED_COLUMNS}
    assert drop == {len(header) - 1}, 'the measured column is the last one'
    return '\n'.join(line.rsplit(',', 1)[0] for line in lines)


def test_the_sweep_records_every_outcome(reference, sweep):
    """Ran, failed and infeasible points, each with its status and error, none missing."""
    rows = read_table(reference)
    assert [r['point'] for r in rows] == list(range(len(sweep.points)))
    status = {r['point']: r['status'] for r in rows}
    bandwidth = 'controller.local_frame_ccc.contour_bandwidth_hz'
    for row in rows:
        if row['path.a_mm'] == 390.0:
            assert row['status'] == Status.INFEASIBLE.value
            assert row['error'].startswith('PathInfeasibleError: path infeasible')
        elif row[bandwidth] == 100.0:
            assert row['status'] == Status.FAILED.value
            assert row['error'].startswith('PlantError: ') and 'blow-up bound' in row['error']
        else:
            assert row['status'] == Status.OK.value and row['error'] is None
            assert row['contour_commanded_rms_um'] > 0.0 and row['wall_time_s'] > 0.0
    assert list(status.values()).count(Status.OK.value) == 4
    # two noise seeds give two different runs
    ok = [r for r in rows if r['status'] == Status.OK.value and r[bandwidth] == 10.0]
    assert [r['seed'] for r in ok] == [1, 2]
    assert ok[0]['contour_commanded_rms_um'] != ok[1]['contour_commanded_rms_um']


def test_one_worker_and_two_give_the_same_table_bit_for_bit(clients, sweep, reference,
                                                            tmp_path):
    """Two workers finish the points in another order; the finished table is the same."""
    order = []

    def watch(progress):
        lines = (tmp_path / TABLE).read_text().splitlines()
        if progress.done and len(lines) > 1:
            order.append(int(lines[-1].split(',', 1)[0]))
    summary = run_sweep(sweep, tmp_path, clock=time.monotonic, client=clients[2],
                        on_progress=watch)
    assert summary.ran == len(sweep.points) and summary.failures == 8
    assert sorted(order) == list(range(len(sweep.points)))
    assert _without_measured(tmp_path / TABLE) == _without_measured(reference / TABLE)


def test_a_sweep_runs_on_a_scheduler_by_its_address(clients, sweep, reference, tmp_path):
    """--scheduler: the same sweep through the address of a running cluster."""
    address = clients[2].scheduler.address
    run_sweep(sweep, tmp_path, clock=time.monotonic, scheduler=address)
    assert _without_measured(tmp_path / TABLE) == _without_measured(reference / TABLE)


def test_resume_runs_only_the_points_without_a_record(clients, sweep, reference, tmp_path):
    """Rows removed (and one torn) are run again; the others keep their record untouched."""
    shutil.copy(reference / 'sweep.json', tmp_path)
    lines = (reference / TABLE).read_text().splitlines(keepends=True)
    kept = [lines[0]] + [line for line in lines[1:] if line.split(',')[0] not in ('0', '5')]
    torn = lines[3][:25]  # point 2's line cut by a crash
    kept.remove(lines[3])
    (tmp_path / TABLE).write_text(''.join(kept) + torn)
    with pytest.raises(SweepError, match='add --resume'):
        run_sweep(sweep, tmp_path, clock=time.monotonic, client=clients[2])
    summary = run_sweep(sweep, tmp_path, clock=time.monotonic, client=clients[2], resume=True)
    assert (summary.resumed, summary.ran) == (len(sweep.points) - 3, 3)
    assert _without_measured(tmp_path / TABLE) == _without_measured(reference / TABLE)
    after = (tmp_path / TABLE).read_text().splitlines(keepends=True)
    # the wall time of every point not run again is the one on disk before: not recomputed
    assert [line for line in after if line in kept] == kept and after[0] == lines[0]


def _dies_once(marker_dir, task):
    """Kill the worker the first time point 1 runs, then run it."""
    marker = pathlib.Path(marker_dir) / f'{task.index}'
    if task.index == 1 and not marker.exists():
        marker.touch()
        os._exit(3)
    return run_point(task)


def _always_dies(task):
    """Kill the worker every time."""
    os._exit(3)


def test_a_task_whose_worker_dies_is_run_again(clients, sweep, reference, tmp_path):
    """The scheduler re-runs the lost task on a new worker; the table is the reference's."""
    markers = tmp_path / 'markers'
    markers.mkdir()
    out = tmp_path / 'sweep'
    summary = run_sweep(sweep, out, clock=time.monotonic, client=clients[2],
                        task=functools.partial(_dies_once, str(markers)))
    assert (markers / '1').exists(), 'the worker was not killed'
    assert summary.ran == len(sweep.points)
    assert _without_measured(out / TABLE) == _without_measured(reference / TABLE)


def test_a_task_that_kills_every_worker_is_recorded_lost(clients, tmp_path):
    """After allowed-failures re-runs the point is recorded as lost, and the sweep ends."""
    one = prepare_sweep(sweep_from_mapping({**SWEEP, 'name': 'lost', 'repeats': None, 'axes': [
        {'key': 'path.a_mm', 'values': [20.0]}]}, '/tmp/lost.yaml'))
    summary = run_sweep(one, tmp_path, clock=time.monotonic, client=clients[1],
                        task=_always_dies)
    rows = read_table(tmp_path)
    assert summary.failures == 1 and [r['status'] for r in rows] == [Status.LOST.value]
    assert rows[0]['error'].startswith('KilledWorker: ')


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(('127.0.0.1', 0))
        return probe.getsockname()[1]


def test_a_scheduler_that_does_not_answer_is_refused_before_anything_is_written(
        sweep, tmp_path):
    """Nothing listens on the port: refused, naming the address; no directory is made."""
    address = f'tcp://127.0.0.1:{_free_port()}'
    with pytest.raises(SweepError, match=f'the Dask scheduler {address!r} does not answer'):
        run_sweep(sweep, tmp_path / 'out', clock=time.monotonic, scheduler=address)
    assert not (tmp_path / 'out').exists()
