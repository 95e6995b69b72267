"""User path files: clamped uniform knots, loading, round trip, every bad input."""

import math
import pathlib

import numpy as np
import pytest
from sr4c_contour.core.geometry.block_feed_law import FeedBlock
from sr4c_contour.core.geometry.nurbs import NurbsCurve, NurbsDefinitionError
from sr4c_contour.core.geometry.path_file import (clamped_uniform_knots, load_feed_blocks,
                                                  load_nurbs_path, nurbs_to_mapping,
                                                  PathFileError)
import yaml

EXAMPLE = pathlib.Path(__file__).resolve().parents[3] / 'config' / 'example_path.yaml'


def base_mapping() -> dict:
    """
    Return a valid cubic path mapping in mm (5 control points, one interior knot).

    :return: a fresh mapping that tests may modify.
    """
    return {
        'type': 'nurbs',
        'units': 'mm',
        'degree': 3,
        'knots': [0, 0, 0, 0, 0.5, 1, 1, 1, 1],
        'weights': [1, 2, 1, 0.5, 1],
        'control_points': [[420, 0, 715], [420, 30, 745], [420, 60, 715], [420, 30, 685],
                           [420, 0, 700]],
    }


def test_clamped_uniform_knots_of_the_paper():
    """Degree 3, 316 points: 320 knots, four 0s, i/313 for i = 1..312, four 1s (not five 0s)."""
    knots = clamped_uniform_knots(316, 3)
    assert knots.shape == (320,)
    np.testing.assert_array_equal(knots[:4], 0.0)
    np.testing.assert_array_equal(knots[-4:], 1.0)
    assert knots[4] == 1 / 313 and knots[4] > 0.0
    np.testing.assert_array_equal(knots[4:-4], np.arange(1, 313) / 313)
    NurbsCurve(3, knots, np.zeros((316, 3)))


def test_clamped_uniform_knots_minimal_and_invalid():
    """The Bezier case has no interior knot; bad sizes raise NurbsDefinitionError."""
    np.testing.assert_array_equal(clamped_uniform_knots(3, 2), [0, 0, 0, 1, 1, 1])
    with pytest.raises(NurbsDefinitionError, match='need at least 4, got 3'):
        clamped_uniform_knots(3, 3)
    with pytest.raises(NurbsDefinitionError, match='degree must be >= 1, got 0'):
        clamped_uniform_knots(3, 0)
    with pytest.raises(NurbsDefinitionError, match='n_control_points must be an integer'):
        clamped_uniform_knots(3.0, 2)


def test_load_mapping_converts_mm_to_m():
    """Control points are divided by 1000 exactly; knots and weights are unitless."""
    curve = load_nurbs_path(base_mapping())
    assert curve.degree == 3
    np.testing.assert_array_equal(curve.control_points[0], [0.42, 0.0, 0.715])
    np.testing.assert_array_equal(curve.weights, [1, 2, 1, 0.5, 1])
    np.testing.assert_array_equal(curve.knots, [0, 0, 0, 0, 0.5, 1, 1, 1, 1])
    metres = base_mapping()
    metres['units'] = 'm'
    metres['control_points'] = (np.array(metres['control_points']) / 1000).tolist()
    np.testing.assert_array_equal(load_nurbs_path(metres).control_points, curve.control_points)


def test_defaults_weights_and_clamped_uniform():
    """Without weights all are 1; 'clamped_uniform' builds clamped_uniform_knots(n, p)."""
    mapping = base_mapping()
    del mapping['weights']
    mapping['knots'] = 'clamped_uniform'
    curve = load_nurbs_path(mapping)
    np.testing.assert_array_equal(curve.weights, np.ones(5))
    np.testing.assert_array_equal(curve.knots, clamped_uniform_knots(5, 3))


@pytest.mark.parametrize('units', ['m', 'mm'])
def test_round_trip_through_a_yaml_file(tmp_path, units):
    """
    A curve written with nurbs_to_mapping and yaml.safe_dump loads back to the same curve.

    Knots and weights are exact (PyYAML writes floats with repr). Control points in mm go
    through x * 1000 / 1000, at most 1 ulp off: 1e-16 m for coordinates below 1 m; in m exact.
    """
    rng = np.random.default_rng(3)
    n = 12
    curve = NurbsCurve(4, np.sort(rng.uniform(0, 2, n + 5)), rng.uniform(-0.8, 0.8, (n, 3)),
                       rng.uniform(0.2, 5, n))
    path = tmp_path / 'path.yaml'
    path.write_text(yaml.safe_dump(nurbs_to_mapping(curve, units)), encoding='utf-8')
    loaded = load_nurbs_path(path)
    assert loaded.degree == curve.degree
    np.testing.assert_array_equal(loaded.knots, curve.knots)
    np.testing.assert_array_equal(loaded.weights, curve.weights)
    atol = 0.0 if units == 'm' else 1.2e-16
    np.testing.assert_allclose(loaded.control_points, curve.control_points, rtol=0, atol=atol)
    assert load_nurbs_path(str(path)).degree == 4


def test_example_file_is_the_exact_circle():
    """
    config/example_path.yaml is the 50 mm circle at x = 420 mm centred at z = 715 mm.

    1e-12 m on the radius: the written weight sqrt(2)/2 is correctly rounded, so only rounding
    remains (a weight off by 1e-5 would move points by ~1e-7 m).
    """
    curve = load_nurbs_path(EXAMPLE)
    assert curve.is_closed
    circle = NurbsCurve.circle([0.42, 0.0, 0.715], 0.05, [1, 0, 0])
    np.testing.assert_allclose(curve.control_points, circle.control_points, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(curve.weights, circle.weights)
    points = curve.point(np.linspace(0, 1, 1001))
    radius = np.hypot(points[:, 1], points[:, 2] - 0.715)
    np.testing.assert_allclose(radius, 0.05, rtol=0, atol=1e-12)
    np.testing.assert_allclose(points[:, 0], 0.42, rtol=0, atol=1e-15)
    assert math.isclose(float(np.max(points[:, 2])), 0.765, abs_tol=1e-12)


def modified(**changes) -> dict:
    """
    Return base_mapping() with keys replaced (None deletes the key).

    :param changes: key -> new value, or None to delete.
    :return: the modified mapping.
    """
    mapping = base_mapping()
    for key, value in changes.items():
        if value is None:
            del mapping[key]
        else:
            mapping[key] = value
    return mapping


@pytest.mark.parametrize('mapping, message', [
    (modified(colour='red', Degree=3), r'unknown key\(s\) Degree, colour; allowed: type, units'),
    (modified(knots=None, units=None), r'missing required key\(s\) units, knots'),
    (modified(type='bspline'), r"type must be one of nurbs, got 'bspline' \(str\)"),
    (modified(units='inch'), r"units must be one of m, mm, got 'inch' \(str\)"),
    (modified(units=1000), r'units must be one of m, mm, got 1000 \(int\)'),
    (modified(degree=3.0), r'degree must be an integer, got 3\.0 \(float\)'),
    (modified(degree='3'), r"degree must be an integer, got '3' \(str\)"),
    (modified(knots='uniform'),
     r"knots must be a list of numbers or the string 'clamped_uniform', got 'uniform'"),
    (modified(knots={'a': 1}), r'knots must be a list of numbers, got'),
    (modified(knots=[0, 0, 0, 0, '1e-3', 1, 1, 1, 1]),
     r"knots\[4\] must be a number, got '1e-3' \(str\) \(YAML 1\.1 reads 1e-3 as a string"),
    (modified(weights=[1, 1, True, 1, 1]), r'weights\[2\] must be a number, got True \(bool\)'),
    (modified(weights=5), r'weights must be a list of numbers, got 5 \(int\)'),
    (modified(control_points=[[1, 2, 3]] * 4 + [[1, 2]]),
     r'control_points\[4\] must be a list of 3 numbers, got \[1, 2\]'),
    (modified(control_points=[[1, 2, 3]] * 4 + [[1, None, 3]]),
     r'control_points\[4\]\[1\] must be a number, got None \(NoneType\)'),
    (modified(control_points='none'), r'control_points must be a list of \[x, y, z\] lists'),
    (modified(knots=[0, 0, 0, 0, 1, 1, 1, 1]),
     r'invalid NURBS: wrong knot count: expected .* = 9 knots, got 8'),
    (modified(weights=[1, 1, 1, 0, 1]), r'invalid NURBS: weights must be positive: weight 3'),
    (modified(degree=0), r'invalid NURBS: degree must be an integer >= 1, got 0'),
])
def test_bad_mappings_name_the_problem(mapping, message):
    """Each malformed mapping raises PathFileError naming the key, value or defect."""
    with pytest.raises(PathFileError, match=message):
        load_nurbs_path(mapping)


def test_bad_files(tmp_path):
    """Invalid YAML, a non-mapping top level and a bad argument type raise PathFileError."""
    broken = tmp_path / 'broken.yaml'
    broken.write_text('type: nurbs\nknots: [0, 1\n', encoding='utf-8')
    with pytest.raises(PathFileError, match=r'broken\.yaml: invalid YAML'):
        load_nurbs_path(broken)
    listing = tmp_path / 'list.yaml'
    listing.write_text('- 1\n- 2\n', encoding='utf-8')
    with pytest.raises(PathFileError, match=r'list\.yaml: top level must be a mapping'):
        load_nurbs_path(listing)
    with pytest.raises(PathFileError, match=r'expected a file path or a mapping, got 42'):
        load_nurbs_path(42)
    with pytest.raises(PathFileError, match=r"cannot read path file '.*missing\.yaml': No such "
                       r'file or directory') as info:
        load_nurbs_path(tmp_path / 'missing.yaml')
    assert isinstance(info.value.__cause__, FileNotFoundError)
    with pytest.raises(PathFileError, match=r"units must be one of m, mm, got 'cm'"):
        nurbs_to_mapping(load_nurbs_path(base_mapping()), 'cm')


def test_invalid_nurbs_error_is_chained():
    """The NurbsDefinitionError behind a PathFileError is kept as its cause."""
    with pytest.raises(PathFileError) as info:
        load_nurbs_path(modified(weights=[1, 1, 1, -1, 1]))
    assert isinstance(info.value.__cause__, NurbsDefinitionError)


def test_feed_blocks_round_trip_and_absence():
    """feed_blocks are written and read back; a path without them has none."""
    curve = load_nurbs_path(base_mapping())
    assert load_feed_blocks(base_mapping()) is None
    blocks = (FeedBlock(0.25, 0.05, True), FeedBlock(1.0, 0.025))
    mapping = yaml.safe_load(yaml.safe_dump(nurbs_to_mapping(curve, 'mm', blocks)))
    assert load_feed_blocks(mapping) == blocks
    assert 'feed_blocks' not in nurbs_to_mapping(curve, 'mm')


@pytest.mark.parametrize(('blocks', 'message'), [
    ([], r'feed_blocks must be a non-empty list'),
    ([{'u_end': 1.0}], r'feed_blocks\[0\] must be a mapping of u_end, feed_m_s'),
    ([{'u_end': 1.0, 'feed_m_s': 0.05, 'speed': 1}], r'feed_blocks\[0\] must be a mapping'),
    ([{'u_end': 1.0, 'feed_m_s': -0.05}], r'feed_blocks\[0\].feed_m_s must be positive'),
    ([{'u_end': 1.0, 'feed_m_s': 0.05, 'stop': 'yes'}], r'feed_blocks\[0\].stop must be true'),
    ([{'u_end': 0.5, 'feed_m_s': 0.05}, {'u_end': 0.5, 'feed_m_s': 0.05}],
     r'feed_blocks\[1\].u_end = 0.5 must be beyond the previous block end 0.5'),
    ([{'u_end': 0.5, 'feed_m_s': 0.05}], r'the last of feed_blocks must end at the curve end'),
])
def test_bad_feed_blocks_are_refused(blocks, message):
    """Malformed feed blocks make the whole path mapping invalid, naming the block."""
    with pytest.raises(PathFileError, match=message):
        load_nurbs_path(modified(feed_blocks=blocks))
