"""
One control period end to end: velocity source, friction feed-forward, disturbance observer, law.

:class:`ControlPipeline` is what runs per step in the offline loop and in the controller node
(both through :class:`~sr4c_contour.core.experiment.controller_stack.ControllerStack`). It knows
only what a real controller knows: measured positions, its own commands, the setpoint and its
own model (rigid body, nominal friction, assumed drive delay). Per step k:

1. What was applied over the last period: its own command of ``delay`` steps before, as
   limited; the friction feed-forward that command contained is remembered with it.
2. Velocity: the filtered backward difference of the measured positions, or the model-based
   observer (:class:`~sr4c_contour.core.control.observer.JointObserver`) driven by the
   applied torque minus its friction feed-forward, so its disturbance estimate is only what
   the feed-forward left (no double compensation).
3. Friction feed-forward: the nominal model at the desired joint velocity, extrapolated (to
   second order) to the middle of the period in which this command acts, ``(delay + 1/2) dt``
   ahead. With online adaptation
   (:class:`~sr4c_contour.core.control.friction_adaptation.FrictionAdaptation`) the model is
   its current estimate, which takes at step 2 the sample ``ff - d`` (the feed-forward in the
   command applied over the last period minus the observer's disturbance torque: the friction
   the joint took) at the observer's velocity; the DOB keeps estimating what the adapted
   feed-forward leaves. Optionally (``settled_gain``) a joint whose estimate has taken
   ``settle_samples`` informative samples gets the observer gain of slower poles: once the
   feed-forward is right the DOB has little left to follow and a slower one feeds back less
   measurement noise (the identified run's 50 Hz against the compensated run's 200 Hz).
4. Disturbance compensation: minus the observer's disturbance torque (DOB).
5. The law's torque with both added before the torque limits (so anti-windup sees the whole
   command); its output carries every term.
"""

from collections import deque
from typing import Any, Optional

import numpy as np

from sr4c_contour.core.control.estimation import VelocityEstimator
from sr4c_contour.core.control.friction_adaptation import FrictionAdaptation
from sr4c_contour.core.control.observer import JointObserver
from sr4c_contour.core.control.references import (
    Compensation, Controller, ControlOutput, TaskReference, ZERO6)
from sr4c_contour.core.control.task_space import DampedInverse
from sr4c_contour.core.control.validation import ControlError
from sr4c_contour.core.robot.joint_friction import JointFriction
from sr4c_contour.core.robot.model import RobotModel


class PipelineError(ControlError):
    """The pieces given to a control pipeline do not fit together."""


class DelayLine:
    """
    The drive delay the controller assumes: the command applied is the one of delay steps ago.

    ``initial`` stands for the commands before the first one.

    :param initial: what the line holds before the first command (the resting torque).
    :param delay_steps: control steps of delay, >= 0 (0: the newest command itself).
    """

    def __init__(self, initial: Any, delay_steps: int) -> None:
        """Fill the line with ``initial``."""
        self._pending = deque(initial for _ in range(delay_steps))

    def push(self, command: Any) -> Any:
        """
        Enter the newest command; return the one applied over the next period.

        :param command: the command of this step.
        :return: the command of ``delay_steps`` steps before (or ``initial``).
        """
        if not self._pending:
            return command
        self._pending.append(command)
        return self._pending.popleft()


class ControlPipeline:
    """
    Velocity source + compensation + control law (see the module docstring).

    :param law: the control law (already reset at q0).
    :param model: the controller's own robot model (the observer's and feed-forward's).
    :param dt_s: control period, s.
    :param q0: first measured position (6,), rad; the arm is at rest there, held by gravity
        compensation (what the delay line is assumed to hold before the first command).
    :param estimator: the filter velocity source; used when ``observer`` is None or
        ``observer_velocity`` is False.
    :param observer: the model-based observer, or None.
    :param observer_velocity: take the velocity from the observer.
    :param friction_model: the nominal friction model for the feed-forward, or None (off).
    :param disturbance_compensation: feed the observer's disturbance estimate back.
    :param delay_steps: drive delay the controller assumes, control steps, >= 0.
    :param adaptation: the online estimate of the friction model, started at
        ``friction_model``, or None (the nominal model throughout); needs the observer and
        the friction model.
    :param settled_gain: observer gain L (3,) for a joint whose adaptation has settled, or
        None (the observer keeps its gain).
    :param settle_samples: informative samples after which a joint's adaptation counts as
        settled.
    :raises PipelineError: when a switch needs a part that is missing.
    """

    def __init__(self, law: Controller, model: RobotModel, dt_s: float, q0: np.ndarray, *,
                 estimator: Optional[VelocityEstimator] = None,
                 observer: Optional[JointObserver] = None, observer_velocity: bool = False,
                 friction_model: Optional[JointFriction] = None,
                 disturbance_compensation: bool = False, delay_steps: int = 0,
                 adaptation: Optional[FrictionAdaptation] = None,
                 settled_gain: Optional[np.ndarray] = None, settle_samples: int = 0) -> None:
        """Check the combination and start at rest at q0."""
        if (observer_velocity or disturbance_compensation) and observer is None:
            raise PipelineError('observer velocity and disturbance compensation need an '
                                'observer')
        if not observer_velocity and estimator is None:
            raise PipelineError('without the observer as velocity source an estimator is '
                                'needed')
        if adaptation is not None and (observer is None or friction_model is None):
            raise PipelineError('friction adaptation needs an observer and a friction model')
        if isinstance(delay_steps, bool) or not isinstance(delay_steps, int) or delay_steps < 0:
            raise PipelineError(f'delay_steps must be an integer >= 0, got {delay_steps!r}')
        self.law = law
        self.model = model
        self.dt_s = float(dt_s)
        self.estimator = estimator
        self.observer = observer
        self.observer_velocity = bool(observer_velocity)
        self.friction_model = friction_model
        self.adaptation = adaptation
        self.settled_gain = None if settled_gain is None else np.array(settled_gain, float)
        self.settle_samples = int(settle_samples)
        self.settled = np.zeros(0 if observer is None else observer.joints, dtype=bool)
        self.disturbance_compensation = bool(disturbance_compensation)
        self.delay_steps = delay_steps
        self.lead_s = (delay_steps + 0.5) * self.dt_s
        q0 = np.asarray(q0, dtype=float)
        resting = (model.gravity(q0), ZERO6)
        self._delay_line = DelayLine(resting, delay_steps)
        self._applied = resting
        self._first = True

    @property
    def compensating(self) -> bool:
        """Tell whether any joint-space compensation is on."""
        return self.friction_model is not None or self.disturbance_compensation

    @property
    def applied_torque_nm(self) -> np.ndarray:
        """Return the torque the controller believes was applied over the last period (6,)."""
        return self._applied[0].copy()

    def _velocity(self, q_measured: np.ndarray) -> np.ndarray:
        if self.observer is not None:
            if self._first:
                self.observer.reset(q_measured)
            else:
                applied, feedforward = self._applied
                self.observer.update(q_measured, applied - feedforward)
                if self.adaptation is not None:
                    self.adaptation.update(self.observer.velocity_rad_s,
                                           feedforward - self.observer.disturbance_nm)
                    if self.settled_gain is not None:
                        self._settle()
        if self.observer_velocity:
            return self.observer.velocity_rad_s
        return self.estimator.update(q_measured)

    def _settle(self) -> None:
        """Give the joints whose adaptation has just settled the settled observer gain."""
        now = (self.adaptation.samples >= self.settle_samples) & ~self.settled
        for joint in np.flatnonzero(now):
            self.observer.set_joint_gain(int(joint), self.settled_gain)
        self.settled |= now

    def desired_joint_velocity(self, q: np.ndarray, reference: TaskReference,
                               lead_s: float) -> np.ndarray:
        """
        Return the desired joint velocity ``lead_s`` ahead, to second order.

        ``q_d' = J^-1 V_d`` and ``q_d'' = J^-1 (A_d - J' q_d')`` (V_d, A_d the desired TCP
        twist and its rate, ``J' q_d'`` the bias acceleration at (q, q_d')), so
        ``q_d'(t + lead) = J^-1 (V_d + lead (A_d - J' q_d')) + O(lead^2)``.

        :param q: joint positions (6,), rad (the measured ones: within micrometres of q_d).
        :param reference: the setpoint.
        :param lead_s: how far ahead, s.
        :return: (6,), rad/s.
        """
        twist = np.concatenate([reference.velocity_m_s, reference.angular_velocity_rad_s])
        rate = np.concatenate([reference.acceleration_m_s2,
                               reference.angular_acceleration_rad_s2])
        inverse = DampedInverse(self.model.tcp_jacobian(q))
        v_now = inverse.solve(twist)
        if lead_s == 0.0:
            return v_now
        bias = self.model.tcp_state(q, v_now).bias_acceleration
        return inverse.solve(twist + lead_s * (rate - bias))

    def step(self, q_measured: np.ndarray, reference: TaskReference,
             learned_acceleration_m_s2: Optional[np.ndarray] = None) -> ControlOutput:
        """
        Compute the command of one control period.

        :param q_measured: measured joint positions (6,), rad.
        :param reference: the setpoint of this period.
        :param learned_acceleration_m_s2: learned linear feed-forward (3,), world, or None.
        :return: the law's output, with the friction and disturbance terms.
        """
        v = self._velocity(q_measured)
        self._first = False
        compensation = None
        feedforward = ZERO6
        if self.compensating:
            if self.friction_model is not None:
                model = self.friction_model if self.adaptation is None else self.adaptation
                feedforward = model.torque(
                    self.desired_joint_velocity(q_measured, reference, self.lead_s))
            disturbance = (-self.observer.disturbance_nm if self.disturbance_compensation
                           else ZERO6)
            compensation = Compensation(friction_nm=feedforward, disturbance_nm=disturbance)
        if learned_acceleration_m_s2 is None:
            # Laws without learning need not take the keyword.
            output = self.law.compute(q_measured, v, reference, self.dt_s,
                                      tau_applied_nm=self._applied[0],
                                      compensation=compensation)
        else:
            output = self.law.compute(q_measured, v, reference, self.dt_s,
                                      tau_applied_nm=self._applied[0],
                                      compensation=compensation,
                                      learned_acceleration_m_s2=learned_acceleration_m_s2)
        self._applied = self._delay_line.push((output.tau_nm, feedforward))
        return output
