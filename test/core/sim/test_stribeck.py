"""The implicit friction step with a Stribeck term: optimality, uniqueness, breakaway, sliding."""

import itertools
import math

import numpy as np
import pytest
from scipy import integrate, optimize, special
from sr4c_contour.core.experiment.plant_setup import plant_config
from sr4c_contour.core.experiment.run_config import make_run_config
from sr4c_contour.core.experiment.settings import ScenarioError
from sr4c_contour.core.robot.joint_friction import JointFriction, JointFrictionError
from sr4c_contour.core.robot.model import RobotModel
from sr4c_contour.core.robot.tables import EFFORT_LIMIT_NM
from sr4c_contour.core.sim.friction_step import solve_friction_step
from sr4c_contour.core.sim.plant import PlantError, SimulatedPlant
from sr4c_contour.core.sim.plant_config import PlantConfig

DT_S = 2e-4  # the realistic runs' 5 kHz plant
ARMATURE = (0.01, 0.01, 0.006, 0.0025, 0.0025, 0.0025)
STRIBECK_VELOCITY = np.full(6, 0.01)
VISCOUS = np.array([0.04, 0.04, 0.03, 0.01, 0.01, 0.01])


def _problem(rng: np.random.Generator):
    """Return a step of the arm with its armature, Coulomb 2 % of rated, S up to 1.5 F_c."""
    model = RobotModel(armature_kg_m2=ARMATURE)
    q = rng.uniform(model.lower_limits_rad, model.upper_limits_rad)
    system = model.dynamics(q, np.zeros(6)).mass_matrix + DT_S * np.diag(
        [0.04, 0.04, 0.03, 0.01, 0.01, 0.01])
    limit = DT_S * 0.02 * np.array(EFFORT_LIMIT_NM) * rng.uniform(0.5, 1.5, 6)
    excess = limit * rng.uniform(0.0, 1.5, 6)
    limit[rng.integers(0, 6)] = 0.0  # a joint with static friction but no Coulomb's
    scale = limit + excess
    rhs = rng.normal(0.0, 1.0, 6) * scale * rng.choice([0.5, 1.0, 2.0, 20.0], 6)
    return system, rhs, limit, excess


def _magnitude(limit, excess, v):
    return limit + excess * np.exp(-(v / STRIBECK_VELOCITY) ** 2)


def _check_kkt(system, rhs, limit, excess, smoothing, v):
    """Check the optimality conditions of the step, to rounding: the impulse b - A v is f(v) dt."""
    impulse = rhs - system @ v
    scale = np.abs(rhs).max() + np.abs(system @ v).max()
    static = _magnitude(limit, excess, np.full(6, smoothing))
    for i in range(6):
        if smoothing > 0.0 and abs(v[i]) <= smoothing * (1 + 1e-9):
            expected = static[i] * v[i] / smoothing
        elif v[i] != 0.0:
            expected = math.copysign(_magnitude(limit, excess, v)[i], v[i])
        else:
            assert abs(impulse[i]) <= static[i] * (1 + 1e-9) + 1e-15 * scale
            continue
        assert impulse[i] == pytest.approx(expected, rel=1e-9, abs=1e-13 * scale)


@pytest.mark.parametrize('smoothing', [0.0, 1e-3])
def test_step_satisfies_the_optimality_conditions(smoothing):
    """
    Each of 40 random steps meets its KKT conditions, so it is the unique minimiser.

    The objective is strictly convex under the uniqueness condition (which the solver checks
    and these problems meet, with the drives' armature), so the conditions identify the one
    solution: sliding joints take ``A v - b = -sign(v) (P + E g(v))``, stuck ones an impulse
    within the static limit P + E (on a ramp, the line to the curve at v_s).
    """
    rng = np.random.default_rng(7)
    for _ in range(40):
        system, rhs, limit, excess = _problem(rng)
        v, regions, converged = solve_friction_step(
            system, rhs, limit, smoothing, stribeck_impulse=excess,
            stribeck_velocity_rad_s=STRIBECK_VELOCITY)
        assert converged
        _check_kkt(system, rhs, limit, excess, smoothing, v)
        assert np.all((regions == 0) | (regions == np.sign(v)))


def _potential(limit, excess, smoothing, v):
    """Return the friction potential phi(v) (its derivative is the impulse), smooth for v_s > 0."""
    a = np.abs(v)
    static = _magnitude(limit, excess, np.full(6, smoothing))
    root = 0.5 * math.sqrt(math.pi) * STRIBECK_VELOCITY
    erf = special.erf
    sliding = (static * smoothing / 2 + limit * (a - smoothing)
               + excess * root * (erf(a / STRIBECK_VELOCITY)
                                  - erf(smoothing / STRIBECK_VELOCITY)))
    ramp = static * v**2 / (2 * smoothing)
    return np.where(a <= smoothing, ramp, sliding).sum()


def test_smoothed_step_is_the_minimiser_scipy_finds():
    """
    With a ramp the solver's step is the minimiser BFGS finds.

    With a ramp (v_s = 1e-3) the objective is continuously differentiable: BFGS on it (with
    the analytic gradient, from the solution of the unsmoothed linear system) finds the same
    velocity to 1e-6 of its scale, and never a lower objective.
    """
    smoothing = 1e-3
    rng = np.random.default_rng(13)
    for _ in range(15):
        system, rhs, limit, excess = _problem(rng)
        v, _, _ = solve_friction_step(system, rhs, limit, smoothing, stribeck_impulse=excess,
                                      stribeck_velocity_rad_s=STRIBECK_VELOCITY)
        static = _magnitude(limit, excess, np.full(6, smoothing))

        def objective(x):
            slope = np.where(np.abs(x) <= smoothing, static * x / smoothing,
                             np.sign(x) * _magnitude(limit, excess, x))
            return (0.5 * x @ system @ x - rhs @ x + _potential(limit, excess, smoothing, x),
                    system @ x - rhs + slope)

        start = np.linalg.solve(system, rhs)
        result = optimize.minimize(objective, start, jac=True, method='BFGS',
                                   options={'gtol': 1e-14, 'maxiter': 10000})
        scale = np.abs(start).max() + smoothing
        np.testing.assert_allclose(v, result.x, rtol=0.0, atol=1e-6 * scale)
        assert objective(v)[0] <= objective(result.x)[0] + 1e-12 * abs(objective(v)[0])


def test_exact_step_is_the_one_root_among_all_regions():
    """
    With exact stick-slip the step is the one consistent root over all regions.

    With exact stick-slip (v_s = 0): over all 3^6 assignments of regions, scipy's root finder
    on each region's equations (stuck: v_i = 0; sliding: A v - b + r (P + E g(v)) = 0) finds
    exactly one assignment whose solution is consistent (signs match, stuck impulses within
    P + E), and it is the solver's step (to 1e-9 of its scale).
    """
    rng = np.random.default_rng(17)
    for _ in range(3):
        system, rhs, limit, excess = _problem(rng)
        v, _, _ = solve_friction_step(system, rhs, limit, 0.0, stribeck_impulse=excess,
                                      stribeck_velocity_rad_s=STRIBECK_VELOCITY)
        has_friction = limit + excess > 0.0
        consistent = []
        for assignment in itertools.product((-1, 0, 1), repeat=6):
            r = np.array(assignment)
            if np.any(r[~has_friction] != 0):
                continue
            stuck = (r == 0) & has_friction

            def equations(x, r=r, stuck=stuck):
                residual = system @ x - rhs + r * _magnitude(limit, excess, x)
                return np.where(stuck, x, residual)

            solution = optimize.root(equations, np.linalg.solve(system, rhs), tol=1e-14)
            x = np.where(stuck, 0.0, solution.x)
            # success is not asked of scipy: at tol 1e-14 it reports no further progress at
            # rounding; the residual is what says a root was found
            if np.abs(equations(x)).max() > 1e-12 * np.abs(rhs).max():
                continue
            impulse = rhs - system @ x
            if (np.all(r[r != 0] * x[r != 0] > 0.0)
                    and np.all(np.abs(impulse[stuck]) <= (limit + excess)[stuck] * (1 + 1e-9))):
                consistent.append(x)
        assert len(consistent) == 1
        np.testing.assert_allclose(v, consistent[0], rtol=0.0,
                                   atol=1e-9 * np.abs(consistent[0]).max() + 1e-18)


def test_without_a_stribeck_term_it_is_the_coulomb_step():
    """E = 0 through the Stribeck solver gives the Coulomb solver's step (to rounding)."""
    rng = np.random.default_rng(19)
    for _ in range(10):
        system, rhs, limit, _ = _problem(rng)
        coulomb, _, _ = solve_friction_step(system, rhs, limit)
        tiny = np.zeros(6)
        tiny[0] = 1e-300  # switches to the Stribeck solver, changes nothing measurable
        stribeck, _, _ = solve_friction_step(system, rhs, limit, stribeck_impulse=tiny,
                                             stribeck_velocity_rad_s=STRIBECK_VELOCITY)
        np.testing.assert_allclose(stribeck, coulomb, rtol=0.0,
                                   atol=1e-12 * np.abs(coulomb).max() + 1e-18)


def test_fallback_agrees_with_the_active_sets():
    """With no active-set iterations the coordinate descent gives the same step."""
    rng = np.random.default_rng(23)
    for smoothing in (0.0, 1e-3):
        for _ in range(8):
            system, rhs, limit, excess = _problem(rng)
            kwargs = dict(stribeck_impulse=excess, stribeck_velocity_rad_s=STRIBECK_VELOCITY)
            reference, _, _ = solve_friction_step(system, rhs, limit, smoothing, **kwargs)
            fallback, _, converged = solve_friction_step(system, rhs, limit, smoothing,
                                                         max_iterations=0, **kwargs)
            assert not converged
            np.testing.assert_allclose(fallback, reference, rtol=0.0,
                                       atol=1e-10 * np.abs(reference).max() + 1e-15)


def test_one_joint_breaks_away_at_static_friction_and_slides_on_the_curve():
    """
    One joint sticks up to its static friction, then slides on the Stribeck curve.

    One joint (A = m + dt B): it sticks up to the static impulse P + E, just above it slides
    with ``A v + P + E g(v) = b`` (brentq), and under a constant torque it settles at the
    speed where ``B v + F_c + S g(v) = tau`` (brentq), from rest, as the steps go on.
    """
    m, b_viscous, coulomb, excess_nm, v_st = 2.5e-3, 0.01, 0.04, 0.03, 0.01
    system = np.array([[m + DT_S * b_viscous]])
    limit, excess = np.array([DT_S * coulomb]), np.array([DT_S * excess_nm])
    kwargs = dict(stribeck_impulse=excess, stribeck_velocity_rad_s=np.array([v_st]))
    static = limit[0] + excess[0]
    v, _, _ = solve_friction_step(system, np.array([static * (1 - 1e-9)]), limit, **kwargs)
    assert v[0] == 0.0
    rhs = static * 1.001
    v, _, _ = solve_friction_step(system, np.array([rhs]), limit, **kwargs)
    root = optimize.brentq(lambda x: system[0, 0] * x + limit[0] + excess[0] * math.exp(
        -(x / v_st) ** 2) - rhs, 0.0, rhs / system[0, 0], xtol=1e-18)
    assert v[0] == pytest.approx(root, rel=1e-10)
    # repeated steps under a torque between F_c + S g(v) at some speed and F_c + S
    tau = coulomb + excess_nm + 1e-3
    velocity, regions = np.zeros(1), None
    for _ in range(20000):
        velocity, regions, _ = solve_friction_step(
            system, m * velocity + DT_S * np.array([tau]), limit, regions=regions,
            start=velocity, **kwargs)
    steady = optimize.brentq(lambda x: b_viscous * x + coulomb + excess_nm * math.exp(
        -(x / v_st) ** 2) - tau, 1e-6, 10.0, xtol=1e-15)
    assert velocity[0] == pytest.approx(steady, rel=1e-6)


def test_a_curve_too_steep_for_the_substep_is_refused():
    """Without the armature the wrist (~5e-5 kg m^2) cannot take S = 0.1 N m over 1e-3 rad/s."""
    model = RobotModel()
    q = np.zeros(6)
    system = model.dynamics(q, np.zeros(6)).mass_matrix
    limit = DT_S * 0.02 * np.array(EFFORT_LIMIT_NM)
    excess = np.full(6, DT_S * 0.1)
    with pytest.raises(PlantError, match='no unique solution'):
        solve_friction_step(system, np.zeros(6), limit, stribeck_impulse=excess,
                            stribeck_velocity_rad_s=np.full(6, 1e-3))


# --- the plant -----------------------------------------------------------------------------

Q_WORK = np.array([0.0, 0.0, 0.0, 0.0, 0.6, 0.0])
WRIST_COULOMB_NM, WRIST_STRIBECK_NM, WRIST_STRIBECK_VELOCITY = 0.04, 0.04, 0.01
RAMP_NM_PER_S = 0.41  # breakaway between two steps at both rates


def _wrist_ramp(rate_hz: float, duration_s: float):
    """
    Run the wrist under a torque ramp on top of gravity, the other joints held by their friction.

    :return: (times at the end of each step, wrist velocities, joints 1-5 ever moved, M_66).
    """
    model = RobotModel(armature_kg_m2=ARMATURE)
    coulomb = 0.02 * np.array(EFFORT_LIMIT_NM)
    coulomb[5] = WRIST_COULOMB_NM
    stribeck = np.zeros(6)
    stribeck[5] = WRIST_STRIBECK_NM
    friction = JointFriction(coulomb_nm=coulomb, viscous_nm_s_per_rad=VISCOUS,
                             smoothing_velocity_rad_s=0.0, stribeck_nm=stribeck,
                             stribeck_velocity_rad_s=np.full(6, WRIST_STRIBECK_VELOCITY))
    plant = SimulatedPlant(model, PlantConfig(rate_hz=rate_hz, friction=friction), Q_WORK)
    dt = 1.0 / rate_hz
    steps = int(round(duration_s * rate_hz))
    wrist, others_moved = np.empty(steps), False
    delta = np.zeros(6)
    for k in range(steps):
        delta[5] = RAMP_NM_PER_S * k * dt
        plant.step(model.gravity(plant.q) + delta, dt)
        wrist[k] = plant.v[5]
        others_moved |= bool(np.any(plant.v[:5] != 0.0))
    mass = model.dynamics(Q_WORK, np.zeros(6)).mass_matrix[5, 5]
    return dt * np.arange(1, steps + 1), wrist, others_moved, mass


def _wrist_reference(mass: float, breakaway_s: float, times: np.ndarray) -> np.ndarray:
    """
    Return the wrist's velocity from the ODE, integrated by scipy (DOP853, rtol 1e-11).

    ``M_66 v' = k t - F_c - S exp(-(v / v_St)^2) - B v`` from rest at breakaway (where the
    right side is zero and then grows): link 6's centre of mass is on its axis (g_6 = 0) and a
    lone last joint has no Coriolis term, as in test_plant's wrist breakaway test.
    """
    b6 = VISCOUS[5]

    def rate(t, v):
        drop = WRIST_STRIBECK_NM * math.exp(-(v[0] / WRIST_STRIBECK_VELOCITY) ** 2)
        return [(RAMP_NM_PER_S * t - WRIST_COULOMB_NM - drop - b6 * v[0]) / mass]

    after = times[times > breakaway_s]
    solution = integrate.solve_ivp(rate, (breakaway_s, times[-1]), [0.0], method='DOP853',
                                   t_eval=after, rtol=1e-11, atol=1e-14)
    return np.concatenate([np.zeros(times.size - after.size), solution.y[0]])


def test_plant_wrist_breaks_away_at_static_friction_and_follows_the_ode():
    """
    The plant's wrist sticks until the ramp reaches F_c + S, then follows the sliding ODE.

    Breakaway: the step is stuck exactly while the held torque is at most F_c + S, so the
    first moving step is the first one whose torque exceeds it (the Coulomb-only plant would
    break away at F_c, 0.1 s earlier). After it the velocity follows scipy's solution of the
    ODE; the plant is backward Euler with the torque held over a step, both first order, so the
    error falls about four times from 10 to 40 kHz (checked: at most 0.35 of it, allowing the
    breakaway's discrete start) and is below 1 % of the final speed at 40 kHz.
    """
    breakaway = (WRIST_COULOMB_NM + WRIST_STRIBECK_NM) / RAMP_NM_PER_S
    errors = []
    for rate in (10000.0, 40000.0):
        times, wrist, others_moved, mass = _wrist_ramp(rate, 0.3)
        assert not others_moved
        dt = 1.0 / rate
        # the torque of step k is k dt k_r: the first k with k dt k_r > F_c + S moves
        first = int(np.argmax(wrist != 0.0))
        assert first == math.floor(breakaway / dt) + 1
        assert np.all(wrist[:first] == 0.0) and np.all(np.diff(wrist[first:]) > 0.0)
        reference = _wrist_reference(mass, breakaway, times)
        errors.append(np.abs(wrist - reference).max())
    final = reference[-1]
    assert final > 1.0  # the Stribeck drop makes the breakaway a jump to a fast slide
    assert errors[1] <= 0.35 * errors[0]
    assert errors[1] <= 0.01 * final


def test_the_realistic_arm_takes_the_stribeck_preset_uniquely():
    """
    The run's Stribeck plant (S = F_c / 2, v_St = 0.01 rad/s) passes the uniqueness test.

    Over 200 random postures of the arm with its drives' armature at the 5 kHz plant step,
    ``A - diag(E sqrt(2/e) / v_St)`` has its smallest eigenvalue (numpy) above zero with a
    margin: the curve's steepest fall takes less than half of the step's inertia.
    """
    model = RobotModel(armature_kg_m2=ARMATURE)
    rng = np.random.default_rng(3)
    coulomb = 0.02 * np.array(EFFORT_LIMIT_NM)
    fall = DT_S * 0.5 * coulomb * math.sqrt(2.0 / math.e) / 0.01
    for _ in range(200):
        q = rng.uniform(model.lower_limits_rad, model.upper_limits_rad)
        system = model.dynamics(q, np.zeros(6)).mass_matrix + DT_S * np.diag(VISCOUS)
        assert np.linalg.eigvalsh(system - np.diag(fall)).min() > 0.0
        assert np.all(fall < 0.5 * np.diag(system))


def test_stribeck_keys_reach_the_plant_and_zero_is_none():
    """plant.stribeck_* become the plant friction's fields; all zeros is no Stribeck term."""
    base = make_run_config('stribeck', {'plant': {'preset': 'realistic'}})
    assert plant_config(base).friction.stribeck_nm is None
    config = base.with_values({'plant.stribeck_nm': [0.0, 0.0, 0.0, 0.0, 0.0, 0.02],
                               'plant.stribeck_velocity_rad_s': [0.02] * 6})
    friction = plant_config(config).friction
    assert friction.stribeck_nm == (0.0,) * 5 + (0.02,)
    assert friction.stribeck_velocity_rad_s == (0.02,) * 6
    assert friction.has_stribeck


def test_static_friction_beyond_the_drive_is_refused():
    """F_c + S above a joint's rated torque is refused, naming the keys."""
    base = make_run_config('stribeck', {'plant': {'preset': 'realistic'}})
    with pytest.raises(ScenarioError, match='stribeck_nm.*joint_6'):
        base.with_values({'plant.stribeck_nm': [0.0] * 5 + [5.0]})


def test_a_stribeck_term_needs_both_fields():
    """S without v_St (or v_St without S) is refused by the friction type."""
    with pytest.raises(JointFrictionError, match='both or neither'):
        JointFriction(coulomb_nm=[0.1], viscous_nm_s_per_rad=[0.0], stribeck_nm=[0.1])
    with pytest.raises(JointFrictionError, match='stribeck_velocity_rad_s of joint 2'):
        JointFriction(coulomb_nm=[0.1, 0.1], viscous_nm_s_per_rad=[0.0, 0.0],
                      stribeck_nm=[0.0, 0.1], stribeck_velocity_rad_s=[0.0, 0.0])
    base = make_run_config('stribeck', {'plant': {'preset': 'realistic'}})
    with pytest.raises(ScenarioError, match='stribeck_velocity_rad_s.*joint_3.*> 0'):
        base.with_values({'plant.stribeck_nm': [0.0, 0.0, 0.1, 0.0, 0.0, 0.0],
                          'plant.stribeck_velocity_rad_s': [0.01, 0.01, 0.0, 0.01, 0.01, 0.01]})
