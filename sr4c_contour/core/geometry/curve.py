"""The parametric-curve protocol shared by NURBS and the quintic comparison paths."""

from typing import Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class ParametricCurve(Protocol):
    """
    A regular-enough 3-D curve r(u) on [u_start, u_end], positions in metres.

    Every path of the package (NURBS, quintic spline, rest-to-rest quintic segments) implements
    this, so that time laws, projection and contour error work on any of them.
    """

    @property
    def u_start(self) -> float:
        """First parameter value."""

    @property
    def u_end(self) -> float:
        """Last parameter value."""

    @property
    def is_closed(self) -> bool:
        """Tell whether r(u_start) == r(u_end): projection then wraps around."""

    def derivatives(self, u: 'float | np.ndarray', max_order: int = 2) -> np.ndarray:
        """
        Evaluate r and its derivatives with respect to u.

        :param u: parameter value(s), clipped to [u_start, u_end].
        :param max_order: highest derivative wanted (0..3).
        :return: array of shape (max_order + 1, *np.shape(u), 3); index k is d^k r / du^k.
        """


class UnitParameterDomain:
    """The parameter domain u in [0, 1] of the exact lemniscate and the quintic paths."""

    @property
    def u_start(self) -> float:
        """First parameter value."""
        return 0.0

    @property
    def u_end(self) -> float:
        """Last parameter value."""
        return 1.0
