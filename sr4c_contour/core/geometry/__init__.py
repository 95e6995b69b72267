"""Geometry: NURBS and quintic paths, foot points, arc length, time laws, local frame, errors."""
