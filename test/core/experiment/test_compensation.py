"""
The compensated controller of the paper experiment reaches the issue's numbers on full runs.

These run the scenario's own runs offline (the node graph computes the same numbers bit for
bit, test/graph/test_full_graph.py). The targets are the issue's (contour error to the
commanded path over the full run): the compensated controller <= 9.9 um max and <= 1.5 um RMS
(Eq. 37), the identified friction model (config/identified_friction.yaml, from
``identify_friction``) with a 50 Hz DOB <= 2.0 / 0.5 um, the ideal plant with the observer
<= 0.1 / 0.02 um. The second friction set (plant
Coulomb x1.3, viscous x0.7, another noise seed, the controller's model 20 % below it) checks
that the result is not tuned to the preset's friction.
"""

import pathlib

import pytest

from sr4c_contour.core.experiment.closed_loop import run_closed_loop
from sr4c_contour.core.experiment.metrics import max_abs, rms_time_integral
from sr4c_contour.core.experiment.scenario import load_scenario

SCENARIO = pathlib.Path(__file__).resolve().parents[3] / 'config' / 'paper_experiment.yaml'


@pytest.mark.parametrize('run, max_um, rms_um', [
    ('nurbs_realistic_compensated_friction_b', 9.9, 1.5),
    ('nurbs_realistic_identified', 2.0, 0.5),
    ('nurbs_ideal_observer', 0.1, 0.02),
])
def test_full_run_reaches_the_targets(run, max_um, rms_um):
    """Max and RMS (Eq. 37) of the true contour error over the whole run."""
    config = load_scenario(SCENARIO).run(run)
    record = run_closed_loop(config)
    error = record.contour_error_commanded_m
    assert max_abs(error) * 1e6 <= max_um
    assert rms_time_integral(record.t_s, error) * 1e6 <= rms_um
    assert record.metadata['saturated_steps'] == 0


def test_the_second_friction_set_is_what_the_plant_gets():
    """The run's plant friction differs from the preset; the controller's model is its own."""
    scenario = load_scenario(SCENARIO)
    preset, other = scenario.run('nurbs_realistic_compensated'), scenario.run(
        'nurbs_realistic_compensated_friction_b')
    for key, factor in (('plant.coulomb_friction_nm', 1.3),
                        ('plant.viscous_friction_nm_s_per_rad', 0.7)):
        assert other[key] == pytest.approx([factor * x for x in preset[key]], rel=1e-12)
    assert other['plant.seed'] != preset['plant.seed']
    assert other['controller.friction_model.coulomb_nm'] == pytest.approx(
        [0.8 * x for x in other['plant.coulomb_friction_nm']], rel=1e-12)
