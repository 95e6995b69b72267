"""Via points of the five-order polynomial paths: the lemniscate's points or NURBS samples."""

import enum

import numpy as np

from sr4c_contour.core.geometry.arc_length import ArcLengthMap
from sr4c_contour.core.geometry.lemniscate import (default_spec, lemniscate_control_points,
                                                   lemniscate_nurbs, LemniscateSpec)
from sr4c_contour.core.geometry.path_errors import check_choice, PathSpecError


class ViaPointSource(enum.StrEnum):
    """Where the via points of the quintic paths come from (see :func:`via_points`)."""

    CONTROL_POINTS = 'control_points'
    NURBS_SAMPLES = 'nurbs_samples'


VIA_SOURCES: tuple[str, ...] = tuple(member.value for member in ViaPointSource)
VIA_SAMPLINGS: tuple[str, ...] = ('equal_u', 'equal_arc_length')


def via_points(source: str, spec: 'LemniscateSpec | None' = None, sampling: str = 'equal_u',
               n_points: 'int | None' = None) -> np.ndarray:
    """
    Return the points the five-order polynomial paths pass through.

    :param source: ``'control_points'`` (the lemniscate points of the spec, which lie on the
        exact lemniscate) or ``'nurbs_samples'`` (points sampled on the commanded NURBS).
    :param spec: lemniscate parameters; default LemniscateSpec().
    :param sampling: for 'nurbs_samples': ``'equal_u'`` or ``'equal_arc_length'``.
    :param n_points: for 'nurbs_samples': number of samples, default spec.n_points.
    :return: array (N, 3) in metres; last row == first row when the NURBS is closed.
    :raises PathSpecError: for an unknown source or sampling, or a bad n_points.
    """
    check_choice('source', source, VIA_SOURCES)
    check_choice('sampling', sampling, VIA_SAMPLINGS)
    spec = default_spec(spec)
    if source == 'control_points':
        if n_points is not None and n_points != spec.n_points:
            raise PathSpecError(f'n_points={n_points!r} does not apply to source '
                                f"'control_points' (they are the spec's {spec.n_points} points)")
        return lemniscate_control_points(spec)
    if n_points is None:
        n_points = spec.n_points
    if isinstance(n_points, bool) or not isinstance(n_points, int) or n_points < 2:
        raise PathSpecError(f'n_points must be an integer >= 2, got {n_points!r}')
    nurbs = lemniscate_nurbs(spec)
    if sampling == 'equal_u':
        u = np.linspace(nurbs.u_start, nurbs.u_end, n_points)
    else:
        arc = ArcLengthMap(nurbs)
        u = arc.u_of_s(np.linspace(0.0, arc.length_m, n_points))
        u[0], u[-1] = nurbs.u_start, nurbs.u_end
    points = nurbs.derivatives(u, 0)[0]
    if nurbs.is_closed:
        points[-1] = points[0]
    return points
