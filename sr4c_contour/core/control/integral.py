"""
Integral action in the local frame, with anti-windup: contour (normal plane) and tangent.

Both integrators clamp what they command (``|k_i z| <= limit``) and freeze (skip the
integration) while the torques saturate: conditional integration, so the integral does not
wind up while the actuators cannot follow. The step of each is one compiled kernel
(:mod:`~sr4c_contour.core.control.kernels`), which the local-frame law's step kernel calls too.
"""

import numpy as np

from sr4c_contour.core.control.kernels import contour_integral_step, tangent_integral_step


class ContourIntegrator:
    """
    Integral of the contour error that does not jump when the Frenet normal flips.

    The state z is a *world-frame* vector. Each step adds the contour error vector
    ``Q e dt`` (``Q = I - t t^T``, the part of e orthogonal to the tangent), projects z onto
    the current normal plane (so what was integrated while the tangent pointed elsewhere is not
    fed back along the tangent), and clamps ``|k_i z|`` to the anti-windup bound. The feedback
    is z itself, a world vector.

    Why not integrate eps_b and eps_n: at an inflection point (the lemniscate's crossing) the
    Frenet normal and binormal flip sign. A stored scalar integral of eps_n would then push
    the wrong way and the torque would jump (PAPER-NOTES.md, pitfalls). Q = b b^T + n n^T is
    invariant under (b, n) -> (-b, -n) and t is continuous through the inflection, so z and
    the torque do not see the flip at all, whichever frame tracker is used.

    :param gain_per_s: k_i in 1/s (0 disables the integral: the state stays zero).
    :param limit_m: anti-windup bound on |k_i z| in m.
    """

    def __init__(self, gain_per_s: float, limit_m: float) -> None:
        """Store the gain and bound; the state starts at zero."""
        self.gain_per_s = float(gain_per_s)
        self.limit_m = float(limit_m)
        self._z = np.zeros(3)

    @property
    def state_m_s(self) -> np.ndarray:
        """Return a copy of z, the integrated contour error vector (3,), m s."""
        return self._z.copy()

    def reset(self) -> None:
        """Set the integral to zero."""
        self._z = np.zeros(3)

    def update(self, e: np.ndarray, tangent: np.ndarray, dt_s: float,
               freeze: bool = False) -> np.ndarray:
        """
        Integrate one step and return the integral to feed back.

        :param e: tracking error (3,), world, m.
        :param tangent: unit tangent of the desired path (3,).
        :param dt_s: step, s.
        :param freeze: True to skip the integration (conditional anti-windup while the
            torques saturate); the projection still follows the tangent.
        :return: z (3,), m s, orthogonal to the tangent, with |k_i z| <= limit.
        """
        z = self._z.copy()
        contour_integral_step(z, np.asarray(e, dtype=float), np.asarray(tangent, dtype=float),
                              float(dt_s), bool(freeze), self.gain_per_s, self.limit_m)
        self._z = z
        return z


class TangentIntegrator:
    """
    Integral of the tangential error ``t . e``, fed back along the current tangent.

    The state is a scalar, the integral of the along-path error; the tangent is continuous
    along the path (also through the lemniscate's inflection), so the fed-back vector
    ``z_t t`` does not jump.

    :param gain_per_s: k_i in 1/s (0 disables it: the state stays zero).
    :param limit_m: anti-windup bound on |k_i z_t| in m.
    """

    def __init__(self, gain_per_s: float, limit_m: float) -> None:
        """Store the gain and bound; the state starts at zero."""
        self.gain_per_s = float(gain_per_s)
        self.limit_m = float(limit_m)
        self._z = 0.0

    @property
    def state_m_s(self) -> float:
        """Return z_t, the integrated tangential error, m s."""
        return self._z

    def reset(self) -> None:
        """Set the integral to zero."""
        self._z = 0.0

    def update(self, along_m: float, dt_s: float, freeze: bool = False) -> float:
        """
        Integrate one step and return the integral to feed back.

        :param along_m: tangential error t . e, m.
        :param dt_s: step, s.
        :param freeze: True to skip the integration (torques saturated).
        :return: z_t, m s, with |k_i z_t| <= limit.
        """
        self._z = tangent_integral_step(self._z, float(along_m), float(dt_s), bool(freeze),
                                        self.gain_per_s, self.limit_m)
        return self._z
