"""Simulated plant: integrator accuracy, friction, encoder, delay, saturation, failures."""

import copy
import dataclasses
import math

import numpy as np
import pinocchio as pin
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import eigh, expm
from sr4c_contour.core.robot.joint_friction import JointFriction
from sr4c_contour.core.robot.model import RobotModel
from sr4c_contour.core.sim.plant import (
    encoder_reading, finite_vector, NOISE_BLOCK_READINGS, PlantError, PlantInputError,
    saturate, SimulatedPlant)
from sr4c_contour.core.sim.plant_config import EncoderConfig, PlantConfig
from sr4c_contour.core.sim.plant_presets import ideal_plant_config, realistic_plant_config

# A configuration well inside the limits, away from singularities, that stays inside the
# limits for 0.5 s of free fall.
Q_FALL = np.array([0.0, -0.3, 0.5, 0.2, 0.6, 0.1])
Q_WORK = np.array([0.0, 0.0, 0.0, 0.0, 0.6, 0.0])
CONTROL_S = 1e-3


def _energy(model: RobotModel, q: np.ndarray, v: np.ndarray) -> float:
    mass = model.dynamics(q, v).mass_matrix
    return 0.5 * v @ mass @ v + pin.computePotentialEnergy(model.model, model.data, q)


def _friction_only(rate_hz: float, viscous, coulomb, smoothing: float = 0.0) -> PlantConfig:
    return PlantConfig(rate_hz=rate_hz, friction=JointFriction(
        coulomb_nm=coulomb, viscous_nm_s_per_rad=viscous, smoothing_velocity_rad_s=smoothing))


# --- integrator ----------------------------------------------------------------------------

def test_free_fall_energy_drift_is_first_order_and_bounded():
    """
    Without friction and torque the total energy drifts by O(dt), within dt max|v' g(q)|.

    Semi-implicit Euler conserves a modified energy ``H + (dt/2) v' dV/dq + O(dt^2)`` for a
    separable Hamiltonian (dV/dq = g(q)); the arm's M(q) makes it non-separable, so the bound
    is taken twice that leading term. Halving dt must halve the drift (first order: ratio 2,
    accepted within 10 %).
    """
    drifts = []
    for rate in (10000.0, 20000.0):
        model = RobotModel()
        plant = SimulatedPlant(model, ideal_plant_config(rate), Q_FALL)
        start = _energy(model, plant.q, plant.v)
        drift, power = 0.0, 0.0
        for _ in range(500):
            plant.step(np.zeros(6), CONTROL_S)
            q, v = plant.q, plant.v
            drift = max(drift, abs(_energy(model, q, v) - start))
            power = max(power, abs(v @ model.gravity(q)))
        assert np.abs(plant.v).max() > 1.0, 'the arm must actually fall for the test to mean much'
        assert drift <= power / rate
        drifts.append(drift)
    assert 1.8 <= drifts[0] / drifts[1] <= 2.2


def test_exact_gravity_compensation_holds_at_rest():
    """With tau = g(q0) and v0 = 0 the ideal plant stays at rest (ABA of g is zero)."""
    model = RobotModel()
    plant = SimulatedPlant(model, ideal_plant_config(10000.0), Q_WORK)
    tau = model.gravity(Q_WORK)
    for _ in range(1000):
        plant.step(tau, CONTROL_S)
    assert plant.t == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(plant.q, Q_WORK, rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(plant.v, 0.0, rtol=0.0, atol=1e-12)


def test_plant_matches_rk45_to_first_order():
    """
    The plant at 10 and 20 kHz agrees with RK45 (rtol 1e-11) on the same ABA ODE.

    Leading-order global error of semi-implicit Euler on [0, T]: the position runs ahead by
    ``(dt/2) T a(0)``; the test allows ``dt T max|a|`` (twice that, for propagation through
    the dynamics) and for the velocity ``dt max|a(t) - a(0)|`` (twice the leading
    ``(dt/2)|a(T) - a(0)|``); halving dt must halve both errors (within 15 %).
    """
    reference_model = RobotModel()
    tau = 0.5 * reference_model.gravity(Q_FALL) + np.array([0.2, 0.0, 0.0, 5e-3, 2e-3, 1e-3])
    duration = 0.2

    def rhs(_t, x):
        return np.concatenate([x[6:], reference_model.forward_dynamics(x[:6], x[6:], tau)])

    exact = solve_ivp(rhs, (0.0, duration), np.concatenate([Q_FALL, np.zeros(6)]),
                      method='RK45', rtol=1e-11, atol=1e-13).y[:, -1]
    errors = []
    for rate in (10000.0, 20000.0):
        model = RobotModel()
        plant = SimulatedPlant(model, ideal_plant_config(rate), Q_FALL)
        a0 = model.forward_dynamics(Q_FALL, np.zeros(6), tau)
        a_max, a_change = np.abs(a0).max(), 0.0
        for _ in range(200):
            plant.step(tau, CONTROL_S)
            a = model.forward_dynamics(plant.q, plant.v, tau)
            a_max, a_change = max(a_max, np.abs(a).max()), max(a_change, np.abs(a - a0).max())
        error_q = np.abs(plant.q - exact[:6]).max()
        error_v = np.abs(plant.v - exact[6:]).max()
        assert error_q <= duration * a_max / rate
        assert error_v <= a_change / rate
        errors.append((error_q, error_v))
    for coarse, fine in zip(*errors):
        assert 1.7 <= coarse / fine <= 2.3


def test_duration_must_be_whole_substeps():
    """A duration that is not a positive whole number of substeps is refused, nothing moves."""
    plant = SimulatedPlant(RobotModel(), ideal_plant_config(10000.0), Q_WORK)
    for duration in (1.5e-4, 0.0, -1e-3, math.nan):
        with pytest.raises(PlantInputError, match='whole number of plant steps'):
            plant.step(np.zeros(6), duration)
    assert plant.t == 0.0 and plant.substeps == 0
    plant.step(plant.model.gravity(Q_WORK), 3e-4)
    assert plant.substeps == 3


# --- friction ------------------------------------------------------------------------------

def test_viscous_decay_matches_matrix_exponential():
    """
    A small velocity under gravity compensation decays as exp(-M^-1 B t) v0.

    The oracle is linear: it neglects the Coriolis terms (O(v^2)) and the change of M(q)
    (O(v t)), both relative O(|v0| x 1 s); at 1e-5 rad/s that is ~1e-5, so implicit Euler must
    give (I + dt M^-1 B)^-n v0 to 1e-4 relative. Per mode (1 + x)^-n differs from exp(-n x) by
    at most x / (2 e), x = lambda dt, so in the M-norm the error is below
    ``max(lambda) dt / (2 e) |v0|_M``.
    """
    rate = 10000.0
    viscous = np.array([0.04, 0.04, 0.03, 0.01, 0.01, 0.01])
    model = RobotModel()
    v0 = np.full(6, 1e-5)
    plant = SimulatedPlant(model, _friction_only(rate, viscous, (0.0,) * 6), Q_WORK, v0)
    mass = model.dynamics(Q_WORK, np.zeros(6)).mass_matrix
    rates = eigh(np.diag(viscous), mass, eigvals_only=True)
    steps = 200
    for _ in range(steps):
        plant.step(model.gravity(plant.q), 1.0 / rate)
    t = steps / rate
    discrete = np.linalg.matrix_power(
        np.linalg.inv(np.eye(6) + np.linalg.solve(mass, np.diag(viscous)) / rate), steps) @ v0
    continuous = expm(-np.linalg.solve(mass, np.diag(viscous)) * t) @ v0

    def m_norm(x):
        return math.sqrt(x @ mass @ x)

    assert m_norm(plant.v - discrete) <= 1e-4 * m_norm(v0)
    assert m_norm(plant.v - continuous) <= rates.max() / rate / (2 * math.e) * m_norm(v0)
    assert plant.v[5] < 0.5 * v0[5], 'the wrist decay must be visible'


def test_coulomb_stiction_holds_below_breakaway():
    """Under gravity compensation plus |delta| < F_c every joint stays exactly at rest."""
    config = realistic_plant_config(10000.0)
    model = RobotModel()
    plant = SimulatedPlant(model, config, Q_WORK)
    signs = np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0])
    delta = 0.9 * signs * np.array(config.friction.coulomb_nm)
    for _ in range(300):
        plant.step(model.gravity(plant.q) + delta, CONTROL_S)
    assert np.array_equal(plant.q, Q_WORK)
    assert np.array_equal(plant.v, np.zeros(6))
    assert plant.friction_fallbacks == 0


def test_wrist_breakaway_is_smooth_and_matches_analytic_velocity():
    """
    Just above breakaway the wrist joint accelerates monotonically (no chatter).

    Joints 1-5 get half their breakaway torque and stay stuck (the reaction of the wrist's
    acceleration, M_i6 a_6, is far below their F_c), so joint 6 alone obeys
    M_66 v' = delta - F_c - B v (link 6's centre of mass is on its axis: g_6 = 0, no
    Coriolis term for a lone last joint): v(t) = (delta - F_c)/B (1 - exp(-B t / M_66)),
    integrated by implicit Euler within x / (2 e) of the final value, x = B dt / M_66.
    """
    rate = 10000.0
    config = realistic_plant_config(rate)
    model = RobotModel()
    friction = config.friction
    plant = SimulatedPlant(model, _friction_only(rate, friction.viscous_nm_s_per_rad,
                                                 friction.coulomb_nm), Q_WORK)
    coulomb = np.array(friction.coulomb_nm)
    delta = 0.5 * coulomb
    delta[5] = 1.25 * coulomb[5]
    wrist = []
    for _ in range(50):
        for _ in range(10):
            plant.step(model.gravity(plant.q) + delta, 1.0 / rate)
            wrist.append(plant.v[5])
        assert np.array_equal(plant.v[:5], np.zeros(5))
    wrist = np.array(wrist)
    assert np.all(np.diff(wrist) > 0.0), 'the wrist velocity must rise monotonically'
    m66 = model.dynamics(plant.q, np.zeros(6)).mass_matrix[5, 5]
    b6 = friction.viscous_nm_s_per_rad[5]
    final = (delta[5] - coulomb[5]) / b6
    t = np.arange(1, wrist.size + 1) / rate
    analytic = final * (1.0 - np.exp(-b6 * t / m66))
    x = b6 / (m66 * rate)
    assert np.abs(wrist - analytic).max() <= x / (2 * math.e) * final
    assert wrist[-1] > 0.9 * final


def test_wrist_under_realistic_plant_does_not_chatter():
    """With delay, limits and every non-ideality on, a small wrist torque gives no sign flips."""
    rate = 10000.0
    model = RobotModel()
    config = realistic_plant_config(rate)
    plant = SimulatedPlant(model, config, Q_WORK)
    delta = np.zeros(6)
    delta[5] = 1.1 * config.friction.coulomb_nm[5]
    velocities = []
    for _ in range(200):
        plant.step(model.gravity(plant.q) + delta, CONTROL_S)
        velocities.append(plant.v[5])
    velocities = np.array(velocities)
    assert np.all(velocities >= 0.0)
    assert np.all(np.diff(velocities[2:]) >= 0.0)
    assert velocities[-1] > 0.0


def test_smoothed_coulomb_creeps_at_the_analytic_speed():
    """
    With a ramp of width v_s, a torque delta < F_c gives a steady creep, reached smoothly.

    On the ramp the friction is F_c v / v_s, so the steady speed is
    delta / (B + F_c / v_s); the implicit step reaches it without overshoot (monotone).
    """
    rate = 10000.0
    model = RobotModel()
    viscous = (0.04, 0.04, 0.03, 0.01, 0.01, 0.01)
    coulomb = (0.0, 0.0, 0.0, 0.0, 0.0, 0.04)
    smoothing = 1e-3
    plant = SimulatedPlant(model, _friction_only(rate, viscous, coulomb, smoothing), Q_WORK)
    delta = np.zeros(6)
    delta[5] = 0.02
    wrist = []
    for _ in range(100):
        plant.step(model.gravity(plant.q) + delta, 1.0 / rate)
        wrist.append(plant.v[5])
    expected = delta[5] / (viscous[5] + coulomb[5] / smoothing)
    assert np.all(np.diff(wrist) >= -1e-18)
    assert wrist[-1] == pytest.approx(expected, rel=1e-6)


# --- encoder, noise, delay, saturation -----------------------------------------------------

def test_quantised_readings_are_whole_counts():
    """Noise off: readings are whole multiples of the step and within half a step of q."""
    model = RobotModel()
    encoder = EncoderConfig(2**17, 50.0, 'motor')
    config = PlantConfig(rate_hz=10000.0, encoder=encoder)
    q0 = Q_WORK + np.array([0.123456789, -0.2, 0.3, 1e-7, 2.5e-7, -7.3e-7])
    plant = SimulatedPlant(model, config, q0)
    step = encoder.joint_step_rad
    reading = plant.measure()
    counts = reading / step
    np.testing.assert_allclose(counts, np.round(counts), rtol=0.0, atol=1e-6)
    assert np.all(np.abs(reading - q0) <= step / 2 * (1 + 1e-9))
    assert np.array_equal(plant.measure(), reading)


def test_noise_is_seeded_and_has_the_configured_spread():
    """Same seed, same readings; another seed differs; the sample std matches sigma."""
    model = RobotModel()

    def readings(seed, count=2000, encoder=None):
        config = PlantConfig(rate_hz=1000.0, noise_std_rad=1e-5, seed=seed, encoder=encoder)
        plant = SimulatedPlant(model, config, Q_WORK)
        return np.array([plant.measure() for _ in range(count)])

    first, again, other = readings(5), readings(5), readings(6)
    assert np.array_equal(first, again)
    assert not np.array_equal(first, other)
    # 12000 samples: the relative standard error of the std is 1/sqrt(2 N) = 0.65 %; 4 %.
    assert np.std(first - Q_WORK) == pytest.approx(1e-5, rel=0.04)
    coarse = EncoderConfig(4096, 1.0, 'joint')
    quantised = readings(5, 50, coarse) / coarse.joint_step_rad
    np.testing.assert_allclose(quantised, np.round(quantised), rtol=0.0, atol=1e-9)


def test_noise_drawn_in_blocks_is_one_draw_per_reading():
    """Readings across several noise blocks are q + one normal draw of 6 per reading, quantised."""
    model = RobotModel()
    encoder = EncoderConfig(2**17, 50.0, 'motor')
    config = PlantConfig(rate_hz=1000.0, noise_std_rad=1e-5, seed=11, encoder=encoder)
    plant = SimulatedPlant(model, config, Q_WORK)
    count = 2 * NOISE_BLOCK_READINGS + 3
    readings = np.array([plant.measure() for _ in range(count)])
    rng = np.random.Generator(np.random.PCG64(11))
    step = encoder.joint_step_rad
    expected = np.array([np.round((plant.q + rng.normal(0.0, 1e-5, 6)) / step) * step
                         for _ in range(count)])
    assert np.array_equal(readings, expected)
    assert len({row.tobytes() for row in readings}) > count // 2


def test_actuator_delay_is_exactly_k_control_steps():
    """A command shows up as the applied torque exactly k control steps later."""
    model = RobotModel()
    k = 3
    plant = SimulatedPlant(model, PlantConfig(rate_hz=10000.0, actuator_delay_steps=k),
                           Q_WORK)
    hold = model.gravity(Q_WORK)
    pulse = hold + np.array([0.0, 0.0, 0.0, 0.0, 0.0, 1e-4])
    applied = []
    for n in range(10):
        plant.step(pulse if n == 4 else hold, CONTROL_S)
        applied.append(plant.applied_torque)
    for n, torque in enumerate(applied):
        np.testing.assert_array_equal(torque, pulse if n == 4 + k else hold)
    # The pulse acted for exactly one control step, k steps late: the wrist moved.
    assert plant.v[5] != 0.0


def test_saturation_clamps_and_counts():
    """Commands beyond the torque limits are clamped; steps and joints are counted."""
    model = RobotModel()
    limits = (20.0, 20.0, 12.0, 4.0, 4.0, 2.0)
    plant = SimulatedPlant(model, PlantConfig(rate_hz=10000.0, torque_limits_nm=limits),
                           Q_WORK)
    hold = model.gravity(Q_WORK)
    plant.step(hold, CONTROL_S)
    assert plant.saturated_steps == 0
    command = hold + np.array([30.0, 0.0, -15.0, 0.0, 0.0, 0.0])
    plant.step(command, CONTROL_S)
    np.testing.assert_array_equal(plant.applied_torque,
                                  [20.0, hold[1], -12.0, hold[3], hold[4], hold[5]])
    plant.step(hold, CONTROL_S)
    assert plant.saturated_steps == 1
    np.testing.assert_array_equal(plant.saturation_counts, [1, 0, 1, 0, 0, 0])


def test_saturate_is_numpy_clip_and_counts_each_clipped_joint():
    """The compiled clamp against np.clip on random torques, some exactly at the limit."""
    rng = np.random.default_rng(5)
    limits = np.array([20.0, 20.0, 12.0, 4.0, 4.0, 2.0])
    counts = np.zeros(6, dtype=np.int64)
    expected = np.zeros(6, dtype=np.int64)
    for _ in range(500):
        command = rng.normal(0.0, 1.0, 6) * limits * 1.5
        command[rng.integers(6)] = limits[0] if rng.random() < 0.2 else command[0]
        out = np.empty(6)
        clipped = saturate(command, limits, out, counts)
        np.testing.assert_array_equal(out, np.clip(command, -limits, limits))
        expected += np.abs(command) > limits
        assert clipped == bool(np.any(np.abs(command) > limits))
    np.testing.assert_array_equal(counts, expected)
    assert finite_vector(np.array([1e308, -1e308, 0.0]))
    assert not finite_vector(np.array([0.0, math.inf]))
    assert not finite_vector(np.array([math.nan, 0.0]))


@pytest.mark.parametrize('substeps', [1, 2, 3])
def test_substeps_alternate_buffers_with_the_bits_of_single_substeps(substeps):
    """
    One control step of n substeps equals n control steps of one substep, bit for bit.

    The substep loop alternates between two state buffers (views taken once per control
    step); with an odd and an even n the state must end in the right one. The friction
    plant runs the implicit friction step, whose warm-started regions carry over too (no
    actuator delay: it counts control steps).
    """
    model = RobotModel()
    config = dataclasses.replace(realistic_plant_config(3000.0), actuator_delay_steps=0)
    long_steps = SimulatedPlant(model, config, Q_FALL)
    short_steps = SimulatedPlant(model, config, Q_FALL)
    tau = model.gravity(Q_FALL) + np.array([2.0, -1.0, 0.5, 0.1, -0.1, 0.05])
    for _ in range(7):
        long_steps.step(tau, substeps / 3000.0)
        for _ in range(substeps):
            short_steps.step(tau, 1.0 / 3000.0)
        assert np.array_equal(long_steps.q, short_steps.q)
        assert np.array_equal(long_steps.v, short_steps.v)
        assert long_steps.substeps == short_steps.substeps
    assert not np.array_equal(long_steps.q, Q_FALL)


def test_a_copied_plant_goes_on_with_the_bits_of_the_original():
    """A deep copy (its own buffers, noise and delay line) steps exactly like the original."""
    model = RobotModel()
    plant = SimulatedPlant(model, realistic_plant_config(5000.0, seed=3), Q_WORK)
    tau = model.gravity(Q_WORK)
    for _ in range(3):
        plant.step(tau, CONTROL_S)
    twin = copy.deepcopy(plant)
    for _ in range(20):
        np.testing.assert_array_equal(twin.measure(), plant.measure())
        plant.step(tau, CONTROL_S)
        twin.step(tau, CONTROL_S)
        assert np.array_equal(twin.q, plant.q) and np.array_equal(twin.v, plant.v)


# --- failures ------------------------------------------------------------------------------

def test_an_error_inside_a_step_leaves_state_and_time_of_the_last_substep_done(monkeypatch):
    """Pinocchio failing at the 2nd of 3 substeps: q, v and t are those after the 1st."""
    model = RobotModel()
    config = ideal_plant_config(3000.0)
    reference = SimulatedPlant(model, config, Q_FALL)
    reference.step(model.gravity(Q_FALL) * 0.5, 1.0 / 3000.0)
    plant = SimulatedPlant(model, config, Q_FALL)
    calls = []
    real_aba = pin.aba

    def failing_aba(*args):
        calls.append(1)
        if len(calls) == 2:
            raise RuntimeError('a Pinocchio failure')
        return real_aba(*args)

    monkeypatch.setattr(pin, 'aba', failing_aba)
    with pytest.raises(RuntimeError, match='Pinocchio failure'):
        plant.step(model.gravity(Q_FALL) * 0.5, 3.0 / 3000.0)
    assert plant.substeps == 1 and plant.t == reference.t
    assert np.array_equal(plant.q, reference.q) and np.array_equal(plant.v, reference.v)
    assert not np.array_equal(plant.q, Q_FALL)


def test_hard_stop_violation_names_joint_value_and_time():
    """Running joint 2 into its stop raises PlantError; the state stays finite and valid."""
    model = RobotModel()
    config = ideal_plant_config(10000.0)
    q0 = Q_WORK.copy()
    q0[1] = model.upper_limits_rad[1] - 0.01
    v0 = np.array([0.0, 3.0, 0.0, 0.0, 0.0, 0.0])
    plant = SimulatedPlant(model, config, q0, v0)
    with pytest.raises(PlantError, match=r'joint_2 position 1\.4\d+ rad is beyond its hard '
                                         r'stops .* at t = 0\.0\d+ s'):
        for _ in range(100):
            plant.step(model.gravity(plant.q), CONTROL_S)
    assert np.all(np.isfinite(plant.q)) and np.all(np.isfinite(plant.v))
    assert plant.q[1] <= model.upper_limits_rad[1] + config.joint_limit_margin_rad
    with pytest.raises(PlantError, match='stopped earlier'):
        plant.step(model.gravity(plant.q), CONTROL_S)
    with pytest.raises(PlantInputError, match=r'joint_1 position 4\.000000'):
        SimulatedPlant(model, config, np.array([4.0, 0, 0, 0, 0, 0]))


def test_non_finite_torque_raises_before_integrating():
    """A NaN torque is refused: time, state and the delay line are untouched."""
    model = RobotModel()
    plant = SimulatedPlant(model, realistic_plant_config(10000.0), Q_WORK)
    plant.step(model.gravity(Q_WORK), CONTROL_S)
    q, v, t, applied = plant.q, plant.v, plant.t, plant.applied_torque
    bad = model.gravity(Q_WORK)
    bad[3] = math.nan
    with pytest.raises(PlantInputError, match='tau_command_nm has non-finite entries'):
        plant.step(bad, CONTROL_S)
    with pytest.raises(PlantInputError, match=r'shape \(6,\)'):
        plant.step(np.zeros(5), CONTROL_S)
    assert np.array_equal(plant.q, q) and np.array_equal(plant.v, v) and plant.t == t
    assert plant.control_steps == 1
    assert np.array_equal(plant.applied_torque, applied)


def test_velocity_blow_up_raises():
    """A wrist torque of 100 N m on 5e-5 kg m^2 exceeds the blow-up bound in one substep."""
    model = RobotModel()
    plant = SimulatedPlant(model, ideal_plant_config(10000.0), Q_WORK)
    tau = model.gravity(Q_WORK)
    tau[5] += 100.0
    with pytest.raises(PlantError, match=r'joint_6 velocity \d+\.\d+ rad/s exceeds the blow-up '
                                         r'bound 60\.000000 rad/s at t = 0\.000100 s'):
        plant.step(tau, CONTROL_S)
    assert plant.substeps == 0 and np.array_equal(plant.v, np.zeros(6))


def test_encoder_reading_is_numpys_rounding_bit_for_bit():
    """The compiled reading: rint((q + noise) / step) * step as numpy computes it, ties too."""
    rng = np.random.default_rng(4)
    steps = (EncoderConfig(2**17, 50.0, 'motor').joint_step_rad,
             EncoderConfig(4096, 1.0, 'joint').joint_step_rad, 0.0)
    for trial in range(3000):
        step = steps[trial % 3]
        q, noise = rng.uniform(-3.0, 3.0, 6), rng.normal(0.0, 1e-5, 6)
        if step and trial % 2:
            q = (np.round(q / step) + 0.5) * step  # halfway between two counts
        for extra in (noise, np.zeros(0)):
            x = q + extra if extra.size else q
            expected = np.round(x / step) * step if step else x
            reading = np.empty(6)
            encoder_reading(q, extra, step, reading)
            assert np.array_equal(reading.view(np.int64), expected.view(np.int64)), trial
