"""
A run of an arm from its URDF: the keys, the plant from the same URDF, the checked start.

Oracles: the URDF file itself read with the standard library's XML parser (names, effort
limits, <dynamics>), the documented friction rule applied to those numbers, and Universal
Robots' published DH chain of the UR5 (test/core/conftest.py) for the start pose.
"""

import pathlib
import xml.etree.ElementTree as ElementTree

import numpy as np
import pytest
from sr4c_contour.core.experiment.plant_setup import make_plant, plant_config
from sr4c_contour.core.experiment.run_config import make_run_config
from sr4c_contour.core.experiment.run_setup import build_setup
from sr4c_contour.core.experiment.scenario import load_scenario, ScenarioError
from sr4c_contour.core.robot.description import urdf_path
from sr4c_contour.core.sim.plant_presets import (
    REALISTIC_COULOMB_NM, REALISTIC_VISCOUS_NM_S_RAD)

ROOT = pathlib.Path(__file__).resolve().parents[3]
UR5 = 'example-robot-data:ur_description/urdf/ur5_robot.urdf'
ARM = {'robot.urdf_file': UR5, 'robot.tcp_frame': 'tool0'}
PANDA = 'example-robot-data:panda_description/urdf/panda.urdf'


def _urdf_joints(text: str) -> list[tuple[str, float, float, float]]:
    """Return (name, effort, friction, damping) of each revolute joint, in file order."""
    joints = []
    for joint in ElementTree.fromstring(text).iter('joint'):
        if joint.get('type') == 'revolute':
            dynamics = joint.find('dynamics')
            joints.append((joint.get('name'), float(joint.find('limit').get('effort')),
                           float(dynamics.get('friction', 0.0)) if dynamics is not None else 0.0,
                           float(dynamics.get('damping', 0.0)) if dynamics is not None else 0.0))
    return joints


def test_a_urdf_arm_takes_its_names_limits_and_the_friction_rule():
    config = make_run_config('ur5', {**ARM, 'plant.preset': 'realistic'})
    joints = _urdf_joints(urdf_path(UR5).read_text())
    assert config.robot.joint_names == tuple(name for name, *_ in joints)
    efforts = np.array([effort for _, effort, *_ in joints])
    assert all(friction == 0.0 and damping == 0.0 for *_, friction, damping in joints)
    # the documented rule where <dynamics> is zero: Coulomb 2 %, viscous 0.002 s/rad x effort
    np.testing.assert_allclose(config.plant.coulomb_friction_nm, 0.02 * efforts, rtol=1e-15)
    np.testing.assert_allclose(config.plant.viscous_friction_nm_s_per_rad, 0.002 * efforts,
                               rtol=1e-15)
    assert config.robot.armature_kg_m2 == (0.0,) * 6
    plant = plant_config(config)
    np.testing.assert_array_equal(plant.torque_limits_nm, efforts)
    np.testing.assert_array_equal(plant.friction.coulomb_nm, config.plant.coulomb_friction_nm)


def test_the_urdf_dynamics_win_over_the_rule_where_given(tmp_path):
    text = urdf_path(UR5).read_text()
    edited = text.replace('<dynamics damping="0.0" friction="0.0"/>',
                          '<dynamics damping="0.7" friction="1.9"/>', 1)
    assert edited != text
    path = tmp_path / 'ur5_friction.urdf'
    path.write_text(edited)
    config = make_run_config('ur5', {'robot.urdf_file': str(path), 'robot.tcp_frame': 'tool0'})
    assert config.plant.coulomb_friction_nm[0] == 1.9
    assert config.plant.viscous_friction_nm_s_per_rad[0] == 0.7
    assert config.plant.coulomb_friction_nm[1] == 0.02 * 150.0


def test_given_keys_win_and_a_change_elsewhere_keeps_them():
    given = [1.0, 1.0, 1.0, 0.2, 0.2, 0.2]
    config = make_run_config('ur5', {**ARM, 'plant.coulomb_friction_nm': given,
                                     'robot.armature_kg_m2': [0.1] * 6})
    assert config.plant.coulomb_friction_nm == tuple(given)
    assert config.robot.armature_kg_m2 == (0.1,) * 6
    changed = config.with_values({'plant.seed': 5, 'robot.armature_kg_m2': [0.2] * 6})
    assert changed.plant.coulomb_friction_nm == tuple(given)
    back = config.with_values({'robot.urdf_file': '', 'robot.tcp_frame': '',
                               'plant.coulomb_friction_nm': list(REALISTIC_COULOMB_NM)})
    assert back.robot.joint_names[0] == 'joint_1'


def test_the_sr4c_keeps_its_declared_defaults():
    config = make_run_config('sr4c', {})
    assert config.robot.arm_defaults() == {}
    assert config.plant.coulomb_friction_nm == REALISTIC_COULOMB_NM
    assert config.plant.viscous_friction_nm_s_per_rad == REALISTIC_VISCOUS_NM_S_RAD


@pytest.mark.parametrize('values, match', [
    ({'robot.urdf_file': UR5, 'robot.tcp_frame': 'flange'}, r"no frame 'flange' for the tool"),
    ({'robot.urdf_file': '/no/such/arm.urdf', 'robot.tcp_frame': 'tool0'},
     r"no URDF file '/no/such/arm.urdf'"),
    ({'robot.urdf_file': PANDA, 'robot.tcp_frame': 'panda_hand_tcp'},
     r"'tool.ik_seed_rad' must have 7 entries, got 6"),
    ({'robot.urdf_file': PANDA, 'robot.tcp_frame': 'panda_link5'},
     r"the chain to 'panda_link5' has 5 movable joints"),
    ({**ARM, 'plant.coulomb_friction_nm': [0.0, 0.0, 0.0, 0.0, 0.0, 30.0]},
     r'Coulomb friction 30.0 N m of wrist_3_joint is more than its effort limit 28.0'),
])
def test_bad_arms_are_refused_naming_the_key(values, match):
    with pytest.raises(ScenarioError, match=match):
        make_run_config('bad', values)


def test_the_arms_scenario_starts_where_the_dh_chain_puts_the_path(ur5_dh_tool0):
    scenario = load_scenario(ROOT / 'config' / 'arms_experiment.yaml')
    run = scenario.run('ur5_realistic_compensated')
    assert run.robot.urdf_file == UR5  # not made relative to the scenario's directory
    setup = build_setup(run)
    start = setup.commanded_path.derivatives(setup.commanded_path.u_start, 0)[0]
    oracle = ur5_dh_tool0(setup.q0)
    # the IK's position tolerance is far below 1 nm; the DH chain agrees with Pinocchio to 1e-9
    np.testing.assert_allclose(oracle[:3, 3], start, rtol=0.0, atol=1e-8)
    np.testing.assert_allclose(oracle[:3, :3], setup.tool_rotation, rtol=0.0, atol=1e-7)
    assert np.all(setup.q0 >= -2 * np.pi) and np.all(setup.q0 <= 2 * np.pi)
    plant = make_plant(run, setup.q0)
    np.testing.assert_allclose(plant.q, setup.q0, rtol=0.0, atol=0.0)


def test_a_redundant_arm_takes_seven_joints_and_rests_mid_range():
    """The Panda: 7 joints from the URDF; the rest posture defaults to the ranges' middles."""
    config = make_run_config('panda', {'robot.urdf_file': PANDA,
                                       'robot.tcp_frame': 'panda_hand_tcp',
                                       'tool.ik_seed_rad': [0.0] * 7,
                                       'controller.friction_model.coulomb_nm': [1.0] * 7,
                                       'controller.friction_model.viscous_nm_s_per_rad':
                                       [0.0] * 7})
    joints = _urdf_joints(urdf_path(PANDA).read_text())[:7]  # the fingers are prismatic
    assert config.robot.joint_names == tuple(name for name, *_ in joints)
    limits = [(float(j.find('limit').get('lower')), float(j.find('limit').get('upper')))
              for j in ElementTree.fromstring(urdf_path(PANDA).read_text()).iter('joint')
              if j.get('type') == 'revolute']
    assert config.controller.null_space.rest_posture_rad == tuple(
        0.5 * (lower + upper) for lower, upper in limits)


def test_the_arms_scenario_runs_the_panda_from_a_checked_start():
    run = load_scenario(ROOT / 'config' / 'arms_experiment.yaml').run(
        'panda_realistic_compensated')
    setup = build_setup(run)
    assert setup.q0.shape == (7,)
    plant = make_plant(run, setup.q0)
    np.testing.assert_allclose(plant.q, setup.q0, rtol=0.0, atol=0.0)
    np.testing.assert_array_equal(plant.config.torque_limits_nm, (87.0,) * 4 + (12.0,) * 3)
