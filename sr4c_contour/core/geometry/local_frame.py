"""
The local task frame (t, n, b) at the desired point D of a path (paper Section 2.2): its type.

Conventions used throughout the package:

- The tracking error is e = X - X_d, actual minus desired (the paper's Section 3; Section 2.1
  writes X_d - X). A positive eps_n therefore means the robot is on the +n side of the path.
- T is the 3x3 matrix whose rows are b, n, t (Eq. 21), and eps = T e = (eps_b, eps_n, eps_t).
  T is orthonormal, so e = T^T eps: the paper's Eq. 11 (T^-1 = T^T) holds for the 3-D frame,
  whereas T^T = T holds only for the symmetric planar matrix of Eq. 10. Because the rows are
  ordered (b, n, t), an odd permutation of the right-handed (t, n, b), det T = -1: T is an
  orthogonal change of components, not a rotation. Use the columns (t, n, b) where a proper
  rotation matrix (e.g. a quaternion) is wanted.
- (t, n, b) is right-handed: t x n = b, n = b x t, b = t x n.
- The contour error vector is the part of e orthogonal to t, eps_b b + eps_n n.

How the frame is chosen from the derivatives of the path (tangent fallback at rest points,
plane normal, Frenet binormal with sign continuity) is
:mod:`~sr4c_contour.core.geometry.local_frame_rules`; following a path sample by sample is
:class:`~sr4c_contour.core.geometry.local_frame_tracker.LocalFrameTracker`.
"""

from dataclasses import dataclass, field

import numpy as np

from sr4c_contour.core.errors import GeometryError

#: Binormal sources recorded in :attr:`LocalFrame.source`.
SOURCE_FRENET = 'frenet'
SOURCE_PLANE = 'plane'
SOURCE_PREVIOUS = 'previous'
SOURCE_ARBITRARY = 'arbitrary'

Vec3 = tuple[float, float, float]


class LocalFrameError(GeometryError):
    """Bad input to the local-frame computation."""


class DegenerateTangentError(LocalFrameError):
    """r', r'' and r''' all vanish and there is no previous frame to take the tangent from."""


class PlaneNormalError(LocalFrameError):
    """The plane normal is zero, not finite, or not orthogonal to the path tangent."""


def readonly_vector(vec: np.ndarray) -> np.ndarray:
    """Return a read-only float copy of ``vec``."""
    out = np.array(vec, dtype=float)
    out.setflags(write=False)
    return out


#: The rows of T by field name.
_ROWS = {'binormal': 0, 'normal': 1, 'tangent': 2}


@dataclass(frozen=True, eq=False)
class LocalFrame:
    """
    Orthonormal right-handed local task frame at the desired point.

    :param tangent: unit tangent t (3,).
    :param normal: unit normal n = b x t (3,).
    :param binormal: unit binormal b (3,).
    :param curvature_per_m: signed curvature, component of the curvature vector along n
        (centre of curvature D + n / kappa); 0 when the tangent came from a fallback or
        r' x r'' is at rounding level.
    :param source: where b came from: 'frenet', 'plane', 'previous' or 'arbitrary'.
    :param tangent_order: derivative order the tangent came from (1 regular, 2 or 3 fallback,
        0 when the previous tangent was kept).
    """

    tangent: np.ndarray
    normal: np.ndarray
    binormal: np.ndarray
    curvature_per_m: float
    source: str
    tangent_order: int = 1
    _matrix: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        """Freeze the vectors and build T once."""
        object.__setattr__(self, 'tangent', readonly_vector(self.tangent))
        object.__setattr__(self, 'normal', readonly_vector(self.normal))
        object.__setattr__(self, 'binormal', readonly_vector(self.binormal))
        object.__setattr__(self, 'curvature_per_m', float(self.curvature_per_m))
        object.__setattr__(self, '_matrix',
                           readonly_vector(np.vstack((self.binormal, self.normal, self.tangent))))

    @classmethod
    def from_matrix(cls, matrix: np.ndarray, curvature_per_m: float, source: str,
                    tangent_order: int) -> 'LocalFrame':
        """
        Build a frame from its matrix T, rows b, n, t (unit, orthogonal), without copies.

        The three vectors are the read-only rows of the read-only T (one array, not four),
        taken at their first use: a control step that reads only T (the compiled laws) does
        not pay for them.

        :param matrix: (3, 3) float array, made read-only and kept.
        :param curvature_per_m: signed curvature (a float).
        :param source: binormal source.
        :param tangent_order: derivative order of the tangent.
        :return: the frame.
        """
        matrix.setflags(write=False)
        frame = object.__new__(cls)
        frame.__dict__.update(curvature_per_m=curvature_per_m, source=source,
                              tangent_order=tangent_order, _matrix=matrix)
        return frame

    def __getattr__(self, name: str) -> np.ndarray:
        """Return a row of T that :meth:`from_matrix` left to its first use (then kept)."""
        row = _ROWS.get(name)
        if row is None or '_matrix' not in self.__dict__:
            raise AttributeError(f"'{type(self).__name__}' object has no attribute '{name}'")
        value = self.__dict__[name] = self.__dict__['_matrix'][row]
        return value

    @property
    def matrix(self) -> np.ndarray:
        """
        Return T (Eq. 21), rows b, n, t; world to local.

        :return: read-only array (3, 3).
        """
        return self._matrix

    def to_local(self, e) -> np.ndarray:
        """
        Transform world vectors into the frame: eps = T e = (eps_b, eps_n, eps_t).

        :param e: vector(s) of shape (..., 3), world frame.
        :return: array (..., 3) of components along b, n, t.
        """
        return np.asarray(e, dtype=float) @ self._matrix.T

    def to_world(self, eps) -> np.ndarray:
        """
        Transform local components back into the world frame: e = T^T eps.

        :param eps: components (..., 3) along b, n, t.
        :return: array (..., 3), world frame.
        """
        return np.asarray(eps, dtype=float) @ self._matrix
