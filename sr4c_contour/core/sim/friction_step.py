"""
One implicit friction step of the plant, as a function (the plant calls the compiled kernel).

:func:`solve_friction_step` says why the step is implicit and how it is solved; the kernel is
:mod:`sr4c_contour.core.sim.friction`.
"""

import numpy as np
from sr4c_contour.core.sim import friction as kernels
from sr4c_contour.core.sim.plant import FRICTION_ITERATIONS, PlantError
from sr4c_contour.core.sim.stribeck import stribeck_solve


def solve_friction_step(system: np.ndarray, rhs: np.ndarray, impulse_limit: np.ndarray,
                        smoothing_velocity_rad_s: float = 0.0,
                        regions: np.ndarray | None = None,
                        max_iterations: int = FRICTION_ITERATIONS,
                        stribeck_impulse: np.ndarray | None = None,
                        stribeck_velocity_rad_s: np.ndarray | None = None,
                        start: np.ndarray | None = None
                        ) -> tuple[np.ndarray, np.ndarray, bool]:
    """
    Solve one implicit step with Coulomb friction: ``A v = b - p``, ``p_i = P_i sat(v_i/v_s)``.

    With ``A = M + dt B`` (viscous friction taken at the new velocity), ``b = M v + dt (tau -
    h)`` and ``P = dt F_c``, ``v`` is the velocity after the step and ``p`` the Coulomb
    impulse evaluated at that velocity (backward Euler). For ``v_s = 0``, ``sat`` is the set
    valued sign: a stuck joint (``v_i = 0``) takes any ``|p_i| <= P_i``. Why implicit: on the
    wrist (``M_66 ~ 5e-5 kg m^2``) an explicit Coulomb impulse ``dt F_c / M_66`` is about
    0.1 rad/s per 10 kHz substep, so an explicit (or tanh-smoothed, once-linearised) model
    flips the velocity sign every substep around zero: chatter. The implicit step is the
    minimiser of the strictly convex ``0.5 v'A v - b'v + sum_i phi_i(v_i)`` (``phi_i`` the
    Huber-type friction potential), unique and found exactly: a primal-dual active set method
    on the regions {-1 sliding back, 0 stuck or on the ramp, +1 sliding forward}, warm started
    from the previous substep's regions (one or two linear solves in practice), with a
    coordinate-descent fallback should the active sets cycle.

    :param system: ``A`` (n, n), symmetric positive definite.
    :param rhs: ``b`` (n,).
    :param impulse_limit: ``P`` (n,) >= 0; joints with 0 have no Coulomb friction.
    :param smoothing_velocity_rad_s: ``v_s`` >= 0.
    :param regions: warm start (n,) of -1/0/+1, or ``None`` (all stuck).
    :param max_iterations: active-set iterations before the fallback.
    :param stribeck_impulse: ``E = dt S`` (n,) >= 0 of a Stribeck term
        (:mod:`~sr4c_contour.core.sim.stribeck`), or ``None`` for none.
    :param stribeck_velocity_rad_s: ``v_St`` (n,), > 0 where E > 0.
    :param start: the velocity before the step, Newton's first point with a Stribeck term
        (default zero).
    :return: (velocity, regions, converged by active sets without fallback).
    :raises PlantError: when a step matrix is not positive definite, or the Stribeck term
        leaves the step without a unique solution.
    """
    system = np.ascontiguousarray(system, dtype=float)
    rhs = np.ascontiguousarray(rhs, dtype=float)
    limit = np.ascontiguousarray(impulse_limit, dtype=float)
    warm = (np.zeros(rhs.size, dtype=np.int64) if regions is None
            else np.ascontiguousarray(regions, dtype=np.int64))
    if stribeck_impulse is None or not np.any(np.asarray(stribeck_impulse) > 0.0):
        v, new_regions, status = kernels.friction_solve(
            system, rhs, limit, float(smoothing_velocity_rad_s), warm, int(max_iterations))
    else:
        v, new_regions, status = stribeck_solve(
            system, rhs, limit, np.ascontiguousarray(stribeck_impulse, dtype=float),
            np.ascontiguousarray(stribeck_velocity_rad_s, dtype=float),
            float(smoothing_velocity_rad_s), warm, int(max_iterations),
            np.zeros(rhs.size) if start is None else np.ascontiguousarray(start, dtype=float))
    if status == kernels.NOT_SPD:
        raise PlantError('the step matrix is not positive definite')
    if status == kernels.NOT_UNIQUE:
        raise PlantError('the Stribeck friction falls faster with speed than the step matrix '
                         'allows: the step has no unique solution')
    return v, new_regions, status == kernels.CONVERGED
