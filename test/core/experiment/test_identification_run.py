"""
identify_friction on a plant with known friction: the command recovers it, writes the file.

And the observer replay it fits on is the controller's own observer, bit for bit.
"""

import pathlib

import numpy as np
import pytest
from sr4c_contour.analysis.identify_cli import main
from sr4c_contour.core.control.friction import load_friction_model
from sr4c_contour.core.control.identification import IdentificationError
from sr4c_contour.core.experiment.controller_stack import ControllerStack
from sr4c_contour.core.experiment.identification_run import (
    identification_config, identify_from_measurements, replay_observer)
from sr4c_contour.core.experiment.plant_setup import make_plant
from sr4c_contour.core.experiment.run_setup import build_setup
from sr4c_contour.core.experiment.scenario import load_scenario, make_run_config
from sr4c_contour.core.experiment.setpoints import SetpointGenerator

SCENARIO_FILE = pathlib.Path(__file__).resolve().parents[3] / 'config' / 'paper_experiment.yaml'
# The second friction set of the issue (Coulomb x1.3, viscous x0.7 the realistic preset's) and
# another noise seed, on a lemniscate of half the size (5.3 s a lap) to keep the test short.
COULOMB = np.array([0.52, 0.52, 0.312, 0.104, 0.104, 0.052])
VISCOUS = np.array([0.028, 0.028, 0.021, 0.007, 0.007, 0.007])
SCENARIO = f"""
name: identification_test
defaults:
  path: {{type: nurbs, a_mm: 50.0}}
  time_law: {{type: constant_feed, laps: 3}}
  plant: {{preset: realistic, seed: 2, coulomb_friction_nm: {COULOMB.tolist()},
          viscous_friction_nm_s_per_rad: {VISCOUS.tolist()}}}
  controller: {{observer: {{bandwidth_hz: 50.0}}, friction_feedforward: true,
               learning: {{gain: 0.5}}}}
runs:
  - name: lap
"""


def test_identification_lap_is_one_lap_with_the_observer_and_no_feedforward(tmp_path):
    """Whatever the run asks for, the lap has the DOB, no feed-forward and no learning."""
    path = tmp_path / 'scenario.yaml'
    path.write_text(SCENARIO)
    lap = identification_config(load_scenario(path).run('lap'))
    assert lap['time_law.laps'] == 1 and lap['controller.velocity_source'] == 'observer'
    assert lap['controller.disturbance_compensation'] is True
    assert lap['controller.friction_feedforward'] is False
    assert lap['controller.learning.gain'] == 0.0
    assert lap['plant.coulomb_friction_nm'] == COULOMB.tolist()
    assert lap.name == 'lap_identification'


def test_identify_friction_recovers_a_known_friction(tmp_path, capsys):
    """
    One lap with a 50 Hz DOB recovers the plant's friction (which the controller never sees).

    Tolerances, from what limits each estimate: Coulomb friction is the level of the
    disturbance torque on every sliding sample, 1 % (the observer's remaining lag and the
    quantisation noise through the model, a few 1e-3 N m against 0.05-0.5 N m); viscous
    friction is the slope over the joint's speed range, 10 % where that range reaches
    0.1 rad/s (joints 1, 3-6: B v there is 1e-3..4e-3 N m, the residuals 1e-4..3e-3 N m).
    Joint 2 barely moves (0.03 rad/s at most): B v < 1e-3 N m is under its residual, so its
    viscous friction is not identifiable, and the report must say so by its standard error.
    """
    path = tmp_path / 'scenario.yaml'
    path.write_text(SCENARIO)
    out = tmp_path / 'friction.yaml'
    assert main([str(path), '--run', 'lap', '--out', str(out)]) == 0
    printed = capsys.readouterr().out
    rows = [line for line in printed.splitlines() if line.startswith('joint_')]
    assert len(rows) == 6 and all(row.count(' +- ') == 2 for row in rows)
    assert str(out) in printed
    model = load_friction_model(out)
    coulomb = np.array(model.coulomb_nm)
    viscous = np.array(model.viscous_nm_s_per_rad)
    np.testing.assert_allclose(coulomb, COULOMB, rtol=0.01)
    identifiable = [0, 2, 3, 4, 5]
    np.testing.assert_allclose(viscous[identifiable], VISCOUS[identifiable], rtol=0.10)
    assert model.viscous_std_nm_s_per_rad[1] > 0.5 * VISCOUS[1]
    assert all(std > 0.0 for std in model.coulomb_std_nm)


def test_the_replayed_observer_is_the_controllers_own_bit_for_bit():
    """
    replay_observer on a lap's measurements and commands gives the live DOB's estimates.

    The oracle is the controller itself: a lap run with the observer as velocity source and
    its disturbance estimate fed back, on the realistic plant with its one-step drive delay.
    The replay sees only the measured positions and the commands, as a bag holds them.
    """
    config = make_run_config('replay', {
        'path': {'type': 'nurbs', 'a_mm': 10.0, 'n_points': 64},
        'time_law': {'type': 'constant_feed', 'settle_s': 0.0},
        'plant': {'preset': 'realistic'},
        'controller': {'velocity_source': 'observer', 'disturbance_compensation': True,
                       'observer': {'bandwidth_hz': 80.0}}})
    assert config['controller.actuator_delay_steps'] == 1
    setup = build_setup(config)
    generator = SetpointGenerator(setup.commanded_path, setup.time_law)
    plant = make_plant(config, setup.q0)
    q_measured = plant.measure()
    stack = ControllerStack(config, setup.commanded_path, setup.tool_rotation,
                            setup.plane_normal, q_measured)
    rows = []
    for k in range(setup.n_steps):
        if k:
            q_measured = plant.measure()
        output = stack.step(q_measured, generator.sample(k * config.control_period_s))
        observer = stack.pipeline.observer
        rows.append((q_measured, output.tau_nm, observer.velocity_rad_s,
                     -observer.disturbance_nm))
        plant.step(output.tau_nm, config.control_period_s)
    q, tau, velocity, friction = (np.array(column) for column in zip(*rows))
    replayed_velocity, replayed_friction = replay_observer(config, q, tau)
    np.testing.assert_array_equal(replayed_velocity, velocity)
    np.testing.assert_array_equal(replayed_friction, friction)
    assert np.max(np.abs(friction)) > 0.3   # the lap did meet friction (0.4 N m on joint 1)


@pytest.mark.parametrize('q, tau, match', [
    (np.zeros((5, 6)), np.zeros((4, 6)), r'same K >= 2'),
    (np.zeros((1, 6)), np.zeros((1, 6)), r'same K >= 2'),
    (np.zeros((5, 5)), np.zeros((5, 5)), r'\(K, 6\)'),
    (np.full((5, 6), np.nan), np.zeros((5, 6)), 'non-finite'),
])
def test_a_malformed_recorded_lap_is_refused(q, tau, match):
    """Shapes and values that no lap has are refused with what was expected."""
    config = make_run_config('bad', {})
    with pytest.raises(IdentificationError, match=match):
        replay_observer(config, q, tau)


def _baseline_lap(config):
    """Run a lap with the run's own controller; return (measured q, commands) per step."""
    setup = build_setup(config)
    generator = SetpointGenerator(setup.commanded_path, setup.time_law)
    plant = make_plant(config, setup.q0)
    q_measured = plant.measure()
    stack = ControllerStack(config, setup.commanded_path, setup.tool_rotation,
                            setup.plane_normal, q_measured)
    positions, commands = np.empty((setup.n_steps, 6)), np.empty((setup.n_steps, 6))
    for k in range(setup.n_steps):
        if k:
            q_measured = plant.measure()
        output = stack.step(q_measured, generator.sample(k * config.control_period_s))
        positions[k], commands[k] = q_measured, output.tau_nm
        plant.step(output.tau_nm, config.control_period_s)
    return positions, commands


def test_a_baseline_lap_says_what_it_does_not_determine():
    """
    Issue 25, item 7c: the default (uncompensated) lap of nurbs_realistic, as from a bag.

    Replayed at the run's own 200 Hz pole (what --bag used without --observer-hz) joints 1-3
    are noise-dominated; before, joint 2 read 0.526 +- 0.008 N m (the plant's 0.40) and
    viscous 0 on joints 1-3 with no note. Replayed at 50 Hz the same lap gives every Coulomb
    friction within 2e-3 N m of the plant (a tolerance 5x the worst standard error seen at
    50 Hz on this lap, 0.0004) and leaves joint 2's viscous friction undetermined (it slides
    only between about 0.01 and 0.03 rad/s).
    """
    run = load_scenario(SCENARIO_FILE).run('nurbs_realistic')
    positions, commands = _baseline_lap(run)
    fast = identify_from_measurements(run, positions, commands)
    noisy = {f.joint for f in fast.fits if any(n.startswith('noise-dominated') for n in f.notes)}
    assert {'joint_1', 'joint_2', 'joint_3'} <= noisy, [f.notes for f in fast.fits]
    slow = identify_from_measurements(run, positions, commands, observer_bandwidth_hz=50.0)
    plant = np.array(run['plant.coulomb_friction_nm'])
    np.testing.assert_allclose([f.coulomb_nm for f in slow.fits], plant, atol=2e-3)
    undetermined = {f.joint: f.notes for f in slow.fits if f.notes}
    assert list(undetermined) == ['joint_2'], undetermined
    assert 'viscous friction undetermined' in undetermined['joint_2'][0]
