"""
``identify_friction``: one lap with the disturbance observer, then Coulomb and viscous friction.

Runs the identification lap of a scenario's run in process
(:func:`sr4c_contour.core.experiment.identification_run.identify_friction`: one lap, observer
velocity, DOB on, friction feed-forward off), or reads a recorded lap from a bag (``--bag``:
the measured ``joint_states`` and the ``joint_effort_command`` of any controller, see
:mod:`sr4c_contour.analysis.bag_lap`), prints each joint's parameters with their standard
errors and writes the friction model file that ``controller.friction_model.file`` loads::

    identify_friction [SCENARIO] --run nurbs_realistic --out identified_friction.yaml
    identify_friction --bag bags/nurbs_realistic --observer-hz 50 --out friction.yaml
"""

import argparse
import pathlib
import sys

from sr4c_contour.analysis.bag_lap import recorded_lap
from sr4c_contour.analysis.bag_reader import BagError
from sr4c_contour.analysis.bag_records import BagRecordError
from sr4c_contour.analysis.experiment_cli import default_scenario_path
from sr4c_contour.core.control.friction import write_friction_model
from sr4c_contour.core.control.identification import format_fits
from sr4c_contour.core.errors import Sr4cError
from sr4c_contour.core.experiment.identification_run import (
    identify_friction, identify_from_measurements)
from sr4c_contour.core.experiment.scenario import load_scenario


def main(argv: 'list[str] | None' = None) -> int:
    """
    Identify the friction of a run's plant and write the model file.

    :param argv: command-line arguments without the program name.
    :return: process exit code (2 for invalid input or a joint that cannot be identified).
    """
    parser = argparse.ArgumentParser(prog='identify_friction',
                                     description=__doc__.split('\n\n')[0])
    parser.add_argument('scenario', nargs='?', help='scenario YAML (default: the installed '
                        'paper_experiment.yaml)')
    parser.add_argument('--run', default='nurbs_realistic', help='run whose path, plant and '
                        'controller drive the lap (default: nurbs_realistic)')
    parser.add_argument('--out', default='identified_friction.yaml',
                        help='friction model file to write')
    parser.add_argument('--observer-hz', type=float, default=None,
                        help="observer pole of the lap, Hz (default: the run's)")
    parser.add_argument('--bag', help='identify on the lap recorded in this bag instead of '
                        'running one (scenario and --run are not used)')
    parser.add_argument('--namespace', default='/', help='namespace the recorded graph ran in '
                        '(with --bag; default /)')
    args = parser.parse_args(argv)
    if args.bag and (args.scenario or args.run != parser.get_default('run')):
        parser.error('--bag identifies on the recorded lap: give no scenario or --run with it')
    scenario_path = pathlib.Path(args.scenario) if args.scenario else default_scenario_path()
    try:
        if args.bag:
            lap = recorded_lap(args.bag, namespace=args.namespace)
            result = identify_from_measurements(lap.config, lap.q_measured_rad, lap.command_nm,
                                                observer_bandwidth_hz=args.observer_hz)
            source = (f'the lap recorded in {args.bag} (run {lap.config.name!r}, steps '
                      f'{lap.first_step}..{lap.first_step + len(lap.q_measured_rad) - 1}, '
                      'its measured positions and commands')
        else:
            run = load_scenario(scenario_path).run(args.run)
            result = identify_friction(run, observer_bandwidth_hz=args.observer_hz)
            source = f'run {args.run!r} of {scenario_path} (one lap, DOB on, no feed-forward'
    except (Sr4cError, BagError, BagRecordError) as error:
        print(f'identify_friction: {error}', file=sys.stderr)
        return 2
    if args.bag:
        for note in lap.notes:
            print(f'note: {note}')
    print(f'friction identified on {source}, observer '
          f'{result.config.controller.observer.bandwidth_hz:g} Hz); value +- standard '
          'error (residuals AR(1)-corrected):')
    print(format_fits(result.fits))
    out = pathlib.Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    write_friction_model(out, result.model())
    print(f'wrote {out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
