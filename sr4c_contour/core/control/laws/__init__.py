"""The control laws, one module each; :mod:`sr4c_contour.core.control.registry` names them."""
