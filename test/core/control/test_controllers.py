"""
Tests of the control laws on real Pinocchio dynamics and the ideal simulated plant.

Setup shared by the closed-loop tests: the exact lemniscate of PAPER-NOTES.md,
y = a cos(phi) / (1 + sin^2 phi), z = z0 + a sin(phi) cos(phi) / (1 + sin^2 phi), x = 0.42 m,
a = 0.1 m, z0 = 0.715 m, with analytic derivatives; the time law phi = phi0 + 1 rad/s * t
(feed 71..100 mm/s); the default 45 degree tool pitch held fixed; control at 1 kHz, the ideal
plant (core/plant.py) at 5 kHz with the torque held over the control period.
"""

import copy
import dataclasses
import math

import numpy as np
import pinocchio as pin
import pytest

from sr4c_contour.core.control.frame_rates import frame_kinematics
from sr4c_contour.core.control.gains import (
    CartesianGains, ClassicCccGains, joint_pd_gains, JointPdGains, LocalFrameGains)
from sr4c_contour.core.control.integral import ContourIntegrator
from sr4c_contour.core.control.laws.cartesian_ct import CartesianComputedTorqueController
from sr4c_contour.core.control.laws.local_frame_ccc import LocalFrameCrossCoupledController
from sr4c_contour.core.control.references import TaskReference
from sr4c_contour.core.control.registry import build_controller, controller_names
from sr4c_contour.core.control.validation import (
    ControllerInputError, ControllerNameError, GainError)
from sr4c_contour.core.geometry.local_frame_rules import local_frame
from sr4c_contour.core.geometry.local_frame_tracker import LocalFrameTracker
from sr4c_contour.core.robot.inverse_kinematics import DEFAULT_SEED_Q, solve_ik
from sr4c_contour.core.robot.model import RobotModel
from sr4c_contour.core.robot.tool_orientation import tool_orientation
from sr4c_contour.core.sim.plant import SimulatedPlant
from sr4c_contour.core.sim.plant_presets import ideal_plant_config

A_M, X_M, Z0_M = 0.1, 0.42, 0.715
PLANE_NORMAL = np.array([1.0, 0.0, 0.0])
ROTATION = tool_orientation()
CONTROL_DT_S = 1e-3
PLANT_HZ = 5000.0
SUBSTEPS = 5
PHASE_RATE = 1.0  # rad/s of phi: |r'(phi)| is a/sqrt(2) .. a, so 71 .. 100 mm/s


def lemniscate(phi: float) -> np.ndarray:
    """
    Return r, r', r'', r''' (rows) of the lemniscate with respect to phi, analytically.

    With y = a N_y / D, z - z0 = a N_z / D, N_y = cos(phi), N_z = sin(2 phi) / 2 and
    D = 1 + sin^2(phi), Leibniz's rule on N = f D gives f^(k) = (N^(k) - sum_{j<k} C(k, j)
    f^(j) D^(k-j)) / D.

    :param phi: curve parameter, rad.
    :return: array (4, 3).
    """
    c, s, c2, s2 = math.cos(phi), math.sin(phi), math.cos(2 * phi), math.sin(2 * phi)
    numerators = {1: (c, -s, -c, s), 2: (0.5 * s2, c2, -2.0 * s2, -4.0 * c2)}
    denominator = (1.0 + s * s, s2, 2.0 * c2, -4.0 * s2)
    out = np.zeros((4, 3))
    for column, numerator in numerators.items():
        f: list[float] = []
        for k in range(4):
            rest = sum(math.comb(k, j) * f[j] * denominator[k - j] for j in range(k))
            f.append((numerator[k] - rest) / denominator[0])
        out[:, column] = A_M * np.array(f)
    out[0, 0] = X_M
    out[0, 2] += Z0_M
    return out


def make_reference(t_s: float, phi: float, phi_dot: float, phi_ddot: float = 0.0,
                   rotation: np.ndarray = ROTATION) -> TaskReference:
    """
    Build the setpoint at phi moving with phi_dot, phi_ddot (both 0: a point held at rest).

    :param t_s: time.
    :param phi: curve parameter.
    :param phi_dot: its rate.
    :param phi_ddot: its second derivative.
    :param rotation: desired tool orientation.
    :return: the reference.
    """
    d = lemniscate(phi)
    return TaskReference(t_s=t_s, path_u=phi, position_m=d[0], velocity_m_s=d[1] * phi_dot,
                         acceleration_m_s2=d[2] * phi_dot ** 2 + d[1] * phi_ddot,
                         rotation=rotation, path_derivatives=d[1:], plane_normal=PLANE_NORMAL)


def moving_reference(phi0: float):
    """
    Return t -> reference on the lemniscate at phi = phi0 + PHASE_RATE t.

    :param phi0: phase at t = 0.
    :return: the reference function.
    """
    return lambda t: make_reference(t, phi0 + PHASE_RATE * t, PHASE_RATE)


def start_state(reference: TaskReference, offset_m: np.ndarray = np.zeros(3)):
    """
    Place the arm at X_d + offset with the desired tool orientation and eps' = 0.

    The TCP velocity is X_d' + w x offset, w the frame's angular velocity, so that
    eps' = T (e' - w x e) = 0 at t = 0 and the response is the free decay from eps(0).

    :param reference: setpoint at t = 0.
    :param offset_m: initial tracking error e(0).
    :return: (q0, v0).
    """
    model = RobotModel()
    q0 = solve_ik(model, reference.position_m + offset_m, reference.rotation, DEFAULT_SEED_Q).q
    rates = frame_kinematics(reference.path_derivatives, reference.velocity_m_s,
                             reference.acceleration_m_s2)
    twist = np.concatenate([reference.velocity_m_s + np.cross(rates.angular_velocity, offset_m),
                            reference.angular_velocity_rad_s])
    return q0, np.linalg.solve(model.tcp_jacobian(q0), twist)


def run_closed_loop(controller, reference_at, q0, v0, steps: int, force_m=None,
                    integrator: str = 'plant'):
    """
    Run controller and plant; the torque is held over each 1 ms control period.

    :param controller: the controller under test.
    :param reference_at: t -> TaskReference.
    :param q0: initial joint positions.
    :param v0: initial joint velocities.
    :param steps: number of control periods.
    :param force_m: optional t -> world force (3,) on the TCP, added as J^T f to the torque.
    :param integrator: 'plant' for core/plant.py (semi-implicit Euler at 5 kHz) or 'rk4' for
        one classical Runge-Kutta step per control period (the test's own oracle plant).
    :return: (outputs, the (q, v) fed to each compute call).
    """
    model = RobotModel()
    plant = SimulatedPlant(model, ideal_plant_config(PLANT_HZ), q0, v0)
    q, v = np.array(q0, dtype=float), np.array(v0, dtype=float)
    controller.reset(q0, 0.0)
    outputs, states = [], []
    for k in range(steps):
        if integrator == 'plant':
            q, v = plant.q, plant.v
        output = controller.compute(q, v, reference_at(k * CONTROL_DT_S), CONTROL_DT_S)
        outputs.append(output)
        states.append((q, v))
        tau = output.tau_nm
        if force_m is not None:
            tau = tau + model.tcp_jacobian(q)[:3].T @ force_m(k * CONTROL_DT_S)
        if integrator == 'plant':
            plant.step(tau, CONTROL_DT_S)
        else:
            q, v = _rk4(model, q, v, tau, CONTROL_DT_S)
    return outputs, states


def _rk4(model: RobotModel, q: np.ndarray, v: np.ndarray, tau: np.ndarray, h: float):
    def f(qq, vv):
        return vv, pin.aba(model.model, model.data, qq, vv, tau)
    k1 = f(q, v)
    k2 = f(q + 0.5 * h * k1[0], v + 0.5 * h * k1[1])
    k3 = f(q + 0.5 * h * k2[0], v + 0.5 * h * k2[1])
    k4 = f(q + h * k3[0], v + h * k3[1])
    return (q + h / 6.0 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0]),
            v + h / 6.0 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1]))


# ------------------------------------------------------------------------ geometry oracles


def test_lemniscate_helper_matches_finite_differences():
    """The test's analytic lemniscate derivatives agree with central differences."""
    h = 1e-5
    for phi in (0.0, 0.3, 1.2, math.pi / 2, 2.9):
        d = lemniscate(phi)
        fd = (lemniscate(phi + h)[:3] - lemniscate(phi - h)[:3]) / (2 * h)
        # central difference: truncation h^2/6 |r^(k+2)| ~ 1e-10 * O(1) m, rounding 1e-16/h.
        np.testing.assert_allclose(d[1:], fd, atol=1e-8)


def test_frame_kinematics_matches_finite_differences():
    """t', t'' and w = t x t' from frame_kinematics agree with differences of t(time)."""
    phi0, rate, accel = 1.3, 1.1, 0.7  # phi = phi0 + rate t + accel t^2 / 2: u'' != 0

    def tangent(t):
        d1 = lemniscate(phi0 + rate * t + 0.5 * accel * t * t)[1]
        return d1 / np.linalg.norm(d1)

    h = 1e-4
    d = lemniscate(phi0)
    rates = frame_kinematics(d[1:], d[1] * rate, d[2] * rate ** 2 + d[1] * accel)
    t_dot = (tangent(h) - tangent(-h)) / (2 * h)
    t_ddot = (tangent(h) - 2 * tangent(0.0) + tangent(-h)) / h ** 2
    # truncation h^2/6 |t'''| ~ 2e-9 * 100, rounding 1e-16 / h^2 = 1e-8 on t''.
    np.testing.assert_allclose(rates.tangent_rate, t_dot, atol=1e-6)
    np.testing.assert_allclose(rates.tangent_acceleration, t_ddot, atol=1e-5)
    assert rates.u_dot == pytest.approx(rate) and rates.u_ddot == pytest.approx(accel)
    # Planar path, binormal = plane normal: w = kappa |v| b with the signed curvature.
    frame = LocalFrameTracker(PLANE_NORMAL).update(*d[1:])
    speed = np.linalg.norm(d[1]) * rate
    np.testing.assert_allclose(rates.angular_velocity,
                               frame.curvature_per_m * speed * frame.binormal, atol=1e-12)

    # w' against a central difference of w itself (evaluated at +-h along the same time law)
    def omega(t):
        phi = phi0 + rate * t + 0.5 * accel * t * t
        d_t = lemniscate(phi)
        phi_dot = rate + accel * t
        return frame_kinematics(d_t[1:], d_t[1] * phi_dot,
                                d_t[2] * phi_dot ** 2 + d_t[1] * accel).angular_velocity

    np.testing.assert_allclose(rates.angular_acceleration, (omega(h) - omega(-h)) / (2 * h),
                               atol=1e-6)
    rest = frame_kinematics(np.zeros((3, 3)), np.zeros(3), np.zeros(3))
    assert not np.any(rest.angular_velocity) and rest.u_dot == 0.0


# -------------------------------------------------------------------------- static checks


def _rest_on_path(phi: float = 1.0):
    """Return q on the IK of a path point and a reference exactly at its TCP pose, at rest."""
    model = RobotModel()
    q = solve_ik(model, lemniscate(phi)[0], ROTATION, DEFAULT_SEED_Q).q
    position, rotation = model.tcp_pose(q)
    # The IK residual is < 1e-10 m; the reference is the FK of q (the path point to within that)
    # so that e = 0 exactly and the 1e-9 N m bound tests the law, not the IK tolerance.
    assert np.linalg.norm(position - lemniscate(phi)[0]) < 1e-9
    d = lemniscate(phi)
    return q, TaskReference(t_s=0.0, path_u=phi, position_m=position, velocity_m_s=np.zeros(3),
                            acceleration_m_s2=np.zeros(3), rotation=rotation,
                            path_derivatives=d[1:], plane_normal=PLANE_NORMAL)


@pytest.mark.parametrize('name', controller_names())
def test_every_controller_returns_gravity_at_rest_on_the_path(name):
    """On the path, at rest, with e = 0: every controller commands exactly g(q)."""
    q, reference = _rest_on_path()
    controller = build_controller(name, RobotModel())
    controller.reset(q, 0.0)
    for _ in range(3):
        output = controller.compute(q, np.zeros(6), reference, CONTROL_DT_S)
    gravity = RobotModel().gravity(q)
    assert np.abs(gravity).max() > 1.0  # the check is not vacuous
    np.testing.assert_allclose(output.tau_nm, gravity, rtol=0.0, atol=1e-9)
    assert not output.saturated and output.contour_error_m == 0.0


def test_controller_uses_its_own_model():
    """A controller holding a model with masses x1.2 compensates 1.2 g: gravity is linear in m."""
    q, reference = _rest_on_path()
    controller = LocalFrameCrossCoupledController(RobotModel().scaled(1.2))
    controller.reset(q)
    output = controller.compute(q, np.zeros(6), reference, CONTROL_DT_S)
    np.testing.assert_allclose(output.tau_nm, 1.2 * RobotModel().gravity(q), atol=1e-9)


def test_task_space_law_is_eq_28():
    """The law M J^-1 (a - J-dot v) + h equals J^T (M_X a + C_X X' + G_X) of Eqs. 25/28."""
    rng = np.random.default_rng(7)
    model = RobotModel()
    controller = LocalFrameCrossCoupledController(RobotModel(), LocalFrameGains(
        contour_bandwidth_hz=5.0, tangent_bandwidth_hz=3.0, contour_integral_gain_per_s=4.0))
    q0, _ = _rest_on_path(0.7)
    controller.reset(q0)
    for trial in range(5):
        q = q0 + rng.normal(0.0, 0.05, 6)
        v = rng.normal(0.0, 0.3, 6)
        reference = make_reference(0.001 * trial, 0.7 + 0.01 * trial, 1.0, 0.3)
        output = controller.compute(q, v, reference, CONTROL_DT_S)
        # Independent route: Coriolis matrix and J-dot from Pinocchio, not RNEA/J-dot v.
        jacobian = model.tcp_jacobian(q)
        mass = pin.crba(model.model, model.data, q)
        mass = np.triu(mass) + np.triu(mass, 1).T
        coriolis = pin.computeCoriolisMatrix(model.model, model.data, q, v)
        pin.computeJointJacobiansTimeVariation(model.model, model.data, q, v)
        pin.updateFramePlacements(model.model, model.data)
        j_dot = pin.getFrameJacobianTimeVariation(model.model, model.data, model.tcp_frame_id,
                                                  pin.LOCAL_WORLD_ALIGNED)
        gravity = model.gravity(q)
        j_inv = np.linalg.inv(jacobian)
        m_x = j_inv.T @ mass @ j_inv
        c_x = j_inv.T @ (coriolis - mass @ j_inv @ j_dot) @ j_inv
        force = m_x @ output.task_acceleration_cmd + c_x @ (jacobian @ v) + j_inv.T @ gravity
        # Both routes are exact; the difference is rounding amplified by cond(J) ~ 10.
        np.testing.assert_allclose(output.tau_requested_nm, jacobian.T @ force, atol=1e-9)


# ------------------------------------------------------------------------------- tracking


@pytest.fixture(scope='module')
def tracking_run():
    """1.5 s of the lemniscate from phi = 0.3 through the crossing (phi = pi/2 at 1.27 s)."""
    reference_at = moving_reference(0.3)
    q0, v0 = start_state(reference_at(0.0))
    controller = LocalFrameCrossCoupledController(RobotModel())
    outputs, _ = run_closed_loop(controller, reference_at, q0, v0, 1500)
    return controller, reference_at, outputs


def test_local_frame_controller_tracks_the_lemniscate(tracking_run):
    """
    Exact model, ideal plant: the contour error stays a few tenths of a micrometre.

    What limits it is the plant's integrator, not the controller or the 1 kHz hold: the
    semi-implicit Euler plant reports v_n = (q_n - q_(n-1)) / h, which lags the motion by h/2,
    so the controller sees a velocity error (h/2) X'' and its derivative gain turns it into
    the steady error e ~ (k_d / k_p) (h/2) X_d''. The normal part of that prediction is
    checked sample by sample; the remainder is the zero-order hold (next test, ~30 nm).
    """
    controller, reference_at, outputs = tracking_run
    gains = controller.gains
    contour = np.array([o.contour_error_m for o in outputs])
    eps_n = np.array([o.contour_components_m[1] for o in outputs])
    a_n = np.array([reference_at(k * CONTROL_DT_S).acceleration_m_s2 @ o.frame.normal
                    for k, o in enumerate(outputs)])
    predicted = gains.contour_kd_per_s / gains.contour_kp_per_s2 * (0.5 / PLANT_HZ) * a_n
    settled = slice(100, None)  # the start is on the path: the first 0.1 s is the lag build-up
    assert contour.max() < 0.5e-6
    assert np.sqrt(np.mean(contour ** 2)) < 0.25e-6
    assert np.abs(predicted[settled]).max() > 0.2e-6  # the mechanism is the dominant term
    # residual: the 1 kHz hold (~30 nm, next test) plus the neglected binormal part.
    np.testing.assert_allclose(eps_n[settled], predicted[settled], rtol=0.0, atol=0.05e-6)
    assert not any(o.saturated for o in outputs)


def test_zero_order_hold_alone_costs_tens_of_nanometres():
    """
    With an accurate plant integrator (RK4 over each 1 ms hold) the 1 kHz hold leaves < 0.1 um.

    Holding the torque while M(q), h(q, v) and X_d'' move biases the mean acceleration over a
    period by about (T/2) d/dt(J M^-1 (tau - h) - X_d''); gravity drift dominates, ~1 N m/s
    through M^-1 ~ 3..15 1/(kg m^2): ~1e-3 m/s^2, i.e. ~1e-7 m at k_p = (2 pi 20 Hz)^2.
    Measured: about 28 nm.
    """
    reference_at = moving_reference(0.3)
    q0, v0 = start_state(reference_at(0.0))
    outputs, _ = run_closed_loop(LocalFrameCrossCoupledController(RobotModel()), reference_at,
                                 q0, v0, 800, integrator='rk4')
    contour = np.array([o.contour_error_m for o in outputs])
    assert contour.max() < 0.1e-6


# ------------------------------------------------------------------------- step responses


def _discrete_oracle(bandwidth_hz: float, damping_ratio: float, steps: int):
    """
    Exact sampled model of one decoupled axis: eps'' = u held over T, plant substeps of h.

    The controller samples (eps, eps') and holds u = -k_p eps - k_d eps' for T = 1 ms; the
    plant's semi-implicit Euler with n substeps gives eps+ = eps + T eps' + T^2 (n+1)/(2n) u
    and eps'+ = eps' + T u. Returns the free response from (1, 0) and the equivalent
    continuous natural frequency and damping of its poles, s = ln(z) / T.
    """
    omega = 2 * math.pi * bandwidth_hz
    period = CONTROL_DT_S
    a = np.array([[1.0, period], [0.0, 1.0]])
    b = np.array([[period ** 2 * (SUBSTEPS + 1) / (2 * SUBSTEPS)], [period]])
    closed = a - b @ np.array([[omega ** 2, 2 * damping_ratio * omega]])
    x = np.array([1.0, 0.0])
    response = []
    for _ in range(steps):
        response.append(x[0])
        x = closed @ x
    pole = np.log(np.linalg.eigvals(closed).astype(complex)[0]) / period
    return np.array(response), abs(pole), -pole.real / abs(pole)


def _prony(x: np.ndarray):
    """Fit x[k+2] = a1 x[k+1] + a0 x[k]; return the natural frequency and damping of its poles."""
    lhs = np.column_stack([x[1:-1], x[:-2]])
    a1, a0 = np.linalg.lstsq(lhs, x[2:], rcond=None)[0]
    pole = np.log(np.roots([1.0, -a1, -a0]).astype(complex)[0]) / CONTROL_DT_S
    return abs(pole), -pole.real / abs(pole)


def _step_run(axis: int, frame_rate_terms: bool = True, steps: int = 250):
    gains = LocalFrameGains(contour_bandwidth_hz=20.0, tangent_bandwidth_hz=10.0,
                            damping_ratio=0.7)
    reference_at = moving_reference(0.3)
    frame = LocalFrameTracker(PLANE_NORMAL).update(*reference_at(0.0).path_derivatives)
    delta = 1e-3
    q0, v0 = start_state(reference_at(0.0), delta * frame.matrix[axis])
    controller = LocalFrameCrossCoupledController(RobotModel(), gains,
                                                  frame_rate_terms=frame_rate_terms)
    outputs, _ = run_closed_loop(controller, reference_at, q0, v0, steps)
    return gains, np.array([o.contour_components_m for o in outputs]) / delta


@pytest.mark.parametrize('axis', [1, 2], ids=['normal', 'tangential'])
def test_offset_decays_at_the_configured_bandwidth(axis):
    """
    A 1 mm offset along n decays at the contour bandwidth, along t at the tangential one.

    Oracle: the exact sampled model of the decoupled axis (:func:`_discrete_oracle`). With the
    exact model and the frame-rate terms, each eps component obeys eps'' = u, so the measured
    response must match it closely; the residual comes from the frame turning (kappa |v| T =
    0.3 %) and the torque, not the acceleration, being held. The discrete poles themselves are
    not the continuous design: sampling at w T = 0.13 (20 Hz) raises the equivalent natural
    frequency by 4.8 % (2.3 % at 10 Hz), which the test computes rather than assumes, and
    which bounds the comparison with the configured bandwidth.
    """
    gains, eps = _step_run(axis)
    bandwidth = gains.contour_bandwidth_hz if axis == 1 else gains.tangent_bandwidth_hz
    omega = 2 * math.pi * bandwidth
    oracle, omega_eq, zeta_eq = _discrete_oracle(bandwidth, gains.damping_ratio, len(eps))
    np.testing.assert_allclose(eps[:, axis], oracle, rtol=0.0, atol=3e-3)
    window = int(4.0 / (gains.damping_ratio * omega) / CONTROL_DT_S)  # 4 time constants
    omega_fit, zeta_fit = _prony(eps[:window, axis])
    assert omega_fit == pytest.approx(omega_eq, rel=5e-3)
    assert zeta_fit == pytest.approx(zeta_eq, abs=5e-3)
    assert abs(omega_eq / omega - 1.0) < 0.05  # the sampling shift named above
    assert omega_fit == pytest.approx(omega, rel=0.055)
    assert zeta_fit == pytest.approx(gains.damping_ratio, abs=0.02)
    # Continuous analytic response with eps(0) = 1, eps'(0) = 0, for the record: the 4.8 %
    # frequency shift moves it by at most ~ 0.048 * max|t d eps/dt| ~ 3 % of the offset.
    zeta = gains.damping_ratio
    omega_d = omega * math.sqrt(1 - zeta ** 2)
    t = np.arange(len(eps)) * CONTROL_DT_S
    analytic = np.exp(-zeta * omega * t) * (np.cos(omega_d * t)
                                            + zeta * omega / omega_d * np.sin(omega_d * t))
    assert np.abs(eps[:, axis] - analytic).max() < 0.04
    # The other components stay (nearly) zero: the loops are decoupled in the local frame.
    assert np.abs(np.delete(eps, axis, axis=1)).max() < 5e-3


def test_frame_rate_terms_decouple_the_local_axes():
    """Without the frame-rate terms a normal offset leaks into eps_t (O(kappa |v| / w))."""
    _, with_terms = _step_run(1, True, 120)
    _, without_terms = _step_run(1, False, 120)
    leak_with = np.abs(with_terms[:, 2]).max()
    leak_without = np.abs(without_terms[:, 2]).max()
    assert leak_with < 3e-3
    assert leak_without > 3.0 * leak_with


# ------------------------------------------------------------------------- integral action


def _held_point_run(gains: LocalFrameGains, steps: int, force_n: float = 0.5):
    """Hold a path point at rest under a constant force along its normal; return outputs."""
    phi = 0.3
    reference = make_reference(0.0, phi, 0.0)
    frame = LocalFrameTracker(PLANE_NORMAL).update(*reference.path_derivatives)
    force = force_n * frame.normal
    q0, v0 = start_state(reference)
    outputs, _ = run_closed_loop(LocalFrameCrossCoupledController(RobotModel(), gains),
                                 lambda t: reference, q0, v0, steps, force_m=lambda t: force)
    # Analytic steady state without integral: X'' = a_cmd + Lambda^-1 [f; 0] = 0 with
    # Lambda^-1 = J M^-1 J^T, so e = (T^T K_p T)^-1 (Lambda^-1 [f; 0])_linear.
    model = RobotModel()
    jacobian = model.tcp_jacobian(q0)
    mass = model.dynamics(q0, np.zeros(6)).mass_matrix
    accel = (jacobian @ np.linalg.solve(mass, jacobian.T) @ np.concatenate([force, np.zeros(3)]))
    gain_matrix = frame.matrix.T @ np.diag([gains.contour_kp_per_s2, gains.contour_kp_per_s2,
                                            gains.tangent_kp_per_s2]) @ frame.matrix
    steady = frame.matrix @ np.linalg.solve(gain_matrix, accel[:3])
    return outputs, steady


def test_integral_removes_a_constant_normal_force():
    """With k_i = 0 the offset is the analytic one; with k_i > 0 the contour error goes to 0."""
    plain, steady = _held_point_run(LocalFrameGains(), 300)
    assert abs(steady[1]) > 50e-6  # a 0.5 N push gives a sizeable offset (light wrist)
    # 1 %: the oracle linearises at the start pose, but at steady state the light wrist has
    # turned the tool by 7 mrad and the TCP moved by 0.2 mm, which changes J and M by a few
    # 1e-3 (the mismatch, 0.4 %, scales with the force: linearisation); the PD transient
    # (20 Hz, critically damped) has died out by 0.3 s.
    np.testing.assert_allclose(plain[-1].contour_components_m[:2], steady[:2], rtol=0.0,
                               atol=0.01 * abs(steady[1]))
    # k_i = 20 1/s: slow pole near -k_i, 0.6 s is 12 time constants.
    integral, _ = _held_point_run(LocalFrameGains(contour_integral_gain_per_s=20.0), 600)
    assert integral[-1].contour_error_m < 1e-3 * abs(steady[1])
    assert np.linalg.norm(integral[-1].contour_integral_m_s) > 0.0


def test_anti_windup_clamp_bounds_the_integral():
    """With |k_i z| clamped to 30 um the contour error settles at |steady| - 30 um exactly."""
    limit = 30e-6
    gains = LocalFrameGains(contour_integral_gain_per_s=20.0, integral_limit_m=limit)
    outputs, steady = _held_point_run(gains, 400)
    final = outputs[-1]
    assert gains.contour_integral_gain_per_s * np.linalg.norm(final.contour_integral_m_s) \
        == pytest.approx(limit, rel=1e-9)
    assert final.contour_error_m == pytest.approx(math.hypot(*steady[:2]) - limit,
                                                  abs=0.01 * abs(steady[1]))


def _push_run(gains: LocalFrameGains, steps: int, force_at):
    """Hold a path point at rest under a force (t -> world force); return outputs and frame."""
    reference = make_reference(0.0, 0.3, 0.0)
    frame = LocalFrameTracker(PLANE_NORMAL).update(*reference.path_derivatives)
    q0, v0 = start_state(reference)
    outputs, _ = run_closed_loop(LocalFrameCrossCoupledController(RobotModel(), gains),
                                 lambda t: reference, q0, v0, steps,
                                 force_m=lambda t: force_at(t, frame))
    return outputs, frame


def test_tangent_integral_removes_a_constant_tangential_force():
    """
    A push along the tangent leaves a PD offset; the tangential integral removes it.

    Oracle for the offset without integral: ``k_p,t eps_t = (Lambda^-1 f)_t`` as in the
    normal case above (``_held_point_run``), to the same 1 % (linearisation at the start pose;
    the tangential loop is 4x softer, so 0.1 N gives an offset of the same size as 0.5 N there).
    """
    force_n = 0.1
    model = RobotModel()
    plain, frame = _push_run(LocalFrameGains(), 300, lambda t, f: force_n * f.tangent)
    q0 = start_state(make_reference(0.0, 0.3, 0.0))[0]
    jacobian, mass = model.tcp_jacobian(q0), model.dynamics(q0, np.zeros(6)).mass_matrix
    accel = jacobian @ np.linalg.solve(mass, jacobian.T) @ np.concatenate(
        [force_n * frame.tangent, np.zeros(3)])
    steady_t = float(frame.tangent @ accel[:3]) / LocalFrameGains().tangent_kp_per_s2
    assert abs(steady_t) > 100e-6
    assert plain[-1].contour_components_m[2] == pytest.approx(steady_t, rel=0.01)
    # k_i,t = 10 1/s (below 2 zeta w_t = 126 /s): 0.8 s is 8 time constants of the slow pole
    integral, _ = _push_run(LocalFrameGains(tangent_integral_gain_per_s=10.0), 800,
                            lambda t, f: force_n * f.tangent)
    assert abs(integral[-1].contour_components_m[2]) < 2e-3 * abs(steady_t)
    # the contour integral is off: the normal-plane state stays zero
    assert not integral[-1].contour_integral_m_s.any()


class _WindingController(LocalFrameCrossCoupledController):
    """The same law without anti-windup: the integrators never see the saturation."""

    def compute(self, *args, **kwargs):
        output = super().compute(*args, **kwargs)
        self._saturated = False  # the next step's integrators are never frozen
        return output


def test_anti_windup_freezes_the_integral_while_saturated():
    """
    The windup case: a 5 cm start offset saturates the drives on purpose.

    The arm starts 5 cm off the path along the normal; the PD request exceeds the rated
    torques, so the torques saturate while the arm swings back (20 of the first steps). With
    the integral's clamp out of the way (integral_limit_m = 0.1 m) the law without
    anti-windup keeps integrating the large error during those steps and overshoots the path
    by 17 mm; freezing the integral while saturated keeps it at 4.6 mm. Without the freeze the
    two runs would be identical (ratio 1); the test asks for at least 2.
    """
    reference = make_reference(0.0, 0.3, 0.0)
    frame = LocalFrameTracker(PLANE_NORMAL).update(*reference.path_derivatives)
    q0, v0 = start_state(reference, 0.05 * frame.normal)
    gains = LocalFrameGains(contour_integral_gain_per_s=20.0, integral_limit_m=0.1)
    runs = {}
    for cls in (LocalFrameCrossCoupledController, _WindingController):
        outputs, _ = run_closed_loop(cls(RobotModel(), gains), lambda t: reference, q0, v0, 800)
        runs[cls] = (sum(o.saturated for o in outputs),
                     -min(o.contour_components_m[1] for o in outputs),
                     max(np.linalg.norm(o.contour_integral_m_s) for o in outputs),
                     outputs[-1].contour_error_m)
    frozen, winding = runs[LocalFrameCrossCoupledController], runs[_WindingController]
    assert frozen[0] > 10  # it does saturate on purpose
    assert winding[1] > 2.0 * frozen[1]  # overshoot past the path
    assert winding[2] > 2.0 * frozen[2]  # the integral wound up
    assert frozen[3] < 1e-6  # and both still settle on the path
    assert winding[3] < 1e-6


def _frenet_without_memory(plane_normal):
    """Tracker factory producing the raw Frenet frame, which flips at an inflection."""
    class Naive:
        def update(self, d1, d2, d3=None):
            return local_frame(d1, d2, d3)
    return Naive()


def test_contour_integrator_ignores_a_frenet_flip():
    """Integrating through the crossing with flipping Frenet frames gives a continuous z."""
    error = np.array([0.0, 2e-5, -1e-5])
    integrator = ContourIntegrator(10.0, 1.0)
    scalar_normal = 0.0
    flips, z_steps, scalar_steps = 0, [], []
    previous = None
    for phi in np.linspace(1.45, 1.70, 251):  # crossing at pi/2
        frame = local_frame(*lemniscate(phi)[1:])
        if previous is not None and frame.normal @ previous.normal < 0.0:
            flips += 1
        z_old = integrator.state_m_s
        z = integrator.update(error, frame.tangent, CONTROL_DT_S)
        z_steps.append(np.linalg.norm(z - z_old))
        # what a scalar integral of eps_n, fed back along the current n, would do:
        feedback_old = scalar_normal * (previous.normal if previous is not None else 0.0)
        scalar_normal += float(frame.normal @ error) * CONTROL_DT_S
        scalar_steps.append(np.linalg.norm(scalar_normal * frame.normal - feedback_old))
        previous = frame
    assert flips == 1
    increment = np.linalg.norm(error) * CONTROL_DT_S
    # each step moves z by at most |e| dt plus the projection onto the turning normal plane
    assert max(z_steps) < 1.5 * increment
    assert max(scalar_steps) > 50.0 * increment  # the naive integral jumps by 2 |integral|


def test_torques_do_not_see_the_frame_flip():
    """A controller fed flipping Frenet frames commands the same torques as the flip-free one."""
    gains = LocalFrameGains(contour_integral_gain_per_s=20.0)
    reference_at = moving_reference(1.45)  # crossing at t = 0.12 s
    q0, v0 = start_state(reference_at(0.0))
    push = np.array([0.0, 3.0, -4.0])
    outputs, states = run_closed_loop(LocalFrameCrossCoupledController(RobotModel(), gains),
                                      reference_at, q0, v0, 250, force_m=lambda t: push)
    naive = LocalFrameCrossCoupledController(RobotModel(), gains,
                                             frame_tracker_factory=_frenet_without_memory)
    naive.reset(q0)
    naive_outputs = [naive.compute(q, v, reference_at(k * CONTROL_DT_S), CONTROL_DT_S)
                     for k, (q, v) in enumerate(states)]
    normals = np.array([o.frame.normal for o in naive_outputs])
    assert np.any(np.sum(normals[1:] * normals[:-1], axis=1) < 0.0)  # the naive frame flipped
    smooth = np.array([o.frame.normal for o in outputs])
    assert np.all(np.sum(smooth[1:] * smooth[:-1], axis=1) > 0.99)
    assert np.linalg.norm(outputs[-1].contour_integral_m_s) > 1e-7  # the integral is active
    tau = np.array([o.tau_nm for o in outputs])
    np.testing.assert_allclose(np.array([o.tau_nm for o in naive_outputs]), tau, rtol=0.0,
                               atol=1e-12)


# --------------------------------------------------------------------- limits, bad inputs


def test_saturation_clips_reports_and_freezes_the_integral():
    """A 10 cm error saturates: torques clipped to the limits, integral frozen afterwards."""
    q, reference = _rest_on_path()
    far = TaskReference(t_s=0.0, path_u=reference.path_u,
                        position_m=reference.position_m + np.array([0.0, 0.1, 0.0]),
                        velocity_m_s=np.zeros(3), acceleration_m_s2=np.zeros(3),
                        rotation=reference.rotation, path_derivatives=reference.path_derivatives,
                        plane_normal=PLANE_NORMAL)
    controller = LocalFrameCrossCoupledController(
        RobotModel(), LocalFrameGains(contour_integral_gain_per_s=10.0))
    controller.reset(q)
    limits = RobotModel().effort_limits_nm
    first = controller.compute(q, np.zeros(6), far, CONTROL_DT_S)
    later = [controller.compute(q, np.zeros(6), far, CONTROL_DT_S) for _ in range(5)]
    assert first.saturated and np.any(np.abs(first.tau_requested_nm) > limits)
    assert np.all(np.abs(first.tau_nm) <= limits)
    np.testing.assert_array_equal(later[-1].contour_integral_m_s, first.contour_integral_m_s)


@pytest.mark.parametrize('name', controller_names())
@pytest.mark.parametrize('q, v, dt, match', [
    (np.array([0.0, np.nan, 0, 0, 0.6, 0]), np.zeros(6), 1e-3, 'q has non-finite'),
    (np.zeros(5), np.zeros(6), 1e-3, r'q must have shape \(6,\)'),
    (DEFAULT_SEED_Q, np.zeros((6, 1)), 1e-3, r'v must have shape \(6,\)'),
    (DEFAULT_SEED_Q, np.zeros(6), 0.0, 'dt_s must be positive'),
    (DEFAULT_SEED_Q, np.zeros(6), float('inf'), 'dt_s must be a finite number'),
])
def test_bad_state_is_rejected(name, q, v, dt, match):
    """NaN, wrong shapes and a bad period raise ControllerInputError naming the input."""
    _, reference = _rest_on_path()
    controller = build_controller(name, RobotModel())
    with pytest.raises(ControllerInputError, match=match):
        controller.compute(q, v, reference, dt)


def test_bad_reference_is_rejected():
    """A malformed setpoint is refused when it is built, naming the field."""
    d = lemniscate(0.5)
    good = dict(t_s=0.0, path_u=0.5, position_m=d[0], velocity_m_s=np.zeros(3),
                acceleration_m_s2=np.zeros(3), rotation=ROTATION, path_derivatives=d[1:])
    TaskReference(**good)
    for field_name, value, match in (
            ('position_m', np.array([0.4, np.nan, 0.7]), 'reference.position_m has non-finite'),
            ('velocity_m_s', np.zeros(2), r'reference.velocity_m_s must have shape \(3,\)'),
            ('rotation', 2.0 * ROTATION, 'reference.rotation must be a rotation'),
            ('rotation', -ROTATION, 'reference.rotation must be a rotation'),
            ('path_derivatives', d[1:3], r'reference.path_derivatives must have shape'),
            ('plane_normal', np.zeros(3), 'reference.plane_normal must be non-zero'),
            ('t_s', float('nan'), 'reference.t_s must be a finite number')):
        with pytest.raises(ControllerInputError, match=match):
            TaskReference(**{**good, field_name: value})
    controller = CartesianComputedTorqueController(RobotModel())
    with pytest.raises(ControllerInputError, match='reference must be a TaskReference'):
        controller.compute(DEFAULT_SEED_Q, np.zeros(6), {'position_m': d[0]}, CONTROL_DT_S)


@pytest.mark.parametrize('make, match', [
    (lambda: LocalFrameGains(contour_bandwidth_hz=500.0), r'contour_bandwidth_hz .*\[0.1, 200\]'),
    (lambda: LocalFrameGains(tangent_bandwidth_hz=0.0), 'tangent_bandwidth_hz'),
    (lambda: LocalFrameGains(damping_ratio=0.1), r'damping_ratio .*\[0.3, 2\]'),
    (lambda: LocalFrameGains(contour_integral_gain_per_s=-1.0), 'contour_integral_gain_per_s'),
    (lambda: LocalFrameGains(contour_integral_gain_per_s=300.0), 'Routh-Hurwitz'),
    (lambda: LocalFrameGains(integral_limit_m=float('nan')), 'integral_limit_m'),
    (lambda: LocalFrameGains(orientation_bandwidth_hz='fast'), 'orientation_bandwidth_hz'),
    (lambda: CartesianGains(bandwidth_hz=1e3), 'bandwidth_hz'),
    (lambda: ClassicCccGains(coupling_gain=-0.5), r'coupling_gain .*\[0, 100\]'),
    (lambda: JointPdGains(bandwidth_hz=0.01), r'bandwidth_hz .*\[0.1, 200\]'),
    (lambda: JointPdGains(damping_ratio=True), 'damping_ratio must be a finite number'),
    (lambda: LocalFrameGains(tangent_integral_gain_per_s=130.0), 'Routh-Hurwitz'),
])
def test_gains_out_of_range_are_rejected(make, match):
    """Each gain is checked against its documented range; the message names the gain."""
    with pytest.raises(GainError, match=match):
        make()


def test_build_controller_names_and_keywords():
    """The factory builds every named controller, lists the names and the allowed keywords."""
    model = RobotModel()
    for name in controller_names():
        assert build_controller(name, model).name == name
    controller = build_controller('local_frame_ccc', model, contour_bandwidth_hz=30.0,
                                  frame_rate_terms=False)
    assert controller.gains.contour_bandwidth_hz == 30.0 and not controller.frame_rate_terms
    with pytest.raises(ControllerNameError, match='local_frame_ccc, cartesian_ct'):
        build_controller('pid', model)
    with pytest.raises(GainError, match="unknown keyword.*'kp'.*contour_bandwidth_hz"):
        build_controller('local_frame_ccc', model, kp=3.0)


def test_joint_pd_gains_from_the_mass_matrix():
    """The bandwidth gives k_p = M_ii w^2 and k_d = 2 zeta M_ii w at reset(q0)."""
    controller = build_controller('joint_pd', RobotModel(), bandwidth_hz=5.0, damping_ratio=0.8)
    controller.reset(DEFAULT_SEED_Q)
    inertia = np.diag(RobotModel().dynamics(DEFAULT_SEED_Q, np.zeros(6)).mass_matrix)
    omega = 2 * math.pi * 5.0
    np.testing.assert_allclose(controller.stiffness_nm_per_rad, inertia * omega ** 2)
    np.testing.assert_allclose(controller.damping_nm_s_per_rad, 1.6 * omega * inertia)
    kp, kd = joint_pd_gains(RobotModel(), DEFAULT_SEED_Q, JointPdGains(5.0, 0.8))
    np.testing.assert_allclose(kp, inertia * omega ** 2)
    np.testing.assert_allclose(kd, 1.6 * omega * inertia)


def test_gain_configuration_fixes_the_joint_pd_gains():
    """gain_configuration_rad evaluates M there; reset(q0) and new gains keep that place."""
    where = np.array([0.2, -0.3, 0.4, 0.0, 0.9, 0.0])
    controller = build_controller('joint_pd', RobotModel(), gain_configuration_rad=where)
    expected, _ = joint_pd_gains(RobotModel(), where, JointPdGains())
    controller.reset(DEFAULT_SEED_Q)
    np.testing.assert_array_equal(controller.stiffness_nm_per_rad, expected)
    controller.gains = JointPdGains(bandwidth_hz=20.0)
    np.testing.assert_allclose(controller.stiffness_nm_per_rad, 4.0 * expected, rtol=1e-12)


def test_assigned_gains_take_effect_and_keep_the_integral():
    """Live retuning: new gains act at the next compute; the integral state survives."""
    q, reference = _rest_on_path()
    offset = TaskReference(t_s=0.0, path_u=reference.path_u,
                           position_m=reference.position_m + 1e-4 * np.array([0.0, 1.0, 0.0]),
                           velocity_m_s=np.zeros(3), acceleration_m_s2=np.zeros(3),
                           rotation=reference.rotation,
                           path_derivatives=reference.path_derivatives,
                           plane_normal=PLANE_NORMAL)
    controller = LocalFrameCrossCoupledController(
        RobotModel(), LocalFrameGains(contour_integral_gain_per_s=10.0))
    controller.reset(q)
    first = controller.compute(q, np.zeros(6), offset, CONTROL_DT_S)
    controller.gains = LocalFrameGains(contour_bandwidth_hz=40.0, tangent_bandwidth_hz=20.0,
                                       contour_integral_gain_per_s=10.0)
    second = controller.compute(q, np.zeros(6), offset, CONTROL_DT_S)
    # the same error, four times the stiffness on every axis: the command grows ~4x (the
    # integral adds ~1 % before and ~2 % after: k_p k_i z against k_p e)
    ratio = (np.linalg.norm(second.task_acceleration_cmd[:3])
             / np.linalg.norm(first.task_acceleration_cmd[:3]))
    assert ratio == pytest.approx(4.0, rel=0.05)
    np.testing.assert_allclose(second.contour_integral_m_s, 2 * first.contour_integral_m_s)
    with pytest.raises(GainError, match='must be LocalFrameGains'):
        controller.gains = CartesianGains()


def test_contour_integrator_keeps_only_the_normal_plane_part():
    """What was integrated across an old tangent is dropped once it lies along the new one."""
    integrator = ContourIntegrator(10.0, 1.0)
    along_z, along_y = np.array([0.0, 0.0, 1.0]), np.array([0.0, 1.0, 0.0])
    for _ in range(10):
        z = integrator.update(np.array([3e-5, 1e-5, 7e-5]), along_z, CONTROL_DT_S)
    # the tangential part of e (along z) is never integrated
    np.testing.assert_allclose(z, [3e-7, 1e-7, 0.0], rtol=1e-12, atol=1e-20)
    # the path turns onto y: the y part of z is now tangential and is no longer fed back
    np.testing.assert_allclose(integrator.update(np.zeros(3), along_y, CONTROL_DT_S),
                               [3e-7, 0.0, 0.0], rtol=1e-12, atol=1e-20)
    assert not np.any(ContourIntegrator(0.0, 1.0).update(np.ones(3), along_z, CONTROL_DT_S))


def test_a_copied_controller_reads_its_own_model_data():
    """A deep copy steps on its own Pinocchio Data: what a fresh one with its history gives."""
    q0 = np.array([0.1, -0.5, 0.4, 0.2, 0.6, -0.1])
    q1 = q0 + 0.05
    position, rotation = RobotModel().tcp_pose(q0)
    reference = TaskReference(t_s=0.0, path_u=0.0, position_m=position + 1e-4,
                              velocity_m_s=np.zeros(3), acceleration_m_s2=np.zeros(3),
                              rotation=rotation, path_derivatives=np.eye(3))

    def started():
        controller = LocalFrameCrossCoupledController(RobotModel(), LocalFrameGains())
        controller.reset(q0)
        controller.compute(q0, np.zeros(6), reference, 1e-3)
        return controller

    original = started()
    twin = copy.deepcopy(original)
    # The original at another q writes its own Data; the copy must not read it.
    other = original.compute(q0 - 0.05, np.zeros(6), reference, 1e-3)
    copied = twin.compute(q1, np.zeros(6), reference, 1e-3)
    expected = started().compute(q1, np.zeros(6), reference, 1e-3)
    np.testing.assert_array_equal(copied.tau_nm, expected.tau_nm)
    assert not np.array_equal(copied.tau_nm, other.tau_nm)


def test_the_frame_tracker_restarts_only_when_the_plane_normal_values_change():
    """Same values (same array or a new one): one tracker; other values: a new tracker."""
    q0 = np.array([0.1, -0.5, 0.4, 0.2, 0.6, -0.1])
    position, rotation = RobotModel().tcp_pose(q0)
    controller = LocalFrameCrossCoupledController(RobotModel(), LocalFrameGains())
    controller.reset(q0)
    # A path along y: both x and z are normals of a plane that holds it.
    derivatives = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])

    def step(normal):
        reference = TaskReference(t_s=0.0, path_u=0.0, position_m=position,
                                  velocity_m_s=np.zeros(3), acceleration_m_s2=np.zeros(3),
                                  rotation=rotation, path_derivatives=derivatives,
                                  plane_normal=normal)
        frame = controller.compute(q0, np.zeros(6), reference, 1e-3).frame
        return controller._tracker, frame

    x_axis = np.array([1.0, 0.0, 0.0])
    first, frame = step(x_axis)
    assert abs(frame.binormal @ x_axis) == 1.0
    assert step(x_axis)[0] is first and step(x_axis.copy())[0] is first
    z_axis = np.array([0.0, 0.0, 1.0])
    second, frame = step(z_axis)
    assert second is not first and abs(frame.binormal @ z_axis) == 1.0
    assert step(None)[0] is not second


class _GeneralPathTracker(LocalFrameTracker):
    """The default tracker without the hook of the compiled step: the laws' general path."""

    kernel_arguments = None


def _task_space_law(name: str, tracker_factory=LocalFrameTracker):
    """Build a task-space law with its integral action on (the anti-windup freeze matters)."""
    integral = {'local_frame_ccc': {'contour_integral_gain_per_s': 20.0,
                                    'tangent_integral_gain_per_s': 5.0},
                'classic_ccc': {}, 'cartesian_ct': {}}[name]
    return build_controller(name, RobotModel(), frame_tracker_factory=tracker_factory,
                            **integral)


def _output_arrays(output) -> list[np.ndarray]:
    """Every number of an output (frame and torque terms included)."""
    terms = output.terms
    return [output.tau_nm, output.tau_requested_nm, np.array([output.saturated]),
            output.tracking_error_m, output.contour_components_m, output.frame.matrix,
            np.array([output.frame.curvature_per_m, output.frame.tangent_order]),
            output.orientation_error_rad, output.task_acceleration_cmd,
            output.contour_integral_m_s, np.array([output.min_singular_value]),
            terms.feedback_nm, terms.feedforward_nm, terms.friction_nm, terms.disturbance_nm,
            terms.learned_nm]


@pytest.mark.parametrize('planar', [True, False], ids=['plane', 'frenet'])
@pytest.mark.parametrize('name', ['local_frame_ccc', 'classic_ccc', 'cartesian_ct'])
def test_one_compiled_step_gives_the_bits_of_the_general_path(name, planar):
    """
    The frame, its rates, the law and the limits in one compiled call change no bit.

    A closed loop with the default tracker (one compiled call per step) is replayed on the
    same states through a tracker that hides that hook (the frame and its rates from the
    tracker in Python, then the law's kernel, then the limits). A 5 cm start offset
    saturates the drives in the first steps, so the limits and the anti-windup freeze are
    in it. Without a plane normal the frame is a Frenet frame, whose torsion twist the
    compiled step leaves to Python: both controllers then take the general path.
    """
    normal = PLANE_NORMAL if planar else None

    def reference_at(t):
        reference = moving_reference(0.3)(t)
        return reference if planar else dataclasses.replace(reference, plane_normal=normal)

    start = reference_at(0.0)
    frame = LocalFrameTracker(PLANE_NORMAL).update(*start.path_derivatives)
    q0, v0 = start_state(start, 0.05 * frame.normal)
    outputs, states = run_closed_loop(_task_space_law(name), reference_at, q0, v0, 300)
    general = _task_space_law(name, _GeneralPathTracker)
    general.reset(q0, 0.0)
    assert sum(o.saturated for o in outputs) > 5  # the limits acted
    assert {o.frame.source for o in outputs} == {'plane' if planar else 'frenet'}
    for k, (q, v) in enumerate(states):
        replayed = general.compute(q, v, reference_at(k * CONTROL_DT_S), CONTROL_DT_S)
        for ours, theirs in zip(_output_arrays(outputs[k]), _output_arrays(replayed)):
            assert np.array_equal(ours, theirs), f'step {k}'


def test_a_point_the_frame_rules_refuse_leaves_the_law_as_it_was():
    """
    The compiled step refuses a setpoint whose r', r'', r''' all vanish, and changes nothing.

    The first setpoint of a fresh controller is degenerate (no previous frame to keep the
    tangent from): compute raises the frame's error naming u, and the same controller then
    gives the bits of a controller that never saw that setpoint.
    """
    reference_at = moving_reference(0.3)
    q0, v0 = start_state(reference_at(0.0))
    still = dataclasses.replace(reference_at(0.0), path_derivatives=np.zeros((3, 3)))
    refused, fresh = _task_space_law('local_frame_ccc'), _task_space_law('local_frame_ccc')
    refused.reset(q0, 0.0)
    fresh.reset(q0, 0.0)
    with pytest.raises(ControllerInputError, match='path_derivatives at u = 0.3.*vanish'):
        refused.compute(q0, v0, still, CONTROL_DT_S)
    for k in range(3):
        reference = reference_at(k * CONTROL_DT_S)
        ours = refused.compute(q0, v0, reference, CONTROL_DT_S)
        theirs = fresh.compute(q0, v0, reference, CONTROL_DT_S)
        for a, b in zip(_output_arrays(ours), _output_arrays(theirs)):
            assert np.array_equal(a, b)


def test_an_output_built_from_the_step_row_is_a_plain_frozen_output():
    """The fields of ControlOutput.from_row are the row's spans, made at first use, kept."""
    reference_at = moving_reference(0.3)
    q0, v0 = start_state(reference_at(0.0))
    law = _task_space_law('local_frame_ccc')
    law.reset(q0, 0.0)
    output = law.compute(q0, v0, reference_at(0.0), CONTROL_DT_S)
    assert output.tau_nm is output.tau_nm  # made once, then kept
    np.testing.assert_array_equal(output.terms.total(), output.tau_requested_nm)
    np.testing.assert_array_equal(np.clip(output.tau_requested_nm, -law.model.effort_limits_nm,
                                          law.model.effort_limits_nm), output.tau_nm)
    assert output.contour_error_m == math.hypot(*output.contour_components_m[:2])
    twin = copy.deepcopy(output)
    for a, b in zip(_output_arrays(twin), _output_arrays(output)):
        assert np.array_equal(a, b)
    assert 'contour_integral_m_s=' in repr(output)
    with pytest.raises(AttributeError, match='no attribute'):
        output.tau  # noqa: B018
    with pytest.raises(dataclasses.FrozenInstanceError):
        output.tau_nm = np.zeros(6)


def test_each_law_kernel_gets_its_own_compiled_step():
    """A law registered under a built-in name but with another kernel runs its own kernel."""
    from sr4c_contour.core.control.laws.local_frame_ccc import local_frame_ccc_step

    class Renamed(CartesianComputedTorqueController):
        name = 'cartesian_ct'  # the name of the built-in law, another kernel
        _step_kernel = staticmethod(local_frame_ccc_step)

    bound = Renamed._task_space_step.py_func.__globals__['law_step']
    assert bound is local_frame_ccc_step
    assert Renamed._task_space_step is LocalFrameCrossCoupledController._task_space_step
    assert (CartesianComputedTorqueController._task_space_step
            is not LocalFrameCrossCoupledController._task_space_step)


def test_invalid_tracker_options_are_the_controller_input_error_of_the_general_path():
    """A tracker with a negative curvature floor: compute says which option, as before."""
    reference_at = moving_reference(0.3)
    q0, v0 = start_state(reference_at(0.0))
    law = _task_space_law(
        'local_frame_ccc', lambda normal: LocalFrameTracker(normal, curvature_floor_per_m=-1.0))
    law.reset(q0, 0.0)
    with pytest.raises(ControllerInputError, match='curvature_floor_per_m must be finite'):
        law.compute(q0, v0, reference_at(0.0), CONTROL_DT_S)
