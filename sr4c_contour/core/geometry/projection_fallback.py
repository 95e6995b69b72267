"""
Guaranteed foot-point fallback: dense sampling, Brent refinement, Newton polish.

When Newton does not converge within its iteration budget, the window is sampled densely and
the best local minima are refined with Brent's bounded method, then polished with Newton inside
their bracket. The same sampling seeds the global search. Only this module evaluates arrays of
samples; Newton evaluates scalars.
"""

import math

import numpy as np
from scipy.optimize import minimize_scalar

from sr4c_contour.core.geometry.projection_newton import safeguarded_newton
from sr4c_contour.core.geometry.projection_problem import ProjectionIterate, ProjectionProblem

CANDIDATE_MINIMA = 3
POLISH_ITERATIONS = 50


def sample_minima(problem: ProjectionProblem, lo: float, hi: float,
                  samples: int) -> 'list[tuple[float, float, float]]':
    """
    Sample the window and return brackets around its best local minima.

    :param problem: the projection problem.
    :param lo: lower bound (finite, or -inf for a whole closed curve).
    :param hi: upper bound.
    :param samples: number of samples.
    :return: up to CANDIDATE_MINIMA (s_best, bracket_lo, bracket_hi), best first.
    """
    cyclic = math.isinf(lo)
    if cyclic:
        grid = problem.u_start + problem.period * np.arange(samples) / samples
    else:
        grid = np.linspace(lo, hi, samples)
    if problem.closed:
        u = problem.u_start + np.mod(grid - problem.u_start, problem.period)
        u[u >= problem.u_end] = problem.u_start
    else:
        u = grid
    e = problem.curve.derivatives(u, 0)[0] - problem.point
    g = np.einsum('ij,ij->i', e, e)
    if cyclic:
        left, right = np.roll(g, 1), np.roll(g, -1)
    else:
        left = np.concatenate(([np.inf], g[:-1]))
        right = np.concatenate((g[1:], [np.inf]))
    minima = np.flatnonzero((g <= left) & (g <= right))
    minima = minima[np.argsort(g[minima])][:CANDIDATE_MINIMA]
    spacing = problem.period / samples if cyclic else (hi - lo) / max(samples - 1, 1)
    brackets = []
    for i in minima:
        s = float(grid[i])
        b_lo, b_hi = s - spacing, s + spacing
        if not cyclic:
            b_lo, b_hi = max(b_lo, lo), min(b_hi, hi)
        brackets.append((s, b_lo, b_hi))
    return brackets


def sampled_fallback(problem: ProjectionProblem, lo: float, hi: float, samples: int,
                     tol_u: float) -> 'tuple[ProjectionIterate, int]':
    """
    Dense sampling, Brent refinement and Newton polish of the best local minima.

    :param problem: the projection problem.
    :param lo: lower bound of the window (unwrapped, may be -inf for a whole closed curve).
    :param hi: upper bound of the window.
    :param samples: number of samples.
    :param tol_u: parameter tolerance.
    :return: (best iterate, iterations used).
    """
    best = None
    iterations = 0
    for s, b_lo, b_hi in sample_minima(problem, lo, hi, samples):
        candidate = problem.iterate(s)
        if b_hi > b_lo:
            brent = minimize_scalar(problem.distance2, bounds=(b_lo, b_hi), method='bounded',
                                    options={'xatol': max(tol_u, 1e-15)})
            iterations += int(brent.nit)
            refined = problem.iterate(float(brent.x))
            if refined.g <= candidate.g:
                candidate = refined
            # Brent stops near sqrt(eps) relative in u because g is flat at its minimum;
            # Newton on g' inside the bracket restores full accuracy where it converges.
            polished, used, ok = safeguarded_newton(problem, candidate.s, b_lo, b_hi, tol_u,
                                                    POLISH_ITERATIONS)
            iterations += used
            if ok and problem.not_worse(polished.g, candidate.g, candidate.r_norm):
                candidate = polished
        if best is None or candidate.g < best.g:
            best = candidate
    return best, iterations
