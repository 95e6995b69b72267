"""
The supervisor's plan (supervisor.plan): every run checked before anything starts.

The step count of a linear time law is arithmetic the test does itself ((duration + settle) x
rate + step 0); the parameter files are read back with yaml and must carry the scenario's
values and the run's name for every node (``/**``).
"""

import pathlib

import pytest
from sr4c_contour.supervisor.plan import (
    plan_graph, PlanError, run_timeout_s, selected_names, write_parameter_files)
import yaml

SCENARIO = """
name: plan_test
defaults:
  path: {a_mm: 5.0}
  robot: {armature_kg_m2: [0.01, 0.01, 0.006, 0.0025, 0.0025, 0.0025]}
  time_law: {type: linear, duration_s: 0.4, settle_s: 0.1}
runs:
  - name: first
    plant: {preset: ideal}
  - name: second
    rates: {control_hz: 500, plant_hz: 5000}
"""


@pytest.fixture
def scenario(tmp_path) -> pathlib.Path:
    """Write the scenario file."""
    path = tmp_path / 'scenario.yaml'
    path.write_text(SCENARIO)
    return path


@pytest.fixture(scope='module')
def planned(tmp_path_factory):
    """Plan the scenario once: (plan, output directory)."""
    tmp = tmp_path_factory.mktemp('plan')
    path = tmp / 'scenario.yaml'
    path.write_text(SCENARIO)
    return plan_graph(str(path), None, tmp / 'out'), tmp / 'out'


def test_plan_of_every_run(planned):
    """Steps, end time, rate, timeout and file places of each run, in the scenario's order."""
    plan, out = planned
    assert [run.name for run in plan.runs] == ['first', 'second']
    first, second = plan.runs
    assert (first.n_steps, first.control_hz) == (501, 1000)   # 0.5 s at 1 kHz, plus step 0
    assert (second.n_steps, second.control_hz) == (251, 500)
    assert first.end_time_s == pytest.approx(0.5) and second.end_time_s == pytest.approx(0.5)
    assert plan.sim_time_s == pytest.approx(1.0)
    out = out.resolve()
    assert first.bag == out / 'bags' / 'first' and first.logs == out / 'logs' / 'first'
    assert first.params == out / 'params' / 'first.yaml'
    assert first.timeout_s == pytest.approx(60.0 + 30.0 + 20.0 * 0.5)
    assert not out.exists()  # planning writes nothing


def test_runs_selects_in_the_given_order(scenario, tmp_path):
    """--runs second: that run only; blanks are ignored."""
    plan = plan_graph(str(scenario), ' second ,', tmp_path / 'out')
    assert [run.name for run in plan.runs] == ['second']
    assert selected_names('') == [] and selected_names(None) == []


@pytest.mark.parametrize('runs, message', [
    ('nosuch', "has no run 'nosuch'"),
    (' , ', "--runs ' , ' names no run"),
])
def test_bad_run_selection_is_refused(scenario, tmp_path, runs, message):
    """An unknown run or an empty selection: PlanError with the reason."""
    with pytest.raises(PlanError, match=message):
        plan_graph(str(scenario), runs, tmp_path / 'out')


def test_missing_scenario_and_infeasible_path_are_refused(tmp_path):
    """A missing file, and a path the core refuses, before any node starts."""
    with pytest.raises(PlanError, match="scenario file 'missing.yaml' does not exist"):
        plan_graph('missing.yaml', None, tmp_path / 'out')
    bad = tmp_path / 'bad.yaml'
    bad.write_text(SCENARIO.replace('a_mm: 5.0', 'a_mm: 400.0'))
    with pytest.raises(PlanError, match='workspace|joint|reach|start point'):
        plan_graph(str(bad), None, tmp_path / 'out')


def test_an_existing_bag_is_refused(scenario, tmp_path):
    """A bag directory of one of the runs exists: refused, nothing overwritten."""
    (tmp_path / 'out' / 'bags' / 'second').mkdir(parents=True)
    with pytest.raises(PlanError, match="bags/second' exists already: choose another --out"):
        plan_graph(str(scenario), None, tmp_path / 'out')


def test_parameter_files_configure_every_node_for_its_run(planned):
    """One file per run, for every node (/**), with the run's name and settings."""
    plan, _ = planned
    write_parameter_files(plan)
    for run, rate in zip(plan.runs, (1000, 500)):
        values = yaml.safe_load(run.params.read_text())['/**']['ros__parameters']
        assert values['run_name'] == run.name
        assert values['rates.control_hz'] == rate
        assert values['time_law.duration_s'] == 0.4 and values['path.a_mm'] == 5.0


def test_run_timeout():
    """robot_sim's 60 s start-up, 30 s, and 20 s per second of sim time, unless fixed."""
    assert run_timeout_s(10.0) == pytest.approx(290.0)
    assert run_timeout_s(10.0, 7.0) == 7.0
