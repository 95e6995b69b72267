"""Reading G-code: words, modes, units, arcs in every plane, and every refusal with its place."""

import math

import numpy as np
import pytest

from sr4c_contour.core.geometry.gcode_program import Program, read_program
from sr4c_contour.core.geometry.gcode_words import GcodeError, split_words
from sr4c_contour.core.geometry.path_primitives import Arc, Line


def read(text: str) -> Program:
    """Read a program from its text."""
    return read_program(split_words(text))


def test_words_comments_line_numbers_and_percent_lines():
    """Comments, ';', N and O words and '%' lines are dropped; words keep their columns."""
    blocks = split_words('%\nO10 (name)\nN5 g1 x 1.5 (c) Y-.5 ; rest\n\n% (end)\n')
    assert len(blocks) == 1
    words = blocks[0].words
    assert [(w.letter, w.value, w.column) for w in words] == [
        ('G', 1.0, 4), ('X', 1.5, 7), ('Y', -0.5, 17)]
    assert blocks[0].line == 3


@pytest.mark.parametrize(('text', 'where', 'message'), [
    ('G21\nG1 X1 F10 (open', '2:11', "comment '\\(' is not closed"),
    ('G21\n/G1 X1', '2:1', 'block delete'),
    ('G21 X', '1:5', "'X' must be followed by a number"),
    ('G21 G1 X1 F10 N5', '1:15', 'must be the first word'),
    ('G21 G1 X1 F10 #1', '1:15', "unexpected character '#'"),
    ('% G1', '1:1', "a '%' line marks"),
])
def test_unreadable_lines_are_refused_with_line_and_column(text, where, message):
    """What the scanner cannot read is refused naming line:column."""
    with pytest.raises(GcodeError, match=f'<gcode>:{where}: .*{message}'):
        split_words(text)


@pytest.mark.parametrize(('text', 'where', 'message'), [
    ('G21 G41 G1 X1 F10', '1:5', 'cutter compensation'),
    ('G21 G1 X1 F10\nG81 X2', '2:1', 'canned cycles'),
    ('G21 G43 H1', '1:5', 'tool length compensation'),
    ('G21 G4 P1', '1:5', 'dwell'),
    ('G21 G55', '1:5', 'only the first coordinate system'),
    ('G21 G93', '1:5', 'inverse-time feed'),
    ('G21 G1 X1 A10 F10', '1:11', 'rotary and parallel axes'),
    ('G21 G1 X1 F10 M98', '1:15', 'unsupported M code'),
    ('G21 G1 X1 F10 H2', '1:15', 'unsupported word H'),
    ('G21 G1 G2 X1 F10', '1:8', 'two motion codes'),
    ('G21 G1 X1 X2 F10', '1:11', 'X appears twice'),
    ('G21 G7', '1:5', 'unsupported G code'),
    ('G21 G1 X1 P2 F10', '1:11', 'P is only accepted with G64'),
    ('G1 X1 F10', '1:4', 'a length before G20 or G21'),
    ('G21 X1', '1:5', 'needs a motion mode'),
    ('G21 G1 X1', '1:5', 'a feed move before any F word'),
    ('G21 G1 X1 F0', '1:11', 'the feed must be positive'),
    ('G21 G1 X1 R2 F10', '1:11', 'R belongs to an arc'),
    ('G21 G1 X1 F10\nG0 X2\nG1 X3', '2:1', r'a rapid move \(G0\) between feed moves'),
    ('G21 G1 X1 F10 M30\nG1 X2', '2:1', 'the program ended at line 1'),
    ('G21 G0 X1', '1:1', 'no feed move'),
])
def test_unsupported_words_and_modes_are_refused_with_line_and_column(text, where, message):
    """Every refusal names the line and the column of the offending word."""
    with pytest.raises(GcodeError, match=f'<gcode>:{where}: .*{message}'):
        read(text)


def test_accepted_and_ignored_words_are_reported():
    """S, T, spindle and coolant M codes, G40/G49/G54/G80/G94/G64 P are listed as ignored."""
    program = read('G21 G40 G49 G54 G80 G94 G64 P0.01\nT1 M6\nS1000 M3 M8\nG1 X1 F100\nM5 M9 M30')
    assert {'line 1: G40', 'line 1: G64', 'line 2: T1', 'line 2: M6', 'line 3: S1000',
            'line 3: M3', 'line 5: M30'} <= set(program.ignored)
    assert len(program.moves) == 1


def test_units_and_feed():
    """G21 mm and G20 inch (25.4 mm exactly); F per minute in the units in force."""
    program = read('G20 G1 X1 Y2 F10\nG21 X50 F600')
    first, second = program.moves
    np.testing.assert_array_equal(first.primitive.end, [0.0254, 0.0508, 0.0])
    assert first.feed_m_s == pytest.approx(10 * 0.0254 / 60, rel=1e-15)
    np.testing.assert_array_equal(second.primitive.end, [0.05, 0.0508, 0.0])
    assert second.feed_m_s == pytest.approx(0.01, rel=1e-15)
    assert program.units == 'inch'


def test_incremental_moves_and_leading_and_trailing_rapids():
    """G91 adds to the position; leading G0s set the start; trailing G0s are dropped."""
    program = read('G21 G0 X10 Y10\nG91 G1 X5 F100\nY5\nG3 X-5 Y5 I-5 J0\nG90 G0 Z20\n')
    assert isinstance(program.moves[0].primitive, Line)
    np.testing.assert_allclose(program.start_m, [0.01, 0.01, 0.0])
    ends = [m.primitive.end for m in program.moves]
    np.testing.assert_allclose(ends, [[0.015, 0.01, 0], [0.015, 0.015, 0], [0.01, 0.02, 0]],
                               rtol=0, atol=1e-17)
    arc = program.moves[2].primitive
    np.testing.assert_allclose(arc.center, [0.01, 0.015, 0.0], rtol=0, atol=1e-17)
    assert arc.sweep_rad == pytest.approx(0.5 * math.pi, rel=1e-12)
    assert any('rapid moves after the last feed move' in text for text in program.ignored)


# Plane -> (first axis, second axis, normal) letters: G2/G3 turn about +normal (CW/CCW).
PLANES = {'G17': ('X', 'Y', 'Z'), 'G18': ('Z', 'X', 'Y'), 'G19': ('Y', 'Z', 'X')}
OFFSET = {'X': 'I', 'Y': 'J', 'Z': 'K'}
INDEX = {'X': 0, 'Y': 1, 'Z': 2}


def _vector(**coordinates) -> np.ndarray:
    v = np.zeros(3)
    for letter, value in coordinates.items():
        v[INDEX[letter]] = value
    return v


@pytest.mark.parametrize('plane', PLANES)
@pytest.mark.parametrize('form', ['ijk', 'r', 'r_long'])
@pytest.mark.parametrize('motion', ['G2', 'G3'])
def test_arc_direction_and_centre_in_every_plane(plane, form, motion):
    """
    From a = 10 to b = 10 (plane axes a, b): G3 turns from a towards b about +normal.

    The oracle is plane geometry: the two circles of radius 10 through (10, 0) and (0, 10)
    have centres (0, 0) and (10, 10). G3 goes the short way (a quarter) round (0, 0) and G2
    round (10, 10); R > 0 picks the short arc, R < 0 the long one (three quarters), so R -10
    swaps the centres. IJK gives the centre explicitly.
    """
    a, b, n = PLANES[plane]
    origin, far = _vector(**{a: 0.0, b: 0.0}), _vector(**{a: 10.0, b: 10.0})
    short_center, long_center = (origin, far) if motion == 'G3' else (far, origin)
    if form == 'ijk':
        center, sweep = short_center, 0.5 * math.pi
        offsets = short_center - _vector(**{a: 10.0})
        arc_words = f'{OFFSET[a]}{offsets[INDEX[a]]:g} {OFFSET[b]}{offsets[INDEX[b]]:g}'
    elif form == 'r':
        center, sweep, arc_words = short_center, 0.5 * math.pi, 'R10'
    else:
        center, sweep, arc_words = long_center, 1.5 * math.pi, 'R-10'
    program = read(f'G21 {plane} G0 {a}10 {b}0 {n}0\n{motion} {a}0 {b}10 {arc_words} F100')
    arc = program.moves[0].primitive
    assert isinstance(arc, Arc)
    np.testing.assert_allclose(arc.center * 1e3, center, rtol=0, atol=1e-12)
    assert arc.sweep_rad == pytest.approx(sweep, rel=1e-12)
    normal = _vector(**{n: 1.0})
    turn = 1.0 if motion == 'G3' else -1.0
    np.testing.assert_array_equal(arc.axis, turn * normal)


def test_arc_radius_mismatch_is_refused_and_a_small_one_corrected():
    """
    Radii at the ends differing beyond the tolerance are refused; within it the centre moves.

    Start radius 10 mm, end radius 10.01 mm: refused at the 5 um default. With 4 um of
    mismatch the centre moves onto the chord's bisector and both ends lie on the new radius.
    """
    with pytest.raises(GcodeError, match=r'<gcode>:2:1: .*differ by 10 um, more than the '
                                         r'tolerance 5 um'):
        read('G21 G0 X10\nG3 X0 Y10.01 I-10 J0 F100')
    program = read('G21 G0 X10\nG3 X0 Y10.004 I-10 J0 F100')
    arc = program.moves[0].primitive
    radius = arc.radius_m
    assert np.linalg.norm(arc.end - arc.center) == pytest.approx(radius, rel=1e-14)
    np.testing.assert_array_equal(arc.end, [0.0, 10.004 / 1000, 0.0])
    assert 1e-6 < program.max_arc_center_shift_m < 4e-6


@pytest.mark.parametrize(('text', 'where', 'message'), [
    ('G21 G3 X10 Y10 Z1 I5 J5 F100', '1:16', r'a move along Z during an arc .* \(a helix\)'),
    ('G21 G3 X10 Y10 I5 J5 K1 F100', '1:22', 'K is along the normal'),
    ('G21 G3 X10 Y10 F100', '1:5', 'an arc needs either I J K'),
    ('G21 G3 X10 Y10 I5 R5 F100', '1:19', 'an arc needs either I J K'),
    ('G21 G3 X10 Y0 R4 F100', '1:15', 'shorter than half the chord'),
    ('G21 G3 X0 Y0 R4 F100', '1:14', 'cannot be a full circle'),
    ('G21 G3 X0 Y0 I0 J0 F100', '1:5', r'the arc centre is its start point'),
    ('G21 G90.1 G3 X10 Y0 I5 F100', '1:11', 'with G90.1'),
])
def test_bad_arcs_are_refused_with_line_and_column(text, where, message):
    """Helices, offsets off the plane, missing or doubled centre words, short R, full R."""
    with pytest.raises(GcodeError, match=f'<gcode>:{where}: .*{message}'):
        read(text)


def test_full_circle_and_absolute_centres():
    """I J with the end on the start is a full circle; G90.1 reads I J as the centre."""
    circle = read('G21 G0 X10\nG2 I-10 F100').moves[0].primitive
    assert circle.sweep_rad == 2.0 * math.pi
    np.testing.assert_array_equal(circle.end, circle.start)
    np.testing.assert_allclose(circle.center, [0.0, 0.0, 0.0], atol=1e-18)
    arc = read('G21 G0 X10 Y5\nG90.1 G3 X0 Y15 I0 J5 F100').moves[0].primitive
    np.testing.assert_allclose(arc.center, [0.0, 0.005, 0.0], rtol=0, atol=1e-17)
