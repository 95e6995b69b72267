#!/usr/bin/env python3
"""
Adaptive against compensated friction feed-forward over a grid of plant frictions.

A script, not a test. For each point of the grid the plant's Coulomb and viscous friction are
the realistic preset's times two factors (independently, ``--factors``, default 0.5 1.0 1.5)
and its noise seed is another one per point; the controller is unchanged (its nominal model
20 % below the *preset*, as in ``nurbs_realistic_compensated``: it knows nothing of the
plant). Both controllers run the same two laps of ``nurbs_realistic_adaptive``
(``config/paper_experiment.yaml``): the compensated one (adaptation off) and the adaptive one.
It prints, per point, the contour error to the commanded path (max / RMS, um) over the whole
run and over the second lap, and the largest of each over the grid.

Usage: ``bench/adaptive_friction_grid.py [--factors 0.5 1.0 1.5] [--laps 2]
[--set KEY=JSON ...] [--figure doc/figures/friction_adaptation_map.png]`` (``--set``
changes a key of the adaptive run, e.g. ``controller.adaptation.settled_observer_hz=50``;
``--figure`` draws the whole run's contour RMS over the grid, compensated beside adaptive).
"""

import argparse
import json
import os
import pathlib
import sys
import time

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from sr4c_contour.core.experiment.closed_loop import run_closed_loop  # noqa: E402
from sr4c_contour.core.experiment.lap_records import split_laps  # noqa: E402
from sr4c_contour.core.experiment.metrics import (  # noqa: E402
    max_abs, rms_time_integral, UM_PER_M)
from sr4c_contour.core.experiment.scenario import load_scenario  # noqa: E402
from sr4c_contour.core.sim.plant_presets import (  # noqa: E402
    REALISTIC_COULOMB_NM, REALISTIC_VISCOUS_NM_S_RAD)


def _errors(record) -> tuple[float, float, float, float]:
    """Return (max, RMS) of the whole run and of its last lap, um."""
    def pair(lap):
        error = lap.contour_error_commanded_m
        return max_abs(error) * UM_PER_M, rms_time_integral(lap.t_s, error) * UM_PER_M
    return pair(record) + pair(split_laps(record)[-1])


def main(argv: list[str] | None = None) -> int:
    """
    Run the grid and print the table.

    :param argv: command line (default: sys.argv[1:]).
    :return: exit code.
    """
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    parser.add_argument('--scenario', default=str(HERE.parent / 'config' /
                                                  'paper_experiment.yaml'))
    parser.add_argument('--run', default='nurbs_realistic_adaptive')
    parser.add_argument('--factors', type=float, nargs='+', default=[0.5, 1.0, 1.5])
    parser.add_argument('--laps', type=int, default=2)
    parser.add_argument('--set', action='append', default=[], metavar='KEY=JSON',
                        help='a key of the adaptive run and its value (JSON)')
    parser.add_argument('--figure', help='write the robustness map (PNG) here')
    args = parser.parse_args(argv)
    changes = {key: json.loads(value) for key, value in
               (item.split('=', 1) for item in args.set)}
    base = load_scenario(args.scenario).run(args.run).with_values({'time_law.laps': args.laps})
    adaptive_changes = changes
    print('| Coulomb x | viscous x | seed | compensated max / RMS | adaptive max / RMS '
          '| adaptive, last lap max / RMS |\n|---:|---:|---:|---|---|---|', flush=True)
    worst = {'compensated': [0.0, 0.0], 'adaptive': [0.0, 0.0], 'last lap': [0.0, 0.0]}
    start = time.perf_counter()
    seed = 100
    maps = {'compensated': {}, 'adaptive': {}}
    for coulomb in args.factors:
        for viscous in args.factors:
            seed += 1
            point = base.with_values({
                'plant.seed': seed,
                'plant.coulomb_friction_nm': [coulomb * x for x in REALISTIC_COULOMB_NM],
                'plant.viscous_friction_nm_s_per_rad': [viscous * x for x in
                                                        REALISTIC_VISCOUS_NM_S_RAD]})
            fixed = _errors(run_closed_loop(point.with_values(
                {'controller.friction_adaptation': False})))
            adapted = _errors(run_closed_loop(point.with_values(adaptive_changes)))
            maps['compensated'][coulomb, viscous] = fixed[1]
            maps['adaptive'][coulomb, viscous] = adapted[1]
            for key, values in (('compensated', fixed[:2]), ('adaptive', adapted[:2]),
                                ('last lap', adapted[2:])):
                worst[key] = [max(a, b) for a, b in zip(worst[key], values)]
            print(f'| {coulomb:g} | {viscous:g} | {seed} | {fixed[0]:.3g} / {fixed[1]:.3g} '
                  f'| {adapted[0]:.3g} / {adapted[1]:.3g} '
                  f'| {adapted[2]:.3g} / {adapted[3]:.3g} |', flush=True)
    print('| worst | | | ' + ' | '.join(f'{worst[k][0]:.3g} / {worst[k][1]:.3g}'
                                        for k in ('compensated', 'adaptive', 'last lap'))
          + ' |')
    print(f'{len(args.factors) ** 2} points in {time.perf_counter() - start:.0f} s',
          file=sys.stderr)
    if args.figure:
        _draw(maps, args.factors, pathlib.Path(args.figure))
    return 0


def _draw(maps: dict, factors: list[float], out: pathlib.Path) -> None:
    """Draw the contour RMS of each controller over the grid, one shared colour scale."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    import numpy as np
    figure = Figure(figsize=(10.0, 4.2))
    FigureCanvasAgg(figure)
    top = max(max(m.values()) for m in maps.values())
    for index, (name, values) in enumerate(maps.items()):
        axes = figure.add_subplot(1, 2, index + 1)
        grid = np.array([[values[c, v] for c in factors] for v in factors])
        image = axes.imshow(grid, origin='lower', cmap='viridis', vmin=0.0, vmax=top)
        for i, v in enumerate(factors):
            for j, c in enumerate(factors):
                axes.text(j, i, f'{grid[i, j]:.2f}', ha='center', va='center', color='w')
        axes.set_xticks(range(len(factors)), [f'{c:g}' for c in factors])
        axes.set_yticks(range(len(factors)), [f'{v:g}' for v in factors])
        axes.set_xlabel('plant Coulomb friction / preset')
        axes.set_ylabel('plant viscous friction / preset')
        axes.set_title(f'{name}: contour RMS / um (target 1.5)', fontsize='medium')
    figure.colorbar(image, ax=figure.axes, shrink=0.8)
    out.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(out, format='png', dpi=110)
    print(f'figure: {out}', file=sys.stderr)


if __name__ == '__main__':
    raise SystemExit(main())
