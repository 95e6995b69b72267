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
  ``NUMBA_CACHE_DIR`` if set). numba checks only the source file of the cached function, not
  that of kernels it calls from other modules; ``scripts/bootstrap.sh`` therefore empties the
  install space's cache whenever the core changed.
- ``error_model='numpy'``: a division by zero gives inf/NaN as numpy does instead of raising
  ``ZeroDivisionError``; callers that must refuse such values check the result.
- no ``fastmath``: IEEE arithmetic in the written order, so results do not depend on what the
  compiler would reassociate or fuse.

An algorithm that calls a kernel chosen by the caller (the foot-point Newton calls the curve's
point evaluation) is written once and bound to each callee by :func:`with_globals`: numba
cannot cache a kernel that receives another kernel as an argument (it is a "dynamic global",
numba issue #2956) nor a closure over one (issue #6264), and a kernel passed from Python costs
about 10 us per call to dispatch.
"""

import types
from typing import Any, Callable, TypeVar

import numba

Function = TypeVar('Function', bound=Callable)


def kernel(function: Function) -> Function:
    """
    Compile a function with the core's numba options (lazily, at its first call).

    :param function: a numba-compatible function.
    :return: the compiled dispatcher, called like the function.
    """
    return numba.njit(cache=True, nogil=True, error_model='numpy')(function)


def with_globals(function: Function, name: str, **bound: Any) -> Function:
    """
    Return a copy of a function whose named globals are bound to other objects.

    The copy has the same code (so one implementation) under a name of its own (so numba's
    on-disk cache keeps one entry per binding). Compile it with :func:`kernel`, or call it as
    it is with Python callables bound.

    :param function: a function that reads the bound names as globals.
    :param name: name and qualified name of the copy (unique within the module).
    :param bound: global name -> object seen by the copy.
    :return: the copy.
    """
    namespace = dict(function.__globals__)
    namespace.update(bound)
    copy = types.FunctionType(function.__code__, namespace, name, function.__defaults__)
    copy.__qualname__ = name
    copy.__doc__ = function.__doc__
    copy.__module__ = function.__module__
    return copy
