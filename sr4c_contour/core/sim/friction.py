"""
The implicit friction step of the plant and the substep around it, compiled (numba).

One substep of the realistic plant solves ``A v = b - p`` with ``A = M + dt B``,
``b = M v + dt (tau - h)`` and the Coulomb impulse ``p_i = P_i sat(v_i / v_s)`` taken at the new
velocity (see :func:`sr4c_contour.core.sim.friction_step.solve_friction_step` for the
reasoning). With a Stribeck term the sliding impulse is ``sign(v_i) (P_i + E_i g(v_i))``,
``g(v) = exp(-(v / v_St)^2)``, ``E_i = dt (F_s - F_c)``: static friction above Coulomb that
decays with the speed; the same active sets, with Newton's method on the sliding joints
(:mod:`sr4c_contour.core.sim.stribeck`, whose substep is built from the same pieces).

The active-set method, its coordinate-descent fallback, the Cholesky solves and
the semi-implicit Euler update are one compiled implementation each, used by every caller; only the
Pinocchio calls (CRBA, non-linear effects, ABA) stay outside.

Status codes returned by the kernels: :data:`CONVERGED` (active sets converged),
:data:`FALLBACK` (the coordinate-descent fallback gave the step), :data:`NOT_SPD` (a step matrix
was not positive definite: nothing usable was computed), :data:`NOT_UNIQUE` (the Stribeck
friction falls faster with the speed than the step's inertia rises: the step has no unique
solution, nothing usable was computed).
"""

import math

import numpy as np

from sr4c_contour.core.jit import kernel

CONVERGED = 0
FALLBACK = 1
NOT_SPD = 2
NOT_UNIQUE = 3

# Relative slack of the complementarity tests (an impulse beyond its limit, a velocity short of
# the ramp): rounding of the solves must not move a joint between regions back and forth.
_REGION_SLACK = 1e-9
_FALLBACK_SWEEPS = 10000


@kernel
def cholesky_solve(matrix, rhs):
    """
    Solve ``matrix x = rhs`` for a symmetric positive definite matrix (lower Cholesky).

    :param matrix: (n, n) symmetric positive definite; only the lower triangle is read.
    :param rhs: (n,).
    :return: (x, ok); ok is False when a pivot is not positive (x is then meaningless).
    """
    n = rhs.shape[0]
    lower = np.zeros((n, n))
    x = np.empty(n)
    for j in range(n):
        pivot = matrix[j, j]
        for k in range(j):
            pivot -= lower[j, k] * lower[j, k]
        if not pivot > 0.0:
            return x, False
        root = math.sqrt(pivot)
        lower[j, j] = root
        for i in range(j + 1, n):
            value = matrix[i, j]
            for k in range(j):
                value -= lower[i, k] * lower[j, k]
            lower[i, j] = value / root
    for i in range(n):
        value = rhs[i]
        for k in range(i):
            value -= lower[i, k] * x[k]
        x[i] = value / lower[i, i]
    for i in range(n - 1, -1, -1):
        value = x[i]
        for k in range(i + 1, n):
            value -= lower[k, i] * x[k]
        x[i] = value / lower[i, i]
    return x, True


@kernel
def solve_regions(system, rhs, limit, smoothing, regions):
    """
    Solve the step with each Coulomb joint assumed in its region.

    Regions: -1 sliding back, +1 sliding forward (impulse at its limit), 0 stuck (v_i = 0,
    for v_s = 0) or on the linear ramp (v_s > 0). Joints with a zero limit have no Coulomb
    friction and must be in region 0.

    :param system: A (n, n).
    :param rhs: b (n,).
    :param limit: P (n,) >= 0.
    :param smoothing: v_s >= 0.
    :param regions: (n,) int regions.
    :return: (v, friction impulse, ok).
    """
    n = rhs.shape[0]
    shifted = np.empty(n)
    impulse = np.empty(n)
    any_inner = False
    for i in range(n):
        impulse[i] = limit[i] * regions[i]
        shifted[i] = rhs[i] - impulse[i]
        if limit[i] > 0.0 and regions[i] == 0:
            any_inner = True
    if not any_inner:
        v, ok = cholesky_solve(system, shifted)
        return v, impulse, ok
    matrix = system.copy()
    if smoothing > 0.0:
        for i in range(n):
            if limit[i] > 0.0 and regions[i] == 0:
                matrix[i, i] += limit[i] / smoothing
        v, ok = cholesky_solve(matrix, shifted)
        for i in range(n):
            if regions[i] == 0:
                impulse[i] = limit[i] * v[i] / smoothing
        return v, impulse, ok
    # Stuck joints: v_i = 0 as an identity row and column, the rest solves the reduced system.
    for i in range(n):
        if limit[i] > 0.0 and regions[i] == 0:
            for k in range(n):
                matrix[i, k] = 0.0
                matrix[k, i] = 0.0
            shifted[i] = 0.0
    for i in range(n):
        if limit[i] > 0.0 and regions[i] == 0:
            matrix[i, i] = 1.0
    v, ok = cholesky_solve(matrix, shifted)
    for i in range(n):
        if limit[i] > 0.0 and regions[i] == 0:
            value = rhs[i]
            for k in range(n):
                value -= system[i, k] * v[k]
            impulse[i] = value
    return v, impulse, ok


@kernel
def next_regions(v, impulse, limit, smoothing, regions):
    """
    Move the joints whose solution contradicts their assumed region (complementarity check).

    :param v: velocities of the solve.
    :param impulse: friction impulses of the solve.
    :param limit: P (n,).
    :param smoothing: v_s.
    :param regions: the assumed regions.
    :return: the new regions (a new array).
    """
    new = regions.copy()
    ramp_end = smoothing * (1.0 - _REGION_SLACK) - 1e-15
    for i in range(regions.shape[0]):
        if regions[i] == 0:
            if limit[i] > 0.0 and abs(impulse[i]) > limit[i] * (1.0 + _REGION_SLACK):
                new[i] = 1 if impulse[i] > 0.0 else -1
        elif regions[i] * v[i] < ramp_end:
            # A sliding joint whose velocity falls short of the ramp (or reverses) re-enters it.
            new[i] = 0
    return new


@kernel
def coordinate_descent(system, rhs, limit, smoothing, v, sweeps):
    """
    Minimise the convex step objective one joint at a time (guaranteed to converge).

    :param system: A (n, n).
    :param rhs: b (n,).
    :param limit: P (n,).
    :param smoothing: v_s.
    :param v: start (n,), not modified.
    :param sweeps: most sweeps over the joints.
    :return: the minimiser.
    """
    v = v.copy()
    n = v.shape[0]
    for _ in range(sweeps):
        largest = 0.0
        for i in range(n):
            c = rhs[i]
            for k in range(n):
                if k != i:
                    c -= system[i, k] * v[k]
            diagonal = system[i, i]
            if smoothing > 0.0 and abs(c) <= diagonal * smoothing + limit[i]:
                new = c / (diagonal + limit[i] / smoothing)
            else:
                new = math.copysign(max(abs(c) - limit[i], 0.0), c) / diagonal
            largest = max(largest, abs(new - v[i]))
            v[i] = new
        biggest = 0.0
        for i in range(n):
            biggest = max(biggest, abs(v[i]))
        if largest <= 1e-15 * (1.0 + biggest):
            break
    return v


@kernel
def friction_solve(system, rhs, limit, smoothing, regions, max_iterations):
    """
    Solve one implicit friction step by active sets, warm started from ``regions``.

    :param system: A (n, n), symmetric positive definite.
    :param rhs: b (n,).
    :param limit: P (n,) >= 0.
    :param smoothing: v_s >= 0.
    :param regions: warm start (n,) int; entries of joints without Coulomb friction ignored.
    :param max_iterations: active-set iterations before the fallback.
    :return: (v, regions, status).
    """
    n = rhs.shape[0]
    current = np.zeros(n, dtype=np.int64)
    any_coulomb = False
    for i in range(n):
        if limit[i] > 0.0:
            any_coulomb = True
            current[i] = regions[i]
    if not any_coulomb:
        v, ok = cholesky_solve(system, rhs)
        return v, current, CONVERGED if ok else NOT_SPD
    v = np.zeros(n)
    for _ in range(max_iterations):
        v, impulse, ok = solve_regions(system, rhs, limit, smoothing, current)
        if not ok:
            return v, current, NOT_SPD
        new = next_regions(v, impulse, limit, smoothing, current)
        if np.array_equal(new, current):
            return v, current, CONVERGED
        current = new
    v = coordinate_descent(system, rhs, limit, smoothing, v, _FALLBACK_SWEEPS)
    biggest = 0.0
    for i in range(n):
        biggest = max(biggest, abs(v[i]))
    ramp = max(smoothing, 1e-12 * (1.0 + biggest))
    for i in range(n):
        current[i] = 0
        if limit[i] > 0.0 and abs(v[i]) > ramp:
            current[i] = 1 if v[i] > 0.0 else -1
    polished, impulse, ok = solve_regions(system, rhs, limit, smoothing, current)
    if ok and np.array_equal(next_regions(polished, impulse, limit, smoothing, current),
                             current):
        return polished, current, FALLBACK
    return v, current, FALLBACK


# Rows of the constants array of the substep kernels.
VISCOUS_DT, COULOMB_IMPULSE, LOWER, UPPER, SPEED, STRIBECK_IMPULSE, STRIBECK_VELOCITY = range(7)


@kernel
def step_system(mass, bias, tau, state, constants, dt):
    """
    Return the step's ``A = sym(M) + diag(dt B)`` and ``b = sym(M) v + dt (tau - h)``.

    :param mass: M (n, n) from CRBA (upper triangle filled, symmetrised here).
    :param bias: h (n,), the non-linear effects.
    :param tau: applied torques (n,).
    :param state: (2, n) positions and velocities before the substep.
    :param constants: (7, n) as for :func:`friction_substep`.
    :param dt: substep, s.
    :return: (A, b).
    """
    n = bias.shape[0]
    system = np.empty((n, n))
    rhs = np.empty(n)
    for i in range(n):
        value = 0.0
        for k in range(n):
            m = 0.5 * (mass[i, k] + mass[k, i])
            system[i, k] = m
            value += m * state[1, k]
        system[i, i] += constants[VISCOUS_DT, i]
        rhs[i] = value + dt * (tau[i] - bias[i])
    return system, rhs


@kernel
def friction_substep(mass, bias, tau, state, out, constants, regions, dt, smoothing,
                     max_iterations):
    """
    One implicit substep with viscous and Coulomb friction, then the position update.

    ``A = sym(M) + diag(dt B)``, ``b = sym(M) v + dt (tau - h)`` (:func:`step_system`),
    :func:`friction_solve` (a plain Cholesky solve without Coulomb friction), then
    ``q + dt v_next`` (:func:`advance`). Results go into ``out`` and ``regions``: a kernel that
    returns new arrays allocates them.

    :param mass: M (n, n) from CRBA (upper triangle filled, symmetrised here).
    :param bias: h (n,), the non-linear effects.
    :param tau: applied torques (n,).
    :param state: (2, n) positions and velocities before the substep.
    :param out: (2, n) written: positions and velocities after it.
    :param constants: (7, n) rows dt B, dt F_c, lowest and highest positions, largest |v|,
        dt S and v_St of a Stribeck term (:mod:`~sr4c_contour.core.sim.stribeck`; not read
        here).
    :param regions: (n,) int friction regions, warm start, updated in place.
    :param dt: substep, s.
    :param smoothing: v_s.
    :param max_iterations: active-set iterations before the fallback.
    :return: (status, whether every position and speed is inside its bound; NaN is not).
    """
    system, rhs = step_system(mass, bias, tau, state, constants, dt)
    v_next, new_regions, status = friction_solve(system, rhs, constants[COULOMB_IMPULSE],
                                                 smoothing, regions, max_iterations)
    regions[:] = new_regions
    out[1] = v_next
    return status, advance(state, out, constants, dt)


@kernel
def ideal_substep(accel, state, out, constants, dt):
    """
    One semi-implicit Euler substep without friction: ``v + dt a``, then ``q + dt v_next``.

    :param accel: accelerations from ABA (n,).
    :param state: (2, n) positions and velocities before the substep.
    :param out: (2, n) written: positions and velocities after it.
    :param constants: (7, n) as for :func:`friction_substep`.
    :param dt: substep, s.
    :return: whether every position and speed is inside its bound (NaN is not).
    """
    for i in range(accel.shape[0]):
        out[1, i] = state[1, i] + dt * accel[i]
    return advance(state, out, constants, dt)


@kernel
def advance(state, out, constants, dt):
    """
    Position update of semi-implicit Euler on a vector-space configuration, and its bounds.

    :param state: (2, n) positions and velocities before the substep.
    :param out: (2, n) with the new velocities in row 1; row 0 written: q + dt v_next.
    :param constants: (7, n) as for :func:`friction_substep`.
    :param dt: substep, s.
    :return: whether every position and speed is inside its bound (NaN is not).
    """
    inside = True
    for i in range(state.shape[1]):
        out[0, i] = state[0, i] + out[1, i] * dt
        if not (constants[LOWER, i] <= out[0, i] <= constants[UPPER, i]
                and abs(out[1, i]) <= constants[SPEED, i]):
            inside = False
    return inside
