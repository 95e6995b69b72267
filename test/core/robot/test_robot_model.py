"""
The Pinocchio model of the SR4C arm against independent oracles.

Oracles: the plain numpy DH chain of Table 1 (forward kinematics), finite differences of the
forward kinematics (Jacobian, J-dot v), a numpy mass matrix and gravity vector built link by link
from the DH chain and Table 2 in the frame ``{i-1} Rz(theta_i) Tz(d_i)`` (PAPER-NOTES.md),
Coriolis terms from Christoffel symbols of finite differences of that mass matrix, and
Pinocchio's own ABA against RNEA.
"""

import math

import numpy as np
import pinocchio as pin
import pytest

from sr4c_contour.core.robot.model import RobotModel, RobotModelError
from sr4c_contour.core.robot.tables import (
    dh_forward_kinematics, DH_TABLE, GRAVITY_M_S2, INERTIA_TABLE, joint_limits)
from sr4c_contour.core.robot.urdf import generate_urdf, URDF_PATH


@pytest.fixture(scope='module')
def model() -> RobotModel:
    """Build the nominal robot once (shared: every call recomputes what it reads from data)."""
    return RobotModel()


def _random_q(rng: np.random.Generator, count: int) -> np.ndarray:
    lower, upper = joint_limits()
    return rng.uniform(lower, upper, size=(count, 6))


def _rot_z(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _link_frames(q: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """Return (rotation, origin) of each link frame {i-1} Rz(theta_i) Tz(d_i), from numpy DH."""
    chain = dh_forward_kinematics(q)
    frames = []
    for index, row in enumerate(DH_TABLE):
        parent = chain[index]
        rotation = parent[:3, :3] @ _rot_z(q[index] + row.theta_offset_rad)
        origin = parent[:3, 3] + row.d_m * parent[:3, 2]
        frames.append((rotation, origin))
    return frames


def _link_jacobians(q: np.ndarray) -> list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
    """Return (COM position, rotation, Jc (3x6), Jw (3x6)) of every link from the DH chain."""
    chain = dh_forward_kinematics(q)
    result = []
    for index, ((rotation, origin), inertia) in enumerate(zip(_link_frames(q), INERTIA_TABLE)):
        com = origin + rotation @ np.array(inertia.com_m)
        jc = np.zeros((3, 6))
        jw = np.zeros((3, 6))
        for joint in range(index + 1):
            axis, point = chain[joint][:3, 2], chain[joint][:3, 3]
            jc[:, joint] = np.cross(axis, com - point)
            jw[:, joint] = axis
        result.append((com, rotation, jc, jw))
    return result


def oracle_mass_matrix(q: np.ndarray) -> np.ndarray:
    """M = sum_i m_i Jc_i^T Jc_i + Jw_i^T R_i I_i R_i^T Jw_i (Table 2, inertia about the COM)."""
    mass = np.zeros((6, 6))
    for (_, rotation, jc, jw), inertia in zip(_link_jacobians(q), INERTIA_TABLE):
        world_inertia = rotation @ inertia.inertia_matrix() @ rotation.T
        mass += inertia.mass_kg * jc.T @ jc + jw.T @ world_inertia @ jw
    return mass


def oracle_gravity(q: np.ndarray) -> np.ndarray:
    """g(q) = dV/dq = -sum_i m_i Jc_i^T g_vec, the torque that holds the arm still."""
    torque = np.zeros(6)
    for (_, _, jc, _), inertia in zip(_link_jacobians(q), INERTIA_TABLE):
        torque -= inertia.mass_kg * jc.T @ GRAVITY_M_S2
    return torque


def oracle_coriolis(q: np.ndarray, v: np.ndarray, step: float = 1e-5) -> np.ndarray:
    """C(q, v) v = M-dot v - 1/2 d/dq (v^T M v), with dM/dq_i by central differences."""
    derivatives = []
    for joint in range(6):
        offset = np.zeros(6)
        offset[joint] = step
        derivatives.append((oracle_mass_matrix(q + offset) - oracle_mass_matrix(q - offset))
                           / (2.0 * step))
    mass_dot = sum(v[joint] * derivatives[joint] for joint in range(6))
    return mass_dot @ v - 0.5 * np.array([v @ d @ v for d in derivatives])


def test_forward_kinematics_matches_the_numpy_dh_chain(model):
    """TCP pose and every joint frame agree with numpy DH at 200 random q within the limits."""
    rng = np.random.default_rng(1)
    for q in _random_q(rng, 200):
        position, rotation = model.tcp_pose(q)
        expected = dh_forward_kinematics(q)[-1]
        # Both are ~10 products of unit-scale matrices: rounding is ~1e-15, 1e-9 is the brief's.
        np.testing.assert_allclose(position, expected[:3, 3], rtol=0, atol=1e-9)
        np.testing.assert_allclose(rotation, expected[:3, :3], rtol=0, atol=1e-9)
        for index, (frame_rotation, frame_origin) in enumerate(_link_frames(q)):
            placement = model.data.oMi[index + 1]
            origin = frame_origin - DH_TABLE[index].d_m * frame_rotation[:, 2]
            np.testing.assert_allclose(placement.rotation, frame_rotation, rtol=0, atol=1e-9)
            np.testing.assert_allclose(placement.translation, origin, rtol=0, atol=1e-9)


def test_home_pose_is_the_path_centre_with_the_tool_along_x(model):
    """At q = 0 the TCP is at (420, 0, 715) mm and the tool axis (z of tcp) points along +x."""
    position, rotation = model.tcp_pose(np.zeros(6))
    np.testing.assert_allclose(position, [0.420, 0.0, 0.715], rtol=0, atol=1e-12)
    np.testing.assert_allclose(rotation[:, 2], [1.0, 0.0, 0.0], rtol=0, atol=1e-12)
    # Without the joint-2 offset the arm would point straight up: check it is really there.
    assert DH_TABLE[1].theta_offset_rad == pytest.approx(math.pi / 2.0)


def test_jacobian_matches_finite_differences_of_the_pose(model):
    """LOCAL_WORLD_ALIGNED Jacobian: linear rows d p / dq, angular rows log3(R+ R-^T) / 2h."""
    rng = np.random.default_rng(2)
    step = 1e-6
    for q in _random_q(rng, 20):
        jacobian = model.tcp_jacobian(q).copy()
        numeric = np.zeros((6, 6))
        for joint in range(6):
            offset = np.zeros(6)
            offset[joint] = step
            p_plus, r_plus = model.tcp_pose(q + offset)
            p_minus, r_minus = model.tcp_pose(q - offset)
            numeric[:3, joint] = (p_plus - p_minus) / (2.0 * step)
            numeric[3:, joint] = pin.log3(r_plus @ r_minus.T) / (2.0 * step)
        # Central differences: truncation h^2/6 |p'''| ~ 2e-13, rounding eps |p| / h ~ 1e-10.
        np.testing.assert_allclose(jacobian, numeric, rtol=0, atol=1e-8)


def test_tcp_state_velocity_and_bias_acceleration(model):
    """tcp_state: twist = J v; J-dot v = second derivative of the pose along q(t) = q + t v."""
    rng = np.random.default_rng(3)
    step = 1e-4
    for q in _random_q(rng, 20):
        v = rng.uniform(-1.0, 1.0, 6)
        state = model.tcp_state(q, v)
        position, rotation = model.tcp_pose(q)
        np.testing.assert_allclose(state.position_m, position, rtol=0, atol=1e-14)
        np.testing.assert_allclose(state.rotation, rotation, rtol=0, atol=1e-14)
        jacobian = model.tcp_jacobian(q).copy()
        np.testing.assert_allclose(state.jacobian, jacobian, rtol=0, atol=1e-14)
        np.testing.assert_allclose(state.linear_velocity_m_s, jacobian[:3] @ v, atol=1e-13)
        np.testing.assert_allclose(state.angular_velocity_rad_s, jacobian[3:] @ v, atol=1e-13)

        p_plus, _ = model.tcp_pose(q + step * v)
        p_minus, _ = model.tcp_pose(q - step * v)
        linear = (p_plus - 2.0 * position + p_minus) / step ** 2
        # Second difference: rounding 4 eps |p| / h^2 ~ 4e-8, truncation h^2/12 |p''''| ~ 1e-9.
        np.testing.assert_allclose(state.bias_acceleration[:3], linear, rtol=0, atol=1e-6)

        small = 1e-5
        w_plus = model.tcp_jacobian(q + small * v)[3:] @ v
        w_minus = model.tcp_jacobian(q - small * v)[3:] @ v
        angular = (w_plus - w_minus) / (2.0 * small)
        # The angular Jacobian is checked above against FK; central difference error ~1e-10.
        np.testing.assert_allclose(state.bias_acceleration[3:], angular, rtol=0, atol=1e-8)


def test_mass_matrix_and_gravity_match_the_numpy_oracle(model):
    """Mass matrix (CRBA) and generalized gravity equal the link-by-link numpy sums."""
    rng = np.random.default_rng(4)
    for q in _random_q(rng, 50):
        terms = model.dynamics(q, np.zeros(6))
        # Sums of ~50 products of O(1) numbers: rounding ~1e-16; 1e-9 is the brief's bound.
        np.testing.assert_allclose(terms.mass_matrix, oracle_mass_matrix(q), rtol=0, atol=1e-9)
        gravity = oracle_gravity(q)
        np.testing.assert_allclose(terms.gravity_nm, gravity, rtol=0, atol=1e-9)
        np.testing.assert_allclose(model.gravity(q), gravity, rtol=0, atol=1e-9)
        np.testing.assert_allclose(terms.nonlinear_nm, gravity, rtol=0, atol=1e-9)


def test_mass_matrix_is_symmetric_positive_definite(model):
    """M(q) from dynamics() is exactly symmetric with positive eigenvalues at random q."""
    rng = np.random.default_rng(5)
    for q in _random_q(rng, 50):
        mass = model.dynamics(q, np.zeros(6)).mass_matrix
        np.testing.assert_array_equal(mass, mass.T)
        # The smallest eigenvalue is the wrist roll inertia, ~5e-5 kg m^2: far above rounding.
        assert np.linalg.eigvalsh(mass).min() > 1e-6


def test_coriolis_terms_match_christoffel_symbols_of_the_oracle(model):
    """The C(q, v) v of RNEA equals M-dot v - 1/2 d(v^T M v)/dq from differences of M."""
    rng = np.random.default_rng(6)
    for q in _random_q(rng, 10):
        v = rng.uniform(-2.0, 2.0, 6)
        a = rng.uniform(-3.0, 3.0, 6)
        coriolis = oracle_coriolis(q, v)
        terms = model.dynamics(q, v)
        # dM/dq by central differences (h = 1e-5): truncation ~1e-11, rounding ~1e-11 per
        # entry, times |v|^2 <= 24: 1e-8 leaves a margin of more than 10.
        np.testing.assert_allclose(terms.nonlinear_nm - terms.gravity_nm, coriolis,
                                   rtol=0, atol=1e-8)
        expected = oracle_mass_matrix(q) @ a + coriolis + oracle_gravity(q)
        np.testing.assert_allclose(model.inverse_dynamics(q, v, a), expected, rtol=0, atol=1e-8)


def test_forward_dynamics_inverts_inverse_dynamics(model):
    """rnea(q, v, aba(q, v, tau)) == tau at random states."""
    rng = np.random.default_rng(7)
    for q in _random_q(rng, 50):
        v = rng.uniform(-2.0, 2.0, 6)
        tau = rng.uniform(-1.0, 1.0, 6) * model.effort_limits_nm * 0.2
        a = model.forward_dynamics(q, v, tau)
        # |a| reaches 1e4 rad/s^2 on the light wrist; eps |M| |a| ~ 1e-13: 1e-9 is safe.
        np.testing.assert_allclose(model.inverse_dynamics(q, v, a), tau, rtol=0, atol=1e-9)
        np.testing.assert_allclose(a, np.linalg.solve(oracle_mass_matrix(q), tau - model.dynamics(
            q, v).nonlinear_nm), rtol=1e-9, atol=1e-9)


def test_scaled_model_scales_mass_matrix_and_gravity(model):
    """scaled(1.2) multiplies M, g and C v by 1.2 and leaves the nominal model untouched."""
    rng = np.random.default_rng(8)
    heavier = model.scaled(1.2)
    assert heavier.mass_scale == 1.2 and heavier.inertia_scale == 1.2
    for q in _random_q(rng, 10):
        v = rng.uniform(-1.0, 1.0, 6)
        nominal = model.dynamics(q, v)
        scaled = heavier.dynamics(q, v)
        # Linear in masses and inertias; only the rounding of m * 1.2 differs (~1e-16 relative).
        np.testing.assert_allclose(scaled.mass_matrix, 1.2 * nominal.mass_matrix,
                                   rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(scaled.gravity_nm, 1.2 * nominal.gravity_nm,
                                   rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(scaled.nonlinear_nm, 1.2 * nominal.nonlinear_nm,
                                   rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(nominal.mass_matrix, oracle_mass_matrix(q), atol=1e-9)
        np.testing.assert_array_equal(heavier.tcp_pose(q)[0], model.tcp_pose(q)[0])


def test_inertia_scale_scales_rotational_inertia_only():
    """inertia_scale changes the rotational inertias, not the masses or the gravity torques."""
    q = np.array([0.3, -0.4, 0.5, 0.2, 0.9, -0.1])
    nominal = RobotModel()
    stiff = RobotModel(mass_scale=1.0, inertia_scale=2.0)
    np.testing.assert_allclose(stiff.gravity(q), nominal.gravity(q), rtol=1e-14, atol=1e-15)
    for index in range(1, 7):
        np.testing.assert_allclose(stiff.model.inertias[index].inertia,
                                   2.0 * nominal.model.inertias[index].inertia, rtol=1e-15)
        assert stiff.model.inertias[index].mass == nominal.model.inertias[index].mass


def test_model_from_the_committed_urdf_file_matches_the_generated_one():
    """from_urdf_file() on config/sr4c.urdf gives the same kinematics and dynamics."""
    from_file = RobotModel.from_urdf_file(URDF_PATH)
    generated = RobotModel()
    q = np.array([0.1, -0.2, 0.3, -0.4, 0.5, -0.6])
    np.testing.assert_array_equal(from_file.tcp_pose(q)[0], generated.tcp_pose(q)[0])
    np.testing.assert_array_equal(from_file.dynamics(q, q).mass_matrix,
                                  generated.dynamics(q, q).mass_matrix)


@pytest.mark.parametrize('scale', [0.0, -1.2, math.nan, math.inf])
def test_bad_scales_raise(model, scale):
    """A mass or inertia scale that is not positive and finite is rejected."""
    with pytest.raises(RobotModelError, match='mass_scale'):
        RobotModel(mass_scale=scale)
    with pytest.raises(RobotModelError, match='inertia_scale'):
        RobotModel(inertia_scale=scale)
    with pytest.raises(RobotModelError, match='mass_scale'):
        model.scaled(scale)


def _two_link_urdf() -> str:
    return ('<?xml version="1.0"?><robot name="tiny"><link name="base_link"/>'
            '<joint name="joint_1" type="revolute"><parent link="base_link"/>'
            '<child link="tcp"/><axis xyz="0 0 1"/>'
            '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint>'
            '<link name="tcp"><inertial><mass value="1"/>'
            '<inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>'
            '</robot>')


@pytest.mark.parametrize('urdf, match', [
    ('this is not xml', 'cannot parse'),
    (_two_link_urdf(), '6-joint'),
    (generate_urdf().replace('"tcp"', '"tool0"'), 'no frame named'),
    (generate_urdf().replace('"joint_3"', '"elbow"'), 'joint names'),
])
def test_wrong_urdf_raises(urdf, match):
    """A URDF that is not the 6-joint arm with a tcp frame and joint_1..joint_6 is rejected."""
    with pytest.raises(RobotModelError, match=match):
        RobotModel(urdf)


def test_bad_configuration_raises(model):
    """check_configuration rejects a wrong shape and non-finite entries."""
    with pytest.raises(RobotModelError, match=r'shape \(6,\)'):
        model.check_configuration(np.zeros(5))
    with pytest.raises(RobotModelError, match='non-finite'):
        model.check_configuration([0.0, 0.0, math.nan, 0.0, 0.0, 0.0])
    np.testing.assert_array_equal(model.check_configuration([0, 1, 2, 3, 4, 5]), np.arange(6.0))


def test_within_limits_uses_table_1_and_the_margin(model):
    """within_limits is true inside the limits, false beyond, and shrinks by the margin."""
    lower, upper = joint_limits()
    assert model.within_limits(lower).all() and model.within_limits(upper).all()
    assert not model.within_limits(upper + 1e-9).any()
    assert not model.within_limits(lower, margin_rad=0.01).any()
    inside = model.within_limits(np.zeros(6), margin_rad=math.radians(29.0))
    np.testing.assert_array_equal(inside, [True, True, True, True, True, True])
    inside = model.within_limits(np.zeros(6), margin_rad=math.radians(31.0))
    np.testing.assert_array_equal(inside, [True, True, True, True, False, True])


def test_armature_adds_to_the_mass_matrix_diagonal_consistently():
    """Armature appears on the diagonal of M, and RNEA inverts ABA with it."""
    armature = np.array([0.01, 0.02, 0.006, 0.0025, 0.002, 0.001])
    plain, driven = RobotModel(), RobotModel(armature_kg_m2=armature)
    q = np.array([0.1, -0.3, 0.4, 0.2, 0.9, -0.5])
    v = np.array([0.2, -0.1, 0.3, 0.5, -0.4, 0.6])
    difference = driven.dynamics(q, v).mass_matrix - plain.dynamics(q, v).mass_matrix
    np.testing.assert_allclose(difference, np.diag(armature), atol=1e-15)
    tau = np.array([1.0, 2.0, -1.0, 0.1, -0.05, 0.02])
    a = driven.forward_dynamics(q, v, tau)
    np.testing.assert_allclose(driven.inverse_dynamics(q, v, a), tau, atol=1e-12)
    np.testing.assert_allclose(driven.scaled(1.2).armature_kg_m2, armature)
    with pytest.raises(RobotModelError, match='armature_kg_m2 must be 6 finite values'):
        RobotModel(armature_kg_m2=[-1.0, 0, 0, 0, 0, 0])
