"""
The one way the core compiles a kernel: numba ``njit`` with an on-disk cache.

A kernel is a plain Python function on floats and float arrays that the core calls where a
formula runs thousands of times per simulated second (plant substeps, NURBS and lemniscate
evaluation, time laws, foot-point Newton). Each formula has this one implementation: arrays and
scalars go through the same compiled code, so there is no numpy twin to keep in step.

Options, and why:

- ``cache=True``, in a directory named after the core's sources
  (``$XDG_CACHE_HOME/sr4c_contour/numba-<hash>``, default ``~/.cache``): nodes load the
  machine code instead of compiling at each start (``scripts/bootstrap.sh`` fills it once per
  change of the core). numba itself checks only the source file of a cached function, not the
  kernels it calls from other modules, so after an edit of one kernel another module's could
  silently run the old one; a directory per state of the sources (:func:`source_stamp`) rules
  that out. ``NUMBA_CACHE_DIR``, if set, wins; where the directory cannot be written numba
  keeps its own choice (next to the module, else its user-wide directory).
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

import hashlib
import os
import pathlib
import tempfile
import types
from typing import Any, Callable, Optional, TypeVar

import numba

Function = TypeVar('Function', bound=Callable)
CORE = pathlib.Path(__file__).resolve().parent


def source_stamp(root: pathlib.Path = CORE) -> str:
    """
    Return a hash of the core's Python sources (their relative paths and contents).

    :param root: the package directory whose ``*.py`` files are hashed (default: the core).
    :return: 16 hex digits.
    """
    digest = hashlib.sha256()
    for path in sorted(root.rglob('*.py')):
        digest.update(path.relative_to(root).as_posix().encode() + b'\0')
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def _cache_directory() -> Optional[str]:
    """Return the writable cache directory of these sources, or None to leave numba's."""
    if os.environ.get('NUMBA_CACHE_DIR'):
        return None
    base = os.environ.get('XDG_CACHE_HOME') or os.path.join(os.path.expanduser('~'), '.cache')
    path = os.path.join(base, 'sr4c_contour', f'numba-{source_stamp()}')
    try:
        os.makedirs(path, exist_ok=True)
        tempfile.TemporaryFile(dir=path).close()
    except OSError:
        return None
    return path


#: Where the kernels of this state of the sources are cached (None: numba's default).
CACHE_DIR = _cache_directory()
if CACHE_DIR is not None:
    # Read by numba when a dispatcher with cache=True is made, i.e. at each kernel's
    # decoration below this module's import.
    numba.config.CACHE_DIR = CACHE_DIR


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


#: Kernels made by :func:`bound_kernel`, by (module, name).
_BOUND: dict[tuple[str, str], Callable] = {}


def bound_kernel(function: Function, name: str, **bound: Any) -> Function:
    """
    Return the compiled copy of ``function`` with ``bound`` globals, made once per name.

    :func:`kernel` of :func:`with_globals`, kept so that every caller that binds the same
    function under the same name (e.g. one name per curve kind's point kernel) gets the same
    dispatcher: compiled, or loaded from numba's on-disk cache, at its first call only.

    :param function: a numba-compatible function that reads the bound names as globals.
    :param name: name of the copy (unique within the function's module for this binding).
    :param bound: global name -> object seen by the copy.
    :return: the compiled dispatcher.
    """
    key = (function.__module__, name)
    compiled = _BOUND.get(key)
    if compiled is None:
        compiled = _BOUND[key] = kernel(with_globals(function, name, **bound))
    return compiled
