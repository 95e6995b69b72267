"""
Tracking error, contour components and contour error estimates (paper Section 2).

Conventions (shared with :mod:`sr4c_contour.core.geometry.local_frame`):

- tracking error e = X - X_d, actual minus desired (Section 3 of the paper; Section 2.1 uses
  X_d - X, which only flips the sign of every component);
- T has rows b, n, t (Eq. 21) and eps = T e = (eps_b, eps_n, eps_t); T is orthonormal, so
  e = T^T eps (Eq. 11 holds for the 3-D frame because T^-1 = T^T);
- the contour error vector is the part of e orthogonal to t, eps_b b + eps_n n, and its length
  hypot(eps_b, eps_n) is the tangent-line estimate of Eq. 7.

Three measures of the contour error, from cheapest to exact:

- :func:`tangent_contour_estimate`, first order: distance from X to the tangent line at D.
  Exact on straight lines; on a curve with curvature kappa its error is O(kappa |e|^2).
- :func:`osculating_circle_estimate`, second order: distance from X to the osculating circle
  at D; exact on circles, error O(|kappa'| |e|^3) in general.
- :func:`true_contour_error`, the distance to the foot point (closest point of the path, found
  by :mod:`sr4c_contour.core.geometry.projection`).
"""

from dataclasses import dataclass
from typing import Optional, Union

import numpy as np

from sr4c_contour.core.errors import GeometryError
from sr4c_contour.core.geometry.curve import ParametricCurve
from sr4c_contour.core.geometry.local_frame import LocalFrame, LocalFrameTracker
from sr4c_contour.core.geometry.projection import FootPoint, FootPointTracker, project_point


class ContourErrorInputError(GeometryError):
    """Bad input to a contour-error computation (shape, finiteness, degenerate tangent)."""


def _vectors(value, name: str) -> np.ndarray:
    """
    Return ``value`` as a finite float array of shape (..., 3).

    :raises ContourErrorInputError: if the last axis is not 3 or an entry is not finite.
    """
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0 or arr.shape[-1] != 3:
        raise ContourErrorInputError(f'{name} must have shape (..., 3), got shape {arr.shape}')
    if not np.all(np.isfinite(arr)):
        raise ContourErrorInputError(f'{name} must be finite, got {arr}')
    return arr


def tracking_error(x_actual, x_desired) -> np.ndarray:
    """
    Return the tracking error e = X - X_d (actual minus desired).

    :param x_actual: actual position(s) X (..., 3), metres.
    :param x_desired: desired position(s) X_d (..., 3), metres.
    :return: e (..., 3), metres.
    :raises ContourErrorInputError: on malformed input.
    """
    return _vectors(x_actual, 'x_actual') - _vectors(x_desired, 'x_desired')


def contour_components(frame: LocalFrame, e) -> np.ndarray:
    """
    Return eps = T e = (eps_b, eps_n, eps_t), the tracking error in the local frame (Eq. 20).

    :param frame: local frame at the desired point.
    :param e: tracking error(s) (..., 3), metres.
    :return: eps (..., 3), metres.
    :raises ContourErrorInputError: on malformed input.
    """
    return frame.to_local(_vectors(e, 'e'))


def contour_error_vector(frame: LocalFrame, e) -> np.ndarray:
    """
    Return the contour error vector eps_b b + eps_n n, the part of e orthogonal to t.

    :param frame: local frame at the desired point.
    :param e: tracking error(s) (..., 3), metres.
    :return: (..., 3), metres, world frame.
    :raises ContourErrorInputError: on malformed input.
    """
    e = _vectors(e, 'e')
    t = frame.tangent
    return e - (e @ t)[..., None] * t


def contour_error_local(eps) -> Union[float, np.ndarray]:
    """
    Return the scalar contour error hypot(eps_b, eps_n) from local components.

    :param eps: (..., 3) components along b, n, t, metres.
    :return: float for a single vector, else an array of shape eps.shape[:-1].
    :raises ContourErrorInputError: on malformed input.
    """
    eps = _vectors(eps, 'eps')
    out = np.hypot(eps[..., 0], eps[..., 1])
    return float(out) if out.ndim == 0 else out


def tangent_contour_estimate(e, tangent) -> float:
    """
    Return the first-order (Eq. 7) estimate: the distance from X to the tangent line at D.

    With t = s / |s| this is |e - (e . t) t| = |e x s| / |s|. The cross-product form is the
    one evaluated: it is the exact line distance of Eq. 1, |(P - P1) x (P2 - P1)| / |P2 - P1|,
    and avoids the cancellation of sqrt(1 - cos^2) in the printed Eq. 7.

    :param e: tracking error (3,), metres.
    :param tangent: tangent direction s (3,), need not be unit (e.g. r' itself).
    :return: distance, metres.
    :raises ContourErrorInputError: on malformed input or a zero tangent.
    """
    e = _vectors(e, 'e')
    s = _vectors(tangent, 'tangent')
    if e.shape != (3,) or s.shape != (3,):
        raise ContourErrorInputError(
            f'e and tangent must have shape (3,), got {e.shape} and {s.shape}')
    s_norm = float(np.linalg.norm(s))
    if not s_norm > 0.0:
        raise ContourErrorInputError(f'tangent must be non-zero, got {tangent}')
    return float(np.linalg.norm(np.cross(e, s)) / s_norm)


def osculating_in_plane_offset(eps, curvature_per_m: float) -> float:
    """
    Return the signed distance, within the osculating plane, from X to the osculating circle.

    In the frame at D the circle has centre (eps_t, eps_n) = (0, 1 / kappa) and radius
    1 / |kappa|. With eps = (eps_b, eps_n, eps_t) the signed in-plane offset is

        delta_n = 1 / kappa - sign(kappa) sqrt(eps_t^2 + (eps_n - 1 / kappa)^2)
                = (2 eps_n - kappa (eps_t^2 + eps_n^2))
                  / (1 + sqrt((kappa eps_t)^2 + (1 - kappa eps_n)^2)),

    positive on the +n side. The second form is the one evaluated: it has no cancellation, its
    denominator is >= 1, and it tends continuously to eps_n (the tangent-line offset) as kappa
    goes to 0 through either sign, so no branch is needed at an inflection.

    :param eps: local components (eps_b, eps_n, eps_t) (3,), metres.
    :param curvature_per_m: signed curvature along n (:attr:`LocalFrame.curvature_per_m`).
    :return: delta_n, metres.
    :raises ContourErrorInputError: on malformed input.
    """
    eps = _vectors(eps, 'eps')
    kappa = float(curvature_per_m)
    if not np.isfinite(kappa):
        raise ContourErrorInputError(f'curvature_per_m must be finite, got {curvature_per_m}')
    eps_n = float(eps[..., 1])
    eps_t = float(eps[..., 2])
    numerator = 2.0 * eps_n - kappa * (eps_t * eps_t + eps_n * eps_n)
    return numerator / (1.0 + float(np.hypot(kappa * eps_t, 1.0 - kappa * eps_n)))


def osculating_circle_estimate(e, frame: LocalFrame) -> float:
    """
    Return the second-order estimate: the distance from X to the osculating circle at D.

    The circle has centre D + n / kappa and radius 1 / |kappa| in the osculating plane (t, n).
    The out-of-plane offset is eps_b and the in-plane offset is delta_n of
    :func:`osculating_in_plane_offset`, so the 3-D distance is exactly hypot(eps_b, delta_n).
    Where the curvature is zero (below the frame's floor the frame reports a tiny or zero
    kappa) the formula reduces continuously to the tangent estimate hypot(eps_b, eps_n): no
    separate fallback branch, so the estimate does not jump at an inflection.

    :param e: tracking error X - X_d (3,), metres.
    :param frame: local frame at D (its signed curvature defines the circle).
    :return: distance, metres.
    :raises ContourErrorInputError: on malformed input.
    """
    eps = contour_components(frame, e)
    if eps.shape != (3,):
        raise ContourErrorInputError(f'e must have shape (3,), got {eps.shape}')
    delta_n = osculating_in_plane_offset(eps, frame.curvature_per_m)
    return float(np.hypot(eps[0], delta_n))


def true_contour_error(tracker_or_curve: Union[FootPointTracker, ParametricCurve], x_actual,
                       u_hint: Optional[float] = None) -> FootPoint:
    """
    Return the foot point of X on the path; its ``distance_m`` is the true contour error.

    :param tracker_or_curve: a :class:`~sr4c_contour.core.geometry.projection.FootPointTracker`
        (continues from its previous foot point, which keeps the branch at the lemniscate's
        crossing), or a :class:`ParametricCurve` (global projection).
    :param x_actual: actual position X (3,), metres.
    :param u_hint: optional parameter guess passed to the projection.
    :return: the FootPoint (u, point_m, distance_m, iterations, converged_by).
    :raises ContourErrorInputError: on malformed input.
    """
    x = _vectors(x_actual, 'x_actual')
    if x.shape != (3,):
        raise ContourErrorInputError(f'x_actual must have shape (3,), got {x.shape}')
    if isinstance(tracker_or_curve, FootPointTracker):
        return tracker_or_curve.update(x, u_hint=u_hint)
    if isinstance(tracker_or_curve, ParametricCurve):
        return project_point(tracker_or_curve, x, u_guess=u_hint)
    raise ContourErrorInputError(
        f'tracker_or_curve must be a FootPointTracker or a ParametricCurve, got '
        f'{type(tracker_or_curve).__name__}')


def _readonly(vec) -> np.ndarray:
    """Return a read-only float copy."""
    out = np.array(vec, dtype=float)
    out.setflags(write=False)
    return out


@dataclass(frozen=True, eq=False)
class ContourErrorSample:
    """
    Tracking and contour error at one instant.

    :param u_desired: parameter of the desired point D.
    :param x_desired_m: desired position X_d (3,).
    :param x_actual_m: actual position X (3,).
    :param e_m: tracking error X - X_d (3,).
    :param eps_m: local components (eps_b, eps_n, eps_t) (3,).
    :param frame: local frame at D.
    :param tangent_estimate_m: first-order estimate hypot(eps_b, eps_n) (Eq. 7).
    :param osculating_estimate_m: second-order estimate (osculating circle).
    :param true_error_m: distance to the foot point, or None when not computed.
    :param foot_u: foot point parameter, or None when not computed.
    """

    u_desired: float
    x_desired_m: np.ndarray
    x_actual_m: np.ndarray
    e_m: np.ndarray
    eps_m: np.ndarray
    frame: LocalFrame
    tangent_estimate_m: float
    osculating_estimate_m: float
    true_error_m: Optional[float] = None
    foot_u: Optional[float] = None

    def __post_init__(self):
        """Make the arrays read-only copies."""
        for name in ('x_desired_m', 'x_actual_m', 'e_m', 'eps_m'):
            object.__setattr__(self, name, _readonly(getattr(self, name)))

    @property
    def tracking_error_m(self) -> float:
        """Return |e|, metres."""
        return float(np.linalg.norm(self.e_m))

    @property
    def contour_vector_m(self) -> np.ndarray:
        """Return the contour error vector eps_b b + eps_n n (3,), world frame."""
        return self.eps_m[0] * self.frame.binormal + self.eps_m[1] * self.frame.normal


def evaluate_contour_error(curve: ParametricCurve, u_desired: float, x_desired, x_actual,
                           frame_tracker: LocalFrameTracker,
                           foot_tracker: Optional[FootPointTracker] = None

                           ) -> ContourErrorSample:
    """
    Evaluate the frame at D = r(u_desired) and every contour error measure for X.

    :param curve: the desired path.
    :param u_desired: parameter of the desired point.
    :param x_desired: desired position X_d (3,); None to use r(u_desired).
    :param x_actual: actual position X (3,), metres.
    :param frame_tracker: tracker giving a continuous frame; updated at u_desired.
    :param foot_tracker: optional foot point tracker; when given the true error is computed.
    :return: the sample.
    :raises ContourErrorInputError: on malformed input.
    :raises sr4c_contour.core.geometry.local_frame.LocalFrameError: if the frame is undefined.
    """
    derivs = np.asarray(curve.derivatives(float(u_desired), 3))
    x_d = derivs[0] if x_desired is None else _vectors(x_desired, 'x_desired')
    x_a = _vectors(x_actual, 'x_actual')
    if x_d.shape != (3,) or x_a.shape != (3,):
        raise ContourErrorInputError(
            f'x_desired and x_actual must have shape (3,), got {x_d.shape} and {x_a.shape}')
    frame = frame_tracker.update(derivs[1], derivs[2], derivs[3])
    e = x_a - x_d
    eps = frame.to_local(e)
    true_error = foot_u = None
    if foot_tracker is not None:
        foot = true_contour_error(foot_tracker, x_a)
        true_error, foot_u = float(foot.distance_m), float(foot.u)
    return ContourErrorSample(
        u_desired=float(u_desired), x_desired_m=x_d, x_actual_m=x_a, e_m=e, eps_m=eps,
        frame=frame, tangent_estimate_m=float(np.hypot(eps[0], eps[1])),
        osculating_estimate_m=float(np.hypot(eps[0], osculating_in_plane_offset(
            eps, frame.curvature_per_m))),
        true_error_m=true_error, foot_u=foot_u)
