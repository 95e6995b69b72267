"""The shipped non-planar path: the lemniscate wrapped onto a cylinder, rebuilt from its recipe."""

import math
import pathlib

import numpy as np
from sr4c_contour.core.geometry.arc_length import ArcLengthMap
from sr4c_contour.core.geometry.frenet_rates import frenet_rates
from sr4c_contour.core.geometry.lemniscate import (
    lemniscate_control_points, lemniscate_nurbs, LemniscateSpec)
from sr4c_contour.core.geometry.path_file import load_nurbs_path
from sr4c_contour.core.geometry.plane_normal import plane_normal_of

PATH_FILE = pathlib.Path(__file__).resolve().parents[3] / 'config' / 'lemniscate_cylinder.yaml'
RADIUS_MM, AXIS_X_MM = 150.0, 270.0


def test_control_points_are_the_wrapped_lemniscate():
    """(420, y, z) -> (270 + 150 cos(y/150), 150 sin(y/150), z), written to 1e-9 mm."""
    planar = lemniscate_control_points(LemniscateSpec(x_m=0.42, center_z_m=0.715, a_m=0.1,
                                                      n_points=316)) * 1e3
    angle = planar[:, 1] / RADIUS_MM
    wrapped = np.column_stack([AXIS_X_MM + RADIUS_MM * np.cos(angle),
                               RADIUS_MM * np.sin(angle), planar[:, 2]])
    curve = load_nurbs_path(PATH_FILE)
    np.testing.assert_allclose(curve.control_points * 1e3, wrapped, rtol=0.0, atol=1e-8)
    # On the cylinder: every control point 150 mm from its axis (each coordinate rounded to
    # 5e-10 mm in the file).
    np.testing.assert_allclose(np.hypot(curve.control_points[:, 0] * 1e3 - AXIS_X_MM,
                                        curve.control_points[:, 1] * 1e3), RADIUS_MM,
                               rtol=0.0, atol=1e-9)


def test_the_path_is_closed_non_planar_and_has_torsion_everywhere_defined():
    """
    Closed (laps), not planar, curvature bounded away from zero, torsion tens of 1/m.

    The numbers are those the file's header states; the length is the planar lemniscate's
    NURBS length to 0.1 % (the wrap is an isometry of the control polygon's plane).
    """
    curve = load_nurbs_path(PATH_FILE)
    assert curve.is_closed
    assert plane_normal_of(curve.control_points) is None
    u = np.linspace(0.0, 1.0, 4001)
    d = curve.derivatives(u, 3)
    rates = [frenet_rates(d[1][i], d[2][i], d[3][i], u_dot=1.0, u_ddot=0.0)
             for i in range(len(u))]
    curvature = np.array([r.curvature_per_m for r in rates])
    torsion = np.array([r.torsion_per_m for r in rates])
    assert 3.0 < curvature.min() and curvature.max() < 34.0
    assert 80.0 < np.abs(torsion).max() < 90.0
    depth_mm = (d[0][:, 0].max() - d[0][:, 0].min()) * 1e3
    assert 31.0 < depth_mm < 33.0
    planar = lemniscate_nurbs(LemniscateSpec(x_m=0.42, center_z_m=0.715, a_m=0.1,
                                             n_points=316))
    assert math.isclose(ArcLengthMap(curve).length_m, ArcLengthMap(planar).length_m,
                        rel_tol=1e-3)
