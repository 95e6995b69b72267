"""
Iterative learning control over laps of a closed path: a feed-forward learned between laps.

On a closed path driven lap after lap by the same time law, the error a friction or model
error leaves repeats from lap to lap. The learning feed-forward ``l`` is an acceleration in the
local task frame, one value (eps_b, eps_n, eps_t components) per control step of a lap, added
to the controller's task acceleration command as ``T^T l``. Between laps it is updated from the
local tracking error ``eps`` the controller itself measured during the lap (never simulator
truth)::

    l_{j+1} = Q[ l_j - gamma P^-1 eps_j ],   P^-1 eps = eps'' + k_d eps' + k_p eps

``P`` is the nominal error response of the feedback loop to an acceleration
(``eps'' + k_d eps' + k_p eps = d + l`` per local component, with the contour gains on b and
n and the tangent gains on t), so with an exact model and ``Q = 1`` every lap removes the
fraction ``gamma`` of the repeating error. ``Q`` is a zero-phase Butterworth low-pass
(``scipy.signal.butter`` run forwards and backwards, ``filtfilt``): it keeps what the model
cannot follow (the loop's delays, noise above the cut-off) from building up over laps. The
lap is periodic (the path is closed and every lap starts where the last one ended), so the
filter and the derivatives wrap around the lap instead of padding with invented data.

Per frequency w the learning converges with the factor ``lambda(w) = Q(w) (1 - gamma H(w))``,
``H = P_model^-1 P_true`` (the derivatives taken as circular central differences, whose
responses are ``i sin(w h) / h`` and ``(2 cos(w h) - 2) / h^2``); :func:`convergence_factor`
computes it, and the test drives a known linear plant and compares lap to lap.
"""

from dataclasses import dataclass
import math

import numpy as np
from sr4c_contour.core.errors import ControlError

LEARNING_GAIN_RANGE = (0.0, 1.5)
CUTOFF_RANGE_HZ = (0.1, 500.0)
FILTER_ORDER_RANGE = (1, 8)
#: The wrap-around padding of the zero-phase filter, in time constants 1 / (2 pi f_c): the
#: Butterworth impulse response has decayed below 1e-6 of its peak after ~20 of them.
PAD_TIME_CONSTANTS = 25.0


class LearningError(ControlError):
    """Bad learning gains, a lap record of the wrong shape, or a sample outside the lap."""


def _check(name: str, value: float, low: float, high: float, unit: str = '') -> float:
    suffix = f' {unit}' if unit else ''
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(
            value) or not low <= value <= high:
        raise LearningError(f'{name} must be a number in [{low:g}, {high:g}]{suffix}, '
                            f'got {value!r}')
    return float(value)


@dataclass(frozen=True)
class LearningGains:
    """
    Gains of the lap-to-lap learning.

    :param learning_gain: gamma, the fraction of the repeating error removed per lap with an
        exact model, 0..1.5 (0 = learning off); default 0.5.
    :param cutoff_hz: cut-off of the zero-phase Q-filter (-6 dB, as the forward-backward pass
        squares the Butterworth magnitude), 0.1..500 Hz and below the Nyquist frequency of the
        control rate; default 20.
    :param filter_order: order of the Butterworth filter run each way, 1..8; default 2.
    """

    learning_gain: float = 0.5
    cutoff_hz: float = 20.0
    filter_order: int = 2

    def __post_init__(self) -> None:
        """Check every gain against its range."""
        _check('learning_gain', self.learning_gain, *LEARNING_GAIN_RANGE)
        _check('cutoff_hz', self.cutoff_hz, *CUTOFF_RANGE_HZ, 'Hz')
        order = self.filter_order
        if isinstance(order, bool) or not isinstance(order, int) or not (
                FILTER_ORDER_RANGE[0] <= order <= FILTER_ORDER_RANGE[1]):
            raise LearningError(f'filter_order must be an integer in {FILTER_ORDER_RANGE[0]}..'
                                f'{FILTER_ORDER_RANGE[1]}, got {order!r}')


@dataclass(frozen=True)
class LoopModel:
    """
    The nominal error dynamics per local component: eps'' + k_d eps' + k_p eps = input.

    :param kp_per_s2: k_p of the (b, n, t) components, 1/s^2.
    :param kd_per_s: k_d of the (b, n, t) components, 1/s.
    """

    kp_per_s2: tuple[float, float, float]
    kd_per_s: tuple[float, float, float]

    def __post_init__(self) -> None:
        """Check that there are three finite non-negative gains of each kind."""
        for name in ('kp_per_s2', 'kd_per_s'):
            values = getattr(self, name)
            if np.shape(values) != (3,):
                raise LearningError(f'{name} must have 3 entries (b, n, t), got {values!r}')
            checked = tuple(_check(f'{name}[{i}]', v, 0.0, 1e9) for i, v in enumerate(values))
            object.__setattr__(self, name, checked)

    @classmethod
    def from_bandwidths(cls, contour_bandwidth_hz: float, tangent_bandwidth_hz: float,
                        damping_ratio: float) -> 'LoopModel':
        """
        Return the model of the local-frame loop: k_p = w^2, k_d = 2 zeta w per component.

        :param contour_bandwidth_hz: bandwidth of the b and n loops, Hz.
        :param tangent_bandwidth_hz: bandwidth of the t loop, Hz.
        :param damping_ratio: of all three loops.
        :return: the model.
        """
        w_c = 2.0 * math.pi * contour_bandwidth_hz
        w_t = 2.0 * math.pi * tangent_bandwidth_hz
        return cls((w_c ** 2, w_c ** 2, w_t ** 2), (2.0 * damping_ratio * w_c,
                                                    2.0 * damping_ratio * w_c,
                                                    2.0 * damping_ratio * w_t))


def scipy_signal():
    """
    Return ``scipy.signal``, imported at the first call rather than with this module.

    Every node imports this module (the run schema names the learning gains), but only a
    learning run filters; importing ``scipy.signal`` was more than half of each node's
    import time (``python -X importtime -c 'import sr4c_contour.nodes.controller'``). A
    learning feed-forward calls this when it is made
    (:class:`~sr4c_contour.core.control.lap_feedforward.LapFeedforward`), so the import does
    not land in the control step that ends its first lap.

    :return: the module.
    """
    from scipy import signal
    return signal


def q_filter_coefficients(gains: LearningGains, period_s: float
                          ) -> tuple[np.ndarray, np.ndarray]:
    """
    Return the Butterworth coefficients (b, a) of the Q-filter.

    :param gains: the learning gains (cut-off and order).
    :param period_s: control period, s.
    :return: (b, a) for ``filtfilt``.
    :raises LearningError: when the cut-off is not below the Nyquist frequency.
    """
    nyquist_hz = 0.5 / period_s
    if not gains.cutoff_hz < nyquist_hz:
        raise LearningError(f'cutoff_hz = {gains.cutoff_hz!r} Hz must be below the Nyquist '
                            f'frequency {nyquist_hz:g} Hz of the control period {period_s!r} s')
    return scipy_signal().butter(gains.filter_order, gains.cutoff_hz / nyquist_hz)


def q_filter(values: np.ndarray, period_s: float, gains: LearningGains) -> np.ndarray:
    """
    Apply the zero-phase Q-filter to one lap, treated as one period of a periodic signal.

    :param values: (n, ...) samples of one lap, along axis 0.
    :param period_s: sample period, s.
    :param gains: cut-off and order.
    :return: the filtered samples, same shape.
    :raises LearningError: for a cut-off at or above the Nyquist frequency.
    """
    b, a = q_filter_coefficients(gains, period_s)
    n = values.shape[0]
    pad = int(math.ceil(PAD_TIME_CONSTANTS / (2.0 * math.pi * gains.cutoff_hz * period_s)))
    index = np.arange(-pad, n + pad)
    padded = np.take(values, index, axis=0, mode='wrap')
    return scipy_signal().filtfilt(b, a, padded, axis=0, padtype=None)[pad:pad + n]


def inverse_model(eps: np.ndarray, period_s: float, model: LoopModel) -> np.ndarray:
    """
    Return eps'' + k_d eps' + k_p eps of one periodic lap, by circular central differences.

    :param eps: (n, 3) local components of one lap.
    :param period_s: sample period h, s.
    :param model: the loop gains.
    :return: (n, 3), m/s^2.
    """
    ahead, behind = np.roll(eps, -1, axis=0), np.roll(eps, 1, axis=0)
    first = (ahead - behind) / (2.0 * period_s)
    second = (ahead - 2.0 * eps + behind) / period_s ** 2
    return second + np.asarray(model.kd_per_s) * first + np.asarray(model.kp_per_s2) * eps


def learning_update(learned: np.ndarray, eps: np.ndarray, period_s: float,
                    gains: LearningGains, model: LoopModel) -> np.ndarray:
    """
    Return the feed-forward of the next lap: Q[l - gamma P^-1 eps].

    The error is filtered before it is differentiated (Q and P^-1 are linear and
    time-invariant on the periodic lap, so the order does not change the result but keeps the
    amplified measurement noise out of the sum).

    :param learned: (n, 3) feed-forward applied in the lap, m/s^2.
    :param eps: (n, 3) local error measured in the lap, m.
    :param period_s: control period, s.
    :param gains: the learning gains.
    :param model: the loop model.
    :return: (n, 3) feed-forward for the next lap, m/s^2.
    :raises LearningError: on mismatched shapes.
    """
    learned, eps = np.asarray(learned, dtype=float), np.asarray(eps, dtype=float)
    if learned.shape != eps.shape or eps.ndim != 2 or eps.shape[1] != 3:
        raise LearningError(f'learned and eps must both have shape (n, 3), got '
                            f'{learned.shape} and {eps.shape}')
    correction = inverse_model(q_filter(eps, period_s, gains), period_s, model)
    return q_filter(learned, period_s, gains) - gains.learning_gain * correction


def q_filter_response(frequency_hz: 'float | np.ndarray', period_s: float,
                      gains: LearningGains) -> np.ndarray:
    """
    Return the (real, zero-phase) frequency response of the Q-filter, |B/A|^2.

    :param frequency_hz: frequency or frequencies, Hz.
    :param period_s: sample period, s.
    :param gains: cut-off and order.
    :return: the response, shape of frequency_hz.
    """
    b, a = q_filter_coefficients(gains, period_s)
    _, h = scipy_signal().freqz(b, a, worN=np.atleast_1d(frequency_hz), fs=1.0 / period_s)
    return np.reshape(np.abs(h) ** 2, np.shape(frequency_hz))


def inverse_model_response(frequency_hz: 'float | np.ndarray', period_s: float,
                           model: LoopModel) -> np.ndarray:
    """
    Return the response of :func:`inverse_model` per component, (..., 3) complex.

    :param frequency_hz: frequency or frequencies, Hz.
    :param period_s: sample period h, s.
    :param model: the loop gains.
    :return: ``(2 cos(w h) - 2) / h^2 + k_d i sin(w h) / h + k_p``.
    """
    wh = 2.0 * math.pi * np.asarray(frequency_hz, dtype=float)[..., None] * period_s
    return ((2.0 * np.cos(wh) - 2.0) / period_s ** 2
            + np.asarray(model.kd_per_s) * 1j * np.sin(wh) / period_s
            + np.asarray(model.kp_per_s2))


def convergence_factor(frequency_hz: 'float | np.ndarray', period_s: float,
                       gains: LearningGains, model: LoopModel,
                       plant_response: np.ndarray) -> np.ndarray:
    """
    Return lambda = Q (1 - gamma P_model^-1 P_true), the lap-to-lap factor per frequency.

    :param frequency_hz: frequency or frequencies, Hz.
    :param period_s: sample period, s.
    :param gains: the learning gains.
    :param model: the loop model the learning inverts.
    :param plant_response: the true response from feed-forward to error at those frequencies,
        (..., 3) complex (one per local component).
    :return: (..., 3) complex factors; the learning converges where |lambda| < 1.
    """
    q = q_filter_response(frequency_hz, period_s, gains)[..., None]
    h = inverse_model_response(frequency_hz, period_s, model) * plant_response
    return q * (1.0 - gains.learning_gain * h)
