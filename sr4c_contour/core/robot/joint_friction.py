"""
The friction of an arm's joints: one law, one type, for the simulated plant and the controller.

``f_i(v) = F_c,i s(v_i / v_s) + B_i v_i`` at the joint (output) side, per joint: Coulomb
friction with a sign ``s`` and viscous friction. The plant and the controller's nominal model
are two instances of :class:`JointFriction` (the controller never sees the plant's); they
differ only in how they take the sign, which ``smoothing_velocity_rad_s`` (v_s) parametrises:

- the simulated plant integrates the exact, set-valued sign for v_s = 0 (stiction: a joint
  sticks while the other torques on it stay below F_c), or a linear ramp ``sat(v / v_s)`` of
  width 2 v_s, in its implicit step (:mod:`sr4c_contour.core.sim.friction`);
- the controller feeds forward :meth:`JointFriction.torque`, the smooth ``tanh(v / v_s)``
  (its desired velocity passes through zero at every reversal, where a hard sign would step).

A Stribeck term is two optional per-joint fields, None meaning no such term: ``stribeck_nm``
S (the static friction above F_c, so that a stuck joint holds up to F_c + S) and
``stribeck_velocity_rad_s`` v_St, over which it decays: sliding friction
``(F_c + S exp(-(v / v_St)^2)) s(v) + B v``. The plant's implicit step integrates it
(:mod:`sr4c_contour.core.sim.stribeck`); the controller's models have none (scenario keys
``plant.stribeck_nm``, ``plant.stribeck_velocity_rad_s``). Identified values carry their
standard errors (``*_std``), which the friction-model file keeps.
"""

from dataclasses import dataclass, field
import math
from typing import Any, Optional, Sequence

import numpy as np

from sr4c_contour.core.checks import vector
from sr4c_contour.core.errors import RobotError

# v_s of the controller's smooth sign. A joint that reverses slowly (joint 2 of the lemniscate:
# ~0.05 rad/s^2) spends 2 v_s / a inside the band, where the feed-forward gives less than the
# Coulomb step the plant needs: 40 ms at 1e-3 rad/s (a 9 um contour spike at each such
# reversal), 4 ms at 1e-4 (doc/history.md, "The smooth sign of the Coulomb feed-forward").
DEFAULT_SMOOTHING_VELOCITY_RAD_S = 1e-4
MAX_SMOOTHING_VELOCITY_RAD_S = 10.0


class JointFrictionError(RobotError):
    """A friction value is negative, not finite, or of another joint count; names the field."""


@dataclass(frozen=True)
class JointFriction:
    """
    Per-joint friction ``F_c s(v / v_s) + B v`` (see the module docstring).

    :param coulomb_nm: F_c per joint, N m, >= 0 (its length is the joint count).
    :param viscous_nm_s_per_rad: B per joint, N m s/rad, >= 0.
    :param smoothing_velocity_rad_s: v_s of the sign, rad/s, in [0, 10]: 0 is the exact sign
        (only the plant's implicit step takes it), the default is the controller's.
    :param coulomb_std_nm: standard errors of F_c when identified, else None.
    :param viscous_std_nm_s_per_rad: standard errors of B when identified, else None.
    :param stribeck_nm: S per joint, N m, >= 0, or None for no Stribeck term.
    :param stribeck_velocity_rad_s: v_St per joint, rad/s, > 0 where S > 0 (else not read);
        given exactly when S is.
    :raises JointFrictionError: on a wrong length, a negative or non-finite value, a Stribeck
        term with only one of its two fields.
    """

    coulomb_nm: Sequence[float]
    viscous_nm_s_per_rad: Sequence[float]
    smoothing_velocity_rad_s: float = DEFAULT_SMOOTHING_VELOCITY_RAD_S
    coulomb_std_nm: Optional[Sequence[float]] = None
    viscous_std_nm_s_per_rad: Optional[Sequence[float]] = None
    stribeck_nm: Optional[Sequence[float]] = None
    stribeck_velocity_rad_s: Optional[Sequence[float]] = None
    _arrays: Any = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        """Validate and store every vector as a tuple of floats."""
        error = JointFrictionError
        coulomb = vector(self.coulomb_nm, 'coulomb_nm', error)
        joints = len(coulomb)
        object.__setattr__(self, 'coulomb_nm', coulomb)
        object.__setattr__(self, 'viscous_nm_s_per_rad', vector(
            self.viscous_nm_s_per_rad, 'viscous_nm_s_per_rad', error, joints))
        for name in ('coulomb_std_nm', 'viscous_std_nm_s_per_rad'):
            if getattr(self, name) is not None:
                object.__setattr__(self, name, vector(getattr(self, name), name, error, joints))
        if (self.stribeck_nm is None) != (self.stribeck_velocity_rad_s is None):
            raise error('stribeck_nm and stribeck_velocity_rad_s come together: give both or '
                        f'neither, got {self.stribeck_nm!r} and {self.stribeck_velocity_rad_s!r}')
        if self.stribeck_nm is not None:
            object.__setattr__(self, 'stribeck_nm', vector(
                self.stribeck_nm, 'stribeck_nm', error, joints))
            object.__setattr__(self, 'stribeck_velocity_rad_s', vector(
                self.stribeck_velocity_rad_s, 'stribeck_velocity_rad_s', error, joints))
            for joint, (s, v) in enumerate(zip(self.stribeck_nm, self.stribeck_velocity_rad_s)):
                if s > 0.0 and v <= 0.0:
                    raise error(f'stribeck_velocity_rad_s of joint {joint + 1} must be > 0 where '
                                f'its stribeck_nm is (> 0), got {v!r}')
        v_s = self.smoothing_velocity_rad_s
        if isinstance(v_s, bool) or not isinstance(v_s, (int, float)) or not (
                math.isfinite(v_s) and 0.0 <= v_s <= MAX_SMOOTHING_VELOCITY_RAD_S):
            raise error(f'smoothing_velocity_rad_s must be a number in [0, '
                        f'{MAX_SMOOTHING_VELOCITY_RAD_S:g}], got {v_s!r}')
        object.__setattr__(self, 'smoothing_velocity_rad_s', float(v_s))
        object.__setattr__(self, '_arrays', (np.array(self.coulomb_nm),
                                             np.array(self.viscous_nm_s_per_rad)))

    @property
    def has_stribeck(self) -> bool:
        """Return whether any joint has a Stribeck term (S > 0)."""
        return self.stribeck_nm is not None and any(s > 0.0 for s in self.stribeck_nm)

    @property
    def joint_count(self) -> int:
        """Return the number of joints the values are for."""
        return len(self.coulomb_nm)

    def torque(self, v_rad_s: np.ndarray) -> np.ndarray:
        """
        Return the friction torque the model predicts at joint velocities v (smooth sign).

        :param v_rad_s: joint velocities, rad/s (one per joint).
        :return: ``F_c tanh(v / v_s) + B v``, N m (opposes motion as a friction force does
            when subtracted; add it to a command to compensate); with v_s = 0 the sign of v;
            with a Stribeck term F_c becomes ``F_c + S exp(-(v / v_St)^2)``.
        """
        coulomb, viscous = self._arrays
        if self.has_stribeck:
            ratio = np.asarray(v_rad_s) / np.array(self.stribeck_velocity_rad_s)
            coulomb = coulomb + np.array(self.stribeck_nm) * np.exp(-ratio * ratio)
        if self.smoothing_velocity_rad_s == 0.0:
            return coulomb * np.sign(v_rad_s) + viscous * v_rad_s
        return coulomb * np.tanh(v_rad_s / self.smoothing_velocity_rad_s) + viscous * v_rad_s
