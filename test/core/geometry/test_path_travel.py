"""A path that does not move the tool is refused before anything runs (issue 25, item 7)."""

import numpy as np
import pytest
from sr4c_contour.core.experiment.run_setup import build_setup, plan_run
from sr4c_contour.core.experiment.scenario import make_run_config
from sr4c_contour.core.geometry.path_file import load_nurbs_path
from sr4c_contour.core.geometry.path_travel import (
    check_tool_travel, DegeneratePathError, MIN_TRAVEL_M, tool_travel_m)
import yaml

START_MM = [420.0, 0.0, 715.0]


def nurbs(points_mm, degree=3) -> dict:
    """Return a path-file mapping with these control points (mm)."""
    return {'type': 'nurbs', 'units': 'mm', 'degree': degree, 'knots': 'clamped_uniform',
            'control_points': [list(p) for p in points_mm]}


def test_travel_of_a_straight_nurbs_is_its_length():
    """Oracle: a degree-1 NURBS from A to B reaches |B - A| from A (its end point)."""
    curve = load_nurbs_path(nurbs([START_MM, [420.0, 30.0, 755.0]], degree=1))
    assert tool_travel_m(curve) == pytest.approx(0.05, abs=1e-15)  # 3-4-5: 50 mm


@pytest.mark.parametrize('offset_mm', [0.0, 1e-4], ids=['coincident', '0.1 um apart'])
def test_a_nurbs_whose_control_points_coincide_is_refused(offset_mm):
    """Five equal control points (and a 0.1 um wobble): refused, naming the start point."""
    points = [[START_MM[0], START_MM[1] + (offset_mm if i == 2 else 0.0), START_MM[2]]
              for i in range(5)]
    curve = load_nurbs_path(nurbs(points))
    with pytest.raises(DegeneratePathError, match=r'does not move the tool.*\[420\.0, 0\.0, '
                                                  r'715\.0\] mm'):
        check_tool_travel(curve)


def test_a_path_just_above_the_least_travel_is_accepted():
    """2 um of travel passes (the bound is 1 um, MIN_TRAVEL_M), so the test can tell them."""
    end = [START_MM[0], START_MM[1] + 2 * MIN_TRAVEL_M * 1e3, START_MM[2]]
    curve = load_nurbs_path(nurbs([START_MM, end], degree=1))
    assert check_tool_travel(curve) == pytest.approx(2 * MIN_TRAVEL_M, rel=1e-9)


@pytest.mark.parametrize('law', [{'time_law.type': 'constant_feed'},
                                 {'time_law.type': 'linear', 'time_law.duration_s': 0.5}],
                         ids=['constant feed', 'linear'])
@pytest.mark.parametrize('build', [build_setup, plan_run], ids=['build_setup', 'plan_run'])
def test_the_run_setup_refuses_it_for_every_time_law(tmp_path, law, build):
    """
    Both time laws are refused by the path check, for the trajectory node and robot_sim alike.

    Before, the linear law ran into a controller traceback, constant feed into an arc-length
    error.
    """
    path_file = tmp_path / 'degenerate.yaml'
    path_file.write_text(yaml.safe_dump(nurbs([START_MM] * 5)))
    config = make_run_config('degenerate', {'path.type': 'file', 'path.file': str(path_file),
                                            **law})
    with pytest.raises(DegeneratePathError, match='does not move the tool'):
        build(config)


def test_the_paper_path_moves_the_tool_by_its_width():
    """The default lemniscate starts at a lobe tip: the other tip is 2 a = 200 mm away."""
    setup = build_setup(make_run_config('default', {}))
    # the NURBS lies up to 26 um inside the exact lemniscate, and 1025 samples miss the tip by
    # less than that: 1e-3 of 200 mm is 200 um
    assert tool_travel_m(setup.commanded_path) == pytest.approx(0.2, rel=1e-3)
    assert np.isfinite(check_tool_travel(setup.commanded_path))


def test_the_experiment_command_exits_2_with_one_line(tmp_path, capsys):
    """The offline command of the issue (linear law: a traceback before): exit 2, one line."""
    from sr4c_contour.analysis.experiment_cli import main as experiment_main
    (tmp_path / 'degenerate.yaml').write_text(yaml.safe_dump(nurbs([START_MM] * 5)))
    (tmp_path / 'scenario.yaml').write_text(yaml.safe_dump({
        'name': 'degenerate', 'description': 'control points that coincide',
        'defaults': {'path': {'type': 'file', 'file': 'degenerate.yaml'}},
        'runs': [{'name': 'linear', 'time_law': {'type': 'linear', 'duration_s': 0.5}}]}))
    assert experiment_main([str(tmp_path / 'scenario.yaml'), '--out', str(tmp_path / 'out'),
                            '--quiet']) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'the path does not move the tool' in err[0], err
