"""
Corners of a path of lines and arcs: found, and either kept or rounded within a tolerance.

A joint of two pieces is a corner when their tangents differ by more than a tangent tolerance
(the rounding of a program's coordinates leaves kinks of a few hundredths of a degree at
joints meant to be tangent; those are joined as they are). A corner is

- kept when the corner tolerance is 0: the path has a tangent discontinuity there and the
  time law must stop on it (:class:`~sr4c_contour.core.geometry.block_feed_law.FeedBlock`
  ``stop``); the local frame then switches from the incoming to the outgoing tangent at the
  knot while the path is at rest, and the foot point of a point beyond the corner is the
  corner itself (tested);
- rounded otherwise: both pieces are cut back by the same arc length d and joined by one
  rational quadratic conic tangent to both at the cut points (its middle control point where
  the two tangents meet, its weight cos(beta / 2) for a turn beta: a circular arc between two
  lines). The path stays G1 (tangent-continuous); its curvature jumps at the blend's ends, as it
  does where a programmed line meets an arc. d is the largest cut (at most 40 % of each
  neighbour, so two corners of one piece never overlap) for which the blend passes within
  the tolerance of the corner point and stays within it of the original pieces. Between two
  lines that is the closed form d = tol sin(beta / 2) / (1 - cos(beta / 2)) (the test's
  oracle); with arcs, a bisection on d.

A corner is kept even with a tolerance when it turns by more than
:data:`MAX_BLEND_TURN_RAD` (a near reversal: the blend would be a hairpin) or when its two
tangent lines do not meet (a corner out of the pieces' common plane): the report says which
and why.
"""

from dataclasses import dataclass
import math

import numpy as np

from sr4c_contour.core.geometry.path_primitives import Arc, BezierPiece, Conic, Line

#: Sharper corners than this turn are kept even with a tolerance.
MAX_BLEND_TURN_RAD = math.radians(170.0)
#: Largest share of a neighbour's length one blend may cut.
MAX_CUT_FRACTION = 0.4
_SAMPLES = np.linspace(0.0, 1.0, 257)
_BISECTIONS = 60


@dataclass(frozen=True, eq=False)
class Corner:
    """
    A corner of the path: where, how sharp, and what became of it.

    :param index: the joint between piece ``index`` and ``index + 1``.
    :param point_m: the corner point, m.
    :param turn_rad: the angle between the incoming and the outgoing tangent.
    :param kept: whether the path keeps the corner (and stops there).
    :param reason: why it was kept ('' when rounded).
    :param cut_m: the arc length cut from each neighbour (0 when kept).
    :param deviation_m: how far the blend passes from the corner point (0 when kept).
    """

    index: int
    point_m: np.ndarray
    turn_rad: float
    kept: bool
    reason: str = ''
    cut_m: float = 0.0
    deviation_m: float = 0.0


def turn_angle(incoming: np.ndarray, outgoing: np.ndarray) -> float:
    """
    Return the angle between two unit tangents (0: straight on, pi: a reversal).

    :param incoming: unit tangent at the end of the first piece.
    :param outgoing: unit tangent at the start of the next.
    :return: the angle, rad, computed as atan2(|a x b|, a . b) (accurate at small angles).
    """
    return math.atan2(float(np.linalg.norm(np.cross(incoming, outgoing))),
                      float(incoming @ outgoing))


def _blend_piece(incoming: 'Line | Arc', outgoing: 'Line | Arc',
                 cut_m: float) -> 'BezierPiece | None':
    """
    Return the conic that joins the two pieces cut back by cut_m, or None if none exists.

    :param incoming: the piece that ends at the corner.
    :param outgoing: the piece that starts there.
    :param cut_m: arc length cut from each, m.
    :return: the piece, or None when the tangent lines at the cut points do not meet ahead
        of both points (a corner out of plane, or a cut too long for the geometry).
    """
    s_in = incoming.length_m - cut_m
    p0, t0 = incoming.point_at(s_in), incoming.tangent_at(s_in)
    p2, t2 = outgoing.point_at(cut_m), outgoing.tangent_at(cut_m)
    # p0 + a t0 = p2 - b t2, in least squares: the two tangent lines' nearest points.
    (a, b), *_ = np.linalg.lstsq(np.column_stack((t0, t2)), p2 - p0, rcond=None)
    near_0, near_2 = p0 + a * t0, p2 - b * t2
    if not (a > 0.0 and b > 0.0) or np.linalg.norm(near_0 - near_2) > 1e-9 * cut_m:
        return None
    beta = turn_angle(t0, t2)
    return BezierPiece(p0, 0.5 * (near_0 + near_2), p2, math.cos(0.5 * beta))


def _deviation(piece: BezierPiece, incoming: 'Line | Arc', outgoing: 'Line | Arc',
               corner_m: np.ndarray) -> float:
    """
    Return how far a blend strays: from the corner point, and from the original pieces.

    :param piece: the blend.
    :param incoming: the original incoming piece.
    :param outgoing: the original outgoing piece.
    :param corner_m: the corner point.
    :return: max(nearest distance of the blend to the corner, largest distance of a blend
        point to the original pieces), over 257 samples of the blend, m.
    """
    points = piece.points(_SAMPLES)
    to_corner = float(np.min(np.linalg.norm(points - corner_m, axis=1)))
    to_path = float(np.max(np.minimum(incoming.distance_to(points),
                                      outgoing.distance_to(points))))
    return max(to_corner, to_path)


def round_corner(index: int, incoming: 'Line | Arc', outgoing: 'Line | Arc',
                 tolerance_m: float, max_cut_in_m: float,
                 max_cut_out_m: float) -> 'tuple[Corner, Conic | None]':
    """
    Round one corner within the tolerance, or say why it is kept.

    :param index: the joint's index (piece ``index`` ends at the corner).
    :param incoming: the piece that ends at the corner.
    :param outgoing: the piece that starts there.
    :param tolerance_m: how far the blend may pass from the corner, m (> 0).
    :param max_cut_in_m: the longest cut the incoming piece allows, m.
    :param max_cut_out_m: the longest cut the outgoing piece allows, m.
    :return: (the corner, the blend or None when the corner is kept).
    """
    corner_m = outgoing.start
    turn = turn_angle(incoming.tangent_at(incoming.length_m), outgoing.tangent_at(0.0))
    if turn > MAX_BLEND_TURN_RAD:
        return Corner(index, corner_m, turn, True,
                      f'turns by {math.degrees(turn):.4g} deg, more than '
                      f'{math.degrees(MAX_BLEND_TURN_RAD):.4g}'), None

    def fits(cut_m: float) -> bool:
        piece = _blend_piece(incoming, outgoing, cut_m)
        return piece is not None and _deviation(piece, incoming, outgoing,
                                                corner_m) <= tolerance_m

    high = min(max_cut_in_m, max_cut_out_m, MAX_CUT_FRACTION * incoming.length_m,
               MAX_CUT_FRACTION * outgoing.length_m)
    if fits(high):
        cut = high
    else:
        low = 0.0
        for _ in range(_BISECTIONS):
            middle = 0.5 * (low + high)
            if fits(middle):
                low = middle
            else:
                high = middle
        cut = low
    piece = _blend_piece(incoming, outgoing, cut) if cut > 0.0 else None
    if piece is None:
        return Corner(index, corner_m, turn, True,
                      'its tangent lines do not meet: the neighbours do not lie in one plane '
                      'at the corner'), None
    deviation = _deviation(piece, incoming, outgoing, corner_m)
    return Corner(index, corner_m, turn, False, '', cut, deviation), Conic(piece)
