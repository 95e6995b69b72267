"""
Friction identification: Coulomb and viscous friction per joint from disturbance estimates.

A lap driven with the disturbance observer (DOB) gives, per control step and joint, the
observer's velocity v and disturbance torque d (what the joint did beyond the rigid-body model
under the torque the controller believes it applied). If the command carried a friction
feed-forward f_ff, the observer was driven without it, so the torque friction took is
``y = f_ff - d`` (``y = -d`` without feed-forward). Per joint the model is the controller's
(:mod:`sr4c_contour.core.control.friction`)::

    y = F_c tanh(v / v_s) + B v + noise

fitted by linear least squares in (F_c, B) on the samples where the joint slides: |v| above
``min_speed_rad_s`` (at rest friction is static, anywhere in [-F_c, F_c], and says nothing
about F_c) and at least ``guard_s`` after the last reversal (the observer needs a few of its
time constants to follow the step of the Coulomb torque), with the torque paired with the
velocity of a few samples before (:func:`fit_friction`, the estimate's lag).

Uncertainty: the residuals of a lap are strongly correlated in time (observer dynamics,
unmodelled inertia), so the textbook standard errors ``sqrt(diag(s^2 (A^T A)^-1))`` are too
small. They are inflated by ``sqrt((1 + rho) / (1 - rho))``, rho the lag-one autocorrelation of
the residuals: the variance of a mean of an AR(1) process, i.e. an effective sample count
``n (1 - rho) / (1 + rho)``. This is a first-order correction, stated as such in the report.

What a lap cannot determine (issue 25, item 7c). The standard errors assume an exact velocity.
The observer's velocity and disturbance estimates are driven by the same quantised, noisy
measurements, so their errors are correlated; with a fast observer pole that noise is large
(the 200 Hz default: 0.21 N m of residual on joint 2 of the paper's lap, against 0.009 N m at
50 Hz) and it biases the fit, most where the two columns are nearly collinear (a joint that
slides only within a narrow band of speeds, like joint 2: correlation 0.95 between
``tanh(v / v_s)`` and ``v``): viscous -5.8 N m s/rad and Coulomb 0.526 +- 0.008 N m for a
plant with 0.04 and 0.40, from a baseline lap and from an identification lap alike. So:

- a parameter that comes out negative is set to 0 and the other is fitted again alone (the
  pair was inconsistent otherwise: 0.526 with the viscous term it came from dropped, against
  0.401 refitted), and the fit says the bound was hit;
- :attr:`JointFrictionFit.notes` says what the lap does not determine: viscous friction at its
  bound or less than :data:`SIGNIFICANCE` standard errors from 0, the two columns collinear above
  :data:`COLLINEAR_LIMIT`, residuals above :data:`NOISE_LIMIT` of the Coulomb torque (noise
  dominated: lower the observer pole).
"""

import dataclasses
from dataclasses import dataclass
import math
from typing import Sequence

import numpy as np

from sr4c_contour.core.errors import ControlError
from sr4c_contour.core.robot.tables import JOINT_NAMES

#: Fewest sliding samples a joint needs for its two parameters to be estimated.
MIN_SAMPLES = 50
#: Correlation of the two columns above which Coulomb and viscous friction are not told apart.
COLLINEAR_LIMIT = 0.95
#: Residual RMS, relative to the Coulomb torque, above which the fit is noise-dominated.
NOISE_LIMIT = 0.1
#: A parameter less than this many standard errors from zero is undetermined by the lap.
SIGNIFICANCE = 3.0


class IdentificationError(ControlError):
    """The data cannot identify the friction of a joint, or the arrays are malformed."""


@dataclass(frozen=True)
class JointFrictionFit:
    """
    The fit of one joint.

    :param joint: joint name.
    :param coulomb_nm: F_c, N m (clipped to 0 if the fit was negative, see ``clipped``).
    :param coulomb_std_nm: its standard error, N m.
    :param viscous_nm_s_per_rad: B, N m s/rad (clipped to 0 likewise).
    :param viscous_std_nm_s_per_rad: its standard error.
    :param samples: sliding samples used.
    :param residual_rms_nm: RMS of the residuals, N m.
    :param residual_autocorrelation: lag-one autocorrelation rho of the residuals.
    :param clipped: True when a parameter came out negative and was set to 0 (the other one
        then fitted alone).
    :param lag_s: lag of the torque behind the velocity the samples were paired with, s.
    :param collinearity: correlation of the columns ``tanh(v / v_s)`` and ``v`` on the samples.
    :param speed_band_rad_s: (10th, 90th) percentile of |v| on the samples, rad/s.
    :param notes: what this lap does not determine for the joint (empty: both parameters).
    """

    joint: str
    coulomb_nm: float
    coulomb_std_nm: float
    viscous_nm_s_per_rad: float
    viscous_std_nm_s_per_rad: float
    samples: int
    residual_rms_nm: float
    residual_autocorrelation: float
    clipped: bool
    lag_s: float = 0.0
    collinearity: float = 0.0
    speed_band_rad_s: tuple[float, float] = (0.0, 0.0)
    notes: tuple[str, ...] = ()

    @property
    def determined(self) -> bool:
        """Tell whether the lap determines both parameters of this joint (no note)."""
        return not self.notes


def _columns(v: np.ndarray, smoothing_velocity_rad_s: float) -> np.ndarray:
    return np.column_stack([np.tanh(v / smoothing_velocity_rad_s), v])


def sliding_mask(v_rad_s: np.ndarray, dt_s: float, min_speed_rad_s: float,
                 guard_s: float) -> np.ndarray:
    """
    Return which samples of one joint slide: |v| > min_speed, ``guard_s`` after a reversal.

    :param v_rad_s: (n,) velocity of one joint.
    :param dt_s: sample period, s.
    :param min_speed_rad_s: smallest speed counted as sliding, rad/s.
    :param guard_s: time excluded after each reversal (or start of sliding), s.
    :return: (n,) booleans.
    """
    moving = np.abs(v_rad_s) > min_speed_rad_s
    sign = np.sign(v_rad_s) * moving
    guard = int(math.ceil(guard_s / dt_s - 1e-9))
    keep = moving.copy()
    # A sample is kept only when the last `guard` samples before it had the same sign.
    for lag in range(1, guard + 1):
        keep[lag:] &= sign[lag:] == sign[:-lag]
        keep[:lag] = False
    return keep


def fit_joint_friction(v_rad_s: np.ndarray, friction_nm: np.ndarray, dt_s: float, *,
                       joint: str = 'joint', smoothing_velocity_rad_s: float = 1e-3,
                       min_speed_rad_s: float = 5e-3, guard_s: float = 0.1
                       ) -> JointFrictionFit:
    """
    Fit F_c and B of one joint by least squares on its sliding samples.

    :param v_rad_s: (n,) velocity, rad/s.
    :param friction_nm: (n,) torque friction took, N m (``f_ff - d``).
    :param dt_s: sample period, s.
    :param joint: name for messages and the result.
    :param smoothing_velocity_rad_s: v_s of the model's smooth sign.
    :param min_speed_rad_s: see :func:`sliding_mask`.
    :param guard_s: see :func:`sliding_mask`.
    :return: the fit.
    :raises IdentificationError: for malformed arrays, or too few sliding samples (or no
        reversal, so F_c and B cannot be told apart).
    """
    v = np.asarray(v_rad_s, dtype=float)
    y = np.asarray(friction_nm, dtype=float)
    if v.ndim != 1 or v.shape != y.shape or not (np.all(np.isfinite(v))
                                                 and np.all(np.isfinite(y))):
        raise IdentificationError(f'{joint}: velocity and friction torque must be finite '
                                  f'(n,) arrays of one length, got {v.shape} and {y.shape}')
    mask = sliding_mask(v, dt_s, min_speed_rad_s, guard_s)
    n = int(np.count_nonzero(mask))
    if n < MIN_SAMPLES:
        raise IdentificationError(
            f'{joint}: only {n} sliding samples (|v| > {min_speed_rad_s} rad/s, {guard_s} s '
            f'after reversals), at least {MIN_SAMPLES} are needed: the joint barely moves')
    if not (np.any(v[mask] > 0.0) and np.any(v[mask] < 0.0)):
        raise IdentificationError(f'{joint}: the joint slides in one direction only, so '
                                  'Coulomb and viscous friction cannot be told apart')
    a = _columns(v[mask], smoothing_velocity_rad_s)
    solution, *_ = np.linalg.lstsq(a, y[mask], rcond=None)
    clipped = bool(np.any(solution < 0.0))
    keep = solution >= 0.0 if clipped else np.ones(2, dtype=bool)
    if clipped and keep.any():  # refit the other parameter alone, with this one at its bound
        solution = np.zeros(2)
        solution[keep] = np.linalg.lstsq(a[:, keep], y[mask], rcond=None)[0]
    elif clipped:
        solution = np.zeros(2)
    residual = y[mask] - a @ solution
    variance = float(residual @ residual) / max(n - int(keep.sum()), 1)
    rho = 0.0
    if n > 2 and float(residual @ residual) > 0.0:
        centred = residual - residual.mean()
        rho = float(centred[1:] @ centred[:-1]) / float(centred @ centred)
    rho = min(max(rho, 0.0), 0.999)
    covariance = variance * np.linalg.inv(a.T @ a) * (1.0 + rho) / (1.0 - rho)
    std = np.sqrt(np.diag(covariance))
    coulomb, viscous = (float(x) for x in solution)
    residual_rms = math.sqrt(float(residual @ residual) / n)
    collinearity = float(np.corrcoef(a.T)[0, 1]) if np.all(a.std(axis=0) > 0) else 1.0
    band = tuple(float(x) for x in np.percentile(np.abs(v[mask]), (10.0, 90.0)))
    notes = _undetermined(coulomb, float(std[0]), viscous, float(std[1]), residual_rms,
                          collinearity, band, clipped and not keep[1])
    return JointFrictionFit(joint, coulomb, float(std[0]), viscous, float(std[1]), n,
                            residual_rms, rho, clipped, collinearity=collinearity,
                            speed_band_rad_s=band, notes=notes)


def _undetermined(coulomb: float, coulomb_std: float, viscous: float, viscous_std: float,
                  residual_rms: float, collinearity: float, band: tuple[float, float],
                  viscous_at_bound: bool) -> tuple[str, ...]:
    """Say what a joint's fit does not determine (see the module docstring)."""
    notes = []
    if residual_rms > NOISE_LIMIT * max(coulomb, 1e-12):
        notes.append(f'noise-dominated: residual {residual_rms:.3g} N m is '
                     f'{100.0 * residual_rms / max(coulomb, 1e-12):.0f} % of the Coulomb '
                     "torque; the observer's velocity and disturbance errors are correlated "
                     'and bias both parameters: replay with a lower observer pole '
                     '(--observer-hz)')
    if viscous_at_bound or viscous < SIGNIFICANCE * viscous_std:
        why = ('at its bound 0' if viscous_at_bound else
               f'{viscous:.3g} +- {viscous_std:.3g}, within {SIGNIFICANCE:g} standard errors of 0')
        notes.append(f'viscous friction undetermined ({why})'
                     + (f': the joint slides only between {band[0]:.3g} and {band[1]:.3g} '
                        f'rad/s, so Coulomb and viscous friction are nearly collinear '
                        f'(correlation {collinearity:.2f})' if collinearity > COLLINEAR_LIMIT
                        else ''))
    if coulomb < SIGNIFICANCE * coulomb_std:
        notes.append(f'Coulomb friction undetermined ({coulomb:.3g} +- {coulomb_std:.3g})')
    return tuple(notes)


def fit_friction(v_rad_s: np.ndarray, friction_nm: np.ndarray, dt_s: float,
                 joints: Sequence[str] = JOINT_NAMES, max_lag_s: float = 0.0,
                 **options: float) -> tuple[JointFrictionFit, ...]:
    """
    Fit every joint (:func:`fit_joint_friction` column by column), lag-aligned.

    The observer's disturbance estimate trails the friction torque it estimates (its
    correction needs a few of its time constants to follow), while its velocity estimate does
    not. With ``max_lag_s`` > 0 the torque samples are paired with the velocity ``L`` samples
    earlier, for the single ``L`` in 0 .. max_lag_s / dt_s that gives the smallest sum over
    the joints of the relative residual (RMS residual over RMS torque); the same observer
    runs on every joint, so one lag serves all of them. The lag found is in each fit.

    :param v_rad_s: (n, 6) velocities, rad/s.
    :param friction_nm: (n, 6) torques friction took, N m.
    :param dt_s: sample period, s.
    :param joints: joint names.
    :param max_lag_s: longest lag tried, s (0: no alignment).
    :param options: ``smoothing_velocity_rad_s``, ``min_speed_rad_s``, ``guard_s``.
    :return: one fit per joint.
    :raises IdentificationError: see :func:`fit_joint_friction`.
    """
    v = np.asarray(v_rad_s, dtype=float)
    y = np.asarray(friction_nm, dtype=float)
    if v.ndim != 2 or v.shape != y.shape or v.shape[1] != len(joints):
        raise IdentificationError(f'velocity and friction torque must be (n, {len(joints)}) '
                                  f'arrays, got {v.shape} and {y.shape}')
    best = None
    for lag in range(int(math.floor(max_lag_s / dt_s + 1e-9)) + 1):
        shifted_v, shifted_y = (v, y) if lag == 0 else (v[:-lag], y[lag:])
        fits = tuple(dataclasses.replace(
            fit_joint_friction(shifted_v[:, i], shifted_y[:, i], dt_s, joint=name, **options),
            lag_s=lag * dt_s) for i, name in enumerate(joints))
        score = sum(f.residual_rms_nm / max(float(np.sqrt(np.mean(shifted_y[:, i] ** 2))),
                                            1e-300) for i, f in enumerate(fits))
        if best is None or score < best[0]:
            best = (score, fits)
    return best[1]


def format_fits(fits: Sequence[JointFrictionFit]) -> str:
    """
    Return a table of the fits: value +- standard error per parameter and joint.

    :param fits: the fits.
    :return: text, one line per joint.
    """
    lag_ms = 1e3 * fits[0].lag_s if fits else 0.0
    lines = [f'{"joint":<8} {"coulomb N m":>22} {"viscous N m s/rad":>24} {"samples":>8} '
             f'{"resid N m":>10} {"rho":>6}   (torque {lag_ms:.0f} ms behind velocity)']
    for fit in fits:
        flag = ' (bound 0 hit, the other refitted)' if fit.clipped else ''
        lines.append(f'{fit.joint:<8} {fit.coulomb_nm:>11.5f} +- {fit.coulomb_std_nm:<8.5f}'
                     f' {fit.viscous_nm_s_per_rad:>11.5f} +- {fit.viscous_std_nm_s_per_rad:<9.5f}'
                     f' {fit.samples:>8d} {fit.residual_rms_nm:>10.2e} '
                     f'{fit.residual_autocorrelation:>6.3f}{flag}')
    lines += [f'note: {fit.joint}: {note}' for fit in fits for note in fit.notes]
    return '\n'.join(lines)
