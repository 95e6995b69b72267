"""
A G-code program as one NURBS path with a feed per block: ``path.type: gcode``.

:func:`gcode_path` reads the program (:mod:`~sr4c_contour.core.geometry.gcode_words`,
:mod:`~sr4c_contour.core.geometry.gcode_program`), keeps or rounds its corners
(:mod:`~sr4c_contour.core.geometry.corner_blend`), writes lines and arcs as exact rational
quadratic pieces (:mod:`~sr4c_contour.core.geometry.path_primitives`) and joins them into one
NURBS of degree 2 (:mod:`~sr4c_contour.core.geometry.nurbs_join`), in the program's frame
(metres; place it with :mod:`~sr4c_contour.core.geometry.placement`).

The feed blocks (:class:`~sr4c_contour.core.geometry.block_feed_law.FeedBlock`) carry each
move's F; a corner blend runs at the lower feed of its two neighbours; every curved piece is
held to ``v <= sqrt(normal_accel / curvature)`` (a blend of a 20 um tolerance round a right
angle has a radius of 48 um: at 50 mm/s its centripetal acceleration would be 52 m/s^2); the
motion stops at every corner that is kept. Consecutive pieces of one feed are one block.

Why the default cap is 0.1 m/s^2: the curvature of a G1 path jumps where a line meets an arc
or a blend, so the centripetal acceleration v^2 kappa steps there, and the controller follows
a step of acceleration with a transient. Measured on the SR4C with the compensated controller
(``bench/placed_paths_offline.py``, a 160 mm x 100 mm outline with four right-angle corners
rounded within 20 um): cap 0.5 m/s^2, contour error 13.1 um max; 0.1 m/s^2, 7.8 um. The arcs of
``config/pocket_outline.nc`` stay below it at their programmed feeds.

The seam of a closed program (its end on its start) is not rounded: the path starts and ends
at rest there.
"""

from dataclasses import dataclass, field
import math
import os

import numpy as np

from sr4c_contour.core.geometry.block_feed_law import FeedBlock
from sr4c_contour.core.geometry.corner_blend import Corner, round_corner, turn_angle
from sr4c_contour.core.geometry.gcode_program import Move, read_program
from sr4c_contour.core.geometry.gcode_words import GcodeError, split_words
from sr4c_contour.core.geometry.nurbs import NurbsCurve
from sr4c_contour.core.geometry.nurbs_join import join_pieces
from sr4c_contour.core.geometry.path_primitives import Arc, curvature_per_m, Line, Primitive


@dataclass(frozen=True)
class GcodeOptions:
    """
    How a program becomes a path.

    :param corner_tolerance_m: how far a rounded corner may pass from the programmed corner,
        m; 0 keeps every corner sharp (and the motion stops there).
    :param tangent_tolerance_rad: joints whose tangents differ by at most this are joined as
        they are, not treated as corners.
    :param arc_tolerance_m: largest difference of an arc's radius at its two ends, m.
    :param normal_accel_m_s2: bound on v^2 kappa that caps the feed of curved pieces, m/s^2.
    :raises GcodeError: for a negative or non-finite value (line 0, column 0).
    """

    corner_tolerance_m: float = 20e-6
    tangent_tolerance_rad: float = math.radians(0.05)
    arc_tolerance_m: float = 5e-6
    normal_accel_m_s2: float = 0.1

    def __post_init__(self) -> None:
        """Check the options."""
        for name in ('corner_tolerance_m', 'tangent_tolerance_rad', 'arc_tolerance_m'):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
                    math.isfinite(value) and value >= 0.0):
                raise GcodeError(f'GcodeOptions.{name} must be a finite number >= 0, got '
                                 f'{value!r}', '<options>', 0, 0)
        value = self.normal_accel_m_s2
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
                math.isfinite(value) and value > 0.0):
            raise GcodeError(f'GcodeOptions.normal_accel_m_s2 must be a finite number > 0, '
                             f'got {value!r}', '<options>', 0, 0)


@dataclass(frozen=True, eq=False)
class GcodeReport:
    """
    What a program became.

    :param source: the program's name.
    :param units: the units it was written in ('mm' or 'inch').
    :param lines: number of G1 moves.
    :param arcs: number of G2/G3 moves.
    :param corners: every corner, kept or rounded.
    :param ignored: words accepted and ignored, and dropped moves ('line N: ...').
    :param max_arc_center_shift_m: largest move of an arc centre onto its chord's bisector.
    :param length_m: length of the path, m (after rounding).
    :param start_m: the path's start in the program frame, m.
    """

    source: str
    units: str
    lines: int
    arcs: int
    corners: 'tuple[Corner, ...]'
    ignored: 'tuple[str, ...]' = field(default=())
    max_arc_center_shift_m: float = 0.0
    length_m: float = 0.0
    start_m: 'np.ndarray | None' = None

    @property
    def rounded_corners(self) -> int:
        """Return how many corners were rounded."""
        return sum(not corner.kept for corner in self.corners)

    @property
    def kept_corners(self) -> int:
        """Return how many corners were kept (the motion stops there)."""
        return sum(corner.kept for corner in self.corners)

    @property
    def max_corner_deviation_m(self) -> float:
        """Return how far the farthest rounded corner passes from its programmed corner, m."""
        return max((corner.deviation_m for corner in self.corners), default=0.0)


@dataclass(frozen=True, eq=False)
class GcodePath:
    """
    A program read into a path.

    :param curve: the NURBS path in the program frame, m (degree 2, u in [0, 1]).
    :param blocks: its feed blocks.
    :param report: what was read, kept, rounded and ignored.
    """

    curve: NurbsCurve
    blocks: 'tuple[FeedBlock, ...]'
    report: GcodeReport


def _corners(moves: 'tuple[Move, ...]', options: GcodeOptions
             ) -> 'tuple[list[Corner], dict[int, object]]':
    """
    Find the corners between consecutive moves and round them where allowed.

    :param moves: the program's moves.
    :param options: the options.
    :return: (the corners, joint index -> its blend (a Conic) for the rounded ones).
    """
    corners, blends = [], {}
    for i in range(len(moves) - 1):
        incoming, outgoing = moves[i].primitive, moves[i + 1].primitive
        turn = turn_angle(incoming.tangent_at(incoming.length_m), outgoing.tangent_at(0.0))
        if turn <= options.tangent_tolerance_rad:
            continue
        if options.corner_tolerance_m == 0.0:
            corners.append(Corner(i, outgoing.start, turn, True, 'corner_tolerance is 0'))
            continue
        corner, blend = round_corner(i, incoming, outgoing, options.corner_tolerance_m,
                                     math.inf, math.inf)
        corners.append(corner)
        if blend is not None:
            blends[i] = blend
    return corners, blends


def _capped_feed(feed_m_s: float, primitive: Primitive, normal_accel_m_s2: float) -> float:
    curvature = curvature_per_m(primitive)
    if curvature > 0.0:
        return min(feed_m_s, math.sqrt(normal_accel_m_s2 / curvature))
    return feed_m_s


def gcode_path(text: str, options: GcodeOptions = GcodeOptions(),
               source: str = '<gcode>') -> GcodePath:
    """
    Read a G-code program into a NURBS path and its feed blocks.

    :param text: the program.
    :param options: tolerances and the feed cap of curved pieces.
    :param source: the program's name, for messages.
    :return: the path, its blocks and the report.
    :raises GcodeError: naming the line and column of what is refused.
    """
    program = read_program(split_words(text, source), source, options.arc_tolerance_m)
    moves = program.moves
    corners, blends = _corners(moves, options)
    stops = {corner.index for corner in corners if corner.kept}
    cut = {corner.index: corner.cut_m for corner in corners if not corner.kept}
    pieces: 'list[tuple[Primitive, float, bool]]' = []
    for i, move in enumerate(moves):
        primitive = move.primitive
        head, tail = cut.get(i - 1, 0.0), cut.get(i, 0.0)
        if head or tail:
            primitive = primitive.trimmed(head, primitive.length_m - tail)
        pieces.append((primitive, _capped_feed(move.feed_m_s, primitive,
                                               options.normal_accel_m_s2), i in stops))
        if i in blends:
            feed = min(move.feed_m_s, moves[i + 1].feed_m_s)
            pieces.append((blends[i], _capped_feed(feed, blends[i], options.normal_accel_m_s2),
                           False))
    beziers, last_bezier = [], []
    for primitive, _, _ in pieces:
        beziers += primitive.bezier_pieces()
        last_bezier.append(len(beziers) - 1)
    curve, ends = join_pieces(beziers)
    piece_end_u = ends[last_bezier]
    blocks: 'list[FeedBlock]' = []
    for index, (_, feed, stop) in enumerate(pieces):
        if blocks and blocks[-1].feed_m_s == feed and not blocks[-1].stop:
            blocks[-1] = FeedBlock(float(piece_end_u[index]), feed, stop)
        else:
            blocks.append(FeedBlock(float(piece_end_u[index]), feed, stop))
    blocks[-1] = FeedBlock(curve.u_end, blocks[-1].feed_m_s, False)
    length = float(sum(primitive.length_m for primitive, _, _ in pieces))
    report = GcodeReport(
        source, program.units, sum(isinstance(m.primitive, Line) for m in moves),
        sum(isinstance(m.primitive, Arc) for m in moves), tuple(corners), program.ignored,
        program.max_arc_center_shift_m, length, program.start_m)
    return GcodePath(curve, tuple(blocks), report)


def load_gcode(path: 'str | os.PathLike', options: GcodeOptions = GcodeOptions()) -> GcodePath:
    """
    Read a G-code file into a path (:func:`gcode_path`).

    :param path: the file.
    :param options: tolerances and the feed cap of curved pieces.
    :return: the path, its blocks and the report.
    :raises GcodeError: for a file that cannot be read (line 0) or a refused program.
    """
    source = os.fspath(path)
    try:
        with open(source, encoding='utf-8') as stream:
            text = stream.read()
    except (OSError, UnicodeDecodeError) as error:
        raise GcodeError(f'cannot read the G-code file: {error}', source, 0, 0) from error
    return gcode_path(text, options, source)
