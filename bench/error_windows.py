#!/usr/bin/env python3
"""
Where in a run its contour error peaks: the largest error in each time window.

A script, not a test. It runs one run of ``config/paper_experiment.yaml`` offline, optionally
with some keys changed, and prints, per window of time, the largest contour error to the
commanded path and when it happens: e.g. whether an adaptive run's maximum is its start,
before its estimator has had an informative sample.

Usage: ``bench/error_windows.py RUN [--set KEY=JSON ...] [--edges 0 0.5 1 2 ...]``.
"""

import argparse
import json
import os
import pathlib
import sys

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

import numpy as np  # noqa: E402

from sr4c_contour.core.experiment.closed_loop import run_closed_loop  # noqa: E402
from sr4c_contour.core.experiment.metrics import UM_PER_M  # noqa: E402
from sr4c_contour.core.experiment.scenario import load_scenario  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    """
    Run the run and print the windows.

    :param argv: command line (default: sys.argv[1:]).
    :return: exit code.
    """
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    parser.add_argument('run')
    parser.add_argument('--scenario', default=str(HERE.parent / 'config' /
                                                  'paper_experiment.yaml'))
    parser.add_argument('--set', action='append', default=[], metavar='KEY=JSON')
    parser.add_argument('--edges', type=float, nargs='+',
                        default=[0.0, 0.5, 1.0, 2.0, 4.0, 6.0, 8.0, 10.6, 13.0, 1e9])
    args = parser.parse_args(argv)
    run = load_scenario(args.scenario).run(args.run)
    run = run.with_values({key: json.loads(value) for key, value in
                           (item.split('=', 1) for item in args.set)})
    record = run_closed_loop(run)
    error = np.abs(record.contour_error_commanded_m) * UM_PER_M
    t = record.t_s
    for low, high in zip(args.edges[:-1], args.edges[1:]):
        inside = np.flatnonzero((t >= low) & (t < high))
        if inside.size:
            k = inside[np.argmax(error[inside])]
            print(f'[{low:g}, {high:g}) s: max {error[k]:.3g} um at t = {t[k]:.3f} s')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
