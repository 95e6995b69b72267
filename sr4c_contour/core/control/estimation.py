"""
Joint velocity from measured (quantised, noisy) joint positions.

Choice: a backward difference followed by a first-order low-pass,

    d_k = (q_k - q_{k-1}) / dt,        v_k = a v_{k-1} + (1 - a) d_k,   a = exp(-2 pi f_c dt),

that is ``H(z) = (1 - a) (1 - z^-1) / (dt (1 - a z^-1))`` from position to velocity. Why this
one rather than a second-order tracking observer (alpha-beta filter): the tracking observer's
velocity output is itself a second-order low-pass of the true velocity,
``k2 / (s^2 + k1 s + k2)``, whose DC delay ``k1 / k2`` (``2 / omega_n`` when critically
damped) is twice that of a first-order filter with ``omega_c = omega_n``; it is lag-free only
in position, which the controllers take from the encoders anyway. The observer does roll off
noise faster (-40 rather than -20 dB/decade on the velocity), the better trade where encoder
noise dominates; with the 17-bit motor encoders of the realistic plant the velocity noise is
only ~1e-3 rad/s at 1 kHz, so delay matters more. The first-order filter has one parameter,
no overshoot, a closed-form response and a bounded noise gain on quantisation.

Group delay (low frequency): ``dt / 2`` from the backward difference plus ``a dt / (1 - a)``
from the low-pass. With ``x = 2 pi f_c dt``, ``a / (1 - a) = 1/x - 1/2 + x/12 - ...``, so the
total is ``1 / (2 pi f_c) + x dt / 12 + ...``: the matched pole absorbs the half sample of the
difference. E.g. 0.90 ms at 1 kHz with f_c = 200 Hz, 8.0 ms with f_c = 20 Hz. A velocity ramp
(constant acceleration ``alpha``) is estimated ``alpha * group_delay`` low, and the half
sample of lag of a plain difference (``f_c = inf``) remains.

Quantisation noise (position reading error ``e_k`` within ``+-s/2`` of a step ``s``): the
impulse response from ``e`` to ``v`` is ``g_0 = (1 - a) / dt``,
``g_k = -(1 - a)^2 a^(k-1) / dt``; its absolute sum ``2 (1 - a) / dt`` bounds the velocity
error by ``s (1 - a) / dt`` always, and when ``e`` is white and uniform its RMS is
``(s / sqrt 12) ((1 - a) / dt) sqrt(2 / (1 + a))``.
"""

import math

import numpy as np

from sr4c_contour.core.errors import ControlError
from sr4c_contour.core.jit import kernel


class EstimatorError(ControlError):
    """A velocity estimator parameter or input is invalid."""


@kernel
def filtered_difference(q, q_previous, v, pole, dt_s):
    """
    Take one sample: ``v = a v + (1 - a) (q - q_previous) / dt``, then ``q_previous = q``.

    Nothing is written unless every entry of q is finite.

    :param q: the new position sample (n,).
    :param q_previous: the previous sample (n,), overwritten by q.
    :param v: the velocity estimate (n,), updated in place.
    :param pole: the filter pole a.
    :param dt_s: the sample period, s.
    :return: whether q was finite (and the sample taken).
    """
    for i in range(q.shape[0]):
        if not math.isfinite(q[i]):
            return False
    for i in range(q.shape[0]):
        difference = (q[i] - q_previous[i]) / dt_s
        v[i] = pole * v[i] + (1.0 - pole) * difference
        q_previous[i] = q[i]
    return True


class VelocityEstimator:
    """Backward-difference velocity with a first-order low-pass, one channel per joint."""

    def __init__(self, dt_s: float, cutoff_hz: float, size: int = 6,
                 q0: np.ndarray | None = None) -> None:
        """
        Create the estimator.

        :param dt_s: sample period of the positions, > 0.
        :param cutoff_hz: low-pass cut-off, > 0; ``math.inf`` gives the plain backward
            difference. The pole is matched, ``a = exp(-2 pi f_c dt)``, so any positive value
            is valid (far above ``1 / (2 dt)`` the filter tends to the plain difference).
        :param size: number of joints.
        :param q0: first position; if ``None`` the first :meth:`update` initialises it.
        :raises EstimatorError: on a non-positive period, cut-off or size.
        """
        if not (isinstance(dt_s, (int, float)) and math.isfinite(dt_s) and dt_s > 0.0):
            raise EstimatorError(f'dt_s must be a positive finite period, got {dt_s!r}')
        if not (isinstance(cutoff_hz, (int, float)) and cutoff_hz > 0.0):
            raise EstimatorError(f'cutoff_hz must be > 0 (math.inf: no filter), '
                                 f'got {cutoff_hz!r}')
        if not (isinstance(size, int) and size >= 1):
            raise EstimatorError(f'size must be a positive integer, got {size!r}')
        self.dt_s = float(dt_s)
        self.cutoff_hz = float(cutoff_hz)
        self.size = size
        self.pole = math.exp(-2.0 * math.pi * self.cutoff_hz * self.dt_s)
        self._q_previous: np.ndarray | None = None
        self._v = np.zeros(size)
        if q0 is not None:
            self.reset(q0)

    @property
    def group_delay_s(self) -> float:
        """
        Return the low-frequency group delay of the estimate.

        :return: ``dt / 2 + a dt / (1 - a)`` in s.
        """
        return self.dt_s * (0.5 + self.pole / (1.0 - self.pole))

    @property
    def velocity(self) -> np.ndarray:
        """Return the current estimate (a copy)."""
        return self._v.copy()

    def frequency_response(self, frequency_hz: float) -> complex:
        """
        Return the ratio of estimated to true velocity for a sinusoid, in steady state.

        The true velocity of ``sin(omega t)`` is ``omega cos(omega t)``; the estimate is this
        ratio times it (amplitude ``abs``, phase ``angle``, negative = lag).

        :param frequency_hz: frequency of the position sinusoid, > 0.
        :return: complex gain ``H(e^{j omega dt}) / (j omega)``.
        """
        omega = 2.0 * math.pi * frequency_hz
        z_inverse = np.exp(-1j * omega * self.dt_s)
        a = self.pole
        h = (1.0 - a) * (1.0 - z_inverse) / (self.dt_s * (1.0 - a * z_inverse))
        return complex(h / (1j * omega))

    def quantisation_noise_bound(self, step_rad: float) -> tuple[float, float]:
        """
        Return the worst-case and white-noise RMS velocity error for a quantisation step.

        :param step_rad: position quantisation step.
        :return: (bound ``s (1 - a) / dt``, RMS ``s / sqrt(12) (1 - a) / dt sqrt(2/(1+a))``).
        """
        gain = (1.0 - self.pole) / self.dt_s
        return (step_rad * gain,
                step_rad / math.sqrt(12.0) * gain * math.sqrt(2.0 / (1.0 + self.pole)))

    def reset(self, q: np.ndarray, v: np.ndarray | None = None) -> None:
        """
        Restart from a known position and velocity.

        :param q: current measured position (size,).
        :param v: current velocity (size,), default zero.
        :raises EstimatorError: on a wrong shape or non-finite entries.
        """
        self._q_previous = self._checked('q', q)
        self._v = np.zeros(self.size) if v is None else self._checked('v', v)

    def update(self, q_measured: np.ndarray) -> np.ndarray:
        """
        Take the next position sample and return the velocity estimate.

        The first sample after construction without ``q0`` only initialises the state and
        returns the current estimate (zero).

        :param q_measured: measured position (size,), one sample period after the last.
        :return: velocity estimate (size,) in rad/s (a copy).
        :raises EstimatorError: on a wrong shape or non-finite entries.
        """
        if self._q_previous is None:
            self._q_previous = self._checked('q_measured', q_measured)
            return self._v.copy()
        q = np.asarray(q_measured, dtype=float)
        if q.shape != (self.size,):
            self._checked('q_measured', q)  # raises, naming the shape
        if not filtered_difference(q, self._q_previous, self._v, self.pole, self.dt_s):
            self._checked('q_measured', q)  # raises, naming the entries
        return self._v.copy()

    def _checked(self, name: str, value: np.ndarray) -> np.ndarray:
        array = np.array(value, dtype=float)
        if array.shape != (self.size,):
            raise EstimatorError(f'{name} must have shape ({self.size},), got {array.shape}')
        # math.isfinite on the floats: a third of the cost of np.all(np.isfinite()) here.
        if not all(map(math.isfinite, array.tolist())):
            raise EstimatorError(f'{name} has non-finite entries: {array.tolist()}')
        return array
