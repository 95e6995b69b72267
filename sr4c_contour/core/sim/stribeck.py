"""
The implicit friction step with a Stribeck term: static friction above Coulomb near rest.

Friction of joint i (:mod:`~sr4c_contour.core.sim.friction` has the Coulomb and viscous
parts)::

    f_i(v) = B_i v + (F_c,i + S_i g_i(v)) sign(v),   g_i(v) = exp(-(v / v_St,i)^2)   (sliding)
    |f_i| <= F_c,i + S_i                                                      (stuck, v = 0)

``S_i = F_s,i - F_c,i`` the static friction above Coulomb (``plant.stribeck_nm``), ``v_St`` the
Stribeck velocity over which it decays. With a ramp of width ``v_s > 0`` the set-valued sign is
replaced, as without the term, by the line from 0 to the sliding curve's value at ``v_s``.

The substep is backward Euler as before: ``A v = b - p`` with the impulse ``p_i = dt f_i`` at the
*new* velocity, so breakaway, sticking and the fall of the friction after breakaway are all
taken at the velocity they act on. It is the minimiser of ``0.5 v'A v - b'v + sum phi_i(v_i)``
with ``phi_i(v) = dt (F_c |v| + S integral_0^|v| g)``; ``phi_i`` alone is not convex (the
friction falls with speed), but the sum is strictly convex, hence has one minimiser that the
active sets find exactly, as long as the inertia of a substep outweighs the steepest fall of
the curve: ``A - diag(dt S_i sqrt(2/e) / v_St,i)`` positive definite (:func:`unique_step`).
Where it is not, the backward-Euler step has several solutions and the plant refuses to go on
(:data:`~sr4c_contour.core.sim.friction.NOT_UNIQUE`): raise the plant rate or the Stribeck
velocity. The realistic arm with its drives' armature (>= 2.5e-3 kg m^2 per joint) at 5 kHz
takes, e.g., ``S = F_c`` and ``v_St = 0.01 rad/s`` with a margin of about 3.7 on the wrist
(``2e-4 s * 0.04 N m * sqrt(2/e) / 0.01 rad/s = 6.9e-4`` against 2.55e-3 kg m^2); with
``v_St = 1e-3 rad/s`` it would not.

Region solve: the sliding joints' impulses are nonlinear in v, so each set of regions is
solved by Newton's method (its Jacobian ``A + diag(p')`` is positive definite by the condition
above); the regions move by the same complementarity test as without the term, with the stuck
limit ``F_c + S`` (``F_c + S g(v_s)`` on a ramp). The fallback is coordinate descent on the same
objective, each coordinate's one-dimensional problem solved by safeguarded Newton.
"""

import math

import numpy as np

from sr4c_contour.core.jit import kernel
from sr4c_contour.core.sim.friction import (
    advance, cholesky_solve, CONVERGED, COULOMB_IMPULSE, FALLBACK, next_regions, NOT_SPD,
    NOT_UNIQUE, step_system, STRIBECK_IMPULSE, STRIBECK_VELOCITY)

#: The steepest fall of ``g``: max over v of ``|g'(v)| v_St``, at ``v = v_St / sqrt 2``.
STRIBECK_STEEPEST = math.sqrt(2.0 / math.e)
_NEWTON_ITERATIONS = 50
_FALLBACK_SWEEPS = 10000


@kernel
def stribeck_impulse(limit, excess, velocity, v):
    """
    Return the sliding impulse's magnitude ``P + E g(v)`` and its derivative in ``|v|``.

    :param limit: P = dt F_c.
    :param excess: E = dt S.
    :param velocity: v_St (> 0 where E > 0).
    :param v: the velocity.
    :return: (magnitude, d magnitude / d|v|).
    """
    if excess == 0.0:
        return limit, 0.0
    x = v / velocity
    decay = math.exp(-x * x)
    return limit + excess * decay, -2.0 * excess * decay * abs(x) / velocity


@kernel
def unique_step(system, excess, velocity):
    """
    Tell whether the step is strictly convex: ``A - diag(E sqrt(2/e) / v_St)`` is SPD.

    :param system: A (n, n).
    :param excess: E (n,).
    :param velocity: v_St (n,).
    :return: True when the step has exactly one solution.
    """
    n = excess.shape[0]
    matrix = system.copy()
    for i in range(n):
        if excess[i] > 0.0:
            matrix[i, i] -= STRIBECK_STEEPEST * excess[i] / velocity[i]
    _, ok = cholesky_solve(matrix, np.zeros(n))
    return ok


@kernel
def static_limits(limit, excess, velocity, smoothing):
    """
    Return the stuck (or ramp-end) limit of each joint: ``P + E g(v_s)``.

    :param limit: P (n,).
    :param excess: E (n,).
    :param velocity: v_St (n,).
    :param smoothing: v_s.
    :return: (n,).
    """
    out = np.empty(limit.shape[0])
    for i in range(limit.shape[0]):
        out[i], _ = stribeck_impulse(limit[i], excess[i], velocity[i], smoothing)
    return out


@kernel
def solve_regions_stribeck(system, rhs, limit, excess, velocity, smoothing, regions, start):
    """
    Solve the step with each joint in its assumed region, sliding impulses by Newton.

    Regions as in :func:`~sr4c_contour.core.sim.friction.solve_regions`; joints without any
    friction (P + E = 0) must be in region 0.

    :param system: A (n, n).
    :param rhs: b (n,).
    :param limit: P (n,).
    :param excess: E (n,).
    :param velocity: v_St (n,).
    :param smoothing: v_s >= 0.
    :param regions: (n,) int regions.
    :param start: Newton's first velocity (n,).
    :return: (v, friction impulse, ok); ok is False when a matrix was not positive definite or
        Newton did not converge.
    """
    n = rhs.shape[0]
    static = static_limits(limit, excess, velocity, smoothing)
    v = start.copy()
    impulse = np.zeros(n)
    converged = False
    for _ in range(_NEWTON_ITERATIONS):
        matrix = system.copy()
        shifted = rhs.copy()
        for i in range(n):
            if regions[i] != 0:
                magnitude, slope = stribeck_impulse(limit[i], excess[i], velocity[i], v[i])
                # p = r (P + E g(v)); linearised at v: p + p' (v_new - v), p' = slope sign(v) r
                derivative = slope * (1.0 if v[i] >= 0.0 else -1.0) * regions[i]
                matrix[i, i] += derivative
                shifted[i] -= regions[i] * magnitude - derivative * v[i]
            elif static[i] > 0.0 and smoothing > 0.0:
                matrix[i, i] += static[i] / smoothing
        if smoothing == 0.0:
            for i in range(n):
                if regions[i] == 0 and static[i] > 0.0:
                    for k in range(n):
                        matrix[i, k] = 0.0
                        matrix[k, i] = 0.0
                    matrix[i, i] = 1.0
                    shifted[i] = 0.0
        new, ok = cholesky_solve(matrix, shifted)
        if not ok:
            return v, impulse, False
        change, biggest = 0.0, 0.0
        for i in range(n):
            change = max(change, abs(new[i] - v[i]))
            biggest = max(biggest, abs(new[i]))
        v = new
        if change <= 1e-14 * (1.0 + biggest):
            converged = True
            break
    for i in range(n):
        if regions[i] != 0:
            magnitude, _ = stribeck_impulse(limit[i], excess[i], velocity[i], v[i])
            impulse[i] = regions[i] * magnitude
        elif static[i] > 0.0 and smoothing > 0.0:
            impulse[i] = static[i] * v[i] / smoothing
        elif static[i] > 0.0:
            value = rhs[i]
            for k in range(n):
                value -= system[i, k] * v[k]
            impulse[i] = value
    return v, impulse, converged


@kernel
def _sliding_speed(diagonal, target, limit, excess, velocity, low):
    """
    Solve ``d x + P + E g(x) = target`` for x >= low (increasing in x: the step is convex).

    :return: x.
    """
    high = max(low, (target - limit) / diagonal)  # E g >= 0: the root is below this
    x = high
    for _ in range(200):
        magnitude, slope = stribeck_impulse(limit, excess, velocity, x)
        residual = diagonal * x + magnitude - target
        if residual > 0.0:
            high = x
        else:
            low = x
        step = x - residual / (diagonal + slope)
        x = step if low < step < high else 0.5 * (low + high)
        if high - low <= 1e-15 * (1.0 + high) or residual == 0.0:
            break
    return x


@kernel
def coordinate_descent_stribeck(system, rhs, limit, excess, velocity, smoothing, v, sweeps):
    """
    Minimise the step objective one joint at a time (each a convex one-dimensional problem).

    :param system: A (n, n).
    :param rhs: b (n,).
    :param limit: P (n,).
    :param excess: E (n,).
    :param velocity: v_St (n,).
    :param smoothing: v_s.
    :param v: start (n,), not modified.
    :param sweeps: most sweeps over the joints.
    :return: the minimiser.
    """
    v = v.copy()
    n = v.shape[0]
    static = static_limits(limit, excess, velocity, smoothing)
    for _ in range(sweeps):
        largest = 0.0
        for i in range(n):
            c = rhs[i]
            for k in range(n):
                if k != i:
                    c -= system[i, k] * v[k]
            diagonal = system[i, i]
            if static[i] == 0.0:
                new = c / diagonal
            elif smoothing > 0.0 and abs(c) <= diagonal * smoothing + static[i]:
                new = c / (diagonal + static[i] / smoothing)
            elif smoothing == 0.0 and abs(c) <= static[i]:
                new = 0.0
            else:
                speed = _sliding_speed(diagonal, abs(c), limit[i], excess[i], velocity[i],
                                       smoothing)
                new = speed if c > 0.0 else -speed
            largest = max(largest, abs(new - v[i]))
            v[i] = new
        biggest = 0.0
        for i in range(n):
            biggest = max(biggest, abs(v[i]))
        if largest <= 1e-15 * (1.0 + biggest):
            break
    return v


@kernel
def stribeck_solve(system, rhs, limit, excess, velocity, smoothing, regions, max_iterations,
                   start):
    """
    Solve one implicit step with Stribeck friction by active sets, warm started.

    :param system: A (n, n), symmetric positive definite.
    :param rhs: b (n,).
    :param limit: P (n,) >= 0.
    :param excess: E (n,) >= 0.
    :param velocity: v_St (n,), > 0 where E > 0.
    :param smoothing: v_s >= 0.
    :param regions: warm start (n,) int.
    :param max_iterations: active-set iterations before the fallback.
    :param start: the velocity before the step (Newton's first point).
    :return: (v, regions, status).
    """
    n = rhs.shape[0]
    if not unique_step(system, excess, velocity):
        return start.copy(), regions.copy(), NOT_UNIQUE
    static = static_limits(limit, excess, velocity, smoothing)
    current = np.zeros(n, dtype=np.int64)
    for i in range(n):
        if static[i] > 0.0:
            current[i] = regions[i]
    v = start.copy()
    for _ in range(max_iterations):
        solution, impulse, ok = solve_regions_stribeck(system, rhs, limit, excess, velocity,
                                                       smoothing, current, v)
        if not ok:
            break
        v = solution
        new = next_regions(v, impulse, static, smoothing, current)
        if np.array_equal(new, current):
            return v, current, CONVERGED
        current = new
    _, ok = cholesky_solve(system, rhs)
    if not ok:
        return v, current, NOT_SPD
    v = coordinate_descent_stribeck(system, rhs, limit, excess, velocity, smoothing, start,
                                    _FALLBACK_SWEEPS)
    biggest = 0.0
    for i in range(n):
        biggest = max(biggest, abs(v[i]))
    ramp = max(smoothing, 1e-12 * (1.0 + biggest))
    for i in range(n):
        current[i] = 0
        if static[i] > 0.0 and abs(v[i]) > ramp:
            current[i] = 1 if v[i] > 0.0 else -1
    polished, impulse, ok = solve_regions_stribeck(system, rhs, limit, excess, velocity,
                                                   smoothing, current, v)
    if ok and np.array_equal(next_regions(polished, impulse, static, smoothing, current),
                             current):
        return polished, current, FALLBACK
    return v, current, FALLBACK


@kernel
def stribeck_substep(mass, bias, tau, state, out, constants, regions, dt, smoothing,
                     max_iterations):
    """
    One implicit substep with viscous, Coulomb and Stribeck friction, then the position update.

    :func:`~sr4c_contour.core.sim.friction.friction_substep` with :func:`stribeck_solve`
    (arguments and results the same; Newton starts from the velocity before the substep).

    :param mass: M (n, n) from CRBA.
    :param bias: h (n,).
    :param tau: applied torques (n,).
    :param state: (2, n) positions and velocities before the substep.
    :param out: (2, n) written: positions and velocities after it.
    :param constants: (7, n) rows dt B, dt F_c, bounds, largest |v|, dt S, v_St.
    :param regions: (n,) int friction regions, warm start, updated in place.
    :param dt: substep, s.
    :param smoothing: v_s.
    :param max_iterations: active-set iterations before the fallback.
    :return: (status, whether every position and speed is inside its bound).
    """
    system, rhs = step_system(mass, bias, tau, state, constants, dt)
    v_next, new_regions, status = stribeck_solve(
        system, rhs, constants[COULOMB_IMPULSE], constants[STRIBECK_IMPULSE],
        constants[STRIBECK_VELOCITY], smoothing, regions, max_iterations, state[1])
    regions[:] = new_regions
    out[1] = v_next
    return status, advance(state, out, constants, dt)
