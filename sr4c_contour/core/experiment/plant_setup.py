"""
The simulated arm of a run: the plant preset with the run's switches.

:func:`make_plant` is what the ``robot_sim`` node steps; :func:`plant_config` applies the
scenario's switches (``plant.friction``, ``plant.noise``, ...) and friction keys to a preset;
:func:`load_plant_code` loads the plant's compiled code before the first command.
"""

import dataclasses
import time

import numpy as np
from sr4c_contour.core.experiment.run_config import RunConfig
from sr4c_contour.core.experiment.run_sections import PlantPreset, PlantSwitch
from sr4c_contour.core.robot.joint_friction import JointFriction
from sr4c_contour.core.sim.plant import SimulatedPlant
from sr4c_contour.core.sim.plant_config import PlantConfig
from sr4c_contour.core.sim.plant_presets import ideal_plant_config, realistic_plant_config


# Each plant switch of the scenario and the PlantConfig fields it sets.
PLANT_SWITCHES = {
    'friction': ('friction',),
    'quantisation': ('encoder',),
    'noise': ('noise_std_rad',),
    'actuator_delay': ('actuator_delay_steps',),
    'torque_limits': ('torque_limits_nm',),
}


def plant_config(config: RunConfig) -> PlantConfig:
    """
    Return the plant preset of a run with its switches (plant.friction, ...) applied.

    The preset's torque limits, when on, are the arm's effort limits (the SR4C's
    ``EFFORT_LIMIT_NM``, a URDF arm's ``<limit effort>``); its friction the run's keys.

    :param config: the run.
    :return: the plant configuration.
    """
    settings = config.plant
    rate, seed = float(config.rates.plant_hz), settings.seed
    preset = (ideal_plant_config if settings.preset is PlantPreset.IDEAL
              else realistic_plant_config)(rate, seed)
    realistic, ideal = realistic_plant_config(rate, seed), ideal_plant_config(rate, seed)
    changes = {}
    for part, fields in PLANT_SWITCHES.items():
        switch = settings.switch(part)
        if switch is not PlantSwitch.PRESET:
            source = realistic if switch is PlantSwitch.ON else ideal
            changes.update({name: getattr(source, name) for name in fields})
    plant = dataclasses.replace(preset, **changes)
    arm = {}  # the arm's own torque limits and friction, set at once (its joint count)
    if plant.torque_limits_nm is not None:
        arm['torque_limits_nm'] = config.robot.effort_limits_nm
    if plant.friction is not None:
        stribeck = any(s > 0.0 for s in settings.stribeck_nm)
        arm['friction'] = JointFriction(
            coulomb_nm=settings.coulomb_friction_nm,
            viscous_nm_s_per_rad=settings.viscous_friction_nm_s_per_rad,
            smoothing_velocity_rad_s=plant.friction.smoothing_velocity_rad_s,
            stribeck_nm=settings.stribeck_nm if stribeck else None,
            stribeck_velocity_rad_s=settings.stribeck_velocity_rad_s if stribeck else None)
    return dataclasses.replace(plant, **arm) if arm else plant


def make_plant(config: RunConfig, q0: np.ndarray) -> SimulatedPlant:
    """
    Build the simulated arm of a run, at rest at q0 (drives holding it against gravity).

    :param config: the run.
    :param q0: initial joint positions.
    :return: the plant.
    """
    return SimulatedPlant(config.robot.model(), plant_config(config), q0)


def load_plant_code(config: RunConfig, q0: np.ndarray) -> float:
    """
    Step a throwaway plant of this run once, so that every kernel a plant step calls is loaded.

    numba loads a kernel from its cache (or compiles it) at the kernel's first call: without
    this, the simulator would pay for it at the first command, a fraction of a second on a
    busy machine. The plant made here is discarded; the run's plant is untouched.

    :param config: the run (its plant preset decides the substep kernel).
    :param q0: joint positions to start from.
    :return: wall time taken, s.
    """
    start = time.perf_counter()
    make_plant(config, q0).step(np.zeros(config.robot.joint_count), config.control_period_s)
    return time.perf_counter() - start
