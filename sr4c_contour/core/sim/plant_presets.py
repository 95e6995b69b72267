"""The two plant presets: ideal (no non-idealities) and realistic (a small harmonic-drive arm)."""

from sr4c_contour.core.robot.joint_friction import JointFriction
from sr4c_contour.core.robot.tables import EFFORT_LIMIT_NM
from sr4c_contour.core.sim.plant_config import EncoderConfig, PlantConfig, Vector6


def ideal_plant_config(rate_hz: float, seed: int = 0) -> PlantConfig:
    """
    Return a plant without non-idealities: no friction, exact readings, no delay, no limits.

    :param rate_hz: integration rate.
    :param seed: noise seed (unused while the noise is zero; kept for a uniform interface).
    :return: the configuration.
    """
    return PlantConfig(rate_hz=rate_hz, seed=seed)


# Assumed values for a small 6-axis arm with 1-2 kg links (not from the paper, which gives
# none); see realistic_plant_config for the reasoning.
REALISTIC_GEAR_RATIO = 50.0
REALISTIC_ENCODER_COUNTS = 2**17
REALISTIC_VISCOUS_NM_S_RAD: Vector6 = (0.04, 0.04, 0.03, 0.01, 0.01, 0.01)
REALISTIC_COULOMB_FRACTION = 0.02
REALISTIC_COULOMB_NM: Vector6 = tuple(REALISTIC_COULOMB_FRACTION * limit
                                      for limit in EFFORT_LIMIT_NM)


def realistic_plant_config(rate_hz: float, seed: int = 0) -> PlantConfig:
    """
    Return a plant with typical non-idealities of a small harmonic-drive arm.

    All values are assumptions from typical datasheet ranges, not from the paper:

    - Encoders: 17-bit (131072 counts/rev) single-turn absolute encoders on the motors, 50:1
      harmonic drives (CSF/CSG-14..20 class units come in 50..160:1): joint step
      ``2 pi / (131072 * 50) = 9.6e-7 rad`` (about 0.5 um at the 0.5 m reach).
    - Measurement noise: 1.0e-6 rad standard deviation on the joint angle before the count
      (about one count of jitter); transmission error of the drive is not modelled.
    - Viscous friction (0.04, 0.04, 0.03, 0.01, 0.01, 0.01) N m s/rad at the joints: the
      0.01-0.05 N m s/rad of small harmonic drives at room temperature.
    - Coulomb friction 2 % of the rated torque (1-5 % is typical of harmonic drives):
      (0.4, 0.4, 0.24, 0.08, 0.08, 0.04) N m, exact stick-slip (no smoothing).
    - Actuator delay: one control step (drive bus and current loop).
    - Torque saturation at the rated torques ``EFFORT_LIMIT_NM`` = (20, 20, 12, 4, 4, 2) N m.

    The reflected rotor inertia (armature) of the drives is not part of this configuration: it
    belongs to the robot model the plant integrates (``RobotModel(armature_kg_m2=...)``, scenario
    key ``robot.armature_kg_m2``); without it the wrist links are very light (~5e-5 kg m^2 on
    joint 6).

    :param rate_hz: integration rate.
    :param seed: seed of the measurement noise.
    :return: the configuration.
    """
    return PlantConfig(
        rate_hz=rate_hz,
        friction=JointFriction(coulomb_nm=REALISTIC_COULOMB_NM,
                               viscous_nm_s_per_rad=REALISTIC_VISCOUS_NM_S_RAD,
                               smoothing_velocity_rad_s=0.0),
        encoder=EncoderConfig(REALISTIC_ENCODER_COUNTS, REALISTIC_GEAR_RATIO, 'motor'),
        noise_std_rad=1.0e-6,
        seed=seed,
        actuator_delay_steps=1,
        torque_limits_nm=tuple(EFFORT_LIMIT_NM),
    )
