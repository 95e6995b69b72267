"""
``experiment sweep SWEEP.yaml``: run a parameter sweep on Dask and draw its map.

Every point of the sweep file (:mod:`sr4c_contour.core.experiment.sweep_spec`) is validated
before any task runs; the points run on an embedded Dask LocalCluster (one worker process per
core, ``--workers N``) or on a running Dask cluster (``--scheduler tcp://host:8786``); each
record is appended to ``OUT/points.csv`` as it completes, so an interrupted sweep continues with
``--resume`` where it stopped. At the end the map (``OUT/map.png``) and the table of the best
points (``OUT/best.txt``) are written (``analyze --sweep OUT`` draws them again).

Exit codes: 0 when the sweep is complete (failed points are data, counted in the table), 2 for
bad input (the sweep file, a point, the output directory, the scheduler), 130 on Ctrl-C (the
records so far are kept: ``--resume``).
"""

import argparse
import pathlib
import sys
import time
from typing import Sequence, TextIO

from sr4c_contour.analysis.sweep_maps import write_sweep_report
from sr4c_contour.core.errors import Sr4cError
from sr4c_contour.core.experiment.sweep_points import distinct_setups, prepare_sweep
from sr4c_contour.core.experiment.sweep_spec import load_sweep

EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130


def _clock_text(seconds: float | None) -> str:
    if seconds is None:
        return '--:--'
    seconds = int(round(seconds))
    hours, rest = divmod(seconds, 3600)
    return (f'{hours}:' if hours else '') + f'{rest // 60:02d}:{rest % 60:02d}'


def progress_line(progress) -> str:
    """
    Return the one-line state of a sweep.

    :param progress: a :class:`~sr4c_contour.core.experiment.sweep_engine.SweepProgress`.
    :return: ``done/total points, failures, elapsed, ETA``.
    """
    return (f'{progress.done}/{progress.total} points, {progress.failures} failed, '
            f'{_clock_text(progress.elapsed_s)} elapsed, ETA {_clock_text(progress.eta_s)}')


def progress_printer(stream: TextIO):
    """
    Return a progress callback: a live line on a terminal, a line per 5 % in a log.

    :param stream: where to write.
    :return: the callback.
    """
    interactive = stream.isatty()
    state = {'step': -1, 'dashboard': False}

    def show(progress) -> None:
        if progress.dashboard and not state['dashboard']:
            stream.write(f'Dask dashboard: {progress.dashboard}\n')
            state['dashboard'] = True
        step = int(20 * progress.done / max(progress.total, 1))
        if not interactive and step == state['step'] and progress.done < progress.total:
            return
        state['step'] = step
        line = progress_line(progress)
        stream.write(f'\r{line}   ' if interactive else line + '\n')
        if interactive and progress.done >= progress.total:
            stream.write('\n')
        stream.flush()
    return show


def main(argv: Sequence[str] | None = None) -> int:
    """
    Run a sweep.

    :param argv: arguments after ``experiment sweep``.
    :return: the exit code.
    """
    parser = argparse.ArgumentParser(
        prog='experiment sweep', description='Run a parameter sweep on Dask and draw its map.')
    parser.add_argument('sweep', help='sweep YAML file (see config/sweeps/)')
    parser.add_argument('--out', help='output directory (default: results/sweeps/NAME)')
    parser.add_argument('--scheduler', help='address of a running Dask scheduler, e.g. '
                        'tcp://host:8786 (default: an embedded LocalCluster)')
    parser.add_argument('--workers', type=int, help='worker processes of the embedded '
                        'cluster (default: one per core)')
    parser.add_argument('--resume', action='store_true', help='continue the table found in '
                        'the output directory (done points are not run again)')
    parser.add_argument('--no-map', action='store_true', help='do not draw the map at the end')
    parser.add_argument('--quiet', action='store_true', help='no progress line')
    args = parser.parse_args(argv)
    stream = sys.stderr
    if args.scheduler is not None and args.workers is not None:
        print('experiment sweep: --workers sizes the embedded cluster; with --scheduler the '
              "cluster's own workers run the points (start more with `dask worker`)",
              file=stream)
        return EXIT_BAD_INPUT
    try:
        spec = load_sweep(args.sweep)
        sweep = prepare_sweep(spec)
        out = pathlib.Path(args.out or pathlib.Path('results') / 'sweeps' / spec.name)
        if not args.quiet:
            print(f'sweep {spec.name} ({args.sweep}): {len(sweep.points)} points, '
                  f'{len(distinct_setups(sweep.points))} distinct path(s), table {out}',
                  file=stream)
        # imported here: Dask is loaded only by the sweep, not by every experiment command
        from sr4c_contour.core.experiment.sweep_engine import run_sweep
        summary = run_sweep(sweep, out, clock=time.monotonic, task_clock=time.perf_counter,
                            scheduler=args.scheduler, workers=args.workers,
                            resume=args.resume,
                            on_progress=None if args.quiet else progress_printer(stream))
    except KeyboardInterrupt:
        print('experiment sweep: interrupted; the records so far are kept, continue with '
              '--resume', file=stream)
        return EXIT_INTERRUPTED
    except (Sr4cError, OSError) as error:
        print(f'experiment sweep: {error}', file=stream)
        return EXIT_BAD_INPUT
    print(f'{summary.ran} point(s) run, {summary.resumed} found done, {summary.failures} '
          f'failed, in {summary.elapsed_s:.1f} s: {out / "points.csv"}')
    if not args.no_map:
        report = write_sweep_report(out)
        print(report.text)
        print('wrote ' + ', '.join(str(path) for path in report.files))
    return 0
