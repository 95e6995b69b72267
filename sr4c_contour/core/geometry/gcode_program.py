"""
The contouring subset of ISO 6983 / RS-274 that CAM writes, read into lines and arcs.

Supported, in the order of execution of RS-274/NGC within a line: ``F`` (per minute, G94),
``G17``/``G18``/``G19`` (planes XY, ZX, YZ; G2/G3 turn clockwise/counter-clockwise seen from
the positive end of the plane's normal Z, Y, X), ``G20``/``G21`` (inch, mm: one of them is
required before the first length, no default), ``G90``/``G91`` (absolute, incremental; default
G90), ``G90.1``/``G91.1`` (arc centres absolute, incremental: default G91.1), then the motion
``G0``/``G1``/``G2``/``G3`` (modal) with ``X Y Z`` and, for arcs, ``I J K`` (the centre's
offsets) or ``R`` (the radius; negative for more than half a turn; no full circle). The
program starts at its origin (0, 0, 0).

Checks of an arc: its radius at the start and at the end may differ by at most
``arc_tolerance_m`` (rounded coordinates); within it, the centre is moved onto the
perpendicular bisector of the chord, so that the arc passes through both programmed ends
(:attr:`Program.max_arc_center_shift_m` reports how far). Refused: a move along the plane's
normal during an arc (a helix), an offset along the normal (``K`` in G17), ``R`` and ``I J K``
together or neither, ``R`` shorter than half the chord beyond the tolerance.

Rapid moves: ``G0`` before the first feed move only sets where the contour starts; ``G0``
after the last feed move (the retract) is ignored; a ``G0`` between feed moves is refused (the
path would be interrupted). A feed move of zero length is dropped (and reported).

Accepted and ignored (listed in :attr:`Program.ignored`): ``S``, ``T``, M codes that do not
move (M0 M1 M3 M4 M5 M6 M7 M8 M9 M48 M49; M2/M30 end the program, nothing may follow),
G40 G49 G54 G80 G94, and G61 G61.1 G64 (``P``/``Q`` with G64): corners follow the path's own
corner tolerance. Refused with the line and column: cutter compensation G41/G42, tool length
compensation G43, canned cycles G73-G89, dwell G4, G28/G30/G53/G92, other coordinate systems,
inverse-time and per-revolution feed G93/G95, rotary and parallel axes A B C U V W, and every
other word or code.
"""

from dataclasses import dataclass, field
import math
from typing import Optional

import numpy as np

from sr4c_contour.core.geometry.gcode_words import Block, GcodeError, Word
from sr4c_contour.core.geometry.path_primitives import Arc, Line

#: Program units per metre as an exact fraction (numerator, denominator): a length in mm is
#: divided by 1000 (420 mm / 1000 is the float nearest 0.42 m, 420 * 1e-3 is not always), an
#: inch is 127 / 5000 m exactly (25.4 mm).
METRES_PER_UNIT = {210: (1, 1000), 200: (127, 5000)}
UNIT_NAMES = {210: 'mm', 200: 'inch'}
#: Plane (G code in tenths) -> (first axis, second axis, normal axis), indices into x, y, z.
PLANES = {170: (0, 1, 2), 180: (2, 0, 1), 190: (1, 2, 0)}
_AXES = 'XYZ'
_OFFSETS = 'IJK'
_MOTION = {0, 10, 20, 30}
_GROUPS = {'motion': _MOTION | {800}, 'plane': set(PLANES), 'units': set(METRES_PER_UNIT),
           'distance': {900, 910}, 'arc distance': {901, 911}, 'feed mode': {940},
           'cutter compensation': {400}, 'tool length': {490}, 'coordinate system': {540},
           'path control': {610, 611, 640}}
_IGNORED_G = {400, 490, 540, 800, 940, 610, 611, 640}
_IGNORED_M = {0, 1, 3, 4, 5, 6, 7, 8, 9, 48, 49}
_END_M = {2, 30}
_REFUSED_G = {
    410: 'cutter compensation (G41/G42) is not supported: write the tool path itself',
    420: 'cutter compensation (G41/G42) is not supported: write the tool path itself',
    430: 'tool length compensation (G43) is not supported',
    40: 'dwell (G4) is not supported', 280: 'G28 (return home) is not supported',
    300: 'G30 (return home) is not supported', 530: 'machine coordinates (G53) are not supported',
    920: 'coordinate offsets (G92) are not supported',
    930: 'inverse-time feed (G93) is not supported: use G94 (per minute)',
    950: 'feed per revolution (G95) is not supported: use G94 (per minute)',
    50: 'splines (G5) are not supported'}
#: Largest chord of an arc whose ends count as one point (a full circle), m.
FULL_CIRCLE_CHORD_M = 1e-12


@dataclass(frozen=True, eq=False)
class Move:
    """
    One feed move of the program: a line or an arc in program coordinates (m).

    :param primitive: the line or arc.
    :param feed_m_s: the programmed feed, m/s.
    :param line: 1-based line of the program.
    :param column: column of the word that set the motion (or the line's first word).
    """

    primitive: 'Line | Arc'
    feed_m_s: float
    line: int
    column: int


@dataclass(frozen=True, eq=False)
class Program:
    """
    A program read into feed moves.

    :param moves: the feed moves in order.
    :param start_m: where the contour starts (after the leading rapids), program frame, m.
    :param units: 'mm' or 'inch', the first units the program set.
    :param ignored: 'line N: WORD' for every word accepted and ignored, and dropped moves.
    :param max_arc_center_shift_m: largest move of an arc centre onto its chord's bisector, m.
    """

    moves: 'tuple[Move, ...]'
    start_m: np.ndarray
    units: str
    ignored: 'tuple[str, ...]' = field(default=())
    max_arc_center_shift_m: float = 0.0


def metres(value: float, units: int) -> float:
    """
    Convert a length of the program to metres.

    :param value: the length in program units.
    :param units: 210 (G21, mm) or 200 (G20, inch).
    :return: metres.
    """
    numerator, denominator = METRES_PER_UNIT[units]
    return value * numerator / denominator


def _refuse(message: str, source: str, word: Word) -> GcodeError:
    return GcodeError(f'{word.text!r}: {message}', source, word.line, word.column)


class _Reader:
    """The modal state of a program being read, and the moves read so far."""

    def __init__(self, source: str, arc_tolerance_m: float) -> None:
        self.source = source
        self.arc_tolerance_m = arc_tolerance_m
        self.position = np.zeros(3)
        self.motion: Optional[int] = None
        self.plane = 170
        self.units: Optional[int] = None
        self.first_units: Optional[int] = None
        self.absolute = True
        self.arc_absolute = False
        self.feed: Optional[Word] = None
        self.moves: 'list[Move]' = []
        self.rapid_after_feed: Optional[Word] = None
        self.start: Optional[np.ndarray] = None
        self.ignored: 'list[str]' = []
        self.end: Optional[Word] = None
        self.max_shift_m = 0.0

    def read(self, block: Block) -> None:
        """Interpret one line."""
        if self.end is not None:
            raise _refuse(f'the program ended at line {self.end.line} ({self.end.text}): '
                          'nothing may follow', self.source, block.words[0])
        g_words, m_words, values = self._classify(block)
        codes = {word.code for word in g_words}
        for word in m_words:
            self.ignored.append(f'line {word.line}: {word.text}')
        for word in g_words:
            if word.code in _IGNORED_G:
                self.ignored.append(f'line {word.line}: {word.text}')
        for code in codes & set(PLANES):
            self.plane = code
        for code in codes & set(METRES_PER_UNIT):
            self.units = code
            self.first_units = self.first_units or code
        if 900 in codes or 910 in codes:
            self.absolute = 900 in codes
        if 901 in codes or 911 in codes:
            self.arc_absolute = 901 in codes
        if 'F' in values:
            self._set_feed(values['F'])
        motion_word = next((w for w in g_words if w.code in _MOTION), None)
        if 800 in codes:
            self.motion = None
        if motion_word is not None:
            self.motion = motion_word.code
        self._check_motion_words(block, values, motion_word)
        arc_words = self.motion in (20, 30) and any(letter in values for letter in 'IJKR')
        if any(letter in values for letter in _AXES) or arc_words or (
                motion_word is not None and motion_word.code in (20, 30)):
            self._move(block, values, motion_word)
        ends = [word for word in m_words if word.code // 10 in _END_M]
        if ends:
            self.end = ends[0]

    def _classify(self, block: Block) -> 'tuple[list[Word], list[Word], dict[str, Word]]':
        g_words, m_words, values = [], [], {}
        groups: 'dict[str, Word]' = {}
        for word in block.words:
            if word.letter == 'G':
                self._check_g(word, groups)
                g_words.append(word)
            elif word.letter == 'M':
                if word.code % 10 or (word.code // 10 not in _IGNORED_M | _END_M):
                    raise _refuse('unsupported M code: only M codes that do not move are '
                                  'accepted (M0 M1 M2 M3 M4 M5 M6 M7 M8 M9 M30 M48 M49)',
                                  self.source, word)
                m_words.append(word)
            elif word.letter in 'ST':
                self.ignored.append(f'line {word.line}: {word.text}')
            elif word.letter in 'XYZIJKRFPQ':
                if word.letter in values:
                    raise _refuse(f'{word.letter} appears twice on the line', self.source, word)
                values[word.letter] = word
            elif word.letter in 'ABCUVW':
                raise _refuse('rotary and parallel axes (A B C U V W) are not supported',
                              self.source, word)
            else:
                raise _refuse(f'unsupported word {word.letter}', self.source, word)
        for letter in 'PQ':
            if letter in values and 640 not in {w.code for w in g_words}:
                raise _refuse(f'{letter} is only accepted with G64', self.source,
                              values[letter])
        return g_words, m_words, values

    def _check_g(self, word: Word, groups: 'dict[str, Word]') -> None:
        code = word.code
        if abs(word.value * 10.0 - code) > 1e-9:
            raise _refuse('not a G code', self.source, word)
        if code in _REFUSED_G:
            raise _refuse(_REFUSED_G[code], self.source, word)
        if 730 <= code <= 890 and code != 800:
            raise _refuse('canned cycles (G73-G89) are not supported', self.source, word)
        if 550 <= code <= 593:
            raise _refuse('only the first coordinate system (G54) is supported',
                          self.source, word)
        group = next((name for name, members in _GROUPS.items() if code in members), None)
        if group is None:
            raise _refuse('unsupported G code', self.source, word)
        if group in groups:
            raise _refuse(f'two {group} codes on one line ({groups[group].text} and '
                          f'{word.text})', self.source, word)
        groups[group] = word

    def _set_feed(self, word: Word) -> None:
        if not word.value > 0.0:
            raise _refuse('the feed must be positive', self.source, word)
        self.feed = word

    def _check_motion_words(self, block: Block, values: 'dict[str, Word]',
                            motion_word: Optional[Word]) -> None:
        arc = self.motion in (20, 30)
        for letter in 'IJKR':
            if letter in values and not arc:
                raise _refuse(f'{letter} belongs to an arc (G2/G3)', self.source, values[letter])
        if any(letter in values for letter in _AXES) and self.motion is None:
            raise _refuse('an axis word needs a motion mode (G0 G1 G2 G3) in effect',
                          self.source, values[next(a for a in _AXES if a in values)])
        if self.units is None:
            lengths = [values[letter] for letter in 'XYZIJKR' if letter in values]
            if lengths:
                raise _refuse('a length before G20 or G21: the program must set its units',
                              self.source, lengths[0])

    def _target(self, values: 'dict[str, Word]') -> np.ndarray:
        target = self.position.copy()
        for index, letter in enumerate(_AXES):
            if letter in values:
                value = metres(values[letter].value, self.units)
                target[index] = self.position[index] + value if not self.absolute else value
        return target

    def _move(self, block: Block, values: 'dict[str, Word]',
              motion_word: Optional[Word]) -> None:
        where = motion_word or block.words[0]
        target = self._target(values)
        if self.motion == 0:
            if self.moves and self.rapid_after_feed is None:
                self.rapid_after_feed = where
            if not self.moves:
                self.start = target
            self.position = target
            return
        if self.rapid_after_feed is not None:
            rapid = self.rapid_after_feed
            raise GcodeError(f'{rapid.text!r}: a rapid move (G0) between feed moves would '
                             f'interrupt the path (next feed move at line {block.line}); '
                             f'replace it by G1 or split the program', self.source,
                             rapid.line, rapid.column)
        if self.feed is None:
            raise _refuse('a feed move before any F word', self.source, where)
        feed_m_s = metres(self.feed.value, self.units) / 60.0
        if self.start is None:
            self.start = self.position.copy()
        if self.motion == 10:
            if np.array_equal(target, self.position):
                self.ignored.append(f'line {block.line}: zero-length move')
                return
            primitive = Line(self.position, target)
        else:
            primitive = self._arc(values, target, where)
        self.moves.append(Move(primitive, feed_m_s, block.line, where.column))
        self.position = target

    def _arc(self, values: 'dict[str, Word]', target: np.ndarray, where: Word) -> Arc:
        first, second, normal = PLANES[self.plane]
        start = self.position
        if abs(target[normal] - start[normal]) > FULL_CIRCLE_CHORD_M:
            raise _refuse(f'a move along {_AXES[normal]} during an arc in the '
                          f'G{self.plane // 10} plane (a helix) is not supported', self.source,
                          values[_AXES[normal]])
        target[normal] = start[normal]
        off_letter = _OFFSETS[normal]
        if off_letter in values and values[off_letter].value != 0.0:
            raise _refuse(f'{off_letter} is along the normal of the G{self.plane // 10} plane',
                          self.source, values[off_letter])
        has_offsets = any(_OFFSETS[i] in values for i in (first, second))
        if has_offsets == ('R' in values):
            raise _refuse('an arc needs either I J K (its centre) or R (its radius)',
                          self.source, values.get('R', where))
        axis = np.zeros(3)
        axis[normal] = 1.0 if self.motion == 30 else -1.0
        chord = float(np.linalg.norm(target - start))
        if 'R' in values:
            center = self._r_center(values['R'], start, target, chord, axis)
        else:
            center = start.copy()
            for index in (first, second):
                letter = _OFFSETS[index]
                if self.arc_absolute and letter not in values:
                    raise _refuse(f'with G90.1 (absolute centres) an arc needs both '
                                  f'{_OFFSETS[first]} and {_OFFSETS[second]}', self.source,
                                  where)
                offset = metres(values[letter].value, self.units) if letter in values else 0.0
                center[index] = offset if self.arc_absolute else start[index] + offset
            center = self._checked_center(center, start, target, chord, where)
        if chord <= FULL_CIRCLE_CHORD_M:
            return Arc(center, start, start, axis, 2.0 * math.pi)
        v0, v1 = start - center, target - center
        sweep = math.atan2(float(np.cross(v0, v1) @ axis), float(v0 @ v1))
        if sweep <= 0.0:
            sweep += 2.0 * math.pi
        return Arc(center, start, target, axis, sweep)

    def _checked_center(self, center: np.ndarray, start: np.ndarray, end: np.ndarray,
                        chord: float, where: Word) -> np.ndarray:
        r0 = float(np.linalg.norm(start - center))
        r1 = float(np.linalg.norm(end - center))
        if not r0 > 0.0:
            raise _refuse('the arc centre is its start point (radius 0)', self.source, where)
        if abs(r1 - r0) > self.arc_tolerance_m:
            raise _refuse(f'arc radius at the start {r0 * 1e3:.6g} mm and at the end '
                          f'{r1 * 1e3:.6g} mm differ by {abs(r1 - r0) * 1e6:.4g} um, more '
                          f'than the tolerance {self.arc_tolerance_m * 1e6:.4g} um', self.source,
                          where)
        if chord <= FULL_CIRCLE_CHORD_M:
            return center
        # The nearest point of the chord's perpendicular bisector: both ends at one radius.
        shift = (r1 * r1 - r0 * r0) / (2.0 * chord * chord) * (end - start)
        self.max_shift_m = max(self.max_shift_m, float(np.linalg.norm(shift)))
        return center + shift

    def _r_center(self, word: Word, start: np.ndarray, end: np.ndarray, chord: float,
                  axis: np.ndarray) -> np.ndarray:
        radius = metres(word.value, self.units)
        if chord <= FULL_CIRCLE_CHORD_M:
            raise _refuse('an arc with R cannot be a full circle: use I J K', self.source, word)
        half = 0.5 * chord
        if radius == 0.0 or abs(radius) < half - self.arc_tolerance_m:
            raise _refuse(f'radius {abs(radius) * 1e3:.6g} mm is shorter than half the chord '
                          f'{half * 1e3:.6g} mm: no arc reaches the end point', self.source,
                          word)
        height = math.sqrt(max(radius * radius - half * half, 0.0))
        direction = (end - start) / chord
        # The centre lies left of the chord (about the arc's own axis) for less than half a
        # turn, right of it for more (R < 0).
        side = 1.0 if radius > 0.0 else -1.0
        return 0.5 * (start + end) + side * height * np.cross(axis, direction)

    def program(self) -> Program:
        """Return what was read."""
        if not self.moves:
            raise GcodeError('the program has no feed move (G1 G2 G3)', self.source, 1, 1)
        ignored = list(self.ignored)
        if self.rapid_after_feed is not None:
            ignored.append(f'line {self.rapid_after_feed.line}: rapid moves after the last '
                           'feed move (the retract)')
        return Program(tuple(self.moves), self.start, UNIT_NAMES[self.first_units],
                       tuple(ignored), self.max_shift_m)


def read_program(blocks: 'list[Block]', source: str = '<gcode>',
                 arc_tolerance_m: float = 5e-6) -> Program:
    """
    Interpret the lines of a program into feed moves.

    :param blocks: the program's words (:func:`~sr4c_contour.core.geometry.gcode_words.
        split_words`).
    :param source: name of the program for messages.
    :param arc_tolerance_m: largest difference of an arc's radius at its two ends, m.
    :return: the program's moves.
    :raises GcodeError: naming the line and column of what is refused.
    """
    reader = _Reader(source, arc_tolerance_m)
    for block in blocks:
        reader.read(block)
    return reader.program()
