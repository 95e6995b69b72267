"""The safe-state brake: gravity compensation plus joint damping, and a damping that is stable."""

import math
from typing import Sequence

import numpy as np
from sr4c_contour.core.robot.model import RobotModel
from sr4c_contour.core.sim.plant import PlantInputError, state_vector


def safe_torque(model: RobotModel, q: np.ndarray, v: np.ndarray,
                damping_nm_s_rad: float | Sequence[float]) -> np.ndarray:
    """
    Return the brake torque ``g(q) - D v``: gravity compensation plus joint damping.

    Held for ``T`` seconds per sample (a control step), explicit damping of a joint of inertia
    ``M_ii`` is stable only for ``D_i T / M_ii < 2``; keep ``D_i T / M_ii`` well below 1 (see
    :func:`brake_damping`). With the plant's own model the arm then loses kinetic energy at
    the rate ``v' D v`` (the Coriolis terms do no work) and comes to rest.

    :param model: model used for the gravity torques.
    :param q: joint positions (6,) in rad.
    :param v: joint velocities (6,) in rad/s (measured or estimated).
    :param damping_nm_s_rad: joint damping, scalar or (6,), >= 0.
    :return: (6,) torques in N m.
    :raises PlantInputError: on a wrong shape, a non-finite value or negative damping.
    """
    q = state_vector('q', q, model.nv)
    v = state_vector('v', v, model.nv)
    damping = np.broadcast_to(np.asarray(damping_nm_s_rad, dtype=float), (model.nv,))
    if not np.all(np.isfinite(damping)) or np.any(damping < 0.0):
        raise PlantInputError(f'damping must be finite and >= 0, got {damping.tolist()}')
    return model.gravity(q) - damping * v


def brake_damping(model: RobotModel, q: np.ndarray, time_constant_s: float) -> np.ndarray:
    """
    Return per-joint damping ``D_i = M_ii(q) / time_constant`` for :func:`safe_torque`.

    Each joint alone then decays with the given time constant; choose it at least ten times
    the hold time of the torque (the control period) for a stable, delay-tolerant brake.

    :param model: model used for the mass matrix.
    :param q: joint positions (6,) in rad.
    :param time_constant_s: decay time constant, > 0.
    :return: (6,) damping in N m s/rad.
    :raises PlantInputError: on a non-positive time constant.
    """
    if not (math.isfinite(time_constant_s) and time_constant_s > 0.0):
        raise PlantInputError(f'time_constant_s must be > 0, got {time_constant_s!r}')
    q = state_vector('q', q, model.nv)
    return np.diag(model.dynamics(q, np.zeros(model.nv)).mass_matrix).copy() / time_constant_s
