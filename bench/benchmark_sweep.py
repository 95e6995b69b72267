#!/usr/bin/env python3
"""
Sweep engine benchmark: speed-up on 2 workers, per-task overhead, worker memory, projection.

A script, not a test (see bench/README.md). Sections, all from this one invocation:

- ``speedup``: a 20-point sweep of full runs (``nurbs_realistic_compensated``, plant friction
  x0.5..x1.5 on a 5 x 4 grid) on an embedded LocalCluster of 1 worker process and of 2, each
  warmed first (numba's cache loaded and the path's setup built on every worker), alternated
  ``--rounds`` times; the speed-up is the median 1-worker wall time over the median 2-worker
  one, and ``busy`` the share of the workers' time spent in points (what the engine controls:
  on a machine whose cores other processes take, the speed-up drops, ``busy`` does not).
- ``overhead``: per point, the sweep's wall time on 1 worker minus the points' own time on
  the worker (``wall_time_s``: validation, run, error table), i.e. scheduling, serialisation,
  the result's way back and its write; beside it the driver's cost of one record (append,
  fsync) and the scheduler's round trip for a task that does nothing.
- ``memory``: the resident memory of each of 2 workers after each of ``--memory-points``
  short points (0.3 s linear law), its growth fitted per 100 points.
- ``projection``: the 11 x 11 friction map's wall time on 2, 16 and 64 cores from the measured
  per-point time and overheads, and the number of cores at which the scheduler or the
  driver's result writer would become the limit.

Usage: ``.venv/bin/python bench/benchmark_sweep.py [--rounds 2] [--memory-points 400]
[--feed-mm-s 50] [--json OUT]``.
"""

import argparse
import json
import math
import os
import pathlib
import statistics
import subprocess
import sys
import tempfile
import time

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from distributed import Client, LocalCluster  # noqa: E402
import numpy as np  # noqa: E402
import psutil  # noqa: E402
from sr4c_contour.core.experiment.sweep_engine import run_sweep  # noqa: E402
from sr4c_contour.core.experiment.sweep_points import (  # noqa: E402
    PointTask, prepare_sweep, run_point)
from sr4c_contour.core.experiment.sweep_spec import sweep_from_mapping  # noqa: E402
from sr4c_contour.core.experiment.sweep_table import read_table, SweepTable  # noqa: E402

SCENARIO = str(ROOT / 'config' / 'paper_experiment.yaml')
BASE = {'scenario': SCENARIO, 'run': 'nurbs_realistic_compensated'}
FULL = {'name': 'bench20', 'base': BASE, 'axes': [
    {'key': 'plant.coulomb_friction_nm', 'scale': True,
     'range': {'from': 0.5, 'to': 1.5, 'count': 5}},
    {'key': 'plant.viscous_friction_nm_s_per_rad', 'scale': True,
     'range': {'from': 0.5, 'to': 1.5, 'count': 4}}]}
MAP_POINTS = 121


def _uptime() -> str:
    return subprocess.run(['uptime'], capture_output=True, text=True).stdout.strip()


def _cluster(workers: int) -> tuple[LocalCluster, Client]:
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                           host='127.0.0.1', dashboard_address='127.0.0.1:0')
    return cluster, Client(cluster)


def _warm(client: Client, sweep) -> float:
    """Run the sweep's first point on every worker (numba cache, setup); return the time."""
    start = time.perf_counter()
    client.run(run_point, PointTask.of(sweep.points[0], time.perf_counter))
    return time.perf_counter() - start


def speedup(rounds: int, feed_mm_s: float, work: pathlib.Path) -> dict:
    """Time the 20-point sweep on 1 and on 2 workers, alternately."""
    spec = {**FULL, 'base': {**BASE, 'overrides': {'time_law': {'feed_mm_s': feed_mm_s}}}}
    sweep = prepare_sweep(sweep_from_mapping(spec, str(work / 'bench20.yaml')))
    clusters = {n: _cluster(n) for n in (1, 2)}
    result = {'points': len(sweep.points), 'warm_s': {}, 'wall_s': {1: [], 2: []},
              'task_s': {1: [], 2: []}, 'busy': {1: [], 2: []}, 'overhead_per_point_s': []}
    try:
        for n, (_, client) in clusters.items():
            result['warm_s'][n] = _warm(client, sweep)
            print(f'  warm-up of {n} worker(s): {result["warm_s"][n]:.1f} s', flush=True)
        for k in range(rounds):
            for n, (_, client) in clusters.items():
                out = work / f'speed_{n}_{k}'
                start = time.perf_counter()
                run_sweep(sweep, out, clock=time.monotonic, task_clock=time.perf_counter,
                          client=client)
                wall = time.perf_counter() - start
                tasks = [r['wall_time_s'] for r in read_table(out)]
                result['wall_s'][n].append(wall)
                result['task_s'][n].append(statistics.median(tasks))
                # the share of the workers' time spent in points (1.0: never idle)
                result['busy'][n].append(sum(tasks) / (wall * n))
                if n == 1:
                    result['overhead_per_point_s'].append((wall - sum(tasks)) / len(tasks))
                print(f'  round {k}: {n} worker(s) {wall:.1f} s, median point '
                      f'{statistics.median(tasks):.2f} s   ({_uptime()})', flush=True)
    finally:
        for cluster, client in clusters.values():
            client.close()
            cluster.close()
    median = {n: statistics.median(v) for n, v in result['wall_s'].items()}
    result['speedup'] = median[1] / median[2]
    result['point_s'] = statistics.median(result['task_s'][1])
    result['overhead_s'] = statistics.median(result['overhead_per_point_s'])
    result['overhead_fraction'] = result['overhead_s'] / result['point_s']
    return result


def writer_and_scheduler(work: pathlib.Path) -> dict:
    """Time one record's append (with fsync) and a no-op task's round trip."""
    sweep = prepare_sweep(sweep_from_mapping({**FULL, 'name': 'writer'},
                                             str(work / 'w.yaml')))
    table = SweepTable.check(work / 'writer', sweep, resume=False)
    table.start()
    record = {c: 1.2345678901234567 for c in sweep.columns}
    times = []
    for point in sweep.points * 10:
        start = time.perf_counter()
        table.append({**record, 'point': point.index, 'status': 'ok', 'error': None})
        times.append(time.perf_counter() - start)
    table.finish()
    cluster, client = _cluster(1)
    try:
        client.submit(abs, -1, pure=False).result()
        n = 500
        start = time.perf_counter()
        futures = [client.submit(abs, -k, pure=False) for k in range(n)]
        client.gather(futures)
        throughput = n / (time.perf_counter() - start)
        trips = []
        for k in range(50):
            start = time.perf_counter()
            client.submit(abs, -k, pure=False).result()
            trips.append(time.perf_counter() - start)
    finally:
        client.close()
        cluster.close()
    return {'append_s': statistics.median(times), 'append_p90_s': float(np.quantile(times, 0.9)),
            'noop_round_trip_s': statistics.median(trips), 'noop_tasks_per_s': throughput}


def _rss_task(log_dir, task):
    """Run a point, then log this worker's resident memory (bench only)."""
    record = run_point(task)
    rss = psutil.Process().memory_info().rss / 2**20
    with open(pathlib.Path(log_dir) / f'rss-{os.getpid()}.txt', 'a') as handle:
        handle.write(f'{task.index} {rss:.3f}\n')
    return record


def memory(points: int, work: pathlib.Path) -> dict:
    """Resident memory of 2 workers over a sweep of short points."""
    import functools
    import cloudpickle
    cloudpickle.register_pickle_by_value(sys.modules[__name__])
    spec = {'name': 'memory', 'base': {**BASE, 'overrides': {
        'time_law': {'type': 'linear', 'duration_s': 0.3}, 'path': {'a_mm': 20.0},
        'controller': {'disturbance_compensation': False}}},
        'axes': [{'key': 'plant.coulomb_friction_nm', 'scale': True,
                  'range': {'from': 0.5, 'to': 1.5, 'count': points}}]}
    sweep = prepare_sweep(sweep_from_mapping(spec, str(work / 'm.yaml')))
    logs = work / 'rss'
    logs.mkdir()
    cluster, client = _cluster(2)
    try:
        start = time.perf_counter()
        summary = run_sweep(sweep, work / 'memory', clock=time.monotonic,
                            task_clock=time.perf_counter, client=client,
                            task=functools.partial(_rss_task, str(logs)))
        wall = time.perf_counter() - start
    finally:
        client.close()
        cluster.close()
    workers = {}
    for path in sorted(logs.glob('rss-*.txt')):
        samples = np.loadtxt(path, ndmin=2)
        order = np.arange(len(samples))
        slope = np.polyfit(order[len(order) // 10:], samples[len(order) // 10:, 1], 1)[0]
        workers[path.stem] = {'points': len(samples), 'first_mib': float(samples[0, 1]),
                              'after_10pct_mib': float(samples[len(samples) // 10, 1]),
                              'last_mib': float(samples[-1, 1]),
                              'max_mib': float(samples[:, 1].max()),
                              'growth_mib_per_100_points': float(100 * slope)}
    return {'points': points, 'wall_s': wall, 'failures': summary.failures, 'workers': workers}


def projection(point_s: float, overhead_s: float, io: dict, warm_s: float) -> dict:
    """Project the 11 x 11 map's wall time from the measured costs."""
    out = {}
    for cores in (2, 16, 64):
        waves = math.ceil(MAP_POINTS / cores)
        out[cores] = warm_s + waves * (point_s + overhead_s)
    driver_s = io['append_s'] + 1.0 / io['noop_tasks_per_s']
    return {'wall_s': out, 'driver_per_record_s': driver_s,
            'cores_at_writer_limit': point_s / io['append_s'],
            'cores_at_scheduler_limit': point_s * io['noop_tasks_per_s'],
            'cores_at_driver_limit': point_s / driver_s}


def main() -> int:
    """Run the benchmark sections and print their numbers."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--rounds', type=int, default=2)
    parser.add_argument('--memory-points', type=int, default=400)
    parser.add_argument('--feed-mm-s', type=float, default=50.0, help='feed of the speed-up '
                        "sweep's runs (50: the friction map's full runs; 100 halves them)")
    parser.add_argument('--json', help='write the numbers to this file')
    args = parser.parse_args()
    report = {'uptime_start': _uptime(), 'cpu_count': os.cpu_count()}
    print(f'start: {report["uptime_start"]}', flush=True)
    with tempfile.TemporaryDirectory(prefix='bench_sweep_') as tmp:
        work = pathlib.Path(tmp)
        report['feed_mm_s'] = args.feed_mm_s
        report['speedup'] = speedup(args.rounds, args.feed_mm_s, work)
        s = report['speedup']
        print(f"speedup: 1 worker {s['wall_s'][1]} s, 2 workers {s['wall_s'][2]} s -> "
              f"{s['speedup']:.2f}x; point {s['point_s']:.2f} s, engine overhead "
              f"{1e3 * s['overhead_s']:.1f} ms per point ({100 * s['overhead_fraction']:.2f} "
              f"%); warm-up {s['warm_s']}", flush=True)
        report['io'] = writer_and_scheduler(work)
        print(f"io: {report['io']}", flush=True)
        report['memory'] = memory(args.memory_points, work)
        print(f"memory: {json.dumps(report['memory'], indent=1)}", flush=True)
    report['projection'] = projection(s['point_s'], s['overhead_s'], report['io'],
                                      max(s['warm_s'].values()))
    print(f"projection: {json.dumps(report['projection'], indent=1)}")
    report['uptime_end'] = _uptime()
    print(f'end: {report["uptime_end"]}')
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps(report, indent=1, default=str) + '\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())
