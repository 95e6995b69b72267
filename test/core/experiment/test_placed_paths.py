"""G-code and point-list runs: their keys, refusals, placement, time law and fit error."""

import dataclasses
import math
import pathlib

import numpy as np
import pytest
from sr4c_contour.analysis import experiment_cli
from sr4c_contour.core.experiment.closed_loop import run_closed_loop
from sr4c_contour.core.experiment.error_table import (compute_error_table, ROW_CONTOUR_COMMANDED,
                                                      ROW_PATH_FIT)
from sr4c_contour.core.experiment.run_path import path_definition
from sr4c_contour.core.experiment.run_setup import build_setup, plan_run, reference_geometry
from sr4c_contour.core.experiment.scenario import (load_scenario, make_run_config, RUN_SCHEMA,
                                                   scenario_from_mapping, ScenarioError)
from sr4c_contour.core.geometry.block_feed_law import BlockFeedTimeLaw
from sr4c_contour.core.geometry.lemniscate import lemniscate_nurbs
from sr4c_contour.core.geometry.point_fit import fit_points
from sr4c_contour.core.geometry.point_list import load_points
from sr4c_contour.core.robot.path_feasibility import PathInfeasibleError
from sr4c_contour.core.robot.placement_search import NoFeasiblePlacementError
from sr4c_contour.core.robot.tool_orientation import tool_orientation
import yaml

CONFIG = pathlib.Path(__file__).resolve().parents[3] / 'config'
GCODE_RUN = {'path.type': 'gcode', 'time_law.type': 'constant_feed'}
#: A full circle of radius 10 mm about the program origin at F 600 (10 mm/s), clockwise.
CIRCLE = 'G21 G17 G90\nG0 X10 Y0\nG2 X10 Y0 I-10 J0 F600\nM30\n'


def gcode_run(tmp_path, text=CIRCLE, **settings):
    """Write a program and return a run of it (keys as dotted names)."""
    program = tmp_path / 'program.nc'
    program.write_text(text)
    return make_run_config('g', {**GCODE_RUN, 'path.file': str(program), **settings})


# ------------------------------------------------------------------------------ the keys


def test_the_new_keys_are_declared_with_their_types(capsys):
    """--list-keys and the ROS parameters come from these settings."""
    assert experiment_cli.main(['--list-keys']) == 0
    listed = capsys.readouterr().out
    assert 'path.center_m' in listed and 'path.fit_tolerance_um' in listed


def test_the_ros_parameters_of_a_gcode_run_name_its_file(tmp_path):
    """--emit-ros-params: the new keys, the program's path absolute (the nodes read it)."""
    out = tmp_path / 'pocket.yaml'
    assert experiment_cli.main([str(CONFIG / 'gcode_experiment.yaml'), '--emit-ros-params',
                                'pocket_realistic_compensated', str(out)]) == 0
    parameters = yaml.safe_load(out.read_text())['/**']['ros__parameters']
    assert parameters['path.file'] == str(CONFIG / 'pocket_outline.nc')
    assert parameters['path.type'] == 'gcode' and parameters['path.center_m'] == [0.42, 0.0,
                                                                                  0.715]
    assert parameters['path.normal'] == [-1.0, 0.0, 0.0] and parameters['tool.yaw_deg'] == 0.0
    assert set(RUN_SCHEMA['path.type'].choices) >= {'gcode', 'points'}
    assert RUN_SCHEMA['path.placement'].choices == ('fixed', 'auto')
    assert RUN_SCHEMA['path.anchor'].choices == ('center', 'origin')
    assert RUN_SCHEMA['path.closed'].choices == ('auto', 'closed', 'open')
    assert RUN_SCHEMA['path.center_m'].default == [0.42, 0.0, 0.715]
    assert RUN_SCHEMA['path.normal'].default == [-1.0, 0.0, 0.0]
    assert RUN_SCHEMA['path.x_axis'].default == [0.0, -1.0, 0.0]
    for key in ('path.corner_tolerance_um', 'path.fit_tolerance_um', 'path.normal_accel_mm_s2',
                'tool.yaw_deg', 'tool.spin_deg'):
        assert RUN_SCHEMA[key].kind is float and RUN_SCHEMA[key].unit
    assert RUN_SCHEMA['path.file'].names_file


def test_the_defaults_are_the_papers_lemniscate_and_tool():
    """The SR4C defaults: the lemniscate's control points and tool_orientation, bit for bit."""
    config = make_run_config('d', {})
    definition = path_definition(config)
    assert definition['control_points'] == lemniscate_nurbs().control_points.tolist()
    _, rotation, _ = reference_geometry(config, definition)
    assert rotation.tobytes() == tool_orientation(math.radians(45.0)).tobytes()


def test_placement_keys_are_for_gcode_and_points_paths():
    """The lemniscate lies in the SR4C's plane: moving it by path.center_m is refused."""
    with pytest.raises(ScenarioError, match=r"'path.center_m', 'path.normal', 'path.x_axis': "
                       'place a G-code'):
        make_run_config('r', {'path.center_m': [0.4, 0.0, 0.7],
                              'path.normal': [0.0, 0.0, 1.0], 'path.x_axis': [1.0, 0.0, 0.0]})
    with pytest.raises(ScenarioError, match=r"'path.normal'.*orthogonal"):
        make_run_config('r', {'path.normal': [1.0, 1.0, 0.0]})
    with pytest.raises(ScenarioError, match=r"'path.center_m' must have 3 entries"):
        make_run_config('r', {'path.center_m': [0.4, 0.0]})


# ------------------------------------------------------------------------------ refusals


def test_a_missing_file_is_refused_at_load_naming_it(tmp_path):
    """path.file relative to the scenario file; a missing one is refused when it is loaded."""
    scenario = tmp_path / 'scenario.yaml'
    scenario.write_text('runs:\n  - name: r\n    path: {type: gcode, file: no_such.nc}\n'
                        '    time_law: {type: constant_feed}\n')
    with pytest.raises(ScenarioError, match=r"'path.file' \(path.type 'gcode'\): "
                       + str(tmp_path / 'no_such.nc') + ':0:0: cannot read'):
        load_scenario(scenario)
    (tmp_path / 'no_such.nc').write_text(CIRCLE)
    assert load_scenario(scenario).runs[0].path.file == str(tmp_path / 'no_such.nc')


def test_a_refused_gcode_word_names_file_line_and_column(tmp_path):
    """G41 on line 3, column 5: the parser's file:line:column comes through."""
    text = 'G21 G17 G90\nG0 X10 Y0\nG1  G41 X0 F600\n'
    program = tmp_path / 'program.nc'
    with pytest.raises(ScenarioError, match=rf"'path.file' \(path.type 'gcode'\): "
                       rf'{program}:3:5: .*G41'):
        gcode_run(tmp_path, text)


def test_points_without_units_are_refused(tmp_path):
    """A CSV whose header does not say mm or m is refused, naming the file."""
    points = tmp_path / 'p.csv'
    points.write_text('x,y\n0,0\n1,0\n1,1\n')
    with pytest.raises(ScenarioError, match=rf"'path.file' \(path.type 'points'\): .*{points}"
                       r'.*unit'):
        make_run_config('p', {'path.type': 'points', 'path.file': str(points)})


def test_gcode_needs_the_constant_feed_law(tmp_path):
    """The F words set the feed: a linear time law is refused."""
    with pytest.raises(ScenarioError, match=r"'time_law.type' = 'linear': path.type 'gcode'"):
        gcode_run(tmp_path, **{'time_law.type': 'linear'})


def test_the_command_line_refuses_with_exit_2_and_one_line(tmp_path, capsys):
    """The experiment command on a bad program: exit 2, one line on stderr."""
    (tmp_path / 'bad.nc').write_text('G21 G17 G90\nG0 X10 Y0\nG1 X0 Y0 A5 F600\n')
    scenario = tmp_path / 'scenario.yaml'
    scenario.write_text('runs:\n  - name: r\n    path: {type: gcode, file: bad.nc}\n'
                        '    time_law: {type: constant_feed}\n')
    assert experiment_cli.main([str(scenario), '--out', str(tmp_path / 'out')]) == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and f'{tmp_path / "bad.nc"}:3:10:' in err, err


def test_center_m_auto_in_a_file_is_the_automatic_placement(tmp_path):
    """'path.center_m: auto' reads as path.placement auto; both ways at once are refused."""
    program = tmp_path / 'c.nc'
    program.write_text(CIRCLE)
    run = {'name': 'r', 'path': {'type': 'gcode', 'file': str(program), 'center_m': 'auto'},
           'time_law': {'type': 'constant_feed'}}
    config = scenario_from_mapping({'runs': [run]}).runs[0]
    assert config.path.placement == 'auto' and config['path.center_m'] == [0.42, 0.0, 0.715]
    run['path']['placement'] = 'fixed'
    with pytest.raises(ScenarioError, match="'path.center_m' is 'auto' but 'path.placement'"):
        scenario_from_mapping({'runs': [run]})


# ------------------------------------------------------------------------------ the paths


def test_a_placed_gcode_circle_is_the_circle_in_the_given_plane(tmp_path):
    """
    The program's circle lands on the analytic circle: radius 10 mm about path.center_m.

    Placed with its origin (the circle's centre) on c in the plane of normal n: every point p
    has |p - c| = 10 mm and (p - c) . n = 0. Tolerance 1e-12 m: the arcs are exact rational
    quadratics, evaluated in float64 on values of 1e-2 m.
    """
    normal = np.array([-1.0, -1.0, 1.0]) / math.sqrt(3.0)
    x_axis = np.array([0.0, 1.0, 1.0]) / math.sqrt(2.0)
    center = np.array([0.42, 0.0, 0.715])
    config = gcode_run(tmp_path, **{'path.anchor': 'origin', 'path.center_m': center.tolist(),
                                    'path.normal': normal.tolist(),
                                    'path.x_axis': x_axis.tolist()})
    setup = build_setup(config)
    curve = setup.commanded_path
    points = curve.point(np.linspace(curve.u_start, curve.u_end, 2001))
    np.testing.assert_allclose(np.linalg.norm(points - center, axis=1), 0.010, rtol=0,
                               atol=1e-12)
    np.testing.assert_allclose((points - center) @ normal, 0.0, atol=1e-12)
    # the program starts at X10 Y0: on the path frame's +x
    np.testing.assert_allclose(points[0], center + 0.010 * x_axis, atol=1e-12)
    # clockwise seen from +normal: the second quarter point is at -y of the frame
    y_axis = np.cross(normal, x_axis)
    quarter = curve.point(np.array([0.25]))[0]
    assert (quarter - center) @ y_axis < -0.0099
    # the tool axis (tcp z) is -normal tilted by the pitch (45 deg) towards the frame's +y
    expected = -math.cos(math.pi / 4) * normal + math.sin(math.pi / 4) * y_axis
    np.testing.assert_allclose(setup.tool_rotation[:, 2], expected, atol=1e-15)
    assert setup.exact_path is None


def test_the_feed_of_each_block_drives_the_time_law(tmp_path):
    """F 600 then F 1200: the law follows each block's feed and never exceeds it."""
    text = 'G21 G17 G90\nG0 X0 Y0\nG1 X20 F600\nG1 X60 F1200\nM30\n'
    setup = build_setup(gcode_run(tmp_path, text))
    law = setup.time_law
    assert isinstance(law, BlockFeedTimeLaw)
    assert [b.feed_m_s for b in law.blocks] == [0.01, 0.02]
    t = np.linspace(0.0, law.duration_s, 4001)
    sample = law.evaluate(t)
    curve = setup.commanded_path
    # the speed by the chain rule, |dr/du| du/dt, from the curve's own derivative
    speed = np.linalg.norm(curve.derivatives(sample.u, 1)[1], axis=1) * sample.du_dt
    x = curve.point(sample.u)
    along = (x - x[0]) @ (x[-1] - x[0]) / np.linalg.norm(x[-1] - x[0])
    first = along < 0.020
    # 1e-9 m/s: the law's arc length on straight lines is exact to rounding (1e-15 m)
    assert abs(speed[first].max() - 0.010) <= 1e-9
    assert abs(speed.max() - 0.020) <= 1e-9
    assert along[-1] == pytest.approx(0.060, abs=1e-12) and speed[-1] == 0.0


def test_a_points_run_reports_its_fit_error_in_its_record_and_table():
    """The fit of the shipped profile, as fit_points gives it, becomes the table's fit row."""
    scenario = load_scenario(CONFIG / 'gcode_experiment.yaml')
    config = scenario.run('profile_realistic_compensated')
    setup = build_setup(config)
    points, closed = load_points(CONFIG / 'measured_profile.csv')
    _, fit = fit_points(points, 5e-6, closed)
    assert setup.path_fit['max_distance_m'] == fit.max_distance_m
    assert setup.path_fit['rms_distance_m'] == fit.rms_distance_m
    assert setup.path_fit['points'] == 360 and setup.path_fit['closed'] is True
    record = run_closed_loop(config, setup=dataclasses.replace(setup, n_steps=50))
    row = compute_error_table(record).row(ROW_PATH_FIT)
    assert (row.max_um, row.rms_um) == (fit.max_distance_m * 1e6, fit.rms_distance_m * 1e6)
    assert any('fit error max 4.88 um' in note for note in setup.notes)


def test_automatic_placement_chooses_a_feasible_centre_of_its_grid(tmp_path):
    """path.placement auto: the chosen centre is on the grid and at least as well conditioned."""
    nominal = build_setup(gcode_run(tmp_path))
    config = gcode_run(tmp_path, **{'path.placement': 'auto'})
    chosen = build_setup(config)
    [note] = [n for n in chosen.notes if n.startswith('path.center_m auto: chose')]
    offset = chosen.commanded_path.point(0.0) - nominal.commanded_path.point(0.0)
    # a rigid shift by a multiple of 5 cm along each axis of the path frame (-y, z, -x here)
    steps = offset / 0.05
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-9)
    assert np.all(np.abs(np.round(steps)) <= [1, 2, 2])
    # sampled along the time law, not u: compare the search's own measure loosely
    assert chosen.feasibility.min_singular_value >= 0.9 * nominal.feasibility.min_singular_value
    assert plan_run(config).q0.tobytes() == chosen.q0.tobytes()  # robot_sim's start, the same


def test_an_infeasible_placement_is_refused_before_anything_moves(tmp_path):
    """Out of reach: the feasibility check names the point; no centre of the grid: refused."""
    far = {'path.center_m': [1.5, 0.0, 0.715]}
    with pytest.raises(PathInfeasibleError, match=r'path infeasible at index 0 .*point '
                       r'\[1500.0, -10.0, 715.0\] mm: unreachable'):
        build_setup(gcode_run(tmp_path, **far))
    with pytest.raises(NoFeasiblePlacementError, match='none of 75 candidate placements'):
        build_setup(gcode_run(tmp_path, **far, **{'path.placement': 'auto'}))


# ------------------------------------------------------------------------------ the targets


@pytest.mark.parametrize('run', ['pocket_realistic_compensated',
                                 'profile_realistic_compensated'])
def test_the_shipped_paths_meet_the_targets_offline(run):
    """The whole run: at most 9.9 um max and 1.5 um RMS contour error to the commanded path."""
    config = load_scenario(CONFIG / 'gcode_experiment.yaml').run(run)
    record = run_closed_loop(config)
    row = compute_error_table(record).row(ROW_CONTOUR_COMMANDED)
    assert row.max_um <= 9.9 and row.rms_um <= 1.5, row
    assert row.max_um > 1.0  # a real run, not a trivially zero error
