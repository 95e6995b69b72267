#!/usr/bin/env python3
"""
Run the arms of ``config/arms_experiment.yaml`` offline and say what limits each one.

For each run: the contour error to the commanded path (max and RMS, um, the whole run), and
the evidence of what could limit it: the path's conditioning (smallest singular value and
largest condition number of the TCP Jacobian along the checked path, the smallest joint
margin), the torque used against the arm's effort limits (peak |tau| / limit per joint, steps
in saturation), the peak planned joint speed against the velocity limits, and the plant's
Coulomb friction against the peak command (peak plant Coulomb / peak |tau|)::

    .venv/bin/python bench/arms_offline.py [--scenario FILE] [--runs a,b]
"""

import argparse
import math
import os
import pathlib
import subprocess
import sys
import time

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

import numpy as np  # noqa: E402

from sr4c_contour.core.experiment.closed_loop import run_closed_loop  # noqa: E402
from sr4c_contour.core.experiment.run_setup import build_setup  # noqa: E402
from sr4c_contour.core.experiment.scenario import load_scenario  # noqa: E402

UM = 1e6


def _row(name: str, values) -> str:
    return f'  {name:34s} ' + ' '.join(f'{v:8.3g}' for v in values)


def report(config) -> dict:
    """
    Run one configuration and print its contour error and what limits it.

    :param config: the run.
    :return: the numbers printed.
    """
    start = time.monotonic()
    setup = build_setup(config)
    record = run_closed_loop(config, setup=setup)
    wall = time.monotonic() - start
    arm = config.robot.description
    feasibility = setup.feasibility
    error = record.contour_error_commanded_m
    # the checked path's joint solutions are at FEASIBILITY_SAMPLES equal steps of time
    step_s = setup.time_law.duration_s / (len(feasibility.q) - 1)
    speed = np.max(np.abs(np.diff(feasibility.q, axis=0)), axis=0) / step_s
    tau = np.abs(record.tau_nm)
    effort = np.array(arm.effort_limits_nm)
    numbers = {
        'max_um': float(np.max(error) * UM),
        'rms_um': float(math.sqrt(np.mean(error ** 2)) * UM),
        'min_singular_value': float(np.min(feasibility.min_singular_values)),
        'max_condition_number': float(np.max(feasibility.condition_numbers)),
        'min_joint_margin_deg': float(np.degrees(np.min(feasibility.joint_margins_rad))),
        'peak_tau_over_effort': (np.max(tau, axis=0) / effort).tolist(),
        'peak_speed_over_limit': (speed / np.array(arm.velocity_limits_rad_s)).tolist(),
        'saturated_steps': record.metadata['saturated_steps'],
        'coulomb_over_peak_tau': (np.array(config.plant.coulomb_friction_nm)
                                  / np.max(tau, axis=0)).tolist(),
        'wall_s': wall,
    }
    print(f'== {config.name}: {arm.source} to {arm.tcp_frame!r} ({arm.joint_count} joints), '
          f'plant {config.plant.preset}, {record.n_samples} steps, {wall:.1f} s wall')
    print(f'  contour error to the commanded path: max {numbers["max_um"]:.3f} um, '
          f'RMS {numbers["rms_um"]:.3f} um')
    print(f'  path: smallest singular value {numbers["min_singular_value"]:.3f}, largest '
          f'cond(J) {numbers["max_condition_number"]:.1f}, smallest joint margin '
          f'{numbers["min_joint_margin_deg"]:.1f} deg')
    print(_row('joints', range(1, arm.joint_count + 1)))
    print(_row('peak |tau| / effort limit', numbers['peak_tau_over_effort']))
    print(_row('plant Coulomb / peak |tau|', numbers['coulomb_over_peak_tau']))
    print(_row('peak planned speed / limit', numbers['peak_speed_over_limit']))
    print(f'  steps with a saturated drive: {numbers["saturated_steps"]}')
    return numbers


def main(argv=None) -> int:
    """Run the scenario's runs (or some) and print one report each."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--scenario', default=str(HERE.parent / 'config' /
                                                  'arms_experiment.yaml'))
    parser.add_argument('--runs', default='', help='comma-separated run names (default all)')
    args = parser.parse_args(argv)
    scenario = load_scenario(args.scenario)
    wanted = [name.strip() for name in args.runs.split(',') if name.strip()]
    runs = [scenario.run(name) for name in wanted] if wanted else list(scenario.runs)
    print('load:', subprocess.run(['uptime'], capture_output=True, text=True).stdout.strip())
    for config in runs:
        report(config)
    print('load:', subprocess.run(['uptime'], capture_output=True, text=True).stdout.strip())
    return 0


if __name__ == '__main__':
    sys.exit(main())
