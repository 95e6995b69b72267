#!/usr/bin/env python3
"""
The controller ladder: each compensation step on the realistic plant, table and figure.

A script, not a test. It runs the ladder's runs of ``config/paper_experiment.yaml`` offline
(the same code as the node graph; see README, "Results"), prints a Markdown table of
the contour error to the commanded path (max, and RMS by Eq. 37) and draws it against time on
a log scale. Extra rows (``--extra-runs``) come from other runs of the same scenario, e.g.
the learning run.

Usage: ``bench/controller_ladder.py [--out doc/figures/controller_ladder.png]``.
"""

import argparse
import os
import pathlib
import sys

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'

from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
import numpy as np  # noqa: E402

from sr4c_contour.core.experiment.closed_loop import run_closed_loop  # noqa: E402
from sr4c_contour.core.experiment.metrics import (  # noqa: E402
    max_abs, rms_time_integral, UM_PER_M)
from sr4c_contour.core.experiment.scenario import load_scenario  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parent.parent
LADDER = (
    ('nurbs_realistic', "baseline: the paper's law, filtered velocity"),
    ('nurbs_realistic_ff', '+ friction feed-forward (model 20 % low)'),
    ('nurbs_realistic_ff_observer', '+ model-based observer as velocity source'),
    ('nurbs_realistic_compensated', '+ disturbance observer (DOB)'),
    ('nurbs_realistic_identified', 'identified friction model, 50 Hz DOB'),
    ('nurbs_realistic_adaptive', 'friction adaptation online (two laps), model 20 % low'),
    ('nurbs_realistic_kalman', 'identified model, Kalman observer'),
)


def main(argv: list[str] | None = None) -> int:
    """
    Run the ladder, print the table, write the figure.

    :param argv: command line (default: sys.argv[1:]).
    :return: exit code.
    """
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    parser.add_argument('--scenario', default=str(ROOT / 'config' / 'paper_experiment.yaml'))
    parser.add_argument('--out', default=str(ROOT / 'doc' / 'figures' /
                                             'controller_ladder.png'))
    parser.add_argument('--extra-runs', default='',
                        help='comma-separated run names appended to the ladder')
    args = parser.parse_args(argv)
    scenario = load_scenario(args.scenario)
    rows = list(LADDER) + [(name, name) for name in args.extra_runs.split(',') if name]
    figure = Figure(figsize=(10.0, 5.5))
    FigureCanvasAgg(figure)
    axes = figure.add_subplot()
    print('| step | run | max / um | RMS / um |\n|---|---|---:|---:|')
    for name, label in rows:
        record = run_closed_loop(scenario.run(name))
        error = record.contour_error_commanded_m
        peak = max_abs(error) * UM_PER_M
        rms = rms_time_integral(record.t_s, error) * UM_PER_M
        print(f'| {label} | `{name}` | {peak:.3g} | {rms:.3g} |', flush=True)
        axes.semilogy(record.t_s, np.maximum(error * UM_PER_M, 1e-4), linewidth=0.6,
                      label=f'{label}: {peak:.3g} / {rms:.3g} um')
    axes.set_xlabel('time / s')
    axes.set_ylabel('contour error to the commanded path / um')
    axes.set_title('Controller ladder on the realistic plant (NURBS lemniscate, 50 mm/s)',
                   fontsize='medium')
    axes.grid(True, which='both', linewidth=0.3)
    axes.legend(loc='lower right', fontsize='small')
    out = pathlib.Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(out, format='png', dpi=110)
    print(f'figure: {out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
