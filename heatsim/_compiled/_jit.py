"""The one import of numba in heatsim (house style: compiled code in one place).

``jit(f)`` compiles a kernel in nopython mode with the GIL released and an on-disk cache;
``jit_inline(f)`` also inlines it into its compiled callers; ``jit_parallel(f)`` compiles it with
numba's parallel loops (``prange`` runs its iterations on the threads of numba's pool; in a
`jit` kernel it is a plain ``range``). ``get_num_threads`` / ``set_num_threads`` read and set
the threads the parallel kernels of the calling thread use (at most ``MAX_THREADS``, numba's
pool). Without
numba (it is a declared dependency, so only in a broken install) ``jit`` returns the Python
function unchanged and ``HAVE_NUMBA`` is False: the callers then take their numpy twins.

The on-disk cache is keyed by the sources of this package (`sources_key`): numba invalidates a
cached kernel when *its own* source file changes, not when a kernel it calls in another module
does (the callee's machine code is part of the caller's cache entry), so a driver of
``whole_step.py`` cached before an edit of ``step_phases.py`` would call a phase with its old
signature. Unless ``NUMBA_CACHE_DIR`` is set, the cache therefore lives in
``heatsim/_compiled/__pycache__/numba-<key>``, a new folder whenever any source of
``heatsim/_compiled`` changes (the default numba location when that folder is not writable).
"""

from __future__ import annotations

import hashlib
import os
import types
from pathlib import Path

try:  # numba is a declared dependency; the numpy twins are the reference
    import numba
    from numba import njit, prange
except ImportError:  # pragma: no cover
    numba = njit = None
    prange = range

__all__ = ["HAVE_NUMBA", "MAX_THREADS", "sources_key", "jit", "jit_inline", "jit_parallel",
           "jit_pair", "jit_variant", "prange", "get_num_threads", "set_num_threads"]

HAVE_NUMBA = njit is not None
#: threads of numba's pool (NUMBA_NUM_THREADS; default: the logical CPUs); 1 without numba
MAX_THREADS = int(numba.config.NUMBA_NUM_THREADS) if HAVE_NUMBA else 1


def sources_key(folder: Path | None = None) -> str:
    """16 hex digits of the SHA-256 of every ``*.py`` file of ``folder`` (default: this package),
    names and bytes in name order: the key of the compiled kernels' on-disk cache."""
    folder = Path(__file__).parent if folder is None else Path(folder)
    h = hashlib.sha256()
    for path in sorted(folder.glob("*.py")):
        h.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()[:16]


def _keyed_cache_dir() -> Path | None:
    """``__pycache__/numba-<sources_key>`` beside this file, or None when it cannot be written."""
    pycache = Path(__file__).parent / "__pycache__"
    try:
        pycache.mkdir(exist_ok=True)
    except OSError:
        return None
    return pycache / f"numba-{sources_key()}" if os.access(pycache, os.W_OK) else None


if HAVE_NUMBA and not os.environ.get("NUMBA_CACHE_DIR"):
    _dir = _keyed_cache_dir()
    if _dir is not None:
        numba.config.CACHE_DIR = str(_dir)


def jit(f):
    """``f`` compiled by numba (``cache=True, nogil=True``, IEEE arithmetic), or ``f`` itself."""
    return f if njit is None else njit(cache=True, nogil=True)(f)


def jit_inline(f):
    """As `jit`, and inlined into every compiled caller at numba-IR level (``inline="always"``):
    for a small function called in a loop with array arguments (e.g. the per-edge Eq. 18 force),
    where an out-of-line call would pay reference counting per iteration."""
    return f if njit is None else njit(cache=True, nogil=True, inline="always")(f)


def jit_parallel(f):
    """As `jit`, with numba's parallel loops (``parallel=True``): ``prange`` loops are split
    over the pool's threads (static contiguous chunks). Use only loops whose iterations write
    disjoint data, so results do not depend on the thread count."""
    return f if njit is None else njit(cache=True, nogil=True, parallel=True)(f)


def _renamed(f, suffix: str, rebind: dict):
    """A copy of the Python function ``f`` named ``<name>_<suffix>`` (its own entry in numba's
    on-disk cache), with the globals in ``rebind`` replaced."""
    code = f.__code__
    name = f"{code.co_name}_{suffix}"
    code = code.replace(co_name=name, co_qualname=f"{code.co_qualname}_{suffix}")
    glb = dict(f.__globals__, **rebind) if rebind else f.__globals__
    fp = types.FunctionType(code, glb, name, f.__defaults__, f.__closure__)
    fp.__qualname__ = code.co_qualname
    fp.__module__ = f.__module__
    fp.__doc__ = f.__doc__
    return fp


def jit_pair(f):
    """``(serial, parallel)`` compiled copies of one kernel source: `jit` and `jit_parallel`
    (the parallel one from a copy named ``<name>_par``)."""
    if njit is None:
        return f, f
    return jit(f), jit_parallel(_renamed(f, "par", {}))


def jit_variant(f, suffix: str, **rebind):
    """A `jit` copy of ``f`` named ``<name>_<suffix>`` whose global names in ``rebind`` refer
    to other objects (e.g. a driver calling the parallel copies of its phases). The globals are
    read when the copy is made: call it after the module's other definitions."""
    if njit is None:
        return _renamed(f, suffix, rebind)
    return jit(_renamed(f, suffix, rebind))


def get_num_threads() -> int:
    """Threads the parallel kernels of the calling thread use (1 without numba)."""
    return int(numba.get_num_threads()) if HAVE_NUMBA else 1


def set_num_threads(n: int) -> None:
    """Set the threads of the parallel kernels of the calling thread (1 <= n <= MAX_THREADS)."""
    if HAVE_NUMBA:
        numba.set_num_threads(int(n))
