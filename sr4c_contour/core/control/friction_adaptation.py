"""
Online friction adaptation: the feed-forward's Coulomb and viscous values estimated in the run.

The disturbance observer (DOB) estimates, per joint, ``d = ff - f``: the friction feed-forward
the controller applied minus the friction the joint took (the observer is driven by the applied
torque minus that feed-forward, :mod:`~sr4c_contour.core.control.pipeline`). So ``y = ff - d``
is a sample of the joint's friction at the joint's velocity v, and the model
``f(v) = F_c tanh(v / v_s) + B v`` is linear in ``theta = (F_c, B)`` with the regressor
``phi = (tanh(v / v_s), v)``: a least-squares problem per joint, solved recursively.

Estimator: recursive least squares in information form with exponential forgetting towards
the prior (stabilised forgetting), per joint (2 x 2)::

    R_k = lam R_{k-1} + (1 - lam) R_0 + phi phi^T / sigma^2
    r_k = lam r_{k-1} + (1 - lam) R_0 theta_0 + phi y / sigma^2,      theta_k = R_k^-1 r_k

with ``lam = exp(-dt / T)`` (T the memory, ``memory_s``), ``theta_0`` the nominal model (the
prior), ``R_0 = diag(1 / (f theta_0)^2)`` its information (``f`` the prior's relative standard
deviation) and ``sigma`` the noise of a friction sample, N m. Why this form rather than the
covariance form with plain forgetting: plain forgetting divides the covariance by ``lam`` in
every direction the regressor does not excite, which winds up (a joint that slides at one speed
excites only ``F_c + B v``; its other direction would grow without bound and the estimate
burst); here the information never falls below ``R_0`` and an unexcited direction relaxes to
the prior, while the directions the data excite follow the data.

Convergence (what the tests check): the update is exactly the minimiser of

    sum_i lam^(k-i) (y_i - phi_i^T theta)^2 / sigma^2 + (theta - theta_0)^T W_k (theta - theta_0),
    W_k = lam^k R_0 + (1 - lam^k) R_0 = R_0,

so on noise-free samples of a true ``theta*`` its error is ``theta_k - theta* = R_k^-1 R_0
(theta_0 - theta*)``: it falls as the data's information ``sum lam^(k-i) phi phi^T / sigma^2``
grows against ``R_0`` (as ``1 / k`` over the first ``T / dt`` samples, then to the floor
``R_inf^-1 R_0 (theta_0 - theta*)``, ``R_inf = R_0 + E[phi phi^T] / ((1 - lam) sigma^2)``).
With noise of standard deviation sigma on y its covariance is ``R_k^-1 (sum lam^(2(k-i)) phi
phi^T / sigma^2) R_k^-1``.

A sample is taken only where it says something about the friction law: where the joint slides
(``|v| >= min_speed_rad_s``) and has slid for at least ``reversal_guard_s`` (away from
reversals and stops, where the plant sticks, the smooth sign of the model does not hold, and the
DOB is still catching up with the step of the friction). Elsewhere the estimate is frozen (no
forgetting either). The feed-forward uses the estimate clipped to ``[0, max_factor theta_0]``
(friction is never negative; a bound on what it may believe); a parameter whose prior is 0 stays
0. The recursion is one compiled kernel over the joints (:func:`adaptation_step`).
"""

from dataclasses import dataclass
import math

import numpy as np

from sr4c_contour.core.control.validation import as_array, ControlError
from sr4c_contour.core.jit import kernel


class AdaptationError(ControlError):
    """A friction adaptation setting or input is invalid."""


@dataclass(frozen=True)
class AdaptationSettings:
    """
    The estimator's settings (module docstring).

    :param memory_s: T of the forgetting, s, > 0.
    :param prior_std_fraction: f, the prior's standard deviation relative to its value, > 0.
    :param sample_noise_nm: sigma, the noise of one friction sample (the DOB's estimate), N m.
    :param min_speed_rad_s: slower than this a joint is not taken as sliding, rad/s, > 0.
    :param reversal_guard_s: how long a joint must have slid before a sample counts, s, >= 0.
    :param max_factor: the estimate is clipped to ``[0, max_factor theta_0]``, >= 1.
    :raises AdaptationError: naming the value out of range.
    """

    memory_s: float = 2.0
    prior_std_fraction: float = 0.5
    sample_noise_nm: float = 0.01
    min_speed_rad_s: float = 0.01
    reversal_guard_s: float = 0.1
    max_factor: float = 3.0

    def __post_init__(self) -> None:
        """Check every field."""
        for name, low, strict in (('memory_s', 0.0, True), ('prior_std_fraction', 0.0, True),
                                  ('sample_noise_nm', 0.0, True),
                                  ('min_speed_rad_s', 0.0, True),
                                  ('reversal_guard_s', 0.0, False), ('max_factor', 1.0, False)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise AdaptationError(f'{name} must be a number, got {value!r}')
            if not (math.isfinite(value) and (value > low if strict else value >= low)):
                relation = '>' if strict else '>='
                raise AdaptationError(f'{name} must be finite and {relation} {low:g}, '
                                      f'got {value!r}')
            object.__setattr__(self, name, float(value))


@kernel
def adaptation_step(v, y, information, vector, slid_steps, theta, prior, prior_information,
                    forgetting, sample_weight, smoothing, min_speed, guard_steps, upper):
    """
    Take one sample per joint where it is informative; write the clipped estimates.

    :param v: joint velocities (n,), rad/s.
    :param y: friction samples ``ff - d`` (n,), N m.
    :param information: (n, 3) R per joint as (R_11, R_12, R_22), updated in place.
    :param vector: (n, 2) r per joint, updated in place.
    :param slid_steps: (n,) int, consecutive sliding steps so far, updated in place.
    :param theta: (n, 2) written: the estimate (F_c, B) clipped to [0, upper].
    :param prior: (n, 2) theta_0.
    :param prior_information: (n, 2) the diagonal of R_0.
    :param forgetting: lam.
    :param sample_weight: 1 / sigma^2.
    :param smoothing: v_s of the model's smooth sign.
    :param min_speed: sliding threshold, rad/s.
    :param guard_steps: sliding steps before a sample counts.
    :param upper: (n, 2) upper bounds of the estimate.
    :return: the number of joints that took a sample.
    """
    taken = 0
    relax = 1.0 - forgetting
    for i in range(v.shape[0]):
        if abs(v[i]) >= min_speed:
            slid_steps[i] += 1
        else:
            slid_steps[i] = 0
        if slid_steps[i] > guard_steps and math.isfinite(y[i]):
            taken += 1
            p1 = math.tanh(v[i] / smoothing)
            p2 = v[i]
            r0_1, r0_2 = prior_information[i, 0], prior_information[i, 1]
            information[i, 0] = (forgetting * information[i, 0] + relax * r0_1
                                 + sample_weight * p1 * p1)
            information[i, 1] = forgetting * information[i, 1] + sample_weight * p1 * p2
            information[i, 2] = (forgetting * information[i, 2] + relax * r0_2
                                 + sample_weight * p2 * p2)
            vector[i, 0] = (forgetting * vector[i, 0] + relax * r0_1 * prior[i, 0]
                            + sample_weight * p1 * y[i])
            vector[i, 1] = (forgetting * vector[i, 1] + relax * r0_2 * prior[i, 1]
                            + sample_weight * p2 * y[i])
        a, b, c = information[i, 0], information[i, 1], information[i, 2]
        determinant = a * c - b * b
        estimate_1 = (c * vector[i, 0] - b * vector[i, 1]) / determinant
        estimate_2 = (a * vector[i, 1] - b * vector[i, 0]) / determinant
        theta[i, 0] = min(max(estimate_1, 0.0), upper[i, 0])
        theta[i, 1] = min(max(estimate_2, 0.0), upper[i, 1])
    return taken


# A prior of 0 has no finite information; this floor on the prior's standard deviation, N m and
# N m s/rad, keeps R_0 finite (the bound [0, max_factor 0] keeps the estimate at 0 anyway).
_PRIOR_STD_FLOOR = 1e-9


class FrictionAdaptation:
    """
    Per-joint RLS of the friction feed-forward's (F_c, B) (module docstring).

    :param prior: the nominal model (``coulomb_nm``, ``viscous_nm_s_per_rad``,
        ``smoothing_velocity_rad_s``), the estimate's start and prior; its length is the
        joint count.
    :param dt_s: the period of the samples (the control period), s.
    :param settings: the estimator's settings.
    :raises AdaptationError: on a period that is not positive.
    """

    def __init__(self, prior, dt_s: float, settings: AdaptationSettings) -> None:
        """Start at the prior, with its information."""
        if not (isinstance(dt_s, (int, float)) and math.isfinite(dt_s) and dt_s > 0.0):
            raise AdaptationError(f'dt_s must be a positive period, got {dt_s!r}')
        self.settings = settings
        self.dt_s = float(dt_s)
        self.smoothing_velocity_rad_s = float(prior.smoothing_velocity_rad_s)
        self.prior = np.ascontiguousarray(
            np.column_stack([prior.coulomb_nm, prior.viscous_nm_s_per_rad]), dtype=float)
        self.joints = len(self.prior)
        std = np.maximum(settings.prior_std_fraction * self.prior, _PRIOR_STD_FLOOR)
        self.prior_information = 1.0 / std**2
        self.upper = settings.max_factor * self.prior
        self.forgetting = math.exp(-self.dt_s / settings.memory_s)
        self.sample_weight = 1.0 / settings.sample_noise_nm**2
        # Whole sliding steps before a sample counts (the guard rounded up).
        self.guard_steps = int(math.ceil(settings.reversal_guard_s / self.dt_s - 1e-9))
        self.reset()

    def reset(self) -> None:
        """Forget every sample: back to the prior."""
        n = self.joints
        self._information = np.zeros((n, 3))
        self._information[:, 0] = self.prior_information[:, 0]
        self._information[:, 2] = self.prior_information[:, 1]
        self._vector = self.prior_information * self.prior
        self._slid = np.zeros(n, dtype=np.int64)
        self._theta = self.prior.copy()
        self.samples = np.zeros(n, dtype=np.int64)

    @property
    def coulomb_nm(self) -> np.ndarray:
        """Return the estimated (clipped) Coulomb friction per joint, N m."""
        return self._theta[:, 0].copy()

    @property
    def viscous_nm_s_per_rad(self) -> np.ndarray:
        """Return the estimated (clipped) viscous friction per joint, N m s/rad."""
        return self._theta[:, 1].copy()

    @property
    def information(self) -> np.ndarray:
        """Return R per joint as full matrices (joints, 2, 2), in 1 / (N m)^2 units."""
        r = self._information
        return np.stack([np.column_stack([r[:, 0], r[:, 1]]),
                         np.column_stack([r[:, 1], r[:, 2]])], axis=1)

    def update(self, v_rad_s: np.ndarray, friction_sample_nm: np.ndarray) -> int:
        """
        Take one step's samples: the velocity and ``ff - d`` of each joint.

        :param v_rad_s: joint velocities (the observer's), rad/s.
        :param friction_sample_nm: the feed-forward applied minus the DOB's estimate, N m.
        :return: the number of joints whose sample was informative.
        :raises ControllerInputError: on a malformed input.
        """
        v = as_array(v_rad_s, (self.joints,), 'v_rad_s')
        y = as_array(friction_sample_nm, (self.joints,), 'friction_sample_nm')
        s = self.settings
        taken = adaptation_step(v, y, self._information, self._vector, self._slid,
                                self._theta, self.prior, self.prior_information,
                                self.forgetting, self.sample_weight,
                                self.smoothing_velocity_rad_s, s.min_speed_rad_s,
                                self.guard_steps, self.upper)
        if taken:
            self.samples += self._slid > self.guard_steps
        return taken

    def torque(self, v_rad_s: np.ndarray) -> np.ndarray:
        """
        Return the feed-forward of the current estimate at joint velocities v.

        :param v_rad_s: joint velocities, rad/s (one per joint).
        :return: ``F_c tanh(v / v_s) + B v``, N m.
        """
        return (self._theta[:, 0] * np.tanh(v_rad_s / self.smoothing_velocity_rad_s)
                + self._theta[:, 1] * v_rad_s)
