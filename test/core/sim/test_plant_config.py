"""Plant configuration: every field validated, the two presets."""

import math

import numpy as np
import pytest
from sr4c_contour.core.robot.tables import EFFORT_LIMIT_NM
from sr4c_contour.core.sim.plant_config import EncoderConfig, PlantConfig, PlantConfigError
from sr4c_contour.core.sim.plant_presets import ideal_plant_config, realistic_plant_config


@pytest.mark.parametrize('make, match', [
    (lambda: PlantConfig(rate_hz=0.0), r'rate_hz = 0.0 is outside \(0.0'),
    (lambda: PlantConfig(rate_hz=1e3, noise_std_rad=-1e-6), r'noise_std_rad = -1e-06'),
    (lambda: PlantConfig(rate_hz=1e3, actuator_delay_steps=-1), r'actuator_delay_steps = -1'),
    (lambda: PlantConfig(rate_hz=1e3, actuator_delay_steps=1.5), r'actuator_delay_steps must'),
    (lambda: PlantConfig(rate_hz=1e3, seed=-3), r'seed = -3'),
    (lambda: PlantConfig(rate_hz=1e3, torque_limits_nm=(1, 1, 1, 1, 1, 0)),
     r'torque_limits_nm must be 6 finite numbers > 0'),
    (lambda: PlantConfig(rate_hz=1e3, torque_limits_nm=(1, 1, 1)),
     r'torque_limits_nm must have 6 entries'),
    (lambda: PlantConfig(rate_hz=1e3, joint_limit_margin_rad=math.nan),
     r'joint_limit_margin_rad = nan'),
    (lambda: PlantConfig(rate_hz=1e3, friction=(0.1,) * 6), r'friction must be a JointFriction'),
    (lambda: EncoderConfig(1, 50.0), r'counts_per_revolution = 1'),
    (lambda: EncoderConfig(4096, 0.0), r'gear_ratio = 0.0'),
    (lambda: EncoderConfig(4096, 50.0, 'wrist'), r"side must be one of .*'wrist'"),
])
def test_invalid_configuration_names_field_and_range(make, match):
    """Every invalid field raises PlantConfigError naming the field and the allowed range."""
    with pytest.raises(PlantConfigError, match=match):
        make()


def test_presets():
    """Ideal has no non-idealities; realistic has the documented, plausible values."""
    ideal = ideal_plant_config(5000.0)
    assert (ideal.friction, ideal.encoder, ideal.noise_std_rad, ideal.actuator_delay_steps,
            ideal.torque_limits_nm) == (None, None, 0.0, 0, None)
    real = realistic_plant_config(5000.0, seed=7)
    assert real.seed == 7 and real.actuator_delay_steps == 1
    assert real.encoder.joint_step_rad == pytest.approx(2 * math.pi / (2**17 * 50), rel=1e-15)
    assert EncoderConfig(2**17, 50.0, 'joint').joint_step_rad == pytest.approx(
        2 * math.pi / 2**17, rel=1e-15)
    assert np.allclose(real.friction.coulomb_nm, 0.02 * np.array(EFFORT_LIMIT_NM))
    assert all(0.01 <= b <= 0.05 for b in real.friction.viscous_nm_s_per_rad)
    assert real.friction.smoothing_velocity_rad_s == 0.0  # exact stick-slip
    assert real.torque_limits_nm == tuple(EFFORT_LIMIT_NM)
