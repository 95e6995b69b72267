"""
The one way the core compiles a kernel: numba ``njit`` with an on-disk cache.

A kernel is a plain Python function on floats and float arrays that the core calls where a
formula runs thousands of times per simulated second (plant substeps, NURBS and lemniscate
evaluation, time laws, foot-point Newton). Each formula has this one implementation: arrays and
scalars go through the same compiled code, so there is no numpy twin to keep in step.

Options, and why:

- ``cache=True``: the machine code is written next to the module (``__pycache__`` of the
  install space, which colcon's user owns) so that nodes do not recompile at each start; where
  that directory is not writable numba falls back to its user-wide cache directory (or
  ``NUMBA_CACHE_DIR`` if set).
- ``error_model='numpy'``: a division by zero gives inf/NaN as numpy does instead of raising
  ``ZeroDivisionError``; callers that must refuse such values check the result.
- no ``fastmath``: IEEE arithmetic in the written order, so results do not depend on what the
  compiler would reassociate or fuse.
"""

from typing import Callable, TypeVar

import numba

Function = TypeVar('Function', bound=Callable)


def kernel(function: Function) -> Function:
    """
    Compile a function with the core's numba options (lazily, at its first call).

    :param function: a numba-compatible function.
    :return: the compiled dispatcher, called like the function.
    """
    return numba.njit(cache=True, nogil=True, error_model='numpy')(function)
