"""The one import of numba in heatsim (house style: compiled code in one place).

``jit(f)`` compiles a kernel in nopython mode with the GIL released and an on-disk cache;
``jit_inline(f)`` also inlines it into its compiled callers. Without
numba (it is a declared dependency, so only in a broken install) ``jit`` returns the Python
function unchanged and ``HAVE_NUMBA`` is False: the callers then take their numpy twins.

Note on the cache: numba invalidates a cached kernel when *its own* source file changes, not when
a kernel it calls in another module does. ``whole_step.py`` calls ``forces.edge_force``: after
editing ``forces.py`` during development, delete ``heatsim/_compiled/__pycache__``.
"""

from __future__ import annotations

try:  # numba is a declared dependency; the numpy twins are the reference
    from numba import njit
except ImportError:  # pragma: no cover
    njit = None

__all__ = ["HAVE_NUMBA", "jit", "jit_inline"]

HAVE_NUMBA = njit is not None


def jit(f):
    """``f`` compiled by numba (``cache=True, nogil=True``, IEEE arithmetic), or ``f`` itself."""
    return f if njit is None else njit(cache=True, nogil=True)(f)


def jit_inline(f):
    """As `jit`, and inlined into every compiled caller at numba-IR level (``inline="always"``):
    for a small function called in a loop with array arguments (e.g. the per-edge Eq. 18 force),
    where an out-of-line call would pay reference counting per iteration."""
    return f if njit is None else njit(cache=True, nogil=True, inline="always")(f)
