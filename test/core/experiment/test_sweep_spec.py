"""Sweep files: their structure, the points they expand to, and every refusal before a task."""

import pathlib

import numpy as np
import pytest
from sr4c_contour.core.experiment.scenario import ScenarioError
from sr4c_contour.core.experiment.sweep_points import prepare_sweep, SETUP_KEY_PREFIXES
from sr4c_contour.core.experiment.sweep_spec import load_sweep, sweep_from_mapping, SweepError
import yaml

ROOT = pathlib.Path(__file__).resolve().parents[3]
SCENARIO = ROOT / 'config' / 'paper_experiment.yaml'
SHORT = {'time_law': {'type': 'linear', 'duration_s': 0.3}}


def _sweep(axes, **top):
    data = {'name': 's', 'base': {'overrides': SHORT}, 'axes': axes, **top}
    return sweep_from_mapping(data, str(ROOT / 'config' / 'sweeps' / 's.yaml'))


def test_a_linear_range_and_a_log_range_are_numpys_linspace_and_geomspace():
    """The values of a range are those numpy's own spacing functions give, bit for bit."""
    spec = _sweep([{'key': 'path.a_mm', 'range': {'from': 50.0, 'to': 100.0, 'count': 6}},
                   {'key': 'controller.observer.bandwidth_hz',
                    'range': {'from': 50.0, 'to': 800.0, 'count': 5, 'spacing': 'log'}}])
    assert spec.axes[0].values == tuple(np.linspace(50.0, 100.0, 6).tolist())
    assert spec.axes[1].values == tuple(np.geomspace(50.0, 800.0, 5).tolist())
    assert spec.axes[1].log and not spec.axes[0].log
    # geomspace's values are the powers: 50, 100, 200, 400, 800 to rounding
    np.testing.assert_allclose(spec.axes[1].values, [50, 100, 200, 400, 800], rtol=1e-14)


def test_random_draws_are_reproducible_from_their_seed_and_follow_the_distribution():
    """The same seed gives the same draws (an independent generator of that seed agrees)."""
    axis = {'key': 'path.a_mm', 'random': {'count': 400, 'seed': 11, 'low': 60.0,
                                           'high': 90.0}}
    first, second = _sweep([axis]).axes[0].values, _sweep([axis]).axes[0].values
    assert first == second
    assert first == tuple(np.random.default_rng(11).uniform(60.0, 90.0, 400).tolist())
    assert 60.0 <= min(first) and max(first) < 90.0
    # 400 uniform draws: the mean is within 4 standard errors (30 / sqrt(12 * 400)) of 75
    assert abs(np.mean(first) - 75.0) < 4 * 30.0 / np.sqrt(12 * 400)
    logs = _sweep([{'key': 'path.a_mm', 'random': {
        'count': 400, 'seed': 3, 'distribution': 'log_uniform', 'low': 10.0,
        'high': 1000.0}}]).axes[0]
    # log-uniform over two decades: half the draws below the geometric mean (100), to 4 sigma
    assert abs(np.mean(np.array(logs.values) < 100.0) - 0.5) < 4 * 0.5 / np.sqrt(400)
    assert logs.log


def test_a_grid_is_the_product_with_the_last_axis_fastest_and_repeats_innermost():
    """Point order: itertools-product order of the axes, each point repeated per seed."""
    spec = _sweep([{'key': 'path.a_mm', 'values': [80.0, 90.0]},
                   {'key': 'controller.local_frame_ccc.contour_bandwidth_hz',
                    'values': [10.0, 20.0, 30.0]}], repeats={'count': 2, 'first': 5})
    points = prepare_sweep(spec).points
    assert len(points) == 12
    got = [(p.values['path.a_mm'], p.values['controller.local_frame_ccc.contour_bandwidth_hz'],
            p.seed) for p in points]
    expected = [(a, b, s) for a in (80.0, 90.0) for b in (10.0, 20.0, 30.0) for s in (5, 6)]
    assert got == expected
    assert [p.index for p in points] == list(range(12))
    assert all(p.values['plant.seed'] == p.seed for p in points)


def test_zipped_axes_go_together():
    """combine: zip takes the i-th value of every axis together."""
    spec = _sweep([{'key': 'path.a_mm', 'values': [80.0, 90.0, 95.0]},
                   {'key': 'controller.local_frame_ccc.contour_bandwidth_hz',
                    'values': [10.0, 20.0, 30.0]}], combine='zip')
    points = prepare_sweep(spec).points
    assert [(p.values['path.a_mm'],
             p.values['controller.local_frame_ccc.contour_bandwidth_hz']) for p in points] == \
        [(80.0, 10.0), (90.0, 20.0), (95.0, 30.0)]


def test_a_group_zips_some_axes_and_the_groups_make_a_grid():
    """Two axes of one group zipped, a third axis crossed with them."""
    spec = _sweep([{'key': 'path.a_mm', 'values': [80.0, 90.0], 'group': 'g'},
                   {'key': 'path.center_z_mm', 'values': [700.0, 710.0], 'group': 'g'},
                   {'key': 'plant.seed', 'values': [1, 2, 3]}])
    points = prepare_sweep(spec).points
    assert [(p.values['path.a_mm'], p.values['path.center_z_mm'], p.values['plant.seed'])
            for p in points] == [(a, z, s) for a, z in ((80.0, 700.0), (90.0, 710.0))
                                 for s in (1, 2, 3)]


def test_a_scale_axis_multiplies_the_base_runs_vector():
    """x0.5 of the scenario run's per-joint friction, as read from the YAML file itself."""
    data = yaml.safe_load(SCENARIO.read_text())
    run = next(r for r in data['runs'] if r['name'] == 'nurbs_realistic_compensated_friction_b')
    given = run['plant']['coulomb_friction_nm']
    spec = sweep_from_mapping({
        'name': 'f', 'base': {'scenario': '../paper_experiment.yaml',
                              'run': 'nurbs_realistic_compensated_friction_b'},
        'axes': [{'key': 'plant.coulomb_friction_nm', 'scale': True,
                  'values': [0.5, 1.5]}]}, str(ROOT / 'config' / 'sweeps' / 'f.yaml'))
    points = prepare_sweep(spec).points
    assert points[0].values['plant.coulomb_friction_nm'] == [v * 0.5 for v in given]
    assert points[1].values['plant.coulomb_friction_nm'] == [v * 1.5 for v in given]
    assert points[0].coordinates == {'plant.coulomb_friction_nm (scale)': 0.5}
    # everything else is the run's: its noise seed, its controller
    assert points[0].values['plant.seed'] == run['plant']['seed'] == 7
    assert points[0].values['controller.disturbance_compensation'] is True


def test_an_integer_key_takes_a_range_of_whole_numbers():
    """A range over an integer key gives ints (the schema refuses 2.0 for an int)."""
    spec = _sweep([{'key': 'plant.seed', 'range': {'from': 1, 'to': 4, 'count': 4}}])
    seeds = [p.values['plant.seed'] for p in prepare_sweep(spec).points]
    assert seeds == [1, 2, 3, 4] and all(type(s) is int for s in seeds)


def test_points_on_one_path_share_one_setup_key():
    """A friction sweep has one distinct path; a sweep over the lemniscate's size has two."""
    friction = prepare_sweep(_sweep([{'key': 'plant.coulomb_friction_nm', 'scale': True,
                                      'values': [0.5, 1.0, 1.5]}])).points
    assert len({p.setup_key for p in friction}) == 1
    sizes = prepare_sweep(_sweep([{'key': 'path.a_mm', 'values': [80.0, 90.0]},
                                  {'key': 'plant.seed', 'values': [1, 2]}])).points
    assert len({p.setup_key for p in sizes}) == 2
    assert all(prefix.endswith('.') for prefix in SETUP_KEY_PREFIXES)


@pytest.mark.parametrize(('axes', 'top', 'message'), [
    ([{'key': 'path.a_mm', 'values': []}], {}, r"axis 'path.a_mm': 'values' is empty"),
    ([{'key': 'path.a_mm', 'range': {'from': 1.0, 'to': 2.0, 'count': 0}}], {},
     r"'count' must be an integer >= 1"),
    ([{'key': 'plant.colomb_friction_nm', 'values': [1.0]}], {},
     r"axis 'plant.colomb_friction_nm': unknown key .*did you mean plant.coulomb_friction_nm"),
    ([{'key': 'path.a_mm', 'values': [50.0, 500.0]}], {},
     r"point 1 \(path.a_mm = 500.0\).*'path.a_mm' = 500.0 in mm is out of range \[1.0, 400.0\]"),
    ([{'key': 'plant.coulomb_friction_nm', 'scale': True, 'values': [1.0, 1000.0]}], {},
     r'point 1 .*plant.coulomb_friction_nm.* out of range'),
    ([{'key': 'path.type', 'scale': True, 'values': [2.0]}], {},
     r'a scale axis multiplies a number'),
    ([{'key': 'path.a_mm', 'values': [1.0], 'range': {'from': 1, 'to': 2, 'count': 2}}], {},
     r'give exactly one of values, range, random \(got values, range\)'),
    ([{'key': 'path.a_mm', 'valeus': [1.0]}], {}, r"unknown key 'valeus'; did you mean 'values'"),
    ([{'key': 'path.a_mm', 'range': {'from': 0.0, 'to': 2.0, 'count': 3, 'spacing': 'log'}}],
     {}, r'a log range needs from > 0'),
    ([{'key': 'path.a_mm', 'random': {'count': 3, 'low': 1.0, 'high': 2.0}}], {},
     r"random draws need 'seed'"),
    ([{'key': 'path.a_mm', 'values': [80.0, 90.0]},
      {'key': 'path.x_mm', 'values': [400.0]}], {'combine': 'zip'},
     r'zipped axes must have the same number of values'),
    ([{'key': 'path.a_mm', 'values': [80.0]}, {'key': 'path.a_mm', 'values': [90.0]}], {},
     r"key 'path.a_mm' is varied twice"),
    ([{'key': 'plant.seed', 'values': [1]}], {'repeats': {'count': 2}},
     r"key 'plant.seed' is varied twice"),
    ([{'key': 'path.a_mm', 'values': [80.0]}], {'map': {'metric': 'contour_rms_um'}},
     r"unknown metric 'contour_rms_um'; did you mean"),
    ([{'key': 'path.a_mm', 'values': [80.0]}], {'combine': 'cross'}, r"'combine' is 'cross'"),
    ([{'key': 'rates.control_hz', 'values': [3000]}], {},
     r"'rates.plant_hz' = 5000 must be an integer multiple"),
])
def test_bad_sweeps_are_refused_naming_the_problem(axes, top, message):
    """Each refusal names the key or value and what is allowed, before anything runs."""
    with pytest.raises((SweepError, ScenarioError), match=message):
        prepare_sweep(_sweep(axes, **top))


def test_a_file_that_is_not_yaml_or_not_a_mapping_is_refused(tmp_path):
    """A sweep file that does not parse, is missing or is a list says so."""
    bad = tmp_path / 'bad.yaml'
    bad.write_text('axes: [\n  - key: {\n')
    with pytest.raises(SweepError, match=r'bad.yaml is not valid YAML'):
        load_sweep(bad)
    with pytest.raises(SweepError, match=r'cannot read sweep file'):
        load_sweep(tmp_path / 'missing.yaml')
    listed = tmp_path / 'list.yaml'
    listed.write_text('- 1\n- 2\n')
    with pytest.raises(SweepError, match=r'a sweep file must be a mapping'):
        load_sweep(listed)


def test_the_base_run_must_exist_in_its_scenario():
    """A run the scenario does not have is refused with the runs it has."""
    spec = sweep_from_mapping({'name': 'x', 'base': {'scenario': '../paper_experiment.yaml',
                                                     'run': 'nurbs_realistic_compensate'},
                               'axes': [{'key': 'path.a_mm', 'values': [90.0]}]},
                              str(ROOT / 'config' / 'sweeps' / 'x.yaml'))
    with pytest.raises(ScenarioError, match=r"no run 'nurbs_realistic_compensate'; runs: "):
        prepare_sweep(spec)


def test_the_shipped_sweeps_are_valid_and_as_documented():
    """friction_robustness: 11 x 11 from x0.5 to x1.5; gain_tuning: the two gains."""
    friction = prepare_sweep(load_sweep(ROOT / 'config' / 'sweeps' / 'friction_robustness.yaml'))
    assert len(friction.points) == 121 and friction.base_name == 'nurbs_realistic_compensated'
    factors = sorted({p.coordinates['plant.coulomb_friction_nm (scale)']
                      for p in friction.points})
    np.testing.assert_allclose(factors, np.arange(0.5, 1.51, 0.1), rtol=0, atol=1e-15)
    assert {p.values['controller.disturbance_compensation'] for p in friction.points} == {True}
    gains = prepare_sweep(load_sweep(ROOT / 'config' / 'sweeps' / 'gain_tuning.yaml'))
    assert {a.key for a in gains.spec.axes} == {
        'controller.local_frame_ccc.contour_bandwidth_hz', 'controller.observer.bandwidth_hz'}
    assert {p.values['plant.preset'] for p in gains.points} == {'realistic'}
