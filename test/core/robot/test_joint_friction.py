"""The one friction type of the plant and the controller: its checks and its torque."""

import math

import numpy as np
import pytest
from sr4c_contour.core.robot.joint_friction import JointFriction, JointFrictionError
from sr4c_contour.core.sim.plant_config import PlantConfig


@pytest.mark.parametrize('make, match', [
    (lambda: JointFriction(coulomb_nm=(0.0,) * 6, viscous_nm_s_per_rad=(0.1,) * 5 + (-0.1,)),
     r'viscous_nm_s_per_rad must be 6 finite numbers >= 0'),
    (lambda: JointFriction(coulomb_nm=(0.1,) * 6, viscous_nm_s_per_rad=(0.1,) * 5),
     r'viscous_nm_s_per_rad must have 6 entries'),
    (lambda: JointFriction((math.nan,) * 6, (0.0,) * 6), 'coulomb_nm must be 6 finite numbers'),
    (lambda: JointFriction((0.1,) * 6, (0.0,) * 6, -1.0),
     r'smoothing_velocity_rad_s must be a number in \[0, 10\]'),
    (lambda: JointFriction((0.1,) * 6, (0.0,) * 6, 0.0, coulomb_std_nm=(0.1,) * 3),
     'coulomb_std_nm must have 6 entries'),
])
def test_invalid_friction_names_the_field(make, match):
    """A negative, non-finite or mis-sized entry is refused, naming the field."""
    with pytest.raises(JointFrictionError, match=match):
        make()


def test_one_field_order_for_both_users():
    """Coulomb first, then viscous, as the controller's model always had it."""
    friction = JointFriction((0.4,) * 6, (0.04,) * 6, 0.0)
    assert friction.coulomb_nm == (0.4,) * 6 and friction.viscous_nm_s_per_rad == (0.04,) * 6
    assert friction.joint_count == 6
    assert PlantConfig(rate_hz=1e3, friction=friction).friction is friction


def test_torque_is_the_law_with_the_sign_its_smoothing_says():
    """The tanh for v_s > 0 (the controller's), the plain sign for v_s = 0, by hand."""
    v = np.array([0.5, -0.5, 0.0, 1e-3, -2e-3, 1.0])
    smooth = JointFriction((0.4,) * 6, (0.04,) * 6, 1e-3).torque(v)
    assert smooth[0] == pytest.approx(0.4 * math.tanh(500.0) + 0.02, rel=1e-15)
    assert smooth[3] == pytest.approx(0.4 * math.tanh(1.0) + 4e-5, rel=1e-15)
    exact = JointFriction((0.4,) * 6, (0.04,) * 6, 0.0).torque(v)
    np.testing.assert_array_equal(exact, 0.4 * np.array([1, -1, 0, 1, -1, 1]) + 0.04 * v)
