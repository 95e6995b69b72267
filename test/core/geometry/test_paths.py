"""Tests of the paper's paths: lemniscate readings, exact lemniscate, NURBS and quintic paths."""

import math

import numpy as np
import pytest
from scipy.interpolate import BPoly, make_interp_spline
from scipy.optimize import minimize_scalar

from sr4c_contour.core.geometry.arc_length import ArcLengthMap
from sr4c_contour.core.geometry.curve import ParametricCurve
from sr4c_contour.core.geometry.lemniscate import (
    exact_lemniscate, ExactLemniscate, lemniscate_control_points, lemniscate_nurbs, LemniscateSpec)
from sr4c_contour.core.geometry.path_errors import PathError, PathSpecError
from sr4c_contour.core.geometry.paths import build_path, PATH_NAMES
from sr4c_contour.core.geometry.quintic_paths import QuinticSplinePath, RestToRestQuinticPath
from sr4c_contour.core.geometry.via_points import via_points

SPEC = LemniscateSpec()


def _bernoulli_residual(points, spec=SPEC):
    """Residual of (y^2 + z^2)^2 = a^2 (y^2 - z^2), relative to the centre, in m^4 / a^4."""
    y = points[..., 1]
    z = points[..., 2] - spec.center_z_m
    return ((y * y + z * z) ** 2 - spec.a_m ** 2 * (y * y - z * z)) / spec.a_m ** 4


def _one_sided_limits(path, u, side, span):
    """
    Return the limits of r', r'', r''', r'''' at u from one side of a quintic breakpoint.

    On one piece r^(k) is a polynomial of degree 5 - k, so a fit of that degree to samples
    inside the piece is exact up to rounding; r'''' is the derivative of the r''' fit. Also
    return the largest |r^(k)| over the samples, as the scale of that derivative nearby.
    """
    x = np.linspace(0.1, 0.9, 9)
    d = path.derivatives(u + side * span * x, 3)
    limits, scales = [], []
    for k in (1, 2, 3):
        fits = [np.polynomial.Polynomial.fit(side * x, d[k][:, i], 5 - k) for i in range(3)]
        limits.append(np.array([f(0.0) for f in fits]))
        scales.append(np.max(np.linalg.norm(d[k], axis=-1)))
    fourth = np.array([[f.deriv()(side * xi) for f in fits] for xi in x]) / span
    limits.append(np.array([f.deriv()(0.0) for f in fits]) / span)
    scales.append(np.max(np.linalg.norm(fourth, axis=-1)))
    return limits, scales


def _max_relative_jumps(path, u_left, u_right, span):
    """Return max_i |r^(k)(u_i+) - r^(k)(u_i-)| / (nearby max |r^(k)|) for k = 1..4."""
    jumps = np.zeros(4)
    for ul, ur in zip(u_left, u_right):
        left, left_scale = _one_sided_limits(path, ul, -1.0, span)
        right, right_scale = _one_sided_limits(path, ur, 1.0, span)
        for k in range(4):
            jumps[k] = max(jumps[k], np.linalg.norm(right[k] - left[k])
                           / max(left_scale[k], right_scale[k]))
    return jumps


# ---------------------------------------------------------------- specification


@pytest.mark.parametrize('kwargs, match', [
    ({'a_m': 0.0}, 'a_m must be positive, got 0.0'),
    ({'a_m': float('nan')}, 'a_m must be a finite number'),
    ({'x_m': '0.42'}, 'x_m must be a finite number'),
    ({'n_points': 3}, 'n_points must be at least degree \\+ 1 = 4, got 3'),
    ({'n_points': 316.0}, 'n_points must be a positive integer'),
    ({'degree': 0}, 'degree must be a positive integer, got 0'),
    ({'degree': True}, 'degree must be a positive integer, got True'),
    ({'parametrisation': 'polar'}, 'parametrisation must be one of rational, paper_literal, '
                                   "paper_lobes; got 'polar'"),
    ({'parametrisation': 'paper_lobes', 'n_points': 315}, 'must be even'),
    ({'parametrisation': 'paper_lobes', 'n_points': 320}, 'more than the pi/2'),
    ({'paper_step_rad': -0.01}, 'paper_step_rad must be positive'),
])
def test_bad_spec_raises(kwargs, match):
    """Every invalid field raises PathSpecError (a ValueError) naming the field and value."""
    with pytest.raises(PathSpecError, match=match):
        LemniscateSpec(**kwargs)
    assert issubclass(PathSpecError, ValueError)


def test_rational_control_points_are_a_closed_figure_eight():
    """Default reading: 316 points on Bernoulli's lemniscate, first == last, one crossing."""
    points = lemniscate_control_points()
    assert points.shape == (316, 3)
    np.testing.assert_array_equal(points[0], points[-1])
    np.testing.assert_array_equal(points[:, 0], SPEC.x_m)
    # On the implicit curve to rounding (values are O(1) in units of a^4).
    assert np.max(np.abs(_bernoulli_residual(points))) < 1e-14
    np.testing.assert_allclose(points[0], [0.420, 0.100, 0.715], atol=1e-15)
    assert np.max(np.abs(points[:, 1])) == pytest.approx(SPEC.a_m, abs=1e-15)
    # Figure-eight: y changes sign exactly twice per lap (through the crossing, twice).
    signs = np.sign(points[:-1, 1])
    assert np.count_nonzero(signs[1:] != signs[:-1]) == 2


def test_paper_literal_reading_is_broken_as_documented():
    """Eq. 36 literally: 157 of 316 points undefined, clipped onto the centre; open curve."""
    spec = LemniscateSpec(parametrisation='paper_literal')
    points = lemniscate_control_points(spec)
    centre = np.array([spec.x_m, 0.0, spec.center_z_m])
    at_centre = np.linalg.norm(points - centre, axis=1) == 0.0
    assert np.count_nonzero(at_centre) == 157
    assert np.linalg.norm(points[0] - points[-1]) > 0.19
    assert np.max(np.abs(_bernoulli_residual(points))) < 1e-14


def test_paper_lobes_reading_is_open_with_corners():
    """The two valid lobes: 158 points each, start at the centre, 4 mm gap, same sense."""
    spec = LemniscateSpec(parametrisation='paper_lobes')
    points = lemniscate_control_points(spec)
    centre = np.array([spec.x_m, 0.0, spec.center_z_m])
    assert points.shape == (316, 3)
    assert np.max(np.abs(_bernoulli_residual(points))) < 1e-14
    # cos(2 theta) at theta = -pi/4 is 6e-17, not 0: its square root puts the first point
    # a * 8e-9 = 8e-10 m from the centre.
    assert np.linalg.norm(points[0] - centre) < 1e-9
    assert 3.5e-3 < np.linalg.norm(points[-1] - points[0]) < 4.5e-3
    rel = points[:, 1:] - centre[1:]
    cross = rel[:-1, 0] * rel[1:, 1] - rel[:-1, 1] * rel[1:, 0]
    # Skip the steps to or from the points at the centre, where the cross product is ~0.
    lobe_1, lobe_2 = cross[1:157], cross[159:]
    # Both lobes turn counter-clockwise about the centre: not a figure-eight.
    assert np.all(lobe_1 > 0.0) and np.all(lobe_2 > 0.0)


# ---------------------------------------------------------------- exact lemniscate


def test_exact_lemniscate_is_a_closed_parametric_curve_through_the_points():
    """The exact curve implements the protocol, lies on the implicit curve, hits u_i."""
    curve = exact_lemniscate()
    assert isinstance(curve, ExactLemniscate) and isinstance(curve, ParametricCurve)
    assert curve.is_closed and (curve.u_start, curve.u_end) == (0.0, 1.0)
    u = np.linspace(0.0, 1.0, 10001)
    assert np.max(np.abs(_bernoulli_residual(curve.derivatives(u, 0)[0]))) < 1e-14
    points = lemniscate_control_points()
    np.testing.assert_allclose(curve.derivatives(np.arange(316) / 315, 0)[0], points,
                               rtol=0.0, atol=1e-16)
    assert curve.derivatives(0.3, 3).shape == (4, 3)
    assert curve.derivatives(np.zeros((2, 5)), 1).shape == (2, 2, 5, 3)


def test_exact_lemniscate_derivatives_match_finite_differences():
    """Analytic r', r'', r''' against central differences of the order below."""
    curve = exact_lemniscate()
    u = np.linspace(0.013, 0.987, 41)
    h = 1e-5
    d = curve.derivatives(u, 3)
    plus, minus = curve.derivatives(u + h, 3), curve.derivatives(u - h, 3)
    for k in range(3):
        fd = (plus[k] - minus[k]) / (2.0 * h)
        # Truncation h^2/6 |r^(k+3)| with |r^(k+3)| <~ a (4 pi)^(k+3) * 3, plus rounding
        # eps |r^(k)| / h; both are < 1e-5 of |r^(k+1)|'s scale a (4 pi)^(k+1).
        scale = SPEC.a_m * (4.0 * math.pi) ** (k + 1)
        np.testing.assert_allclose(fd, d[k + 1], rtol=0.0, atol=1e-5 * scale)


def test_exact_lemniscate_float_and_array_give_the_same_bits():
    """One kernel for both: a float u and the same u in an array agree bit for bit."""
    curve = exact_lemniscate()
    u = np.concatenate((np.linspace(-0.1, 1.1, 241), [0.25, 0.75, -0.0]))
    vector = curve.derivatives(u, 3)
    scalar = np.stack([curve.derivatives(float(x), 3) for x in u], axis=1)
    np.testing.assert_array_equal(scalar.view(np.int64), vector.view(np.int64))
    # Clipped to [0, 1]: the ends hold.
    np.testing.assert_array_equal(vector[:, 0], curve.derivatives(0.0, 3))


def test_exact_lemniscate_rejects_bad_order():
    """max_order outside 0..3 raises PathError."""
    with pytest.raises(PathError, match='max_order must be an integer in 0..3, got 4'):
        exact_lemniscate().derivatives(0.1, 4)


# ---------------------------------------------------------------- the commanded NURBS


def test_nurbs_is_the_papers_curve():
    """Clamped uniform knots (320 for 316 points, degree 3), unit weights, closed."""
    nurbs = lemniscate_nurbs()
    assert isinstance(nurbs, ParametricCurve)
    assert nurbs.is_closed
    knots = np.asarray(nurbs.knots)
    assert knots.size == 320
    np.testing.assert_array_equal(knots[:4], 0.0)
    np.testing.assert_array_equal(knots[-4:], 1.0)
    np.testing.assert_allclose(knots[4:-4], np.arange(1, 313) / 313, rtol=0, atol=1e-15)
    np.testing.assert_allclose(nurbs.derivatives(0.0, 0)[0], lemniscate_control_points()[0])


def _distance_to_exact(point, exact, t_guess, dt):
    """Return the distance from point to the exact lemniscate near parameter t_guess."""
    result = minimize_scalar(
        lambda u: np.sum((exact.derivatives(u, 0)[0] - point) ** 2),
        bounds=(t_guess - dt, t_guess + dt), method='bounded',
        options={'xatol': 1e-12})
    return math.sqrt(result.fun), result.x


def test_nurbs_lies_inside_the_exact_lemniscate_by_tens_of_micrometres():
    """
    Max deviation NURBS vs exact lemniscate is 10..40 um (PAPER-NOTES: ~26 um, RMS ~11 um).

    Independent of any projection module: dense samples of both curves give a starting
    parameter on the exact curve, minimize_scalar refines it in a bracket of +-2 samples.
    """
    nurbs, exact = lemniscate_nurbs(), exact_lemniscate()
    u = np.linspace(0.0, 1.0, 1201)[:-1]
    samples = nurbs.derivatives(u, 0)[0]
    dense_u = np.linspace(0.0, 1.0, 20001)
    dense = exact.derivatives(dense_u, 0)[0]
    distances = np.empty(u.size)
    inside = np.empty(u.size, dtype=bool)
    for i, point in enumerate(samples):
        # The nearest exact point follows the NURBS parameter; searching near u keeps the
        # crossing from jumping to the other branch.
        window = np.abs(dense_u - u[i]) < 0.01
        j = np.flatnonzero(window)[np.argmin(np.linalg.norm(dense[window] - point, axis=1))]
        distances[i], foot_u = _distance_to_exact(point, exact, dense_u[j], 1e-4)
        d = exact.derivatives(foot_u, 2)
        tangent = d[1] / np.linalg.norm(d[1])
        curvature_vector = d[2] - np.dot(d[2], tangent) * tangent
        inside[i] = np.dot(point - d[0], curvature_vector) > 0.0
    max_um, rms_um = 1e6 * distances.max(), 1e6 * math.sqrt(np.mean(distances ** 2))
    assert 10.0 < max_um < 40.0, max_um
    assert 5.0 < rms_um < 20.0, rms_um
    # "Inside": towards the centre of curvature wherever the deviation is noticeable.
    assert np.all(inside[distances > 1e-6])


# ---------------------------------------------------------------- rest-to-rest quintic


def test_rest_to_rest_matches_textbook_formula():
    """r(u) = p_i + (p_{i+1} - p_i)(10 tau^3 - 15 tau^4 + 6 tau^5) and its derivatives."""
    rng = np.random.default_rng(7)
    points = rng.uniform(-0.1, 0.1, size=(9, 3))
    path = RestToRestQuinticPath(points)
    u = rng.uniform(0.0, 1.0, 200)
    i = np.minimum((u * 8).astype(int), 7)
    tau = u * 8 - i
    dp = points[i + 1] - points[i]
    shape = [10 * tau ** 3 - 15 * tau ** 4 + 6 * tau ** 5,
             8 * (30 * tau ** 2 - 60 * tau ** 3 + 30 * tau ** 4),
             64 * (60 * tau - 180 * tau ** 2 + 120 * tau ** 3),
             512 * (60 - 360 * tau + 360 * tau ** 2)]
    d = path.derivatives(u, 3)
    for k in range(4):
        expected = (points[i] if k == 0 else 0.0) + dp * shape[k][:, None]
        # Power-basis coefficients grow like 8^k / h^5: allow 1e-12 relative to the scale.
        np.testing.assert_allclose(d[k], expected, rtol=0.0, atol=1e-12 * 8 ** k * 512)
    # Second implementation: scipy's own Hermite construction in the Bernstein basis.
    other = BPoly.from_derivatives(np.linspace(0, 1, 9),
                                   [np.stack((p, 0 * p, 0 * p)) for p in points])
    np.testing.assert_allclose(d[0], other(u), rtol=0.0, atol=1e-15)


def test_rest_to_rest_stops_at_every_via_point():
    """Passes through every via point with zero parametric velocity and acceleration."""
    points = lemniscate_control_points()
    path = RestToRestQuinticPath(points)
    assert path.is_closed
    d = path.derivatives(np.linspace(0.0, 1.0, points.shape[0]), 3)
    # Each piece starts at its via point exactly; the end u = 1 is the last piece at tau = 1.
    np.testing.assert_array_equal(d[0][:-1], points[:-1])
    np.testing.assert_allclose(d[0][-1], points[-1], rtol=0.0, atol=1e-15)
    # r' and r'' vanish up to the rounding of the power basis (|c| ~ |dp| * 315^5 ~ 1e10).
    assert np.max(np.abs(d[1])) < 1e-9 and np.max(np.abs(d[2])) < 1e-6
    assert np.min(np.linalg.norm(d[3], axis=-1)) > 1.0  # but the jerk does not
    np.testing.assert_array_equal(path.breakpoints, np.linspace(0.0, 1.0, 316))
    assert not RestToRestQuinticPath(points[:100]).is_closed


def test_rest_to_rest_third_derivative_jumps():
    """Negative control of the continuity check: r''' jumps at the via points."""
    path = RestToRestQuinticPath(lemniscate_control_points())
    u = np.arange(1, 315, 37) / 315
    jumps = _max_relative_jumps(path, u, u, 1.0 / 315)
    assert jumps[0] < 1e-9 and jumps[1] < 1e-9
    assert jumps[2] > 0.1


# ---------------------------------------------------------------- quintic spline


def test_quintic_spline_interpolates_and_is_c4():
    """Periodic quintic spline: through the vias, r' .. r'''' continuous, also across u = 0."""
    points = lemniscate_control_points()
    path = QuinticSplinePath(points)
    assert path.is_closed and path.periodic
    vias = np.linspace(0.0, 1.0, 316)
    np.testing.assert_allclose(path.derivatives(vias, 0)[0], points, rtol=0.0, atol=1e-15)
    interior = vias[1:-1:13]
    # The fits are exact for polynomial pieces; what is left is rounding, ~1e-10 relative.
    jumps = _max_relative_jumps(path, interior, interior, 1.0 / 315)
    assert np.all(jumps < 1e-7), jumps
    wrap = _max_relative_jumps(path, [1.0], [0.0], 1.0 / 315)
    assert np.all(wrap < 1e-7), wrap


def test_open_quintic_spline_is_not_a_knot_and_matches_scipy():
    """periodic=False: not-a-knot spline, same values as scipy's BSpline it is built from."""
    points = lemniscate_control_points(LemniscateSpec(parametrisation='paper_lobes'))
    path = QuinticSplinePath(points, periodic=False)
    assert not path.is_closed and not path.periodic
    u_via = np.linspace(0.0, 1.0, 316)
    reference = make_interp_spline(u_via, points, k=5)
    u = np.linspace(0.0, 1.0, 3001)
    d = path.derivatives(u, 3)
    for k in range(4):
        np.testing.assert_allclose(d[k], reference.derivative(k)(u) if k else reference(u),
                                   rtol=1e-9, atol=1e-12 * 315 ** k)


def test_quintic_spline_rejects_open_vias_when_periodic():
    """periodic=True with first != last raises and suggests periodic=False."""
    points = lemniscate_control_points()[:200]
    with pytest.raises(PathError, match='needs first == last via point.*periodic=False'):
        QuinticSplinePath(points)
    with pytest.raises(PathError, match='at least 6 via points, got 5'):
        QuinticSplinePath(points[:5], periodic=False)


@pytest.mark.parametrize('bad, match', [
    (np.zeros((5, 2)), r'shape \(N, 3\), got \(5, 2\)'),
    (np.zeros((1, 3)), 'at least 2 via points, got 1'),
    (np.full((3, 3), np.nan), 'must be finite'),
])
def test_bad_via_points_raise(bad, match):
    """Bad via arrays raise PathError with the shape or count."""
    with pytest.raises(PathError, match=match):
        RestToRestQuinticPath(bad)


# ---------------------------------------------------------------- via points and factory


def test_via_points_from_control_points_and_nurbs():
    """'control_points' are the lemniscate points; 'nurbs_samples' lie on the NURBS."""
    np.testing.assert_array_equal(via_points('control_points'), lemniscate_control_points())
    nurbs = lemniscate_nurbs()
    equal_u = via_points('nurbs_samples', n_points=101)
    np.testing.assert_allclose(equal_u, nurbs.derivatives(np.linspace(0, 1, 101), 0)[0],
                               rtol=0.0, atol=1e-15)
    np.testing.assert_array_equal(equal_u[0], equal_u[-1])
    equal_s = via_points('nurbs_samples', sampling='equal_arc_length', n_points=101)
    np.testing.assert_array_equal(equal_s[0], equal_s[-1])
    step_m = ArcLengthMap(nurbs).length_m / 100
    # A chord is shorter than its arc by kappa^2 ds^3 / 24 <= 34^2 * 5.2e-3^3 / 24 ~ 7e-6 m,
    # i.e. by at most 0.14 % here: chords of equal arcs agree to 2e-3.
    chords = np.linalg.norm(np.diff(equal_s, axis=0), axis=1)
    assert np.all(chords <= step_m * (1.0 + 1e-9)) and np.all(chords > step_m * (1.0 - 2e-3))
    # Equal-u samples are not equally spaced (the clamped ends are traversed faster).
    spacing = np.linalg.norm(np.diff(equal_u, axis=0), axis=1)
    assert spacing.max() > 1.3 * step_m and spacing.min() < 0.9 * step_m


@pytest.mark.parametrize('kwargs, match', [
    ({'source': 'exact'}, "source must be one of control_points, nurbs_samples; got 'exact'"),
    ({'source': 'nurbs_samples', 'sampling': 'random'}, 'sampling must be one of'),
    ({'source': 'nurbs_samples', 'n_points': 1}, 'n_points must be an integer >= 2, got 1'),
    ({'source': 'control_points', 'n_points': 100}, 'does not apply to source'),
])
def test_bad_via_point_options_raise(kwargs, match):
    """Unknown sources/samplings and bad counts raise PathSpecError."""
    with pytest.raises(PathSpecError, match=match):
        via_points(**kwargs)


def test_build_path_by_name():
    """Each name builds its path type; options reach the spec and the via points."""
    nurbs = build_path('nurbs')
    assert nurbs.is_closed
    rest = build_path('quintic_rest_to_rest', a_m=0.05)
    assert isinstance(rest, RestToRestQuinticPath)
    assert np.max(np.abs(rest.via_points[:, 1])) == pytest.approx(0.05, abs=1e-15)
    spline = build_path('quintic_spline', via_source='nurbs_samples', n_via=64)
    assert isinstance(spline, QuinticSplinePath) and spline.periodic
    assert spline.via_points.shape == (64, 3)
    lobes = build_path('quintic_spline', parametrisation='paper_lobes')
    assert not lobes.periodic and not lobes.is_closed
    spec = LemniscateSpec(n_points=100)
    assert build_path('quintic_spline', spec=spec).via_points.shape == (100, 3)


@pytest.mark.parametrize('name, options, match', [
    ('bspline', {}, 'path name must be one of ' + ', '.join(PATH_NAMES) + "; got 'bspline'"),
    ('nurbs', {'via_source': 'control_points'}, "unknown option.*via_source.*for path 'nurbs'"),
    ('quintic_rest_to_rest', {'periodic': True}, 'unknown option.*periodic'),
    ('quintic_spline', {'a_m': -1.0}, 'a_m must be positive'),
    ('quintic_spline', {'spec': {'a_m': 0.1}}, 'spec must be a LemniscateSpec, got dict'),
])
def test_build_path_errors(name, options, match):
    """Unknown names list the allowed ones; unknown options and bad values are named."""
    with pytest.raises(PathSpecError, match=match):
        build_path(name, **options)
