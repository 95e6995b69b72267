"""
Compiled kernels of the control laws: frame rates, integrals, log3, the damped inverse, limits.

Each formula has this one implementation (:mod:`sr4c_contour.core.jit`); the Python classes
(:class:`~sr4c_contour.core.control.task_space.DampedInverse`,
:func:`~sr4c_contour.core.control.frame_rates.frame_kinematics`, the integrators of
:mod:`~sr4c_contour.core.control.integral`) call it for one value, and the laws' step kernels
(under ``laws/``, with :mod:`~sr4c_contour.core.control.task_space_kernels`) call the same
functions inside one compiled step. Kernels write into arrays the caller allocates.
"""

import math

import numpy as np

from sr4c_contour.core.jit import kernel

#: Below this |r'| (m per unit parameter) the path speed is treated as zero.
MIN_PARAMETRIC_SPEED = 1e-12
#: Below this smallest singular value of the (mixed-unit) TCP Jacobian the task-space
#: controllers switch from the exact inverse to a damped least-squares inverse. Along the
#: paper's lemniscate with the default tool pitch the smallest singular value stays above
#: 0.156 (see :mod:`sr4c_contour.core.robot.path_feasibility`), so the damping never acts there.
SINGULAR_VALUE_THRESHOLD = 0.01
#: Largest damping of the damped least-squares inverse, reached at an exact singularity.
MAX_DAMPING = 0.01
#: Sweeps of the one-sided Jacobi SVD before it stops (6x6 converges in 5-8).
_MAX_SWEEPS = 60
#: A column pair counts as orthogonal when |a_i . a_j| <= this times |a_i| |a_j|.
_ORTHOGONALITY = 1e-15
#: Rows of the rates array of :func:`frame_rates`.
TANGENT, TANGENT_RATE, TANGENT_ACCELERATION, ANGULAR_VELOCITY, ANGULAR_ACCELERATION = range(5)


@kernel
def cross_into(a, b, out):
    """
    Write the cross product a x b into out (3,).

    :param a: (3,).
    :param b: (3,).
    :param out: (3,), written (may not alias a or b).
    """
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


@kernel
def rotation_defects(rotation):
    """
    Return max |R^T R - I| and det R of a 3x3 matrix.

    :param rotation: (3, 3) finite array.
    :return: (deviation from orthonormality, determinant).
    """
    deviation = 0.0
    for j in range(3):
        for k in range(j, 3):
            gram = (rotation[0, j] * rotation[0, k] + rotation[1, j] * rotation[1, k]
                    + rotation[2, j] * rotation[2, k])
            deviation = max(deviation, abs(gram - (1.0 if j == k else 0.0)))
    a, b, c = rotation[0, 0], rotation[0, 1], rotation[0, 2]
    d, e, f = rotation[1, 0], rotation[1, 1], rotation[1, 2]
    g, h, i = rotation[2, 0], rotation[2, 1], rotation[2, 2]
    determinant = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
    return deviation, determinant


@kernel
def frame_rates(d, velocity, acceleration, out):
    """
    Differentiate the unit tangent of the desired path with respect to time.

    See :func:`sr4c_contour.core.control.frame_rates.frame_kinematics` for the formulas.

    :param d: rows r', r'', r''' (3, 3).
    :param velocity: X_d' (3,).
    :param acceleration: X_d'' (3,).
    :param out: (5, 3), written: rows t, t', t'', w = t x t', w' = t x t'' (all zeros where
        |r'| vanishes).
    :return: (u', u'').
    """
    x1, y1, z1 = d[0, 0], d[0, 1], d[0, 2]
    x2, y2, z2 = d[1, 0], d[1, 1], d[1, 2]
    x3, y3, z3 = d[2, 0], d[2, 1], d[2, 2]
    speed = math.sqrt(x1 * x1 + y1 * y1 + z1 * z1)
    if speed <= MIN_PARAMETRIC_SPEED:
        out[:] = 0.0
        return 0.0, 0.0
    vx, vy, vz = velocity[0], velocity[1], velocity[2]
    ax, ay, az = acceleration[0], acceleration[1], acceleration[2]
    speed2 = speed ** 2
    tx, ty, tz = x1 / speed, y1 / speed, z1 / speed
    u_dot = (vx * x1 + vy * y1 + vz * z1) / speed2
    # (a_d - r'' u'^2) . r'
    u_dot2 = u_dot ** 2
    u_ddot = ((ax - x2 * u_dot2) * x1 + (ay - y2 * u_dot2) * y1 + (az - z2 * u_dot2) * z1) \
        / speed2
    t_r2 = tx * x2 + ty * y2 + tz * z2
    ux, uy, uz = (x2 - t_r2 * tx) / speed, (y2 - t_r2 * ty) / speed, (z2 - t_r2 * tz) / speed
    # t_uu = (r3 - (t . r3) t - t (t_u . r2) - 2 (t . r2) t_u) / s, with r2 = r'', r3 = r'''
    t_r3 = tx * x3 + ty * y3 + tz * z3
    tu_r2 = ux * x2 + uy * y2 + uz * z2
    twice = 2.0 * t_r2
    uux = (x3 - t_r3 * tx - tx * tu_r2 - twice * ux) / speed
    uuy = (y3 - t_r3 * ty - ty * tu_r2 - twice * uy) / speed
    uuz = (z3 - t_r3 * tz - tz * tu_r2 - twice * uz) / speed
    out[TANGENT, 0], out[TANGENT, 1], out[TANGENT, 2] = tx, ty, tz
    out[TANGENT_RATE, 0] = ux * u_dot
    out[TANGENT_RATE, 1] = uy * u_dot
    out[TANGENT_RATE, 2] = uz * u_dot
    out[TANGENT_ACCELERATION, 0] = uux * u_dot2 + ux * u_ddot
    out[TANGENT_ACCELERATION, 1] = uuy * u_dot2 + uy * u_ddot
    out[TANGENT_ACCELERATION, 2] = uuz * u_dot2 + uz * u_ddot
    cross_into(out[TANGENT], out[TANGENT_RATE], out[ANGULAR_VELOCITY])
    cross_into(out[TANGENT], out[TANGENT_ACCELERATION], out[ANGULAR_ACCELERATION])
    return u_dot, u_ddot


@kernel
def contour_integral_step(z, e, tangent, dt, freeze, gain, limit):
    """
    One step of the world-frame contour-error integral (:class:`ContourIntegrator`).

    :param z: (3,) state, m s, updated in place.
    :param e: tracking error (3,), m.
    :param tangent: unit tangent (3,).
    :param dt: step, s.
    :param freeze: skip the integration (the projection still follows the tangent).
    :param gain: k_i, 1/s (0: the state is left as it is).
    :param limit: bound on |k_i z|, m.
    """
    if gain == 0.0:
        return
    if not freeze:
        along = tangent[0] * e[0] + tangent[1] * e[1] + tangent[2] * e[2]
        for i in range(3):
            z[i] = z[i] + (e[i] - along * tangent[i]) * dt
    along = tangent[0] * z[0] + tangent[1] * z[1] + tangent[2] * z[2]
    for i in range(3):
        z[i] = z[i] - along * tangent[i]
    bound = limit / gain
    norm = math.sqrt(z[0] * z[0] + z[1] * z[1] + z[2] * z[2])
    if norm > bound:
        scale = bound / norm
        for i in range(3):
            z[i] = z[i] * scale


@kernel
def tangent_integral_step(z, along, dt, freeze, gain, limit):
    """
    One step of the tangential-error integral (:class:`TangentIntegrator`).

    :param z: the state, m s.
    :param along: tangential error t . e, m.
    :param dt: step, s.
    :param freeze: skip the integration.
    :param gain: k_i, 1/s (0: the state is returned as it is).
    :param limit: bound on |k_i z|, m.
    :return: the new state.
    """
    if gain == 0.0:
        return z
    if not freeze:
        z = z + along * dt
    bound = limit / gain
    return max(-bound, min(bound, z))


@kernel
def orientation_error(desired, actual, out):
    """
    Write e_R = log3(R_d R^T) (world axes) into out (3,).

    With ``R = R_d R^T``, ``sin(theta) = |vee(R - R^T)| / 2`` and ``cos(theta) = (tr R - 1) / 2``
    give theta by atan2 (accurate at small angles, where acos is not), and
    ``log3 = theta / sin(theta) vee(R - R^T) / 2``. Within 1e-2 of pi, where vee(R - R^T)
    vanishes, the axis comes from the diagonal, ``w_i^2 = theta^2 (R_ii - cos) / (1 - cos)``,
    with the sign of ``vee(R - R^T)_i`` (Pinocchio's log3 does the same).

    :param desired: R_d (3, 3).
    :param actual: R (3, 3).
    :param out: (3,), written.
    """
    r = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            r[i, j] = (desired[i, 0] * actual[j, 0] + desired[i, 1] * actual[j, 1]
                       + desired[i, 2] * actual[j, 2])
    wx, wy, wz = r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]
    sine = 0.5 * math.sqrt(wx * wx + wy * wy + wz * wz)
    cosine = 0.5 * (r[0, 0] + r[1, 1] + r[2, 2] - 1.0)
    theta = math.atan2(sine, cosine)
    if theta < math.pi - 1e-2:
        factor = 0.5 * (theta / sine if sine > 0.0 else 1.0)
        out[0], out[1], out[2] = factor * wx, factor * wy, factor * wz
        return
    beta = theta * theta / (1.0 - cosine)
    signs = (wx, wy, wz)
    for i in range(3):
        square = (r[i, i] - cosine) * beta
        value = math.sqrt(square) if square > 0.0 else 0.0
        out[i] = value if signs[i] >= 0.0 else -value


@kernel
def jacobi_svd(a, av, v):
    """
    One-sided Jacobi SVD of a square matrix: ``a v = av`` with orthogonal columns.

    Plane rotations of column pairs (Hestenes) until every pair is orthogonal to 1e-15
    relative; then ``a = U diag(s) V^T`` with ``s_i = |av_i|`` and ``U_i = av_i / s_i``.

    :param a: (n, n).
    :param av: (n, n), written: a V.
    :param v: (n, n), written: V (orthogonal).
    :return: the number of sweeps, or -1 when it did not converge (or a is not finite).
    """
    n = a.shape[0]
    for i in range(n):
        for j in range(n):
            if not math.isfinite(a[i, j]):
                return -1
            av[i, j] = a[i, j]
            v[i, j] = 1.0 if i == j else 0.0
    for sweep in range(_MAX_SWEEPS):
        rotated = False
        for i in range(n - 1):
            for j in range(i + 1, n):
                alpha, beta, gamma = 0.0, 0.0, 0.0
                for k in range(n):
                    x, y = av[k, i], av[k, j]
                    alpha += x * x
                    beta += y * y
                    gamma += x * y
                if not abs(gamma) > _ORTHOGONALITY * math.sqrt(alpha * beta):
                    continue
                rotated = True
                zeta = (beta - alpha) / (2.0 * gamma)
                t = (1.0 if zeta >= 0.0 else -1.0) / (abs(zeta) + math.sqrt(1.0 + zeta * zeta))
                c = 1.0 / math.sqrt(1.0 + t * t)
                s = c * t
                for k in range(n):
                    x, y = av[k, i], av[k, j]
                    av[k, i], av[k, j] = c * x - s * y, s * x + c * y
                    x, y = v[k, i], v[k, j]
                    v[k, i], v[k, j] = c * x - s * y, s * x + c * y
        if not rotated:
            return sweep + 1
    return -1


@kernel
def singular_values(av, out):
    """
    Write the singular values |av_i| of a Jacobi SVD into out and return the smallest.

    :param av: (n, n) from :func:`jacobi_svd`.
    :param out: (n,), written (unsorted).
    :return: the smallest singular value.
    """
    n = av.shape[0]
    smallest = math.inf
    for j in range(n):
        total = 0.0
        for k in range(n):
            total += av[k, j] * av[k, j]
        out[j] = math.sqrt(total)
        smallest = min(smallest, out[j])
    return smallest


@kernel
def damping_squared(s_min):
    """
    Return the squared damping of the inverse for a smallest singular value.

    ``l^2 = (1 - (s_min / s0)^2) l_max^2`` below the threshold s0, 0 above it.

    :param s_min: smallest singular value.
    :return: l^2.
    """
    if s_min >= SINGULAR_VALUE_THRESHOLD:
        return 0.0
    return (1.0 - (s_min / SINGULAR_VALUE_THRESHOLD) ** 2) * MAX_DAMPING ** 2


@kernel
def damped_solve(av, v, s, damping2, rhs, out):
    """
    Solve J x = rhs with the SVD of J, damped: ``x = V diag(1 / (s^2 + l^2)) (J V)^T rhs``.

    Since ``J V = U diag(s)`` this is ``V diag(s / (s^2 + l^2)) U^T rhs``, the damped
    least-squares solution, and the exact one for l = 0; a zero singular value needs no
    division by s.

    :param av: J V (n, n).
    :param v: V (n, n).
    :param s: singular values (n,).
    :param damping2: l^2.
    :param rhs: (n,).
    :param out: (n,), written (may not alias rhs).
    """
    n = av.shape[0]
    for i in range(n):
        out[i] = 0.0
    for j in range(n):
        projection = 0.0
        for k in range(n):
            projection += av[k, j] * rhs[k]
        projection = projection / (s[j] * s[j] + damping2)
        for i in range(n):
            out[i] += v[i, j] * projection


@kernel
def symmetric_from_upper(upper, out):
    """
    Write the symmetric matrix whose upper triangle is that of ``upper`` (CRBA fills only it).

    :param upper: (n, n).
    :param out: (n, n), written.
    """
    n = upper.shape[0]
    for i in range(n):
        for j in range(i, n):
            out[i, j] = upper[i, j]
            out[j, i] = upper[i, j]


@kernel
def limit_into(tau, limits, out):
    """
    Clip torques to +-limits into out and tell whether any was beyond its limit.

    :param tau: requested torques (n,).
    :param limits: positive limits (n,).
    :param out: (n,), written.
    :return: True when some |tau_i| > limit_i.
    """
    saturated = False
    for i in range(tau.shape[0]):
        value, bound = tau[i], limits[i]
        if abs(value) > bound:
            saturated = True
        out[i] = min(max(value, -bound), bound)
    return saturated
