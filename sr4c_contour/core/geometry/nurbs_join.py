"""
Rational quadratic Bezier pieces joined end to end into one NURBS curve of degree 2.

Consecutive pieces share their end control point; each joint is a knot of multiplicity 2 (the
degree), so the curve passes through it and is C0 in its parameter there: that is what a joint
of different rational pieces needs (a circular arc and a line, or two arcs of different
radii, do not agree in their homogeneous derivatives). Geometric continuity is the pieces'
business: a tangent joint stays G1 whatever the knots. The knots are the cumulative piece
lengths divided by the total, on [0, 1], so the parametric speed stays close to the path
length everywhere (within the factor of about 2 a rational quarter circle has).
"""

from typing import Sequence

import numpy as np

from sr4c_contour.core.geometry.nurbs import NurbsCurve
from sr4c_contour.core.geometry.path_primitives import BezierPiece, PrimitiveError

#: Largest gap between one piece's end and the next piece's start that counts as a joint, m.
JOINT_TOLERANCE_M = 1e-12


def join_pieces(pieces: Sequence[BezierPiece]) -> 'tuple[NurbsCurve, np.ndarray]':
    """
    Join rational quadratic pieces into one clamped NURBS of degree 2 on u in [0, 1].

    :param pieces: the pieces in order, each starting where the previous one ends.
    :return: (the curve, the parameter of each piece's end: (len(pieces),), the last 1.0).
    :raises PrimitiveError: for no pieces, a gap between pieces or a piece of zero length.
    """
    if not pieces:
        raise PrimitiveError('a path needs at least one piece')
    lengths = np.array([piece.length_m for piece in pieces])
    if not np.all(lengths > 0.0):
        index = int(np.argmin(lengths > 0.0))
        raise PrimitiveError(f'piece {index} has zero length')
    points, weights = [pieces[0].p0], [1.0]
    for index, piece in enumerate(pieces):
        if index and np.linalg.norm(piece.p0 - pieces[index - 1].p2) > JOINT_TOLERANCE_M:
            raise PrimitiveError(
                f'piece {index} starts at {piece.p0} but piece {index - 1} ends at '
                f'{pieces[index - 1].p2}')
        points += [piece.p1, piece.p2]
        weights += [piece.w, 1.0]
    ends = np.cumsum(lengths) / lengths.sum()
    ends[-1] = 1.0
    knots = np.concatenate(([0.0, 0.0, 0.0], np.repeat(ends[:-1], 2), [1.0, 1.0, 1.0]))
    return NurbsCurve(2, knots, np.array(points), np.array(weights)), ends
