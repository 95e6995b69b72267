"""Laps and learning in the closed loop: scenario keys, refusals, and learning on the arm."""

import numpy as np
import pytest
from sr4c_contour.core.experiment.closed_loop import run_closed_loop
from sr4c_contour.core.experiment.lap_records import lap_rows
from sr4c_contour.core.experiment.run_path import (
    build_time_law, path_definition, path_from_definition)
from sr4c_contour.core.experiment.run_setup import build_setup
from sr4c_contour.core.experiment.scenario import make_run_config, ScenarioError
from sr4c_contour.core.geometry.laps import LapTimeLaw

# A small lemniscate (a = 10 mm, 52 mm long, 1.2 s a lap at 50 mm/s) keeps the runs short.
SMALL = {'path': {'type': 'nurbs', 'a_mm': 10.0, 'n_points': 64},
         'time_law': {'type': 'constant_feed', 'settle_s': 0.0}}


def test_laps_make_a_lap_time_law_of_whole_control_periods():
    """time_law.laps: 3 gives three laps, each a whole number of control periods long."""
    config = make_run_config('laps', {**SMALL, 'time_law': {**SMALL['time_law'], 'laps': 3}})
    curve = path_from_definition(path_definition(config))
    law = build_time_law(config, curve)
    assert isinstance(law, LapTimeLaw) and law.laps == 3
    samples = law.lap_period_s / config.control_period_s
    assert samples == pytest.approx(round(samples), abs=1e-9)
    assert law.lap_period_s - law.lap_law.duration_s < config.control_period_s
    single = build_time_law(config.with_values(time_law__laps=1), curve)
    assert single.duration_s == law.lap_law.duration_s
    setup = build_setup(config)
    assert setup.n_steps == int(round(law.duration_s / config.control_period_s)) + 1


def test_laps_on_an_open_path_and_learning_on_other_laws_are_refused():
    """An open path cannot be driven twice; learning needs a task-space law with frame gains."""
    open_path = {'path': {'type': 'nurbs', 'parametrisation': 'paper_lobes'},
                 'time_law': {'type': 'constant_feed', 'laps': 2}}
    config = make_run_config('open', open_path)
    with pytest.raises(ScenarioError, match="'time_law.laps' = 2: .*closed path"):
        build_time_law(config, path_from_definition(path_definition(config)))
    with pytest.raises(ScenarioError, match='time_law.laps'):
        make_run_config('bad', {'time_law': {'laps': 0}})
    # refused when the run is made (the law's gains say whether it can learn), not at run time
    with pytest.raises(ScenarioError, match="'controller.learning.gain' = 0.5 needs"):
        make_run_config('pd', {**SMALL, 'controller': {'type': 'joint_pd',
                                                       'learning': {'gain': 0.5}}})


def test_learning_over_laps_removes_the_friction_error_on_the_arm():
    """
    On the arm with friction (the paper's law, no compensation) each lap learns half the error.

    gamma = 0.5: with an exact model the repeating error would fall to 0.5 and 0.25 of the
    first lap's in laps 2 and 3; the loop's delay and estimator lag, the joint-reversal steps
    above the 20 Hz Q-filter and the model's neglect of the law's frame-rate terms leave more,
    so the bounds are 0.65 and 0.4. Without learning the second lap repeats the first to
    within 5 % (the first starts at rest on the path, the second with the friction offset the
    first left).
    """
    base = {**SMALL, 'time_law': {**SMALL['time_law'], 'laps': 3},
            'plant': {'preset': 'ideal', 'friction': 'on'}}
    learning = run_closed_loop(make_run_config(
        'ilc', {**base, 'controller': {'learning': {'gain': 0.5, 'cutoff_hz': 20.0}}}))
    rms = [row.rms_um for row in lap_rows(learning)]
    assert len(rms) == 3
    assert rms[1] < 0.65 * rms[0] and rms[2] < 0.4 * rms[0], rms
    plain = run_closed_loop(make_run_config(
        'plain', {**base, 'time_law': {**base['time_law'], 'laps': 2}}))
    repeat = [row.rms_um for row in lap_rows(plain)]
    np.testing.assert_allclose(repeat[1], repeat[0], rtol=0.05)
    # The first lap learns nothing yet: it is the plain run's, bit for bit.
    assert repeat[0] == rms[0]
