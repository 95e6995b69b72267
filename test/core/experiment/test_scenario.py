"""Scenario files and run configurations are validated before anything runs."""

import pathlib

import pytest
from sr4c_contour.core.experiment.scenario import (
    load_scenario, make_run_config, RUN_SCHEMA, scenario_from_mapping, ScenarioError)
import yaml

CONFIG = pathlib.Path(__file__).resolve().parents[3] / 'config'


def _scenario(**run):
    return {'name': 's', 'defaults': {}, 'runs': [dict(name='r', **run)]}


def test_defaults_fill_every_key():
    """A run with no settings gets every schema default, each valid under its own schema."""
    config = make_run_config('r', {})
    assert set(config.values) == set(RUN_SCHEMA)
    for key, setting in RUN_SCHEMA.items():
        assert setting.validate(config[key]) == config[key]
    assert config.plant_substeps * config['rates.control_hz'] == config['rates.plant_hz']


def test_nested_and_flat_forms_agree_and_round_trip():
    """Nested YAML and dotted keys describe the same run; nested() round-trips."""
    nested = make_run_config('r', {'controller': {'local_frame_ccc': {
        'contour_bandwidth_hz': 33.0}}})
    flat = make_run_config('r', {'controller.local_frame_ccc.contour_bandwidth_hz': 33.0})
    assert nested.values == flat.values
    assert make_run_config('r', nested.nested()).values == nested.values
    assert nested.with_values(controller__local_frame_ccc__damping_ratio=0.7)[
        'controller.local_frame_ccc.damping_ratio'] == 0.7


@pytest.mark.parametrize('run, match', [
    ({'controller': {'contour_bandwith_hz': 20}},
     r"unknown key 'controller.contour_bandwith_hz'"
     r'.*did you mean .*controller.local_frame_ccc.contour_bandwidth_hz'),
    ({'path': {'x': 420}}, r"unknown key 'path.x'.*allowed: .*path.x_mm"),
    ({'rates': {'control_hz': -5}}, r"'rates.control_hz' = -5 .* out of range"),
    ({'rates': {'control_hz': 1000, 'plant_hz': 4500}}, r'integer multiple'),
    ({'rates': {'control_hz': 1000.5}}, r"'rates.control_hz' must be an integer"),
    ({'controller': {'local_frame_ccc': {'contour_bandwidth_hz': 500.0}}},
     r'out of range \[0.1, 200.0\]'),
    ({'controller': {'type': 'pid'}}, r'allowed values: local_frame_ccc'),
    ({'path': {'type': 'file'}}, r"'path.file' must name a file"),
    ({'time_law': {'duration_s': 'ten'}}, r'must be a number in s'),
    ({'tool': {'ik_seed_rad': [0, 0, 0]}}, r'must have 6 entries'),
    ({'plant': {'preset': True}}, r'must be a string'),
])
def test_bad_runs_are_refused_with_the_key_named(run, match):
    """Each defect is refused with a message that names the key and what is allowed."""
    with pytest.raises(ScenarioError, match=match):
        scenario_from_mapping(_scenario(**run))


def test_scenario_structure_errors():
    """Unknown top-level keys, empty runs and duplicate names are refused."""
    with pytest.raises(ScenarioError, match="unknown top-level key 'run'"):
        scenario_from_mapping({'name': 's', 'run': []})
    with pytest.raises(ScenarioError, match="'runs' must be a non-empty list"):
        scenario_from_mapping({'name': 's', 'runs': []})
    with pytest.raises(ScenarioError, match="duplicate run name 'a'"):
        scenario_from_mapping({'runs': [{'name': 'a'}, {'name': 'a'}]})
    with pytest.raises(ScenarioError, match='has no run'):
        scenario_from_mapping({'runs': [{'name': 'a'}]}).run('b')


def test_missing_and_broken_files(tmp_path):
    """A missing file and a file that is not YAML give clear errors."""
    with pytest.raises(ScenarioError, match='cannot read scenario file'):
        load_scenario(tmp_path / 'nope.yaml')
    broken = tmp_path / 'broken.yaml'
    broken.write_text('runs: [unclosed')
    with pytest.raises(ScenarioError, match='is not valid YAML'):
        load_scenario(broken)


def test_run_overrides_defaults():
    """A run's own keys override the scenario defaults, others are inherited."""
    scenario = scenario_from_mapping({
        'defaults': {'plant': {'preset': 'realistic'}, 'time_law': {'duration_s': 3.0}},
        'runs': [{'name': 'a'}, {'name': 'b', 'plant': {'preset': 'ideal'}}]})
    a, b = scenario.runs
    assert (a['plant.preset'], b['plant.preset']) == ('realistic', 'ideal')
    assert a['time_law.duration_s'] == b['time_law.duration_s'] == 3.0


def test_shipped_scenarios_are_valid():
    """Every scenario file in config/ loads (the files are parsed, not trusted)."""
    files = [p for p in CONFIG.glob('*.yaml')
             if 'runs' in (yaml.safe_load(p.read_text()) or {})]
    assert files, 'no scenario files in config/'
    for path in files:
        assert load_scenario(path).runs


def test_shipped_ros_parameter_file_is_in_sync_with_the_scenario():
    """config/nurbs_realistic.params.yaml is what --emit-ros-params writes for that run."""
    from sr4c_contour.analysis.experiment_cli import ros_parameters_text
    run = load_scenario(CONFIG / 'paper_experiment.yaml').run('nurbs_realistic')
    assert (CONFIG / 'nurbs_realistic.params.yaml').read_text() == ros_parameters_text(run)


def test_emit_ros_params_repeated_writes_each_run_or_none(tmp_path):
    """--emit-ros-params twice: one file per run; a misspelt run: exit 2 and no file at all."""
    from sr4c_contour.analysis.experiment_cli import main, ros_parameters_text
    scenario_path = CONFIG / 'paper_experiment.yaml'
    scenario = load_scenario(scenario_path)
    first, second = tmp_path / 'a.yaml', tmp_path / 'b.yaml'
    assert main([str(scenario_path), '--emit-ros-params', 'nurbs_ideal', str(first),
                 '--emit-ros-params', 'quintic_spline_realistic', str(second)]) == 0
    assert first.read_text() == ros_parameters_text(scenario.run('nurbs_ideal'))
    assert second.read_text() == ros_parameters_text(scenario.run('quintic_spline_realistic'))
    third, fourth = tmp_path / 'c.yaml', tmp_path / 'd.yaml'
    assert main([str(scenario_path), '--emit-ros-params', 'nurbs_ideal', str(third),
                 '--emit-ros-params', 'nurbs_idael', str(fourth)]) == 2
    assert not third.exists() and not fourth.exists()


def test_file_names_in_a_scenario_are_relative_to_it(tmp_path, monkeypatch):
    """A scenario and its path and friction files move together, whatever the working dir."""
    folder = tmp_path / 'cell'
    folder.mkdir()
    # A named friction-model file is read when the run is made: both must exist.
    friction = (CONFIG / 'identified_friction.yaml').read_text()
    (folder / 'friction.yaml').write_text(friction)
    (tmp_path / 'elsewhere.yaml').write_text(friction)
    (folder / 'scenario.yaml').write_text(
        'runs:\n'
        '  - name: relative\n'
        '    path: {type: file, file: paths/mine.yaml}\n'
        '    controller: {friction_model: {file: friction.yaml}}\n'
        f'  - name: absolute\n'
        f'    controller: {{friction_model: {{file: {tmp_path / "elsewhere.yaml"}}}}}\n')
    monkeypatch.chdir(tmp_path)
    scenario = load_scenario('cell/scenario.yaml')
    relative, absolute = scenario.run('relative'), scenario.run('absolute')
    assert relative['path.file'] == str(folder / 'paths' / 'mine.yaml')
    assert relative['controller.friction_model.file'] == str(folder / 'friction.yaml')
    assert absolute['controller.friction_model.file'] == str(tmp_path / 'elsewhere.yaml')
    assert absolute['path.file'] == ''
