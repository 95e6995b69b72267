"""
What goes into a control law and what comes out: the setpoint, the command and its terms.

- :class:`TaskReference`: the setpoint of one control period (desired TCP motion, tool
  orientation, path geometry), validated and read-only.
- :class:`TorqueTerms`: the requested torque split by origin (feedback, feed-forward of the
  desired motion, friction feed-forward, disturbance compensation, learned feed-forward), so a
  logger can plot what each part of the controller does; the terms add up to the request.
- :class:`ControlOutput`: the torque command with its terms and what a logger wants.
- :class:`Controller`: the protocol every control law implements (``reset``, ``compute``).
"""

from dataclasses import dataclass, field
import math
from typing import Optional, Protocol, runtime_checkable

import numpy as np

from sr4c_contour.core.control.validation import (
    as_scalar, ControllerInputError, frozen_array, rotation_defects)
from sr4c_contour.core.geometry.local_frame import LocalFrame

_ROTATION_TOLERANCE = 1e-6
ZERO3 = np.zeros(3)
ZERO3.setflags(write=False)
ZERO6 = np.zeros(6)
ZERO6.setflags(write=False)


@dataclass(frozen=True, eq=False, kw_only=True)
class TaskReference:
    """
    The setpoint of one control period: desired TCP motion, tool orientation and path geometry.

    Every array is validated (shape, finite) and stored read-only; construct it with keywords.

    :param t_s: time of the setpoint, s.
    :param path_u: path parameter u of the desired point.
    :param position_m: desired TCP position X_d (3,), world, m.
    :param velocity_m_s: X_d' (3,), m/s.
    :param acceleration_m_s2: X_d'' (3,), m/s^2.
    :param rotation: desired tool orientation world_R_tcp (3, 3).
    :param path_derivatives: rows r'(u), r''(u), r'''(u) (3, 3) at ``path_u``, for the local
        frame and its rates (the units are those of u; only their ratios with the velocity
        matter).
    :param angular_velocity_rad_s: desired tool angular velocity (3,), world, rad/s.
    :param angular_acceleration_rad_s2: its derivative (3,), rad/s^2.
    :param plane_normal: unit normal of the path plane for planar paths, used as the fixed
        binormal of the local frame, or None for the (sign-continuous) Frenet frame.
    :raises ControllerInputError: on a wrong shape, a non-finite entry or a rotation that is
        not orthonormal with det +1 (within 1e-6).
    """

    t_s: float
    path_u: float
    position_m: np.ndarray
    velocity_m_s: np.ndarray
    acceleration_m_s2: np.ndarray
    rotation: np.ndarray
    path_derivatives: np.ndarray
    angular_velocity_rad_s: np.ndarray = field(default_factory=lambda: np.zeros(3))
    angular_acceleration_rad_s2: np.ndarray = field(default_factory=lambda: np.zeros(3))
    plane_normal: Optional[np.ndarray] = None

    def __post_init__(self) -> None:
        """Validate and freeze every field."""
        object.__setattr__(self, 't_s', as_scalar(self.t_s, 'reference.t_s'))
        object.__setattr__(self, 'path_u', as_scalar(self.path_u, 'reference.path_u'))
        for name, shape in (('position_m', (3,)), ('velocity_m_s', (3,)),
                            ('acceleration_m_s2', (3,)), ('rotation', (3, 3)),
                            ('path_derivatives', (3, 3)), ('angular_velocity_rad_s', (3,)),
                            ('angular_acceleration_rad_s2', (3,))):
            object.__setattr__(self, name, frozen_array(getattr(self, name), shape,
                                                        f'reference.{name}'))
        deviation, determinant = rotation_defects(self.rotation)
        if deviation > _ROTATION_TOLERANCE or determinant <= 0.0:
            raise ControllerInputError(
                f'reference.rotation must be a rotation matrix (R^T R = I within '
                f'{_ROTATION_TOLERANCE:g}, det +1), got deviation {deviation:.3g}, '
                f'det {determinant:.6g}')
        if self.plane_normal is not None:
            normal = frozen_array(self.plane_normal, (3,), 'reference.plane_normal')
            x, y, z = normal.tolist()
            if not math.sqrt(x * x + y * y + z * z) > 0.0:
                raise ControllerInputError('reference.plane_normal must be non-zero, got '
                                           f'{normal.tolist()}')
            object.__setattr__(self, 'plane_normal', normal)

    @classmethod
    def _trusted(cls, *, t_s: float, path_u: float, position_m: np.ndarray,
                 velocity_m_s: np.ndarray, acceleration_m_s2: np.ndarray, rotation: np.ndarray,
                 path_derivatives: np.ndarray,
                 plane_normal: Optional[np.ndarray] = None) -> 'TaskReference':
        """
        Build a reference from values its caller computed itself, with a cheaper check.

        Private to the in-process closed loop
        (:func:`sr4c_contour.core.experiment.closed_loop.run_closed_loop`): its setpoints come
        from the
        package's own curve and time law, so the shapes are right by construction, and the
        rotation and plane normal are the run's, checked by the public constructor at the
        first step. Only finiteness is checked, by one sum (finite only if every term is);
        when that fails the public constructor runs and raises its usual error. Everything
        else (read-only copies, zero angular terms) is as with the public constructor; it
        saves the shape checks on every step. Anything received from outside goes through the
        public one.

        :param t_s: as for the public constructor.
        :param path_u: as for the public constructor.
        :param position_m: (3,) float array.
        :param velocity_m_s: (3,) float array.
        :param acceleration_m_s2: (3,) float array.
        :param rotation: (3, 3) rotation matrix already accepted once.
        :param path_derivatives: (3, 3) float array.
        :param plane_normal: (3,) non-zero float array already accepted once, or None.
        :return: the reference.
        :raises ControllerInputError: as the public constructor, on a non-finite value.
        """
        arrays = [position_m, velocity_m_s, acceleration_m_s2, rotation, path_derivatives]
        if plane_normal is not None:
            arrays.append(plane_normal)
        total = float(t_s) + float(path_u)
        for array in arrays:
            total += sum(array.ravel().tolist())
        if not math.isfinite(total):
            return cls(t_s=t_s, path_u=path_u, position_m=position_m, velocity_m_s=velocity_m_s,
                       acceleration_m_s2=acceleration_m_s2, rotation=rotation,
                       path_derivatives=path_derivatives, plane_normal=plane_normal)
        reference = object.__new__(cls)
        set_field = object.__setattr__
        set_field(reference, 't_s', float(t_s))
        set_field(reference, 'path_u', float(path_u))
        for name, value in (('position_m', position_m), ('velocity_m_s', velocity_m_s),
                            ('acceleration_m_s2', acceleration_m_s2), ('rotation', rotation),
                            ('path_derivatives', path_derivatives),
                            ('plane_normal', plane_normal)):
            if value is not None:
                value = np.array(value, dtype=float)
                value.setflags(write=False)
            set_field(reference, name, value)
        set_field(reference, 'angular_velocity_rad_s', ZERO3)
        set_field(reference, 'angular_acceleration_rad_s2', ZERO3)
        return reference


@dataclass(frozen=True, eq=False)
class TorqueTerms:
    """
    The requested joint torque split by origin (each (6,), N m); the terms sum to the request.

    :param feedback_nm: what the error feedback asks for (for a task-space law
        ``M J^-1 a_feedback``: the PD, integral and frame-rate terms).
    :param feedforward_nm: what the desired motion and the model ask for (inverse dynamics of
        the desired acceleration: gravity, Coriolis, inertia).
    :param friction_nm: the friction feed-forward of the controller's nominal friction model.
    :param disturbance_nm: the disturbance observer's compensation (minus its estimate).
    :param learned_nm: the learned feed-forward (iterative learning over laps).
    """

    feedback_nm: np.ndarray
    feedforward_nm: np.ndarray
    friction_nm: np.ndarray = field(default_factory=lambda: ZERO6)
    disturbance_nm: np.ndarray = field(default_factory=lambda: ZERO6)
    learned_nm: np.ndarray = field(default_factory=lambda: ZERO6)

    NAMES = ('feedback', 'feedforward', 'friction', 'disturbance', 'learned')

    def total(self) -> np.ndarray:
        """
        Return the sum of the terms, the requested torque (6,), N m.

        :return: feedback + feedforward + friction + disturbance + learned.
        """
        return (self.feedback_nm + self.feedforward_nm + self.friction_nm
                + self.disturbance_nm + self.learned_nm)

    def as_dict(self) -> dict[str, np.ndarray]:
        """
        Return the terms by name (:attr:`NAMES`).

        :return: ``{'feedback': ..., ...}``.
        """
        return {name: getattr(self, f'{name}_nm') for name in self.NAMES}


@dataclass(frozen=True, eq=False)
class Compensation:
    """
    Joint torques added to a law's own request before the limits (each (6,), N m).

    :param friction_nm: friction feed-forward.
    :param disturbance_nm: disturbance compensation.
    """

    friction_nm: np.ndarray = field(default_factory=lambda: ZERO6)
    disturbance_nm: np.ndarray = field(default_factory=lambda: ZERO6)


@dataclass(frozen=True, eq=False)
class ControlOutput:
    """
    Result of one :meth:`Controller.compute` call: the torque command and what a logger wants.

    :param tau_nm: joint torques to apply (6,), N m, clipped to the effort limits.
    :param tau_requested_nm: the torques before clipping (6,), N m.
    :param saturated: True when any joint was clipped.
    :param tracking_error_m: e = X - X_d (3,), world, m.
    :param contour_components_m: eps = T e = (eps_b, eps_n, eps_t) (3,), m.
    :param frame: the local frame T was built from.
    :param orientation_error_rad: e_R = log3(R_d R^T) (3,), world, rad.
    :param task_acceleration_cmd: commanded [X''; w'] (6,) for the task-space controllers
        (zeros for the joint PD), m/s^2 and rad/s^2.
    :param contour_integral_m_s: the world-frame contour-error integral fed back (3,), m s
        (zeros without integral action).
    :param min_singular_value: smallest singular value of the TCP Jacobian at q.
    :param q_desired_rad: joint setpoint of the joint PD (6,), None for task-space control.
    :param terms: ``tau_requested_nm`` split by origin (:class:`TorqueTerms`).
    """

    tau_nm: np.ndarray
    tau_requested_nm: np.ndarray
    saturated: bool
    tracking_error_m: np.ndarray
    contour_components_m: np.ndarray
    frame: LocalFrame
    orientation_error_rad: np.ndarray
    task_acceleration_cmd: np.ndarray
    contour_integral_m_s: np.ndarray
    min_singular_value: float
    q_desired_rad: Optional[np.ndarray] = None
    terms: Optional[TorqueTerms] = None

    @property
    def contour_error_m(self) -> float:
        """
        Return |(eps_b, eps_n)|, the tangent-line contour error estimate (Eq. 7).

        :return: contour error in m.
        """
        return float(math.hypot(self.contour_components_m[0], self.contour_components_m[1]))


@runtime_checkable
class Controller(Protocol):
    """State and setpoint in, joint torques out."""

    name: str

    def reset(self, q0: np.ndarray, t0: float = 0.0) -> None:
        """
        Forget the internal state (integrals, frame history, IK warm start) before a run.

        :param q0: joint positions at the start (6,), rad.
        :param t0: start time, s.
        """

    def compute(self, q: np.ndarray, v: np.ndarray, reference: TaskReference, dt_s: float, *,
                tau_applied_nm: Optional[np.ndarray] = None,
                compensation: Optional[Compensation] = None,
                learned_acceleration_m_s2: Optional[np.ndarray] = None) -> ControlOutput:
        """
        Compute the torque command for one control period.

        :param q: measured joint positions (6,), rad.
        :param v: joint velocities (6,), rad/s (estimated from the measurements).
        :param reference: setpoint of this period.
        :param dt_s: control period, s (used by integral action).
        :param tau_applied_nm: the torque the controller believes was applied over the last
            period (its own earlier command, delayed and limited), N m; None when unknown.
        :param compensation: joint torques to add before the limits (friction feed-forward,
            disturbance compensation), reported in the output's terms.
        :param learned_acceleration_m_s2: a learned task-space feed-forward (3,), world, m/s^2,
            added to the linear acceleration command (task-space laws).
        :return: the command and diagnostics.
        """
