"""Point lists: reading (units required), fitting within a tolerance, closed or open."""

import math
import pathlib

import numpy as np
import pytest

from sr4c_contour.core.geometry.point_fit import fit_points, is_closed_list
from sr4c_contour.core.geometry.point_list import (load_points, PointListError,
                                                   points_from_csv, points_from_mapping)

PROFILE = pathlib.Path(__file__).resolve().parents[3] / 'config' / 'measured_profile.csv'
NOISE_M = 2e-6


def truth(theta: np.ndarray) -> np.ndarray:
    """Return the profile of config/measured_profile.csv without its noise, m."""
    return np.column_stack((0.075 * np.cos(theta) + 0.006 * np.cos(3 * theta),
                            0.045 * np.sin(theta) - 0.004 * np.sin(2 * theta),
                            np.zeros_like(theta)))


def noisy_profile(seed: int = 7) -> np.ndarray:
    """360 points of the profile with 2 um of noise in x and y."""
    rng = np.random.default_rng(seed)
    points = truth(np.radians(np.arange(360.0)))
    points[:, :2] += NOISE_M * rng.standard_normal((360, 2))
    return points


def distances_to(curve, points: np.ndarray) -> np.ndarray:
    """
    Distance of each point to the curve, by sampling (independent of the foot-point solver).

    A coarse global sample (8001) finds each point's neighbourhood, then 20001 samples over
    +-1e-3 in u there: a spacing of 0.04 um on this 394 mm curve, so the sampled distance
    exceeds the true one by at most spacing^2 / (8 d) < 1e-10 m for d >= 2 um.
    """
    coarse_u = np.linspace(curve.u_start, curve.u_end, 8001)
    coarse = curve.point(coarse_u)
    result = np.empty(len(points))
    for i, point in enumerate(points):
        centre = coarse_u[np.argmin(np.linalg.norm(coarse - point, axis=1))]
        u = np.linspace(centre - 1e-3, centre + 1e-3, 20001)
        if curve.is_closed:
            u = np.mod(u - curve.u_start, curve.u_end - curve.u_start) + curve.u_start
        result[i] = np.min(np.linalg.norm(curve.point(np.clip(u, curve.u_start, curve.u_end))
                                          - point, axis=1))
    return result


def test_interpolation_passes_through_every_point():
    """Tolerance 0: every point on the curve to rounding; closed, C2 at the seam."""
    points = noisy_profile()
    curve, report = fit_points(points)
    assert report.closed and curve.is_closed and report.smoothing == 0.0
    assert report.max_distance_m < 1e-15
    d = [curve.derivatives(u, 2) for u in (curve.u_start, curve.u_end)]
    for order, scale in ((1, 1e-12), (2, 1e-9)):
        np.testing.assert_allclose(d[0][order], d[1][order], rtol=0,
                                   atol=scale * np.linalg.norm(d[0][order]))


def test_the_fit_error_is_within_the_tolerance_against_the_points_themselves():
    """
    Tolerance 5 um on 2 um noise: every point within 5 um; the report says how far.

    Oracle: the distance of each point to the fitted curve by sampling (:func:`distances_to`);
    the report's foot-point distances are the true minima, so at most the sampled ones and at
    least them minus the sampling's 1e-10 m.
    """
    points = noisy_profile()
    tolerance = 5e-6
    curve, report = fit_points(points, tolerance)
    sampled = distances_to(curve, points)
    assert sampled.max() <= tolerance + 1e-10
    assert report.max_distance_m == pytest.approx(sampled.max(), abs=1e-10)
    assert report.rms_distance_m == pytest.approx(math.sqrt(np.mean(sampled ** 2)), abs=1e-10)
    assert report.smoothing > 0.0 and report.control_points < len(points)


def test_smoothing_does_not_follow_the_noise():
    """
    The 5 um fit of noisy points stays closer to the noiseless profile than the points are.

    Oracle: the analytic profile. The points scatter about it by 2 um per axis (2.8 um RMS in
    the plane); the fitted curve's RMS distance to it is below the noise's.
    """
    curve, _ = fit_points(noisy_profile(), 5e-6)
    coarse_theta = np.linspace(0.0, 2.0 * math.pi, 3601)
    coarse = truth(coarse_theta)
    gap = []
    for point in curve.point(np.linspace(0.0, 1.0, 2001)):
        # nearest of a coarse sampling, then 4001 samples over +-2 mrad: 75 nm apart
        centre = coarse_theta[np.argmin(np.linalg.norm(coarse - point, axis=1))]
        fine = truth(np.linspace(centre - 2e-3, centre + 2e-3, 4001))
        gap.append(np.min(np.linalg.norm(fine - point, axis=1)))
    assert math.sqrt(np.mean(np.square(gap))) < NOISE_M


def test_open_and_closed_lists():
    """An arc of 300 deg is open, the full profile closed; the key overrides the detection."""
    points = noisy_profile()
    assert is_closed_list(points)
    assert not is_closed_list(points[:300])
    curve, report = fit_points(points[:300], 5e-6)
    assert not report.closed and not curve.is_closed
    _, forced = fit_points(points, 5e-6, closed=False)
    assert not forced.closed


def test_the_shipped_profile_and_its_units(tmp_path):
    """
    config/measured_profile.csv reads in mm; the same points in m and as YAML agree.

    Its points scatter about the analytic profile by the 2 um it was written with.
    """
    points, closed = load_points(PROFILE)
    assert closed is None and points.shape == (360, 3)
    np.testing.assert_array_equal(points[:, 2], 0.0)
    assert np.max(np.abs(points - truth(np.radians(np.arange(360.0))))) < 5 * NOISE_M
    in_m = 'x_m,y_m\n' + '\n'.join(f'{x / 1000!r},{y / 1000!r}' for x, y in
                                   (points[:, :2] * 1000).tolist())
    np.testing.assert_allclose(points_from_csv(in_m), points, rtol=0, atol=1e-18)
    path = tmp_path / 'profile.yaml'
    path.write_text('units: mm\nclosed: true\npoints: [[1, 2, 3], [4, 5, 6]]\n')
    yaml_points, yaml_closed = load_points(path)
    np.testing.assert_array_equal(yaml_points, [[0.001, 0.002, 0.003], [0.004, 0.005, 0.006]])
    assert yaml_closed is True


@pytest.mark.parametrize(('text', 'message'), [
    ('x,y,z\n1,2,3', 'the header must name the columns with one unit'),
    ('x_mm,y_m\n1,2', 'the header must name the columns with one unit'),
    ('# only a comment\n', 'no header line'),
    ('x_mm,y_mm\n1,2,3', r'<csv>:2: expected 2 values, got 3'),
    ('x_mm,y_mm\n1,a', r'<csv>:2: could not convert'),
    ('x_mm,y_mm\n', 'no points after the header'),
])
def test_bad_csv_is_refused(text, message):
    """A header without units, mixed units, a wrong count or a non-number are refused."""
    with pytest.raises(PointListError, match=message):
        points_from_csv(text)


@pytest.mark.parametrize(('data', 'message'), [
    ({'points': [[1, 2, 3]]}, 'units is required'),
    ({'units': 'cm', 'points': [[1, 2, 3]]}, 'units is required'),
    ({'units': 'mm', 'points': [[1, 2, 3]], 'colour': 'red'}, r'unknown key\(s\) colour'),
    ({'units': 'mm', 'points': [[1, 2, 3], [1, 2]]}, 'point 1 must have 3 numbers'),
    ({'units': 'mm', 'points': [[1, 2, float('nan')]]}, 'point 0, column 3'),
    ({'units': 'mm', 'points': [[1, 2, 3]], 'closed': 'yes'}, 'closed must be true or false'),
])
def test_bad_yaml_is_refused(data, message):
    """Units are required; unknown keys, ragged rows, NaN, a non-boolean closed are refused."""
    with pytest.raises(PointListError, match=message):
        points_from_mapping(data)


def test_bad_fits_are_refused():
    """Too few points, a repeated point and a negative tolerance are refused."""
    with pytest.raises(PointListError, match='at least 5 points'):
        fit_points(np.zeros((4, 3)))
    points = noisy_profile()
    points[10] = points[9]
    with pytest.raises(PointListError, match='points 9 and 10 are the same point'):
        fit_points(points)
    with pytest.raises(PointListError, match='tolerance_m must be a finite number >= 0'):
        fit_points(noisy_profile(), -1.0)
