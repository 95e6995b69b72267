"""
Compiled kernels of the geometry: NURBS and exact-lemniscate evaluation, the arc-length inverse.

Each formula has exactly one implementation here; the classes call it for one parameter and
for arrays alike, so a scalar and the same value inside an array give the same bits. Kernels
write into arrays the caller allocates (a kernel that returns a new array allocates it) and
take flat 1-D parameter arrays (the callers reshape).
"""

import math

import numpy as np

from sr4c_contour.core.jit import kernel

_TWO_PI = 2.0 * math.pi


@kernel
def nurbs_derivatives(u, knots, last_span, mid, taylor, falling, max_order, out):
    """
    Evaluate a NURBS curve and its derivatives from one knot span per parameter.

    Per parameter: clip to [knots[p], knots[n]], find the span by binary search (the span to
    the right at a knot, the last non-empty one at u_end), evaluate the homogeneous curve
    (w P, w) and its derivatives from the span's Taylor coefficients about the span midpoint
    by Horner's rule, then the quotient rule (NURBS Book Eq. 4.8):
    C^(k) = (A^(k) - sum_{i=1..k} binom(k, i) w^(i) C^(k-i)) / w.

    :param u: (m,) finite parameters.
    :param knots: (n + p + 1,) knot vector.
    :param last_span: index of the last non-empty span.
    :param mid: (n,) span midpoints (0 for empty spans).
    :param taylor: (n, p + 1, 4) coefficients A^(j)(mid) / j! per span.
    :param falling: (4, p + 1) falling factorials j! / (j - k)! (0 for j < k).
    :param max_order: highest derivative order, 0..3.
    :param out: (max_order + 1, m, 3), written: out[k, i] = d^k r / du^k at u[i].
    :return: the index of the first parameter that is not finite (nothing written from it
        on), or -1.
    """
    p = taylor.shape[1] - 1
    u_start, u_end = knots[p], knots[last_span + 1]
    homogeneous = np.zeros((4, 4))
    for i in range(u.shape[0]):
        x = u[i]
        if not math.isfinite(x):
            return i
        if x < u_start:
            x = u_start
        elif x > u_end:
            x = u_end
        # bisect_right(knots, x) - 1, limited to [p, last_span].
        lo, hi = p, last_span + 1
        while hi - lo > 1:
            centre = (lo + hi) // 2
            if knots[centre] <= x:
                lo = centre
            else:
                hi = centre
        span = lo
        d = x - mid[span]
        for k in range(max_order + 1):
            for c in range(4):
                acc = 0.0
                for j in range(p, k - 1, -1):
                    acc = acc * d + falling[k, j] * taylor[span, j, c]
                homogeneous[k, c] = acc
        inv_w = 1.0 / homogeneous[0, 3]
        for k in range(max_order + 1):
            for c in range(3):
                value = homogeneous[k, c]
                binomial = 1.0
                for j in range(1, k + 1):
                    binomial = binomial * (k - j + 1) / j
                    value -= binomial * homogeneous[j, 3] * out[k - j, i, c]
                out[k, i, c] = value * inv_w
    return -1


@kernel
def nurbs_point(data, u, max_order, out):
    """
    Evaluate one parameter of a NURBS curve: :func:`nurbs_derivatives` on a scalar.

    The point evaluation the foot-point Newton is bound to
    (:mod:`~sr4c_contour.core.geometry.projection_newton`).

    :param data: (knots, last_span, mid, taylor, falling) as for :func:`nurbs_derivatives`
        (``NurbsCurve.point_kernel_data``).
    :param u: a finite parameter.
    :param max_order: highest derivative order, 0..3.
    :param out: (>= max_order + 1, 3) C-contiguous; rows 0..max_order written.
    """
    one = np.empty(1)
    one[0] = u
    nurbs_derivatives(one, data[0], data[1], data[2], data[3], data[4], max_order,
                      out.reshape((out.shape[0], 1, 3)))


@kernel
def lemniscate_point(data, u, max_order, out):
    """
    Evaluate one parameter of the exact lemniscate: :func:`lemniscate_derivatives` on a scalar.

    :param data: (x_m, z0_m, a_m) (``ExactLemniscate.point_kernel_data``).
    :param u: a parameter.
    :param max_order: highest derivative order, 0..3.
    :param out: (>= max_order + 1, 3) C-contiguous; rows 0..max_order written.
    """
    one = np.empty(1)
    one[0] = u
    lemniscate_derivatives(one, data[0], data[1], data[2], max_order,
                           out.reshape((out.shape[0], 1, 3)))


@kernel
def lemniscate_derivatives(u, x_m, z0_m, a_m, max_order, out):
    """
    Evaluate Bernoulli's lemniscate in its rational parametrisation and its derivatives.

    With t = 2 pi u (u clipped to [0, 1]): y = a cos t g, z = z0 + a (sin 2t / 2) g,
    g = 1 / D, D = 1 + sin^2 t. The derivatives of the numerators, of D and of g, then
    Leibniz's rule, times (2 pi)^k for d/du.

    :param u: (m,) parameters (NaN gives NaN rows).
    :param x_m: x of the path plane.
    :param z0_m: z of the crossing.
    :param a_m: half-width.
    :param max_order: highest derivative order, 0..3.
    :param out: (max_order + 1, m, 3), written.
    """
    for i in range(u.shape[0]):
        x = u[i]
        if x < 0.0:
            x = 0.0
        elif x > 1.0:
            x = 1.0
        t = _TWO_PI * x
        c, s = math.cos(t), math.sin(t)
        c2, s2 = math.cos(2.0 * t), math.sin(2.0 * t)
        d0, d1, d2, d3 = 1.0 + s * s, s2, 2.0 * c2, -4.0 * s2
        g0 = 1.0 / d0
        g1 = -d1 * g0 * g0
        g2 = (2.0 * d1 * d1 - d0 * d2) * g0 * g0 * g0
        g3 = (-6.0 * d1 * d1 * d1 + 6.0 * d0 * d1 * d2 - d0 * d0 * d3) * g0 * g0 * g0 * g0
        out[0, i, 0] = x_m
        out[0, i, 1] = a_m * (c * g0)
        out[0, i, 2] = a_m * (0.5 * s2 * g0) + z0_m
        if max_order >= 1:
            scale = a_m * _TWO_PI
            out[1, i, 0] = 0.0
            out[1, i, 1] = scale * (c * g1 - s * g0)
            out[1, i, 2] = scale * (0.5 * s2 * g1 + c2 * g0)
        if max_order >= 2:
            scale = a_m * _TWO_PI * _TWO_PI
            out[2, i, 0] = 0.0
            out[2, i, 1] = scale * (c * g2 - 2.0 * s * g1 - c * g0)
            out[2, i, 2] = scale * (0.5 * s2 * g2 + 2.0 * c2 * g1 - 2.0 * s2 * g0)
        if max_order >= 3:
            scale = a_m * _TWO_PI * _TWO_PI * _TWO_PI
            out[3, i, 0] = 0.0
            out[3, i, 1] = scale * (c * g3 - 3.0 * s * g2 - 3.0 * c * g1 + s * g0)
            out[3, i, 2] = scale * (0.5 * s2 * g3 + 3.0 * c2 * g2 - 6.0 * s2 * g1
                                    - 4.0 * c2 * g0)


@kernel
def u_of_s(s, length_m, u_grid, s_grid, coefficients, tolerance_m, max_iterations, out):
    """
    Invert a piecewise cubic arc-length table: u with s(u) = s, per value.

    Binary search of the table interval, then Newton on the interval's cubic, safeguarded by
    bisection inside the interval (this covers a zero slope, where the parametric speed
    vanishes), so the iteration always converges.

    :param s: (m,) arc lengths, clipped to [0, length_m].
    :param length_m: the table's total length.
    :param u_grid: (N + 1,) parameter nodes.
    :param s_grid: (N + 1,) arc length at the nodes, non-decreasing.
    :param coefficients: (N, 4) power basis in (u - u_j) of each interval, highest first.
    :param tolerance_m: residual |s(u) - s| at which the iteration stops.
    :param max_iterations: iteration bound.
    :param out: (m,) written: the parameters.
    """
    intervals = u_grid.shape[0] - 1
    for i in range(s.shape[0]):
        target = s[i]
        if target < 0.0:
            target = 0.0
        elif target > length_m:
            target = length_m
        lo_j, hi_j = 0, intervals
        while hi_j - lo_j > 1:
            centre = (lo_j + hi_j) // 2
            if s_grid[centre] <= target:
                lo_j = centre
            else:
                hi_j = centre
        j = lo_j
        c0, c1, c2, c3 = (coefficients[j, 0], coefficients[j, 1], coefficients[j, 2],
                          coefficients[j, 3])
        rise = s_grid[j + 1] - s_grid[j]
        lo, hi = 0.0, u_grid[j + 1] - u_grid[j]
        d = hi * (target - s_grid[j]) / rise if rise > 0.0 else 0.0
        for _ in range(max_iterations):
            f = ((c0 * d + c1) * d + c2) * d + c3 - target
            if abs(f) <= tolerance_m:
                break
            if f < 0.0:
                lo = d
            else:
                hi = d
            slope = (3.0 * c0 * d + 2.0 * c1) * d + c2
            newton = d - f / slope if slope > 0.0 else lo
            d = newton if lo < newton < hi else 0.5 * (lo + hi)
        out[i] = u_grid[j] + d


# Entries of the parameter array of :func:`s_curve`.
(S_DURATION, S_RAMP, S_LENGTH, S_PEAK, S_T1, S_T2, S_S1, S_V1, S_S2, S_V2, S_JERK,
 S_ACCEL) = range(12)


@kernel
def s_ramp(tau, t1, t2, jerk_max, accel, s1, v1, s2, v2):
    """
    Arc length and its time derivatives of a jerk-limited ramp from rest, at time tau.

    Jerk +J until t1, constant acceleration until t2, jerk -J after (the ramp's end is where
    the caller stops using it). The state at t1 is (s1, v1) and at t2 (s2, v2).

    :param tau: time since the ramp's start, s (within the ramp).
    :param t1: end of the jerk-up phase, s.
    :param t2: end of the constant-acceleration phase, s.
    :param jerk_max: J, m/s^3.
    :param accel: the acceleration reached, J t1, m/s^2.
    :param s1: s at t1, m.
    :param v1: ds/dt at t1, m/s.
    :param s2: s at t2, m.
    :param v2: ds/dt at t2, m/s.
    :return: (s, ds/dt, d2s/dt2, d3s/dt3) of the ramp.
    """
    if tau < t1:
        d, s_0, v_0, a_0, jerk = tau, 0.0, 0.0, 0.0, jerk_max
    elif tau < t2:
        d, s_0, v_0, a_0, jerk = tau - t1, s1, v1, accel, 0.0
    else:
        d, s_0, v_0, a_0, jerk = tau - t2, s2, v2, accel, -jerk_max
    s_r = s_0 + d * (v_0 + d * (0.5 * a_0 + d * jerk / 6.0))
    return s_r, v_0 + d * (a_0 + 0.5 * d * jerk), a_0 + d * jerk, jerk


@kernel
def s_curve(t, plan, out):
    """
    Arc length and its time derivatives of a 7-segment S-curve plan: ramp, cruise, ramp.

    The start ramp (:func:`s_ramp`) has jerk +J until t1, constant acceleration until t2,
    jerk -J until the ramp time; the stop ramp is the start ramp run backwards from T:
    s = L - s_up(T - t). Outside [0, T] s holds its end value and the derivatives are zero.

    :param t: (m,) times in s, not NaN.
    :param plan: the plan, indexed by the ``S_*`` constants.
    :param out: (4, m) written: s, ds/dt, d2s/dt2, d3s/dt3.
    """
    duration, ramp, length = plan[S_DURATION], plan[S_RAMP], plan[S_LENGTH]
    t1, t2, j, a_p = plan[S_T1], plan[S_T2], plan[S_JERK], plan[S_ACCEL]
    for i in range(t.shape[0]):
        tc = min(max(t[i], 0.0), duration)
        in_down = tc > duration - ramp
        in_up = not in_down and tc < ramp
        tau = duration - tc if in_down else min(tc, ramp)
        s_r, v_r, a_r, jerk = s_ramp(tau, t1, t2, j, a_p, plan[S_S1], plan[S_V1], plan[S_S2],
                                     plan[S_V2])
        if in_down:
            s, v, acc = length - s_r, v_r, -a_r
        elif in_up:
            s, v, acc = s_r, v_r, a_r
        else:
            s, v, acc, jerk = s_r + plan[S_PEAK] * (tc - ramp), plan[S_PEAK], 0.0, 0.0
        if not 0.0 <= t[i] <= duration:
            v = acc = jerk = 0.0
        out[0, i] = min(max(s, 0.0), length)
        out[1, i] = v
        out[2, i] = acc
        out[3, i] = jerk


# Columns of the phase table of :func:`block_feed_profile`: start time and arc length, the
# velocity at the start, the phase's kind (0 cruise, +1 speeding up, -1 slowing down), and the
# ramp of a speed change as :func:`s_ramp` takes it.
(P_T0, P_S0, P_V0, P_SIGN, P_T1, P_T2, P_JERK, P_ACCEL, P_S1, P_V1, P_S2, P_V2) = range(12)


@kernel
def block_feed_profile(t, phases, out):
    """
    Arc length and its time derivatives of a piecewise plan of cruises and speed changes.

    A cruise at v0 gives s = s0 + v0 tau; a change of speed from v0 gives
    s = s0 + v0 tau + sign s_ramp(tau) (its velocity v0 + sign ds_ramp/dt), so a jerk-limited
    ramp from rest serves every change of speed. The last row only holds the plan's duration
    (``P_T0``) and length (``P_S0``). Outside [0, T] s holds its end value and the derivatives
    are zero.

    :param t: (m,) times in s, not NaN.
    :param phases: (P + 1, 12) the phases in time order, columns ``P_*``, then the end row.
    :param out: (4, m) written: s, ds/dt, d2s/dt2, d3s/dt3.
    """
    last = phases.shape[0] - 1
    duration, length = phases[last, P_T0], phases[last, P_S0]
    for i in range(t.shape[0]):
        if not t[i] > 0.0:
            s, v, acc, jerk = 0.0, 0.0, 0.0, 0.0
        elif t[i] >= duration:
            s, v, acc, jerk = length, 0.0, 0.0, 0.0
        else:
            lo, hi = 0, last
            while hi - lo > 1:
                centre = (lo + hi) // 2
                if phases[centre, P_T0] <= t[i]:
                    lo = centre
                else:
                    hi = centre
            tau = t[i] - phases[lo, P_T0]
            v0, sign = phases[lo, P_V0], phases[lo, P_SIGN]
            s = phases[lo, P_S0] + v0 * tau
            v, acc, jerk = v0, 0.0, 0.0
            if sign != 0.0:
                s_r, v_r, a_r, j_r = s_ramp(tau, phases[lo, P_T1], phases[lo, P_T2],
                                            phases[lo, P_JERK], phases[lo, P_ACCEL],
                                            phases[lo, P_S1], phases[lo, P_V1],
                                            phases[lo, P_S2], phases[lo, P_V2])
                s += sign * s_r
                v += sign * v_r
                acc, jerk = sign * a_r, sign * j_r
        out[0, i] = min(max(s, 0.0), length)
        out[1, i] = v
        out[2, i] = acc
        out[3, i] = jerk


@kernel
def arc_length_chain_rule(path, d, out):
    """
    Time derivatives of u from those of s and the curve's derivatives: the chain rule.

    With sigma = |r'(u)|: du/ds = 1/sigma, d2u/ds2 = -(r'.r'')/sigma^4,
    d3u/ds3 = -(|r''|^2 + r'.r''')/sigma^5 + 4 (r'.r'')^2/sigma^7; then
    du/dt = u_s v, d2u/dt2 = u_s a + u_ss v^2, d3u/dt3 = u_s j + 3 u_ss v a + u_sss v^3.
    A zero speed gives inf/NaN (numpy's division semantics), which the caller reports.

    :param path: (4, m) s and its time derivatives (row 0 is not read).
    :param d: (4, m, 3) r and its first three derivatives at u(s).
    :param out: (4, m); rows 1..3 written: du/dt, d2u/dt2, d3u/dt3 (row 0 is not touched).
    :return: the index of the first time whose derivatives are not finite, or -1.
    """
    bad = -1
    for i in range(path.shape[1]):
        r1r1 = d[1, i, 0] * d[1, i, 0] + d[1, i, 1] * d[1, i, 1] + d[1, i, 2] * d[1, i, 2]
        r1r2 = d[1, i, 0] * d[2, i, 0] + d[1, i, 1] * d[2, i, 1] + d[1, i, 2] * d[2, i, 2]
        r2r2 = d[2, i, 0] * d[2, i, 0] + d[2, i, 1] * d[2, i, 1] + d[2, i, 2] * d[2, i, 2]
        r1r3 = d[1, i, 0] * d[3, i, 0] + d[1, i, 1] * d[3, i, 1] + d[1, i, 2] * d[3, i, 2]
        sigma = math.sqrt(r1r1)
        u_s = 1.0 / sigma
        u_ss = -r1r2 / (r1r1 * r1r1)
        u_sss = -(r2r2 + r1r3) / (r1r1 * r1r1 * sigma) + 4.0 * r1r2 * r1r2 / (
            r1r1 * r1r1 * r1r1 * sigma)
        v, acc, jerk = path[1, i], path[2, i], path[3, i]
        out[1, i] = u_s * v
        out[2, i] = u_s * acc + u_ss * v * v
        out[3, i] = u_s * jerk + 3.0 * u_ss * v * acc + u_sss * v * v * v
        if bad < 0 and not (math.isfinite(out[1, i]) and math.isfinite(out[2, i])
                            and math.isfinite(out[3, i])):
            bad = i
    return bad


@kernel
def linear_law(t, duration, u_start, u_end, out):
    """
    Evaluate the linear time law u = u_start + (u_end - u_start) t / T and its derivatives.

    :param t: (m,) times in s, not NaN; clamped to [0, T] (derivatives zero outside).
    :param duration: T in s.
    :param u_start: u at t = 0.
    :param u_end: u at t = T.
    :param out: (4, m) written: u, du/dt, d2u/dt2, d3u/dt3.
    """
    rate = (u_end - u_start) / duration
    for i in range(t.shape[0]):
        fraction = min(max(t[i], 0.0), duration) / duration
        out[0, i] = u_start + (u_end - u_start) * fraction
        out[1, i] = rate if 0.0 <= t[i] <= duration else 0.0
        out[2, i] = 0.0
        out[3, i] = 0.0
