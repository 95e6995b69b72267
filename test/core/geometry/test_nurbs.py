"""NurbsCurve against geomdl, finite differences and the exact circle; definition errors."""

import math

from geomdl import NURBS
import numpy as np
import pytest
from scipy.interpolate import BSpline

from sr4c_contour.core.geometry.curve import ParametricCurve
from sr4c_contour.core.geometry.nurbs import NurbsCurve, NurbsDefinitionError, NurbsEvaluationError


def random_nurbs(seed: int, degree: int, clamped: bool, n: int = 11) -> NurbsCurve:
    """
    Build a random NURBS with weights in [0.3, 3] and knot gaps of at least 1/40.

    The lower bound on knot gaps keeps derivatives moderate (they scale like 1 / gap^k), so
    that fixed relative tolerances mean the same thing on every random curve.

    :param seed: random seed.
    :param degree: degree.
    :param clamped: clamped ends or a fully random (unclamped) knot vector.
    :param n: number of control points.
    :return: the curve.
    """
    rng = np.random.default_rng(seed)
    if clamped:
        gaps = rng.uniform(1.0, 3.0, n - degree)
        interior = np.cumsum(gaps)[:-1] / gaps.sum()
        knots = np.concatenate((np.zeros(degree + 1), interior, np.ones(degree + 1)))
    else:
        gaps = rng.uniform(1.0, 3.0, n + degree)
        knots = np.concatenate(([0.0], np.cumsum(gaps))) * 0.7 - 1.3
    points = rng.uniform(-1.0, 1.0, (n, 3))
    weights = rng.uniform(0.3, 3.0, n)
    return NurbsCurve(degree, knots, points, weights)


def geomdl_curve(curve: NurbsCurve) -> NURBS.Curve:
    """
    Build the same curve in geomdl (knot vector not normalised).

    :param curve: our curve.
    :return: the geomdl curve.
    """
    other = NURBS.Curve(normalize_kv=False)
    other.degree = curve.degree
    w = curve.weights[:, None]
    other.ctrlptsw = np.hstack((curve.control_points * w, w)).tolist()
    other.knotvector = curve.knots.tolist()
    return other


def span_midpoints(curve: NurbsCurve) -> np.ndarray:
    """
    Midpoints of the non-empty knot spans inside the domain.

    :param curve: the curve.
    :return: parameters where every derivative is smooth in a neighbourhood.
    """
    k = curve.knots
    inside = k[curve.degree:len(k) - curve.degree]
    left, right = inside[:-1], inside[1:]
    return 0.5 * (left + right)[right > left]


def test_nurbs_curve_implements_the_protocol():
    """The runtime-checkable ParametricCurve protocol accepts NurbsCurve."""
    assert isinstance(random_nurbs(0, 3, True), ParametricCurve)


@pytest.mark.parametrize('clamped', [True, False])
@pytest.mark.parametrize('degree', [1, 2, 3, 4, 5])
@pytest.mark.parametrize('seed', [1, 2, 3])
def test_points_and_derivatives_match_geomdl(seed, degree, clamped):
    """
    Points and derivatives up to order 3 agree with geomdl, scalar and vectorised paths.

    Tolerance 1e-9 relative to the largest magnitude of each derivative order on the sample:
    both are double-precision implementations of the same formula (A2.3/A4.2 in geomdl, local
    Taylor polynomials and scipy splines here), so they differ by rounding, ~1e-14 relative for
    these weights and knot gaps; a wrong span, weight or binomial gives O(1) differences.
    """
    curve = random_nurbs(seed, degree, clamped)
    other = geomdl_curve(curve)
    rng = np.random.default_rng(100 + seed)
    interior = curve.knots[degree + 1:len(curve.knots) - degree - 1]
    u = np.concatenate((rng.uniform(curve.u_start, curve.u_end, 40), interior,
                        [curve.u_start, curve.u_end]))
    expected = np.array([other.derivatives(float(x), 3) for x in u]).transpose(1, 0, 2)
    scale = np.max(np.linalg.norm(expected, axis=2), axis=1)[:, None, None]
    scalar = np.stack([curve.derivatives(float(x), 3) for x in u], axis=1)
    vector = curve.derivatives(u, 3)
    np.testing.assert_array_less(np.abs(scalar - expected) / scale, 1e-9)
    np.testing.assert_array_less(np.abs(vector - expected) / scale, 1e-9)


def five_point(f, u: float, h: float) -> np.ndarray:
    """
    Fourth-order central difference of f at u.

    :param f: function of a scalar returning an array.
    :param u: point.
    :param h: step.
    :return: (-f(u+2h) + 8 f(u+h) - 8 f(u-h) + f(u-2h)) / (12 h).
    """
    return (-f(u + 2 * h) + 8 * f(u + h) - 8 * f(u - h) + f(u - 2 * h)) / (12 * h)


@pytest.mark.parametrize('clamped', [True, False])
@pytest.mark.parametrize('degree', [1, 2, 3, 5])
def test_derivatives_match_finite_differences(degree, clamped):
    """
    Orders 1, 2, 3 equal 5-point differences of orders 0, 1, 2 at span midpoints.

    With h = 1e-4 times the smallest span (spans >= 1/40 of the domain after scaling) the
    truncation error is h^4 / 30 |C^(k+4)| ~ 1e-17 relative and rounding eps |C^(k-1)| / h
    ~ 1e-11 relative, so 1e-7 relative to the derivative's magnitude on the curve leaves four
    orders of margin and still catches any wrong factor (the first wrong digit is O(1)).
    """
    curve = random_nurbs(7, degree, clamped)
    u_mid = span_midpoints(curve)
    h = 1e-4 * float(np.min(np.diff(np.unique(curve.knots))))
    for order in (1, 2, 3):
        analytic = curve.derivatives(u_mid, 3)[order]
        numeric = np.array([five_point(lambda x: curve.derivatives(x, 2)[order - 1], x, h)
                            for x in u_mid])
        scale = np.max(np.linalg.norm(analytic, axis=1))
        np.testing.assert_allclose(numeric, analytic, rtol=0, atol=1e-7 * scale)


def test_long_curve_matches_scipy_de_boor_and_scalars_equal_arrays():
    """
    On 3160 control points the kernel equals scipy's de Boor with the quotient rule.

    Two algorithms (span Taylor polynomials by Horner vs scipy's de Boor on the homogeneous
    points): 1e-12 relative to each order's magnitude is rounding plus the conditioning of a
    cubic power basis on half a span. A float u and the same u in an array run the same
    kernel: the same bits.
    """
    rng = np.random.default_rng(5)
    n = 3160
    knots = np.concatenate((np.zeros(3), np.linspace(0.0, 1.0, n - 2), np.ones(3)))
    points, weights = rng.uniform(-1, 1, (n, 3)), rng.uniform(0.5, 2.0, n)
    curve = NurbsCurve(3, knots, points, weights)
    u = np.concatenate((rng.uniform(0.0, 1.0, 300), knots[::97], [0.0, 1.0]))
    vector = curve.derivatives(u, 3)
    spline = BSpline(knots, np.column_stack((points * weights[:, None], weights)), 3)
    a = [spline(u, k) for k in range(4)]
    c = []
    for k in range(4):
        acc = a[k][:, :3].copy()
        for i in range(1, k + 1):
            acc -= math.comb(k, i) * a[i][:, 3:] * c[k - i]
        c.append(acc / a[0][:, 3:])
    scale = np.max(np.linalg.norm(vector, axis=2), axis=1)[:, None, None]
    np.testing.assert_array_less(np.abs(np.array(c) - vector) / scale, 1e-12)
    scalar = np.stack([curve.derivatives(float(x), 3) for x in u], axis=1)
    np.testing.assert_array_equal(scalar.view(np.int64), vector.view(np.int64))


def test_output_shapes_and_clipping():
    """Shapes follow (max_order + 1, *shape(u), 3); parameters outside the domain are clipped."""
    curve = random_nurbs(3, 3, False)
    assert curve.derivatives(0.5 * (curve.u_start + curve.u_end), 1).shape == (2, 3)
    assert curve.derivatives(np.full((2, 5), curve.u_start), 3).shape == (4, 2, 5, 3)
    assert curve.derivatives(np.array([]), 0).shape == (1, 0, 3)
    np.testing.assert_array_equal(curve.derivatives(curve.u_start - 5.0, 3),
                                  curve.derivatives(curve.u_start, 3))
    np.testing.assert_array_equal(curve.derivatives(np.array([curve.u_end + 5.0]), 2)[:, 0],
                                  curve.derivatives(np.array([curve.u_end]), 2)[:, 0])
    np.testing.assert_array_equal(curve.point(curve.u_end), curve.derivatives(curve.u_end, 0)[0])


def test_orders_above_the_degree_are_zero():
    """A polynomial (unit-weight) line has zero second and third derivatives."""
    line = NurbsCurve(1, [0, 0, 1, 1], [[0, 0, 0], [1, 2, 3]])
    d = line.derivatives(np.linspace(0, 1, 7), 3)
    np.testing.assert_allclose(d[1], np.tile([1.0, 2.0, 3.0], (7, 1)), rtol=1e-15)
    np.testing.assert_array_equal(d[2:], 0.0)


def test_properties_and_immutability():
    """Properties expose the definition; arrays are read-only; domain is [knots[p], knots[n]]."""
    curve = random_nurbs(4, 3, False)
    assert curve.degree == 3
    assert curve.u_start == curve.knots[3] and curve.u_end == curve.knots[11]
    for array in (curve.knots, curve.control_points, curve.weights):
        with pytest.raises(ValueError, match='read-only'):
            array[0] = 0.0
    points = np.zeros((4, 3))
    clamped = NurbsCurve(3, [0, 0, 0, 0, 1, 1, 1, 1], points)
    points[0] = 1.0
    assert np.all(clamped.control_points == 0.0), 'the curve must copy its inputs'
    np.testing.assert_array_equal(clamped.weights, np.ones(4))
    assert 'degree=3' in repr(clamped)


def test_is_closed():
    """Closed iff the ends coincide within 1e-12 m, for clamped and for unclamped knots."""
    points = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 0]], dtype=float)
    knots = [0, 0, 0, 0, 0.5, 1, 1, 1, 1]
    assert NurbsCurve(3, knots, points).is_closed
    points[-1, 2] = 1e-9
    assert not NurbsCurve(3, knots, points).is_closed
    # Uniform unclamped cubic whose last 3 control points repeat the first 3: closed in
    # position although no control point is repeated at the ends.
    ring = np.array([[math.cos(a), math.sin(a), 0.0]
                     for a in np.linspace(0, 2 * math.pi, 8, endpoint=False)])
    periodic = NurbsCurve(3, np.arange(15.0), np.vstack((ring, ring[:3])))
    assert periodic.is_closed
    open_uniform = NurbsCurve(3, np.arange(15.0), np.vstack((ring, ring[:2], ring[4])))
    assert not open_uniform.is_closed


@pytest.mark.parametrize('normal', [[1, 0, 0], [0, 0, 2], [0.3, -0.5, 0.8]])
def test_exact_circle(normal):
    """
    Every point of NurbsCurve.circle lies at the radius, in the plane, tangent orthogonal.

    1e-12 m: the rational quadratic represents the circle exactly, so only rounding of
    coordinates of magnitude ~1 m remains (~1e-16 m); a wrong weight (e.g. 0.7 instead of
    sqrt(2)/2) moves points by ~1e-3 R.
    """
    center = np.array([0.42, 0.0, 0.715])
    radius = 0.05
    curve = NurbsCurve.circle(center, radius, normal)
    n_hat = np.asarray(normal, dtype=float) / np.linalg.norm(normal)
    u = np.linspace(0.0, 1.0, 10001)
    d = curve.derivatives(u, 1)
    offset = d[0] - center
    np.testing.assert_allclose(np.linalg.norm(offset, axis=1), radius, rtol=0, atol=1e-12)
    np.testing.assert_allclose(offset @ n_hat, 0.0, atol=1e-12)
    np.testing.assert_allclose(np.einsum('ij,ij->i', offset, d[1]), 0.0, atol=1e-12)
    # Counter-clockwise about the normal: (r - c) x r' is along +n.
    assert np.all(np.cross(offset, d[1]) @ n_hat > 0.0)
    assert curve.is_closed and curve.degree == 2 and curve.control_points.shape == (9, 3)
    np.testing.assert_allclose(curve.weights[1::2], math.sqrt(0.5), rtol=1e-16)


LINE_KNOTS = [0, 0, 0, 0, 0.5, 1, 1, 1, 1]
FIVE_POINTS = np.arange(15.0).reshape(5, 3)


@pytest.mark.parametrize('kwargs, message', [
    ({'knots': LINE_KNOTS[:-1]}, r'wrong knot count: expected .* = 9 knots, got 8'),
    ({'knots': [0, 0, 0, 0, 0.5, 0.2, 1, 1, 1]}, r'knot 5 = 0\.2 < knot 4 = 0\.5'),
    ({'weights': [1, 1, 0.0, 1, 1]}, r'weights must be positive: weight 2 = 0\.0'),
    ({'weights': [1, 1, 1, -2, 1]}, r'weight 3 = -2\.0'),
    ({'weights': [1, 1, 1, 1]}, r'one entry per control point: expected 5, got 4'),
    ({'weights': [[1, 1, 1, 1, 1]]}, r'weights must be a 1-D array, got shape \(1, 5\)'),
    ({'weights': [1, 1, np.inf, 1, 1]}, r'weights must be finite, got inf .* index 2'),
    ({'control_points_m': FIVE_POINTS[:3], 'knots': LINE_KNOTS[:7]},
     r'too few control points for degree 3: need at least 4, got 3'),
    ({'control_points_m': FIVE_POINTS[:, :2]}, r'shape \(n, 3\), got \(5, 2\)'),
    ({'control_points_m': FIVE_POINTS.ravel()}, r'control_points_m must be a 2-D array'),
    ({'control_points_m': np.where(FIVE_POINTS == 7, np.nan, FIVE_POINTS)},
     r'control_points_m must be finite, got nan .* index \(2, 1\)'),
    ({'control_points_m': [['a', 0, 0]] * 5}, r'control_points_m must be numeric'),
    ({'knots': [0, 0, 0, 0, np.nan, 1, 1, 1, 1]}, r'knots must be finite, got nan .* index 4'),
    ({'knots': np.array(LINE_KNOTS)[None, :]}, r'knots must be a 1-D array'),
    ({'degree': 0}, r'degree must be an integer >= 1, got 0'),
    ({'degree': 3.0}, r'degree must be an integer >= 1, got 3\.0'),
    ({'degree': True}, r'degree must be an integer >= 1, got True'),
    ({'knots': [0, 0, 0, 0, 0, 0.5, 1, 1, 1]},
     r'knot 0\.0 \(from index 0\) has multiplicity 5 > degree \+ 1 = 4'),
    ({'knots': [0, 0, 0, 0.5, 0.5, 0.5, 1, 1, 1]},
     r'empty parameter domain: knot 3 = 0\.5 must be < knot 5 = 0\.5'),
    ({'control_points_m': np.arange(24.0).reshape(8, 3),
      'knots': [0, 0, 0, 0, 0.5, 0.5, 0.5, 0.5, 1, 1, 1, 1]},
     r'interior knot 0\.5 .* multiplicity 4 = degree \+ 1: the curve would be discontinuous'),
])
def test_invalid_definitions_name_the_defect(kwargs, message):
    """Each invalid definition raises NurbsDefinitionError with a message naming the defect."""
    arguments = {'degree': 3, 'knots': LINE_KNOTS, 'control_points_m': FIVE_POINTS,
                 'weights': None}
    arguments.update(kwargs)
    with pytest.raises(NurbsDefinitionError, match=message):
        NurbsCurve(**arguments)


def test_full_multiplicity_at_the_domain_end_of_an_unclamped_curve():
    """
    knots[n - 1] == knots[n]: u_end must use the last non-empty span on both paths.

    Oracle: with multiplicity p + 1 at u_end the curve ends exactly at control point n - 1
    (p + 1 equal knots clamp), so r(u_end) = P_{n-1} to rounding (1e-15 m for unit points).
    """
    points = np.arange(15.0).reshape(5, 3) / 15.0
    curve = NurbsCurve(3, [0, 0, 0, 0, 0.5, 0.5, 0.5, 0.5, 1], points, [1, 2, 1, 3, 1])
    assert curve.u_end == 0.5
    np.testing.assert_allclose(curve.point(0.5), points[3], rtol=0, atol=1e-15)
    np.testing.assert_allclose(curve.derivatives(np.array([0.25, 0.5]), 3)[:, 1],
                               curve.derivatives(0.5, 3), rtol=1e-13)


def test_double_interior_knot_at_degree_three_is_accepted():
    """Multiplicity <= degree inside the domain is valid (C^(p-m) continuity)."""
    curve = NurbsCurve(3, [0, 0, 0, 0, 0.5, 0.5, 0.5, 1, 1, 1, 1], np.arange(21.0).reshape(7, 3))
    assert curve.u_end == 1.0


@pytest.mark.parametrize('args, message', [
    (([0, 0, 0], 0.0, [1, 0, 0]), r'radius_m must be finite and > 0, got 0\.0'),
    (([0, 0, 0], 1.0, [0, 0, 0]), r'normal must be non-zero'),
    (([0, 0], 1.0, [0, 0, 1]), r'must have 3 entries'),
])
def test_invalid_circle(args, message):
    """Bad circle arguments raise NurbsDefinitionError."""
    with pytest.raises(NurbsDefinitionError, match=message):
        NurbsCurve.circle(*args)


def test_invalid_evaluation():
    """A derivative order outside 0..3 or a NaN parameter raises NurbsEvaluationError."""
    curve = random_nurbs(0, 3, True)
    with pytest.raises(NurbsEvaluationError, match=r'max_order must be 0, 1, 2 or 3, got 4'):
        curve.derivatives(0.5, 4)
    with pytest.raises(NurbsEvaluationError, match=r'u must be finite, got nan'):
        curve.derivatives(float('nan'), 2)
    with pytest.raises(NurbsEvaluationError, match=r'u must be finite'):
        curve.derivatives(np.array([0.1, np.inf]), 2)
