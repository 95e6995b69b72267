"""Contouring control of the SR4C arm along NURBS paths (Wang et al., Symmetry 2022)."""
