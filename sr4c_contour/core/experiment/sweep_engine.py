"""
Run a sweep's points on Dask distributed, from one machine to a cluster.

Dask rather than a home-made pool, ``multiprocessing``, Ray or a batch array job: the same
client code runs on an embedded :class:`distributed.LocalCluster` (one single-threaded worker
process per core, nothing to start) and on any Dask cluster, started by hand
(``dask scheduler`` / ``dask worker``), on a batch system (dask-jobqueue: Slurm, PBS, SGE, LSF)
or on Kubernetes (dask-kubernetes), where the scheduler re-runs the task of a worker that died
(``distributed.scheduler.allowed-failures`` times, then :class:`distributed.KilledWorker`), and
serves a dashboard. It is a plain PyPI dependency of the scientific Python stack (numpy,
cloudpickle, tornado), with no object store, no extra daemon and no GPU-oriented runtime to
carry, and our tasks are what it does best: independent, seconds long, a few kB in and out.

:func:`run_sweep` validates every point first (:func:`prepare_sweep`, no cluster needed),
checks each distinct path once on the cluster, then submits the points (a bounded window of
them in flight, so a sweep of 10^5 points does not sit in the scheduler's memory) and appends
each record to the table (:mod:`~sr4c_contour.core.experiment.sweep_table`) as it completes.
This is the one core module that imports Dask; the rest of the core never does.
"""

from contextlib import contextmanager
from dataclasses import dataclass
import os
import pathlib
import socket
from typing import Callable, Iterator

from distributed import as_completed, Client, KilledWorker, LocalCluster
from distributed.client import FutureCancelledError
from distributed.comm.core import CommClosedError
from sr4c_contour.core.experiment.sweep_columns import metric_values, Status
from sr4c_contour.core.experiment.sweep_points import (check_point_setup, distinct_setups,
                                                       PointTask, PreparedSweep, run_point)
from sr4c_contour.core.experiment.sweep_spec import SweepError
from sr4c_contour.core.experiment.sweep_table import SweepTable
from sr4c_contour.core.jit import source_stamp

#: Seconds a scheduler address has to answer before the sweep is refused.
CONNECT_TIMEOUT_S = 10.0
#: Points in flight per worker thread (enough to keep every worker busy between two results).
WINDOW_PER_THREAD = 4
MIN_WINDOW = 16
#: The embedded cluster's dashboard port (Dask's usual one; any free one when it is taken).
DASHBOARD_PORT = 8787


@dataclass(frozen=True)
class SweepProgress:
    """
    Where a sweep stands, after each record.

    :param done: points with a record (those found on disk included).
    :param total: points of the sweep.
    :param failures: recorded points whose status is not ok.
    :param elapsed_s: time since this invocation started submitting.
    :param eta_s: time left at this invocation's rate (None before its first record).
    :param dashboard: the Dask dashboard's address, or None.
    """

    done: int
    total: int
    failures: int
    elapsed_s: float
    eta_s: float | None
    dashboard: str | None


@dataclass(frozen=True)
class SweepSummary:
    """What a sweep invocation did."""

    out_dir: pathlib.Path
    total: int
    resumed: int
    ran: int
    failures: int
    elapsed_s: float
    dashboard: str | None


@contextmanager
def connect(scheduler: str | None = None, workers: int | None = None
            ) -> Iterator[Client]:
    """
    Return a client of an existing Dask cluster, or of an embedded local one.

    :param scheduler: ``tcp://host:port`` of a running scheduler, or None for a LocalCluster.
    :param workers: worker processes of the LocalCluster (default: one per core).
    :return: a context manager yielding the client (and closing what it started).
    :raises SweepError: when the scheduler does not answer, or ``workers`` is not >= 1.
    """
    if scheduler is not None:
        try:
            client = Client(scheduler, timeout=CONNECT_TIMEOUT_S)
        except (OSError, TimeoutError, ValueError, TypeError) as error:
            raise SweepError(f'the Dask scheduler {scheduler!r} does not answer within '
                             f'{CONNECT_TIMEOUT_S:g} s: {error}') from error
        try:
            yield client
        finally:
            client.close()
        return
    count = (os.cpu_count() or 1) if workers is None else workers
    if count < 1:
        raise SweepError(f'--workers must be >= 1, got {workers}')
    cluster = LocalCluster(n_workers=count, threads_per_worker=1, processes=True,
                           host='127.0.0.1', dashboard_address=_dashboard_address())
    client = Client(cluster)
    try:
        yield client
    finally:
        client.close()
        cluster.close()


def _dashboard_address() -> str:
    """Return Dask's usual dashboard address, or a free port's when another cluster has it."""
    with socket.socket() as probe:
        try:
            probe.bind(('127.0.0.1', DASHBOARD_PORT))
        except OSError:
            return '127.0.0.1:0'
    return f'127.0.0.1:{DASHBOARD_PORT}'


def dashboard_of(client: Client) -> str | None:
    """
    Return the dashboard address of the client's scheduler, if it serves one.

    :param client: the client.
    :return: the link, or None.
    """
    services = client.scheduler_info().get('services', {})
    return client.dashboard_link if 'dashboard' in services else None


def _check_workers(client: Client) -> None:
    """Refuse workers that run other core sources than this process (other numbers)."""
    here = source_stamp()
    other = {worker: stamp for worker, stamp in client.run(source_stamp).items()
             if stamp != here}
    if other:
        raise SweepError(f'workers run other sr4c_contour core sources than this process '
                         f'({here}): {other}; install the same version on every worker')


def run_sweep(sweep: PreparedSweep, out_dir: 'str | pathlib.Path', *,
              clock: Callable[[], float], client: Client | None = None,
              scheduler: str | None = None, workers: int | None = None, resume: bool = False,
              on_progress: Callable[[SweepProgress], None] | None = None,
              task: Callable[[PointTask], dict] = run_point,
              task_clock: Callable[[], float] | None = None) -> SweepSummary:
    """
    Run the points of a sweep that have no record yet, appending each record as it comes.

    :param sweep: the validated sweep (:func:`~sr4c_contour.core.experiment.sweep_points.
        prepare_sweep`).
    :param out_dir: the sweep directory (``sweep.json``, ``points.csv``).
    :param clock: monotonic clock of this process, s (progress, ETA).
    :param client: a client to use (its cluster is left running); else ``scheduler`` or an
        embedded LocalCluster of ``workers`` processes is connected for this call.
    :param scheduler: address of a running Dask scheduler.
    :param workers: worker processes of the embedded cluster (default one per core).
    :param resume: continue the table of this sweep found in ``out_dir``.
    :param on_progress: called after each record.
    :param task: the function a worker runs per point (default :func:`run_point`).
    :param task_clock: the clock workers time a point with (default ``clock``).
    :return: what was done.
    :raises SweepError: for an output directory holding another sweep's table (or this
        sweep's without ``resume``), a scheduler that does not answer, workers running other
        sources, or a scheduler lost in the middle (resume then continues).
    """
    table = SweepTable.check(out_dir, sweep, resume)
    resumed = len(table.done)
    pending = [p for p in sweep.points if p.index not in table.done]
    if not pending:  # nothing left to run: no cluster needed
        table.start()
        table.finish()
        return SweepSummary(pathlib.Path(out_dir), len(sweep.points), resumed, 0,
                            table.failures(), 0.0, None)
    if client is None:
        with connect(scheduler, workers) as own:
            return run_sweep(sweep, out_dir, clock=clock, client=own, resume=resume,
                             on_progress=on_progress, task=task, task_clock=task_clock)
    _check_workers(client)
    dashboard = dashboard_of(client)
    start = clock()
    tick = task_clock or clock
    prefix = f'sweep-{sweep.digest[:12]}'

    def report() -> None:
        if on_progress is None:
            return
        elapsed, ran = clock() - start, len(table.done) - resumed
        left = len(sweep.points) - len(table.done)
        on_progress(SweepProgress(len(table.done), len(sweep.points), table.failures(),
                                  elapsed, elapsed / ran * left if ran else None, dashboard))

    table.start()
    try:
        report()
        runnable = _check_paths(client, table, pending, tick, prefix, report)
        window = max(MIN_WINDOW, WINDOW_PER_THREAD * sum(client.nthreads().values()))
        queue = iter(runnable)
        futures = as_completed()

        def top_up() -> None:
            while futures.count() < window:
                point = next(queue, None)
                if point is None:
                    return
                futures.add(client.submit(task, PointTask.of(point, tick), pure=False,
                                          key=f'{prefix}-point-{point.index}'))
        top_up()
        by_index = {point.index: point for point in runnable}
        for future in futures:
            point = by_index.pop(int(future.key.rsplit('-', 1)[1]))
            table.append({**point.coordinates, 'seed': point.seed,
                          **_result(future, point.index)})
            future.release()
            report()
            top_up()
    finally:
        table.finish()
    return SweepSummary(pathlib.Path(out_dir), len(sweep.points), resumed,
                        len(table.done) - resumed, table.failures(), clock() - start, dashboard)


def _not_run(index: int, status: str, error: str) -> dict:
    return {'point': index, 'status': status, 'error': error, **metric_values(None)}


def _result(future, index: int) -> dict:
    """Return a finished task's record; a task whose workers kept dying is recorded lost."""
    try:
        return future.result()
    except KilledWorker as error:
        return _not_run(index, Status.LOST.value, f'KilledWorker: {error}')
    except (FutureCancelledError, CommClosedError) as error:
        raise SweepError(f'lost the Dask scheduler in the middle of the sweep ({error}); the '
                         'records so far are on disk: run it again with --resume') from error


def _check_paths(client: Client, table: SweepTable, pending: list, tick, prefix: str,
                 report: Callable[[], None]) -> list:
    """Check each distinct path of the pending points once; record the points it refuses."""
    firsts = distinct_setups(pending)
    futures = {key: client.submit(check_point_setup, PointTask.of(point, tick), pure=False,
                                  key=f'{prefix}-path-{point.index}')
               for key, point in firsts.items()}
    refused = {}
    for key, future in futures.items():
        outcome = _result(future, firsts[key].index)
        future.release()
        if outcome is not None:
            refused[key] = (outcome['status'], outcome['error']) if isinstance(
                outcome, dict) else outcome
    runnable = []
    for point in pending:
        if point.setup_key in refused:
            table.append({**point.coordinates, 'seed': point.seed,
                          **_not_run(point.index, *refused[point.setup_key])})
            report()
        else:
            runnable.append(point)
    return runnable
