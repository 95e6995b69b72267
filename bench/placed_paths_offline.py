#!/usr/bin/env python3
"""
Run the shipped G-code path and point list offline on the SR4C, placed by the core functions.

Until the typed run configuration has the new keys (``path.type: gcode | points``), this
builds each run's setup the way :func:`~sr4c_contour.core.experiment.run_setup.build_setup`
does, from the core functions alone: the path read (:func:`load_gcode`, or
:func:`load_points` and :func:`fit_points`), placed on the SR4C's plane
(:func:`place_nurbs`, the anchor the centre of its bounding box, at x = 420 mm, z = 715 mm),
written as a path definition and rebuilt from it (:func:`nurbs_to_mapping`,
:func:`path_from_definition`, :func:`load_feed_blocks`: what a bag would hold), its time law
(:class:`BlockFeedTimeLaw` for the G-code's F words, the constant feed of the scenario for the
points), the tool orientation (:func:`tool_rotation`, the scenario's pitch), the whole path
checked (:func:`check_path_feasibility`); then :func:`run_closed_loop` with the controller and
plant of one run of ``config/paper_experiment.yaml`` (default ``nurbs_realistic_compensated``).
Prints the contour error to the commanded path (max and RMS, um) per run::

    .venv/bin/python bench/placed_paths_offline.py [--run NAME] [--gcode FILE | corners]
        [--corner-tolerance-um 20] [--normal-accel-mm-s2 100] [--fit-tolerance-um 5]
"""

import argparse
import dataclasses
import math
import os
import pathlib
import sys
import time

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

import numpy as np  # noqa: E402

from sr4c_contour.core.experiment.closed_loop import run_closed_loop  # noqa: E402
from sr4c_contour.core.experiment.error_table import (compute_error_table,  # noqa: E402
                                                      ROW_CONTOUR_COMMANDED)
from sr4c_contour.core.experiment.run_path import path_from_definition  # noqa: E402
from sr4c_contour.core.experiment.run_setup import RunSetup  # noqa: E402
from sr4c_contour.core.experiment.scenario import load_scenario  # noqa: E402
from sr4c_contour.core.geometry.arc_length import ArcLengthMap  # noqa: E402
from sr4c_contour.core.geometry.block_feed_law import BlockFeedTimeLaw  # noqa: E402
from sr4c_contour.core.geometry.constant_feed_law import ConstantFeedTimeLaw  # noqa: E402
from sr4c_contour.core.geometry.gcode_path import (gcode_path, GcodeOptions,  # noqa: E402
                                                   load_gcode)
from sr4c_contour.core.geometry.path_file import (load_feed_blocks,  # noqa: E402
                                                  nurbs_to_mapping)
from sr4c_contour.core.geometry.placement import (bounding_box_center, place_nurbs,  # noqa: E402
                                                  sr4c_placement, tool_rotation)
from sr4c_contour.core.geometry.plane_normal import plane_normal_of  # noqa: E402
from sr4c_contour.core.geometry.point_fit import fit_points  # noqa: E402
from sr4c_contour.core.geometry.point_list import load_points  # noqa: E402
from sr4c_contour.core.robot.inverse_kinematics import solve_ik  # noqa: E402
from sr4c_contour.core.robot.model import RobotModel  # noqa: E402
from sr4c_contour.core.robot.path_feasibility import check_path_feasibility  # noqa: E402

CONFIG = HERE.parent / 'config'
FEASIBILITY_SAMPLES = 1000
#: ``--gcode corners``: the pocket outline with four sharp right-angle corners instead of its
#: corner arcs (160 mm x 100 mm, the same notch), to measure kept and rounded corners.
CORNERS = '\n'.join((
    'G21 G17 G90',
    'G0 X0 Y-50',
    'G1 X80 F3000',
    'G1 Y50',
    'G1 X30',
    'G3 X20. Y40. I0. J-10. F1500.',
    'G2 X-20. Y40. I-20. J0.',
    'G3 X-30. Y50. I-10. J0.',
    'G1 X-80 F3000',
    'G1 Y-50',
    'G1 X0',
    ''))


def placed_setup(config, local_curve, feed_blocks=None) -> RunSetup:
    """
    Place a path on the SR4C and build the run's setup as build_setup does.

    :param config: the run (controller, plant, time-law bounds, tool pitch, IK seed).
    :param local_curve: the path in its own frame.
    :param feed_blocks: its feed blocks (None: the scenario's constant feed).
    :return: the setup, the whole path checked.
    """
    placement = sr4c_placement()
    curve = place_nurbs(local_curve, placement, bounding_box_center(local_curve))
    definition = nurbs_to_mapping(curve, 'm', feed_blocks)
    curve = path_from_definition(definition)  # what a bag's path definition gives back
    blocks = load_feed_blocks(definition)
    accel, jerk = config['time_law.accel_mm_s2'] * 1e-3, config['time_law.jerk_mm_s3'] * 1e-3
    arc = ArcLengthMap(curve)
    if blocks is None:
        law = ConstantFeedTimeLaw(arc, config['time_law.feed_mm_s'] * 1e-3, accel, jerk)
    else:
        law = BlockFeedTimeLaw(arc, blocks, accel, jerk)
    rotation = tool_rotation(placement, math.radians(config['tool.pitch_deg']))
    normal = plane_normal_of(curve.control_points)
    model = RobotModel()
    times = np.linspace(0.0, law.duration_s, FEASIBILITY_SAMPLES)
    u = law.evaluate(times).u
    positions = curve.derivatives(u, 0)[0]
    report = check_path_feasibility(model, positions, rotation,
                                    np.asarray(config['tool.ik_seed_rad']), parameters=u)
    q0 = solve_ik(model, positions[0], rotation, report.q[0]).q
    period = config.control_period_s
    n_steps = int(round((law.duration_s + config['time_law.settle_s']) / period)) + 1
    return RunSetup(config, definition, curve, None, law, rotation, normal, q0, n_steps, report)


def main(argv=None) -> int:
    """Run the G-code and the point-list path; print their contour errors."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--run', default='nurbs_realistic_compensated')
    parser.add_argument('--gcode', default=str(CONFIG / 'pocket_outline.nc'),
                        help="a G-code file, or 'corners' (the outline with sharp corners)")
    parser.add_argument('--points', default=str(CONFIG / 'measured_profile.csv'))
    parser.add_argument('--corner-tolerance-um', type=float, default=20.0)
    parser.add_argument('--fit-tolerance-um', type=float, default=5.0)
    parser.add_argument('--normal-accel-mm-s2', type=float, default=None,
                        help='cap of v^2 kappa on curved pieces (default GcodeOptions: 100)')
    parser.add_argument('--only', choices=('gcode', 'points'), default=None)
    parser.add_argument('--steps', type=int, default=None, help='first N steps of each run')
    args = parser.parse_args(argv)
    config = load_scenario(CONFIG / 'paper_experiment.yaml').run(args.run)
    options = {'corner_tolerance_m': args.corner_tolerance_um * 1e-6}
    if args.normal_accel_mm_s2 is not None:
        options['normal_accel_m_s2'] = args.normal_accel_mm_s2 * 1e-3
    if args.gcode == 'corners':
        gcode = gcode_path(CORNERS, GcodeOptions(**options), 'corners')
    else:
        gcode = load_gcode(args.gcode, GcodeOptions(**options))
    report = gcode.report
    print(f'{args.gcode}: {report.lines} lines, {report.arcs} arcs, '
          f'{report.length_m * 1e3:.1f} mm, corners rounded {report.rounded_corners} '
          f'(farthest {report.max_corner_deviation_m * 1e6:.2f} um), kept '
          f'{report.kept_corners}, {len(gcode.blocks)} feed blocks')
    points, closed = load_points(args.points)
    fitted, fit = fit_points(points, args.fit_tolerance_um * 1e-6, closed)
    print(f'{args.points}: {fit.points} points, closed {fit.closed}, '
          f'{fit.control_points} control points, fit error max '
          f'{fit.max_distance_m * 1e6:.2f} um, RMS {fit.rms_distance_m * 1e6:.2f} um')
    for name, curve, blocks in (('gcode', gcode.curve, gcode.blocks),
                                ('points', fitted, None)):
        if args.only not in (None, name):
            continue
        start = time.perf_counter()
        setup = placed_setup(config, curve, blocks)
        if args.steps is not None:
            setup = dataclasses.replace(setup, n_steps=min(args.steps, setup.n_steps))
        record = run_closed_loop(config, setup=setup)
        row = next(r for r in compute_error_table(record).rows
                   if r.name == ROW_CONTOUR_COMMANDED)
        worst = int(np.argmax(np.abs(record.contour_error_commanded_m)))
        print(f'{name:6s} {args.run}: contour error to the commanded path max '
              f'{row.max_um:.2f} um, RMS {row.rms_um:.2f} um (worst at t = '
              f'{record.t_s[worst]:.3f} s, u = {record.u_desired[worst]:.4f}); '
              f'{setup.n_steps} steps, duration {setup.time_law.duration_s:.2f} s, '
              f'min singular value {setup.feasibility.min_singular_value:.3f}, '
              f'{time.perf_counter() - start:.0f} s')
    return 0


if __name__ == '__main__':
    sys.exit(main())
