"""
The comparison paths by name: the lemniscate NURBS and the two five-order polynomial paths.

The lemniscate and its readings are :mod:`~sr4c_contour.core.geometry.lemniscate`, the quintic
paths :mod:`~sr4c_contour.core.geometry.quintic_paths`, the points they pass through
:mod:`~sr4c_contour.core.geometry.via_points`.
"""

from dataclasses import fields, replace
from typing import Any

import numpy as np

from sr4c_contour.core.geometry.curve import ParametricCurve
from sr4c_contour.core.geometry.lemniscate import default_spec, lemniscate_nurbs, LemniscateSpec
from sr4c_contour.core.geometry.path_errors import check_choice, PathSpecError
from sr4c_contour.core.geometry.quintic_paths import (CLOSED_TOL_M, QuinticSplinePath,
                                                      RestToRestQuinticPath)
from sr4c_contour.core.geometry.via_points import via_points

PATH_NAMES: tuple[str, ...] = ('nurbs', 'quintic_rest_to_rest', 'quintic_spline')

_VIA_OPTIONS = ('via_source', 'via_sampling', 'n_via')
_SPEC_FIELDS = tuple(f.name for f in fields(LemniscateSpec))


def build_path(name: str, **options: Any) -> ParametricCurve:
    """
    Build one of the comparison paths by name.

    Options: ``spec`` (a LemniscateSpec) and/or any LemniscateSpec field as an override
    (``a_m=0.05``); for the quintic paths also ``via_source`` (default 'control_points'),
    ``via_sampling`` (default 'equal_u'), ``n_via`` (see
    :func:`~sr4c_contour.core.geometry.via_points.via_points`); for 'quintic_spline' ``periodic``
    (default: whether the via set is closed).

    :param name: one of ``PATH_NAMES``.
    :param options: see above.
    :return: the path, a ParametricCurve on u in [0, 1].
    :raises PathSpecError: for an unknown name or option, or bad values.
    """
    check_choice('path name', name, PATH_NAMES)
    allowed = ('spec',) + _SPEC_FIELDS
    if name != 'nurbs':
        allowed += _VIA_OPTIONS
    if name == 'quintic_spline':
        allowed += ('periodic',)
    unknown = sorted(set(options) - set(allowed))
    if unknown:
        raise PathSpecError(f'unknown option(s) {", ".join(unknown)} for path {name!r}; '
                            f'allowed: {", ".join(allowed)}')
    spec = default_spec(options.get('spec'))
    overrides = {key: options[key] for key in _SPEC_FIELDS if key in options}
    if overrides:
        spec = replace(spec, **overrides)
    if name == 'nurbs':
        return lemniscate_nurbs(spec)
    points = via_points(options.get('via_source', 'control_points'), spec,
                        options.get('via_sampling', 'equal_u'), options.get('n_via'))
    if name == 'quintic_rest_to_rest':
        return RestToRestQuinticPath(points)
    periodic = options.get('periodic')
    if periodic is None:
        periodic = bool(np.linalg.norm(points[0] - points[-1]) <= CLOSED_TOL_M)
    return QuinticSplinePath(points, periodic=periodic)
