"""One implicit friction step: optimality against a dual QP oracle, the fallback."""


import numpy as np
import pytest
from scipy.optimize import minimize
from sr4c_contour.core.robot.model import RobotModel
from sr4c_contour.core.robot.tables import EFFORT_LIMIT_NM
from sr4c_contour.core.sim.friction_step import solve_friction_step


def _random_step_problem(rng: np.random.Generator, dt: float = 1e-4):
    model = RobotModel()
    q = rng.uniform(model.lower_limits_rad, model.upper_limits_rad)
    mass = model.dynamics(q, np.zeros(6)).mass_matrix
    system = mass + dt * np.diag([0.04, 0.04, 0.03, 0.01, 0.01, 0.01])
    limit = dt * 0.02 * np.array(EFFORT_LIMIT_NM) * rng.uniform(0.0, 2.0, 6)
    limit[rng.integers(0, 6)] = 0.0
    rhs = rng.normal(0.0, 1.0, 6) * limit * rng.choice([0.3, 1.0, 3.0], 6) + \
        rng.normal(0.0, 1e-7, 6)
    return system, rhs, limit


@pytest.mark.parametrize('smoothing', [0.0, 1e-3])
def test_friction_step_matches_dual_box_qp(smoothing):
    """
    The active-set step satisfies the optimality conditions and beats an L-BFGS-B oracle.

    The step minimises the convex f(v) = 0.5 v'A v - b'v + sum phi_i(v_i), so the KKT
    conditions (impulse b - A v in the friction set at v) prove optimality; they are checked
    to rounding. Independently, L-BFGS-B on the dual box QP (min over |p_i| <= P_i of
    0.5 (b - p)' A^-1 (b - p) + sum v_s p_i^2 / (2 P_i), v = A^-1 (b - p)) must not find a
    lower f, and its v agrees to 1e-5 of |A^-1 b| (the dual Hessian has condition ~1e4, which
    limits L-BFGS-B to ~1e-6 relative).
    """
    rng = np.random.default_rng(3)
    for _ in range(30):
        system, rhs, limit = _random_step_problem(rng)
        v, regions, converged = solve_friction_step(system, rhs, limit, smoothing)
        assert converged
        inverse = np.linalg.inv(system)
        scale = np.abs(inverse @ rhs).max()
        safe = np.where(limit > 0.0, limit, 1.0)

        def dual(w):
            p = limit * w
            r = rhs - p
            ramp = np.sum(smoothing * limit * w**2 / 2.0)
            return 0.5 * r @ inverse @ r + ramp, -limit * (inverse @ r) + smoothing * limit * w

        result = minimize(dual, np.zeros(6), jac=True, method='L-BFGS-B',
                          bounds=[(-1.0, 1.0)] * 6,
                          options={'ftol': 1e-30, 'gtol': 1e-30, 'maxiter': 10000})
        oracle = inverse @ (rhs - limit * result.x)
        np.testing.assert_allclose(v, oracle, rtol=0.0, atol=1e-5 * scale + 1e-15)

        def primal(x):
            magnitude = np.abs(x)
            if smoothing > 0.0:
                potential = np.where(magnitude <= smoothing, limit * x**2 / (2 * smoothing),
                                     limit * (magnitude - smoothing / 2))
            else:
                potential = limit * magnitude
            return 0.5 * x @ system @ x - rhs @ x + potential.sum()

        assert primal(v) <= primal(oracle) + 1e-12 * abs(primal(oracle))
        # KKT: the friction impulse p = b - A v lies in the friction set at v.
        impulse = rhs - system @ v
        assert np.all(np.abs(impulse) <= limit * (1 + 1e-9) + 1e-15 * scale)
        if smoothing == 0.0:
            moving = np.abs(v) > 0.0
            np.testing.assert_allclose(impulse[moving & (limit > 0)],
                                       (limit * np.sign(v))[moving & (limit > 0)],
                                       rtol=1e-9)
        else:
            expected = limit * np.clip(v / smoothing, -1.0, 1.0)
            np.testing.assert_allclose(impulse, expected, rtol=1e-9, atol=1e-15 * safe.max())
        assert np.all(regions[limit == 0.0] == 0)


def test_friction_step_fallback_agrees_with_active_set():
    """With no active-set iterations the coordinate-descent fallback gives the same step."""
    rng = np.random.default_rng(11)
    for _ in range(10):
        system, rhs, limit = _random_step_problem(rng)
        reference, _, _ = solve_friction_step(system, rhs, limit)
        fallback, _, converged = solve_friction_step(system, rhs, limit, max_iterations=0)
        assert not converged
        np.testing.assert_allclose(fallback, reference, rtol=0.0,
                                   atol=1e-12 * np.abs(reference).max() + 1e-18)
