"""The controller's nominal friction model and its file."""

import math

import numpy as np
import pytest

from sr4c_contour.core.control.friction import (
    FrictionModelError, load_friction_model, write_friction_model)
from sr4c_contour.core.robot.joint_friction import JointFriction


def test_torque_is_smooth_coulomb_plus_viscous():
    """F_c tanh(v / v_s) + B v, checked on single joints by hand."""
    model = JointFriction((0.4, 0.4, 0.24, 0.08, 0.08, 0.04),
                          (0.04, 0.04, 0.03, 0.01, 0.01, 0.01), 1e-3)
    v = np.array([0.5, -0.5, 0.0, 1e-3, -2e-3, 1.0])
    torque = model.torque(v)
    assert torque[0] == pytest.approx(0.4 * math.tanh(500.0) + 0.04 * 0.5, rel=1e-15)
    assert torque[1] == pytest.approx(-torque[0], rel=1e-15)
    assert torque[2] == 0.0
    assert torque[3] == pytest.approx(0.08 * math.tanh(1.0) + 1e-5, rel=1e-15)
    assert torque[4] == pytest.approx(-0.08 * math.tanh(2.0) - 2e-5, rel=1e-15)


def test_file_round_trip_with_standard_errors(tmp_path):
    """What write_friction_model writes, load_friction_model reads back exactly."""
    model = JointFriction((0.1, 0.2, 0.3, 0.4, 0.5, 0.6), (1e-3, 2e-3, 3e-3, 4e-3, 5e-3, 6e-3),
                          2e-3, (1e-4,) * 6, (2e-5,) * 6)
    path = tmp_path / 'friction.yaml'
    write_friction_model(path, model)
    again = load_friction_model(path, 2e-3)
    assert again == model
    assert 'joint_3' in path.read_text() and 'coulomb_nm_std' in path.read_text()


@pytest.mark.parametrize('text, match', [
    ('type: something\n', 'type: joint_friction'),
    ('type: joint_friction\njoints: {joint_1: {coulomb_nm: 1, viscous_nm_s_per_rad: 0}}\n',
     'joints must map each of joint_1'),
    ('type: joint_friction\njoints:\n' + ''.join(
        f'  joint_{i}: {{coulomb_nm: 0.1}}\n' for i in range(1, 7)),
     'joint_1 has no viscous_nm_s_per_rad'),
    ('type: joint_friction\njoints:\n' + ''.join(
        f'  joint_{i}: {{coulomb_nm: -0.1, viscous_nm_s_per_rad: 0.0}}\n' for i in range(1, 7)),
     'coulomb_nm must be 6 finite numbers >= 0'),
    ('type: joint_friction\njoints:\n' + ''.join(
        f'  joint_{i}: {{coulomb_nm: 0.1, viscous_nm_s_per_rad: 0.0, stiction: 1}}\n'
        for i in range(1, 7)), r"unknown key\(s\) \['stiction'\]"),
    (': not yaml: [', 'not valid YAML'),
])
def test_bad_files_are_refused_with_the_entry(tmp_path, text, match):
    """A broken file names the entry and what is allowed."""
    path = tmp_path / 'f.yaml'
    path.write_text(text)
    with pytest.raises(FrictionModelError, match=match):
        load_friction_model(path)
    with pytest.raises(FrictionModelError, match='cannot read'):
        load_friction_model(tmp_path / 'missing.yaml')
