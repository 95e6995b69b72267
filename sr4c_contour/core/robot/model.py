"""
Pinocchio model of a serial arm: kinematics and dynamics quantities at the tool centre point.

The arm is the SR4C generated from the paper's tables, or any URDF arm's chain from its root
to a named tool frame (:mod:`~sr4c_contour.core.robot.description`, ``load_description``).

One :class:`RobotModel` owns a ``pin.Model`` and one ``pin.Data``; each user (controller,
plant, IK) builds its own, so a controller can hold a model that differs from the plant's
(model error, :meth:`RobotModel.scaled`). All Jacobians are ``LOCAL_WORLD_ALIGNED``: the
velocity of the TCP point itself, expressed in world axes (the WORLD Jacobian would be the
velocity of the point at the world origin). ``J-dot q-dot`` is the *classical* acceleration of
the TCP, not the spatial one.
"""

from dataclasses import dataclass
import pathlib
from typing import Any

import numpy as np
import pinocchio as pin

from sr4c_contour.core.errors import RobotError
from sr4c_contour.core.robot.description import chain_model, RobotDescription
from sr4c_contour.core.robot.tables import joint_limits, JOINT_NAMES
from sr4c_contour.core.robot.urdf import generate_urdf, TCP_FRAME, URDF_PATH


class RobotModelError(RobotError):
    """A robot model could not be built or was used with inputs of the wrong shape."""


@dataclass(frozen=True)
class TcpState:
    """Kinematics of the tool centre point at (q, v), world axes, SI units."""

    position_m: np.ndarray          # (3,)
    rotation: np.ndarray            # (3, 3), world_R_tcp
    linear_velocity_m_s: np.ndarray  # (3,)
    angular_velocity_rad_s: np.ndarray  # (3,)
    jacobian: np.ndarray            # (6, 6), rows: linear then angular, LOCAL_WORLD_ALIGNED
    bias_acceleration: np.ndarray   # (6,), J-dot v: classical linear, then angular


@dataclass(frozen=True)
class DynamicsTerms:
    """Joint-space dynamics at (q, v): M(q) v-dot + h(q, v) = tau, with h = C v + g."""

    mass_matrix: np.ndarray   # (6, 6), symmetric
    nonlinear_nm: np.ndarray  # (6,), C(q, v) v + g(q)
    gravity_nm: np.ndarray    # (6,)


class RobotModel:
    """A serial arm (the SR4C by default) as a Pinocchio model with a tool frame."""

    def __init__(self, urdf_xml: str | None = None, *, mass_scale: float = 1.0,
                 inertia_scale: float | None = None,
                 armature_kg_m2: 'np.ndarray | None' = None,
                 tcp_frame: str | None = None) -> None:
        """
        Build the model from URDF text (default: generated from the paper's tables).

        Without ``tcp_frame`` the URDF must be the SR4C's (six joints named as Table 1's, a
        ``tcp`` frame; limits from Table 1). With it, any serial arm: the chain from the root
        to that frame (:func:`~sr4c_contour.core.robot.description.chain_model`), its limits
        from the URDF.

        :param urdf_xml: URDF document; ``None`` uses :func:`generate_urdf`.
        :param mass_scale: factor on every link mass (model error seen by a controller).
        :param inertia_scale: factor on every rotational inertia; defaults to ``mass_scale``.
        :param armature_kg_m2: reflected rotor inertia of each drive on the joint side
            (gear ratio squared times rotor inertia), added to the diagonal of M by Pinocchio's
            CRBA, ABA and RNEA alike; default zeros (the paper's Table 2 has no drives).
        :param tcp_frame: the tool frame of a URDF arm (None: the SR4C's ``tcp``).
        :raises RobotModelError: when the URDF does not describe a 6-joint arm with a tcp frame,
            a scale is not positive or an armature is negative.
        :raises RobotDescriptionError: when a URDF arm's chain is refused (the reason named).
        """
        inertia_scale = mass_scale if inertia_scale is None else inertia_scale
        for name, value in (('mass_scale', mass_scale), ('inertia_scale', inertia_scale)):
            if not np.isfinite(value) or value <= 0.0:
                raise RobotModelError(f'{name} must be a positive finite number, got {value!r}')
        self.urdf_xml = urdf_xml
        self.tcp_frame = tcp_frame
        if tcp_frame is None:
            self.model = self._sr4c_model(urdf_xml)
        else:
            self.model = chain_model(urdf_xml or generate_urdf(), tcp_frame)
        self.nv = int(self.model.nv)
        self.mass_scale = float(mass_scale)
        self.inertia_scale = float(inertia_scale)
        if mass_scale != 1.0 or inertia_scale != 1.0:
            for index in range(1, self.model.njoints):
                inertia = self.model.inertias[index]
                self.model.inertias[index] = pin.Inertia(
                    inertia.mass * mass_scale, inertia.lever, inertia.inertia * inertia_scale)
        armature = (np.zeros(self.nv) if armature_kg_m2 is None
                    else np.asarray(armature_kg_m2, float))
        if (armature.shape != (self.nv,) or not np.all(np.isfinite(armature))
                or np.any(armature < 0)):
            raise RobotModelError(
                f'armature_kg_m2 must be {self.nv} finite values >= 0, got '
                f'{np.asarray(armature_kg_m2)}')
        self.model.armature = armature.copy()
        self.armature_kg_m2 = armature.copy()
        self.model.gravity.linear = np.array([0.0, 0.0, -9.81])
        self.data = self.model.createData()
        self.tcp_frame_id = self.model.getFrameId(TCP_FRAME if tcp_frame is None else tcp_frame)
        self.joint_names = tuple(self.model.names[1:])
        if tcp_frame is None:
            if self.joint_names != JOINT_NAMES:
                raise RobotModelError(
                    f'joint names {self.joint_names} differ from {JOINT_NAMES}')
            self.lower_limits_rad, self.upper_limits_rad = joint_limits()
        else:
            self.lower_limits_rad = np.array(self.model.lowerPositionLimit)
            self.upper_limits_rad = np.array(self.model.upperPositionLimit)
        self.effort_limits_nm = np.array(self.model.effortLimit)
        self.velocity_limits_rad_s = np.array(self.model.velocityLimit)

    @staticmethod
    def _sr4c_model(urdf_xml: str | None) -> 'pin.Model':
        try:
            model = pin.buildModelFromXML(generate_urdf() if urdf_xml is None else urdf_xml)
        except (RuntimeError, ValueError) as error:
            raise RobotModelError(f'cannot parse the URDF: {error}') from error
        if model.nq != 6 or model.nv != 6:
            raise RobotModelError(f'expected a 6-joint arm, the URDF has nq={model.nq}')
        if not model.existFrame(TCP_FRAME):
            raise RobotModelError(f'the URDF has no frame named {TCP_FRAME!r}')
        return model

    @classmethod
    def from_description(cls, description: RobotDescription, **options: Any) -> 'RobotModel':
        """
        Build the model of a run's arm (from :func:`load_description`).

        :param description: the arm; the SR4C's gives exactly ``RobotModel(**options)``.
        :param options: ``mass_scale``, ``inertia_scale``, ``armature_kg_m2``.
        :return: the model.
        """
        if description.sr4c:
            return cls(**options)
        return cls(description.urdf_xml, tcp_frame=description.tcp_frame, **options)

    @classmethod
    def from_urdf_file(cls, path: 'str | pathlib.Path' = URDF_PATH, **scales: float
                       ) -> 'RobotModel':
        """
        Load the model from a URDF file.

        :param path: URDF file (default: the package's config/sr4c.urdf).
        :param scales: ``mass_scale`` / ``inertia_scale`` as for the constructor.
        :return: the model.
        """
        return cls(pathlib.Path(path).read_text(), **scales)

    def scaled(self, mass_scale: float, inertia_scale: float | None = None) -> 'RobotModel':
        """
        Return an independent copy of the nominal model with scaled link masses and inertias.

        The drives' armature is kept as it is (it is a property of the motors, not of the
        links whose parameters the scale misestimates).

        :param mass_scale: factor on every link mass.
        :param inertia_scale: factor on rotational inertias (default: mass_scale).
        :return: a new model with its own data.
        """
        return RobotModel(self.urdf_xml, mass_scale=mass_scale, inertia_scale=inertia_scale,
                          armature_kg_m2=self.armature_kg_m2, tcp_frame=self.tcp_frame)

    def check_configuration(self, q: np.ndarray, name: str = 'q') -> np.ndarray:
        """
        Validate a joint vector: one finite value per joint.

        :param q: joint vector.
        :param name: name used in the error message.
        :return: the vector as a float array.
        :raises RobotModelError: on a wrong shape or a non-finite entry.
        """
        array = np.asarray(q, dtype=float)
        if array.shape != (self.nv,):
            raise RobotModelError(f'{name} must have shape ({self.nv},), got {array.shape}')
        if not np.all(np.isfinite(array)):
            raise RobotModelError(f'{name} has non-finite entries: {array.tolist()}')
        return array

    def tcp_pose(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """
        Forward kinematics of the tool centre point.

        :param q: joint positions (6,) in rad.
        :return: (position (3,) in m, rotation (3, 3)) in the base frame.
        """
        pin.framesForwardKinematics(self.model, self.data, q)
        placement = self.data.oMf[self.tcp_frame_id]
        return placement.translation.copy(), placement.rotation.copy()

    def tcp_position(self, q: np.ndarray) -> np.ndarray:
        """
        Return the position of the tool centre point (:meth:`tcp_pose` without the rotation).

        The joint placements and the TCP frame's only, not every frame's: the same numbers.

        :param q: joint positions (6,) in rad.
        :return: position (3,) in m, in the base frame.
        """
        pin.forwardKinematics(self.model, self.data, q)
        return pin.updateFramePlacement(self.model, self.data,
                                        self.tcp_frame_id).translation.copy()

    def tcp_jacobian(self, q: np.ndarray) -> np.ndarray:
        """
        Return the LOCAL_WORLD_ALIGNED Jacobian of the tool centre point.

        :param q: joint positions (6,) in rad.
        :return: (6, 6) Jacobian, linear rows first.
        """
        return pin.computeFrameJacobian(self.model, self.data, q, self.tcp_frame_id,
                                        pin.LOCAL_WORLD_ALIGNED)

    def tcp_state(self, q: np.ndarray, v: np.ndarray) -> TcpState:
        """
        Compute position, orientation, velocity, Jacobian and J-dot v of the TCP at once.

        :param q: joint positions (6,) in rad.
        :param v: joint velocities (6,) in rad/s.
        :return: the TCP state.
        """
        model, data, frame = self.model, self.data, self.tcp_frame_id
        pin.forwardKinematics(model, data, q, v, np.zeros(self.nv))
        pin.updateFramePlacement(model, data, frame)
        jacobian = pin.computeFrameJacobian(model, data, q, frame, pin.LOCAL_WORLD_ALIGNED)
        # computeFrameJacobian re-runs forwardKinematics(q) and leaves velocities intact.
        twist = pin.getFrameVelocity(model, data, frame, pin.LOCAL_WORLD_ALIGNED)
        bias = pin.getFrameClassicalAcceleration(model, data, frame, pin.LOCAL_WORLD_ALIGNED)
        placement = data.oMf[frame]
        return TcpState(
            position_m=placement.translation.copy(),
            rotation=placement.rotation.copy(),
            linear_velocity_m_s=twist.linear.copy(),
            angular_velocity_rad_s=twist.angular.copy(),
            jacobian=jacobian.copy(),
            bias_acceleration=np.concatenate([bias.linear, bias.angular]),
        )

    def dynamics(self, q: np.ndarray, v: np.ndarray) -> DynamicsTerms:
        """
        Compute M(q), C(q, v) v + g(q) and g(q).

        :param q: joint positions (6,) in rad.
        :param v: joint velocities (6,) in rad/s.
        :return: the dynamics terms.
        """
        mass = pin.crba(self.model, self.data, q)
        mass = np.triu(mass) + np.triu(mass, 1).T
        nonlinear = pin.nonLinearEffects(self.model, self.data, q, v).copy()
        gravity = pin.computeGeneralizedGravity(self.model, self.data, q).copy()
        return DynamicsTerms(mass, nonlinear, gravity)

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """
        Return the gravity torques g(q).

        :param q: joint positions (6,) in rad.
        :return: (6,) torques in N m.
        """
        return pin.computeGeneralizedGravity(self.model, self.data, q).copy()

    def inverse_dynamics(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """
        Return tau = M a + C v + g (RNEA).

        :param q: joint positions (6,) in rad.
        :param v: joint velocities (6,) in rad/s.
        :param a: joint accelerations (6,) in rad/s^2.
        :return: (6,) torques in N m.
        """
        return pin.rnea(self.model, self.data, q, v, a).copy()

    def forward_dynamics(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """
        Return the joint accelerations for given torques (ABA).

        :param q: joint positions (6,) in rad.
        :param v: joint velocities (6,) in rad/s.
        :param tau: joint torques (6,) in N m.
        :return: (6,) accelerations in rad/s^2.
        """
        return pin.aba(self.model, self.data, q, v, tau).copy()

    def within_limits(self, q: np.ndarray, margin_rad: float = 0.0) -> np.ndarray:
        """
        Tell which joints are inside their limits (shrunk by a margin).

        :param q: joint positions (6,) in rad.
        :param margin_rad: margin kept from each limit.
        :return: boolean (6,) array.
        """
        q = np.asarray(q, dtype=float)
        lower, upper = self.lower_limits_rad + margin_rad, self.upper_limits_rad - margin_rad
        return (q >= lower) & (q <= upper)
