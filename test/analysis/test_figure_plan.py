"""
Which runs each figure shows and how they are named, on the runs of config/paper_experiment.yaml.

The oracle is the scenario file read here with yaml: every run's overrides say what it changes,
and each figure must hold exactly the runs that change only what its question is about.
"""

import pathlib

import numpy as np
import pytest
from sr4c_contour.analysis.figure_plan import describe, plan_figures, run_settings
from sr4c_contour.core.experiment.run_record import RunRecord
from sr4c_contour.core.experiment.scenario import make_run_config
import yaml

REPO = pathlib.Path(__file__).resolve().parents[2]


def _record(name: str, config) -> RunRecord:
    n = 3
    zeros3 = np.zeros((n, 3))
    return RunRecord(
        label=name, path_name=config['path.type'], controller_name=config['controller.type'],
        plant_name=config['plant.preset'], t_s=np.arange(n) * 1e-3, x_desired_m=zeros3,
        x_actual_m=zeros3, u_desired=np.zeros(n), contour_error_commanded_m=np.zeros(n),
        contour_error_exact_m=np.zeros(n), contour_estimate_m=np.zeros(n),
        eps_local_m=zeros3, tau_nm=np.zeros((n, 6)), metadata={'config': config.nested()})


def _merge(into: dict, overrides: dict) -> None:
    for key, value in overrides.items():
        if isinstance(value, dict) and isinstance(into.get(key), dict):
            _merge(into[key], value)
        else:
            into[key] = value


@pytest.fixture(scope='module')
def paper_runs() -> list[RunRecord]:
    """Return records (empty series) with the configurations of the paper experiment's runs."""
    scenario = yaml.safe_load((REPO / 'config' / 'paper_experiment.yaml').read_text())
    records = []
    for run in scenario['runs']:
        settings = yaml.safe_load(yaml.safe_dump(scenario['defaults']))
        _merge(settings, {k: v for k, v in run.items() if k != 'name'})
        # as recorded runs: their friction-model file is not read (it is relative to config/)
        records.append(_record(run['name'], make_run_config(run['name'], settings,
                                                            load_files=False)))
    return records


def test_each_figure_holds_the_runs_of_its_question(paper_runs):
    """File names, runs and legend words of every planned figure."""
    planned = {p.filename: p for p in plan_figures(paper_runs)}
    runs = {name: [r.label for r in p.records] for name, p in planned.items()}
    assert runs == {
        'path_nurbs.png': ['nurbs_ideal', 'nurbs_realistic'],
        'path_quintic_rest_to_rest.png': ['quintic_rest_to_rest_ideal',
                                          'quintic_rest_to_rest_realistic'],
        'path_quintic_spline.png': ['quintic_spline_ideal', 'quintic_spline_realistic'],
        'contour_error_realistic.png': ['nurbs_realistic', 'quintic_rest_to_rest_realistic',
                                        'quintic_spline_realistic'],
        'contour_error_ideal.png': ['nurbs_ideal', 'quintic_rest_to_rest_ideal',
                                    'quintic_spline_ideal'],
        'contour_error_time_law_ideal.png': ['nurbs_ideal', 'nurbs_ideal_linear_law'],
        'contour_error_causes.png': ['nurbs_realistic', 'nurbs_ideal', 'nurbs_friction_only',
                                     'nurbs_realistic_without_friction',
                                     'nurbs_realistic_integral'],
        'contour_error_controllers.png': [
            'nurbs_realistic', 'nurbs_realistic_model_error', 'nurbs_realistic_cartesian_ct',
            'nurbs_realistic_classic_ccc', 'nurbs_realistic_joint_pd'],
        'contour_error_compensation.png': [
            'nurbs_realistic', 'nurbs_realistic_ff', 'nurbs_realistic_ff_observer',
            'nurbs_realistic_compensated', 'nurbs_realistic_compensated_high',
            'nurbs_realistic_compensated_mass_error'],
    }
    assert planned['contour_error_causes.png'].labels == (
        'realistic plant', 'ideal plant', 'ideal plant + friction',
        'realistic plant without friction', 'realistic plant, + integral action 40 /s')
    assert planned['contour_error_ideal.png'].labels == (
        'NURBS', 'five-order polynomial, stopping at every via point',
        'five-order spline through the via points')
    assert planned['contour_error_controllers.png'].labels[1] == \
        "paper's controller (local-frame cross-coupled), model masses x1.2"
    assert planned['contour_error_compensation.png'].labels[3] == (
        'friction feed-forward, observer velocity, disturbance compensation, model Coulomb '
        'friction 0.32 N m on joint 1')
    assert planned['contour_error_causes.png'].log_scale
    assert not planned['contour_error_ideal.png'].log_scale
    for figure in planned.values():
        assert not any('_' in label for label in figure.labels), figure.labels  # no run keys


def test_one_run_gets_its_path_and_contour_figures_only(paper_runs):
    """A single run has nothing to compare: its path and its contour error alone."""
    planned = plan_figures(paper_runs[:1])
    assert [(p.filename, [r.label for r in p.records]) for p in planned] == [
        ('path_nurbs.png', ['nurbs_realistic']),
        ('contour_error_realistic.png', ['nurbs_realistic'])]


def test_describe_names_plant_switches_in_words(paper_runs):
    """Switches set on or off against the preset are named, in the order of the schema."""
    settings = run_settings(paper_runs[0])
    settings.update({'plant.noise': 'off', 'plant.actuator_delay': 'on'})
    assert describe(settings, ('plant',)) == \
        'realistic plant without measurement noise + actuator delay'
