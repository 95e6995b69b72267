"""
``experiment``: run a scenario's closed-loop runs in process and write tables, JSON and plots.

This is the offline experiment: the same core objects the ROS nodes wrap, stepped in one
process (see :mod:`sr4c_contour.core.experiment.closed_loop`). Every key is validated before the
first
run starts; an infeasible path is refused with the place and the reason.

``experiment sweep SWEEP.yaml`` runs a parameter sweep on Dask instead
(:mod:`sr4c_contour.analysis.sweep_cli`).

``experiment --emit-ros-params RUN OUT.yaml`` writes the ROS parameter file that configures the
node graph for one run of the scenario (``/**: ros__parameters: {...}``); repeated, it writes
one file per run in one process (the ``graph`` command writes them in its own process).
"""

import argparse
import pathlib
import sys
import time

from sr4c_contour.analysis.results import sample_curve, write_results
from sr4c_contour.core.experiment.closed_loop import run_closed_loop
from sr4c_contour.core.experiment.run_setup import build_setup
from sr4c_contour.core.experiment.scenario import (load_scenario, RUN_SCHEMA, RunConfig,
                                                   ScenarioError)
import yaml

DEFAULT_SCENARIO = 'paper_experiment.yaml'


def default_scenario_path() -> pathlib.Path:
    """
    Return the installed default scenario (source tree or share/sr4c_contour/config).

    :return: path of paper_experiment.yaml.
    """
    source = pathlib.Path(__file__).resolve().parents[2] / 'config' / DEFAULT_SCENARIO
    if source.exists():
        return source
    try:
        from ament_index_python.packages import get_package_share_directory
        return pathlib.Path(get_package_share_directory('sr4c_contour')) / 'config' / \
            DEFAULT_SCENARIO
    except (ImportError, LookupError):
        return source


def ros_parameters(config: RunConfig) -> dict:
    """
    Return the ROS parameter file content that configures every node for one run.

    :param config: the run.
    :return: ``{'/**': {'ros__parameters': {dotted keys: values, 'run_name': name}}}``.
    """
    return {'/**': {'ros__parameters': {**config.values, 'run_name': config.name}}}


def ros_parameters_text(config: RunConfig) -> str:
    """
    Return the ROS parameter file of one run as YAML text, with a header naming its source.

    :param config: the run.
    :return: the file content.
    """
    header = (f'# ROS 2 parameters of run {config.name!r}, written by `experiment '
              f'--emit-ros-params`.\n# Every node loads this file; descriptions, units and '
              f'ranges of each key:\n# `experiment --list-keys` or `ros2 param describe`.\n')
    return header + yaml.safe_dump(ros_parameters(config), sort_keys=False)


def _progress_printer(label: str, stream):
    start = time.monotonic()
    interactive = stream.isatty()
    last = [-1]

    def progress(fraction: float) -> None:
        tenth = int(10 * fraction)
        if not interactive and tenth == last[0]:
            return  # logs get one line per 10 %, terminals a live bar
        last[0] = tenth
        bar = '#' * int(30 * fraction)
        line = (f'  {label:<40s} [{bar:<30s}] {100 * fraction:5.1f} % '
                f'{time.monotonic() - start:6.1f} s')
        stream.write(('\r' + line) if interactive else (line + '\n'))
        if interactive and fraction >= 1.0:
            stream.write('\n')
        stream.flush()
    return progress


def _list_keys() -> str:
    return '\n'.join(f'{key} (default {setting.default!r}): {setting.describe()}'
                     for key, setting in RUN_SCHEMA.items())


def main(argv: list[str] | None = None) -> int:
    """
    Run the offline experiment.

    :param argv: command-line arguments without the program name.
    :return: process exit code (2 for invalid input).
    """
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ['sweep']:
        from sr4c_contour.analysis.sweep_cli import main as sweep_main
        return sweep_main(argv[1:])
    parser = argparse.ArgumentParser(prog='experiment', description=__doc__.split('\n\n')[0])
    parser.add_argument('scenario', nargs='?', help='scenario YAML (default: the installed '
                        f'{DEFAULT_SCENARIO}); or `sweep SWEEP.yaml ...` for a sweep '
                        '(experiment sweep --help)')
    parser.add_argument('--runs', help='comma-separated run names (default: all)')
    parser.add_argument('--out', default='results/offline', help='output directory')
    parser.add_argument('--list-keys', action='store_true', help='print every run key')
    parser.add_argument('--emit-ros-params', nargs=2, metavar=('RUN', 'OUT_YAML'),
                        action='append', help='write the ROS parameter file of one run and '
                        'exit (repeat it for more runs)')
    parser.add_argument('--quiet', action='store_true', help='no progress output')
    args = parser.parse_args(argv)
    if args.list_keys:
        print(_list_keys())
        return 0
    scenario_path = pathlib.Path(args.scenario) if args.scenario else default_scenario_path()
    try:
        scenario = load_scenario(scenario_path)
        if args.emit_ros_params:
            # every run is looked up before the first file is written
            texts = [(pathlib.Path(out_yaml), ros_parameters_text(scenario.run(run_name)))
                     for run_name, out_yaml in args.emit_ros_params]
            for out_yaml, text in texts:
                out_yaml.write_text(text)
            return 0
        runs = scenario.runs if not args.runs else tuple(
            scenario.run(name.strip()) for name in args.runs.split(','))
        # Build (and check the feasibility of) every run before the first one starts.
        setups = [build_setup(run) for run in runs]
    except (ScenarioError, ValueError, OSError) as error:
        print(f'experiment: {error}', file=sys.stderr)
        return 2
    stream = sys.stderr
    if not args.quiet:
        print(f'scenario {scenario.name} ({scenario_path}): {len(runs)} run(s)', file=stream)
        for run, setup in zip(runs, setups):
            for note in setup.notes:  # what a G-code or points path became, where it was placed
                print(f'{run.name}: {note}', file=stream)
    records, commanded = [], {}
    for run, setup in zip(runs, setups):
        progress = None if args.quiet else _progress_printer(run.name, stream)
        records.append(run_closed_loop(run, progress, setup))
        commanded[run.name] = sample_curve(setup.commanded_path)
    exact = next((sample_curve(s.exact_path) for s in setups if s.exact_path is not None),
                 None)
    text, files = write_results(records, args.out, commanded, exact,
                                {'scenario': scenario.name, 'source': str(scenario_path),
                                 'runs': {r.name: r.nested() for r in runs}})
    print(text)
    print(f'\nwrote {files.tables_txt}, {files.results_json}, {len(files.records)} records and '
          f'{len(files.figures)} figures to {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
