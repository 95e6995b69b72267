"""
Safeguarded Newton iteration for the foot point, confined to a search window.

Every step must stay in the window and must not increase the distance, otherwise it is halved
(a bisection towards the current iterate); a non-positive f' (the iterate sits where the
distance is locally concave) gives a bounded descent step instead.

The iteration is written once (:func:`_newton_iterations`) and runs compiled for a curve with
a compiled point evaluation (``point_kernel`` and ``point_kernel_data``: the NURBS and the
exact lemniscate), as one call per solve, and interpreted for any other
:class:`~sr4c_contour.core.geometry.curve.ParametricCurve` (its ``derivatives``): the same code
bound to either evaluation (:func:`~sr4c_contour.core.jit.with_globals`).
"""

import math
from typing import Any, Callable

import numpy as np

from sr4c_contour.core.geometry.curve import ParametricCurve
from sr4c_contour.core.geometry.projection_problem import (
    descent_accepted, distance_terms, ProjectionIterate, ProjectionProblem, wrap_parameter)
from sr4c_contour.core.jit import bound_kernel, with_globals


def _newton_iterations(data, px, py, pz, scale_m, u_start, u_end, closed, s0, lo, hi, tol_u,
                       max_iterations, work, r):
    """
    Safeguarded Newton on f(s) = r' . (r - p) inside [lo, hi] (bounds may be infinite).

    Reads the global ``evaluate(data, u, max_order, out)``, bound per curve kind.

    :param data: the curve, as ``evaluate`` takes it.
    :param px: x of the point p.
    :param py: y of p.
    :param pz: z of p.
    :param scale_m: |p|, for the rounding slack of the descent test.
    :param u_start: first parameter of the curve.
    :param u_end: last parameter.
    :param closed: whether the curve is periodic in u.
    :param s0: start parameter (unwrapped).
    :param lo: lower bound of the window (unwrapped).
    :param hi: upper bound of the window (unwrapped).
    :param tol_u: convergence tolerance on the parameter step.
    :param max_iterations: Newton iterations allowed.
    :param work: (3, 3) scratch for the evaluations.
    :param r: (3,) written: the curve point of the returned iterate.
    :return: (s, |r|, g, f, f', iterations used, converged) of the last accepted iterate.
    """
    max_step = 0.5 * (u_end - u_start)
    s = min(max(s0, lo), hi)
    evaluate(data, wrap_parameter(s, u_start, u_end, closed), 2, work)  # noqa: F821
    r_norm, g, f, fp = distance_terms(work, px, py, pz)
    r[:] = work[0]
    for iteration in range(1, max_iterations + 1):
        if fp > 0.0:
            step = -f / fp
        else:
            # Locally concave distance: Newton would climb. Step downhill, backtracking below
            # shortens it.
            step = -math.copysign(0.25 * max_step, f) if f != 0.0 else 0.25 * max_step
        step = max(-max_step, min(max_step, step))
        target = min(max(s + step, lo), hi)
        step = target - s
        if abs(step) <= tol_u:
            return s, r_norm, g, f, fp, iteration, True
        while True:
            evaluate(data, wrap_parameter(target, u_start, u_end, closed), 2,  # noqa: F821
                     work)
            trial_norm, trial_g, trial_f, trial_fp = distance_terms(work, px, py, pz)
            if descent_accepted(trial_g, g, scale_m, r_norm):
                break
            step *= 0.5
            if abs(step) <= tol_u:
                # No descent along either half-step down to the tolerance: a minimum to
                # rounding.
                return s, r_norm, g, f, fp, iteration, True
            target = s + step
        s, r_norm, g, f, fp = target, trial_norm, trial_g, trial_f, trial_fp
        r[:] = work[0]
    return s, r_norm, g, f, fp, max_iterations, False


def _python_point(curve: ParametricCurve, u: float, max_order: int, out: np.ndarray) -> None:
    """Evaluate any curve at one parameter into ``out`` (the interpreted binding)."""
    out[:max_order + 1] = curve.derivatives(u, max_order)


_INTERPRETED = with_globals(_newton_iterations, '_newton_interpreted', evaluate=_python_point)


def newton_program(curve: ParametricCurve) -> 'tuple[Callable, Any]':
    """
    Return the Newton iteration for a curve and the data it evaluates the curve with.

    :param curve: any ParametricCurve; one with ``point_kernel`` and ``point_kernel_data``
        gets the compiled iteration.
    :return: (iteration, data) for :func:`safeguarded_newton`.
    """
    point_kernel = getattr(curve, 'point_kernel', None)
    if point_kernel is None:
        return _INTERPRETED, curve
    # Compiled once per kind of point kernel, at the first solve on such a curve (from numba's
    # on-disk cache after the first run).
    compiled = bound_kernel(_newton_iterations, f'_newton_{point_kernel.__name__}',
                            evaluate=point_kernel)
    return compiled, curve.point_kernel_data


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
    if problem.newton is None:
        problem.newton = newton_program(problem.curve)
    iteration, data = problem.newton
    px, py, pz = problem.point_xyz
    r = np.empty(3)
    s, r_norm, g, f, fp, used, converged = iteration(
        data, px, py, pz, problem.scale_m, problem.u_start, problem.u_end, problem.closed,
        float(s0), float(lo), float(hi), float(tol_u), int(max_iterations), np.empty((3, 3)), r)
    return ProjectionIterate(s, r, r_norm, g, f, fp), used, converged
