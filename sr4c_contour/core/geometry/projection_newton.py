"""
Safeguarded Newton iteration for the foot point, confined to a search window.

Every step must stay in the window and must not increase the distance, otherwise it is halved
(a bisection towards the current iterate); a non-positive f' (the iterate sits where the
distance is locally concave) gives a bounded descent step instead.
"""

import math

from sr4c_contour.core.geometry.projection_problem import ProjectionIterate, ProjectionProblem


def safeguarded_newton(problem: ProjectionProblem, s0: float, lo: float, hi: float,
                       tol_u: float,
                       max_iterations: int) -> 'tuple[ProjectionIterate, int, bool]':
    """
    Safeguarded Newton on f(s) = r' . (r - p) inside [lo, hi] (bounds may be infinite).

    :param problem: the projection problem.
    :param s0: start parameter (unwrapped).
    :param lo: lower bound of the window (unwrapped).
    :param hi: upper bound of the window (unwrapped).
    :param tol_u: convergence tolerance on the parameter step.
    :param max_iterations: Newton iterations allowed.
    :return: (last accepted iterate, iterations used, converged).
    """
    max_step = 0.5 * problem.period
    it = problem.iterate(min(max(s0, lo), hi))
    for iteration in range(1, max_iterations + 1):
        if it.fp > 0.0:
            step = -it.f / it.fp
        else:
            # Locally concave distance: Newton would climb. Step downhill, backtracking below
            # shortens it.
            step = -math.copysign(0.25 * max_step, it.f) if it.f != 0.0 else 0.25 * max_step
        step = max(-max_step, min(max_step, step))
        target = min(max(it.s + step, lo), hi)
        step = target - it.s
        if abs(step) <= tol_u:
            return it, iteration, True
        while True:
            trial = problem.iterate(target)
            if problem.not_worse(trial.g, it.g, it.r_norm):
                break
            step *= 0.5
            if abs(step) <= tol_u:
                # No descent along either half-step down to the tolerance: a minimum to
                # rounding.
                return it, iteration, True
            target = it.s + step
        it = trial
    return it, max_iterations, False
