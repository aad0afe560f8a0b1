"""FEM solves cached by the content of the problem they solve.

Runs that pose the same FEM problem (the same solid, supports, contact patch, material, load,
element order and load steps) share one solve, whatever scene, sweep or study they come from:
the key (:func:`problem_key`) is the sha256 of the problem's arrays and numbers, of the solve
kind, and of :func:`code_digest` (the source of ``reference_fem`` and the versions of numpy,
scipy and scikit-fem), so that a change to the solver never reads an old result. An entry is
``<cache>/<key>.npz`` (the :class:`reference_fem.FEMResult` arrays, its scalars and ``info``
as JSON, and the warnings the solve emitted, which a hit emits again), written atomically. A
file that does not read back as a consistent FEMResult (truncated, garbage, arrays of the
wrong shape or not finite) is reported on stderr (one line, ``heatsim: FEM cache entry ...``:
not a warning, which the solves' callers often silence), moved into ``<cache>/corrupt/`` with
a UTC time stamp and counts as a miss: the solve is redone and the entry written again.
One solve per key at a time: :func:`cached` holds ``<cache>/locks/<key>.lock``
(``fcntl.flock``) while it looks the entry up, solves and writes, so that a second process
posing the same problem (two runs of one shared pool, a calibration and the study that reads
it) waits and then reads the entry instead of solving again; the lock goes with its process,
so a holder that crashed or was killed blocks nobody. A solve that fails before its first
state is not cached; a nonlinear path that stops after
some keeps them (``info["stopped"]``, experiments.run.references.solve) and is cached like
any other.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import fcntl
import hashlib
import importlib
import importlib.util
import json
import os
import sys
import warnings
from collections.abc import Callable, Iterator
from functools import lru_cache
from importlib import metadata as _md
from pathlib import Path

import numpy as np

from experiments.atomic import atomic_save_npz, json_default
from experiments.paths import check_name, inside

__all__ = ["code_digest", "problem_key", "load_solve", "save_solve", "solve_lock", "cached"]

#: the folder of the per-key lock files, inside the cache folder
LOCKS_DIR = "locks"

_ARRAYS = ("force", "displacement", "surface_displacement", "newton_iterations",
           "load_factors", "contact_reaction", "support_reaction", "step_wall_times")
_SCALARS = ("wall_time", "model", "order", "n_dofs", "n_tets")


@lru_cache(maxsize=1)
def code_digest() -> str:
    """sha256 of reference_fem's source files and of the numerical libraries' versions."""
    h = hashlib.sha256()
    spec = importlib.util.find_spec("reference_fem")
    for root in spec.submodule_search_locations:
        for path in sorted(Path(root).rglob("*.py")):
            h.update(str(path.relative_to(root)).encode())
            h.update(path.read_bytes())
    for dist in ("numpy", "scipy", "scikit-fem"):
        try:
            h.update(f"{dist}={_md.version(dist)}".encode())
        except _md.PackageNotFoundError:  # pragma: no cover
            h.update(f"{dist}=?".encode())
    return h.hexdigest()


def _update(h, *items) -> None:
    for x in items:
        if isinstance(x, np.ndarray):
            a = np.ascontiguousarray(x)
            h.update(f"{a.dtype.str}{a.shape}".encode())
            h.update(a.tobytes())
        else:
            h.update(repr(x).encode())
        h.update(b"|")


def _load_steps(kind: str, problem) -> int:
    """The load steps a solve of ``kind`` takes (0 for the linear solves: one step)."""
    if kind in ("svk", "neo_hookean"):
        return int(problem.svk_steps)
    if kind == "corotational":
        return int(problem.corotational_steps)
    return 0


def problem_key(kind: str, problem) -> str:
    """Content hash of solving ``problem`` (experiments.run.references.FEMProblem) by
    ``kind`` (a kind of experiments.run.references.REFERENCE_KINDS): the path's load factors
    and, for the hyperelastic kinds, the load steps and the Newton budget are part of it."""
    h = hashlib.sha256()
    s, p, load = problem.solid, problem.patch, problem.load
    columns = np.zeros(0, np.int64) if s.columns is None else np.asarray(s.columns, np.int64)
    hyperelastic = kind in ("svk", "neo_hookean")
    _update(h, code_digest(), kind, problem.order,
            _load_steps(kind, problem),
            tuple(float(x) for x in getattr(problem, "load_factors", ())),
            int(getattr(problem, "newton_budget", 40)) if hyperelastic else 0,
            np.asarray(s.points, np.float64), np.asarray(s.tets, np.int64),
            np.asarray(s.surface_to_fem, np.int64), s.kind, columns,
            np.asarray(problem.supports, np.int64),
            int(p.node), np.asarray(p.nodes, np.int64), np.asarray(p.faces, np.int64),
            float(p.area), float(p.radius),
            float(problem.material.E), float(problem.material.nu),
            type(load).__name__, tuple(float(c) for c in getattr(
                load, "force", getattr(load, "displacement", ()))),
            getattr(load, "components", ""))
    return h.hexdigest()[:32]


@contextlib.contextmanager
def solve_lock(cache_dir, key: str) -> Iterator[None]:
    """Hold ``<cache>/locks/<key>.lock`` (``fcntl.flock``, exclusive) inside the block: one
    process at a time looks up, solves and writes the entry of ``key``; the others wait. The
    kernel releases the lock when its process ends, however it ends."""
    locks = inside(Path(cache_dir), LOCKS_DIR)
    locks.mkdir(parents=True, exist_ok=True)
    with open(inside(locks, f"{check_name(key, 'FEM cache key')}.lock"), "a") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def cached(cache_dir, key: str, solve: Callable[[], object]):
    """The FEMResult of ``key``: read from the cache, else ``solve()`` (its warnings recorded,
    the result stored, the warnings emitted again to the caller's filters, as an uncached
    solve would), all under :func:`solve_lock`, so that concurrent callers solve once."""
    with solve_lock(cache_dir, key):
        res = load_solve(cache_dir, key)
        if res is not None:
            return res
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            res = solve()
        save_solve(cache_dir, key, res, caught)
    for w in caught:
        warnings.warn_explicit(w.message, w.category, w.filename, w.lineno, source=w.source)
    return res


def save_solve(cache_dir, key: str, res, caught=()) -> None:
    """Store ``res`` (FEMResult) and the warnings ``caught`` (``warnings.WarningMessage``)."""
    cache_dir = Path(cache_dir)
    path = inside(cache_dir, f"{check_name(key, 'FEM cache key')}.npz")
    cache_dir.mkdir(parents=True, exist_ok=True)
    meta = {k: getattr(res, k) for k in _SCALARS}
    meta["info"] = res.info
    meta["warnings"] = [[w.category.__module__, w.category.__qualname__, str(w.message)]
                        for w in caught]
    arrays = {k: np.asarray(getattr(res, k)) for k in _ARRAYS}
    atomic_save_npz(path, meta=np.array(json.dumps(meta, default=json_default)), **arrays)


def load_solve(cache_dir, key: str):
    """The cached FEMResult of ``key``, its warnings emitted again; None on a miss."""
    from reference_fem.result import FEMResult

    path = inside(cache_dir, f"{check_name(key, 'FEM cache key')}.npz")
    if not path.exists():
        return None
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in _ARRAYS}
            meta = json.loads(str(z["meta"]))
        _check_entry(arrays, meta)
        res = FEMResult(**arrays, **{k: meta[k] for k in _SCALARS}, info=meta["info"])
    except Exception as exc:  # noqa: BLE001 - any failure to read back is a corrupt entry
        moved = _set_aside(path)
        print(f"heatsim: FEM cache entry {path} is unreadable ({type(exc).__name__}: "
              f"{' '.join(str(exc).split())[:200]}); moved to {moved}, solving again",
              file=sys.stderr)
        return None
    for module, qualname, message in meta["warnings"]:
        warnings.warn(message, _warning_class(module, qualname), stacklevel=2)
    return res


def _check_entry(arrays: dict, meta) -> None:
    """ValueError unless the arrays and metadata make a consistent, finite FEMResult."""
    if not isinstance(meta, dict) or not all(k in meta for k in (*_SCALARS, "info",
                                                                   "warnings")):
        raise ValueError("metadata incomplete")
    n = arrays["force"].shape
    if arrays["force"].ndim != 1 or arrays["displacement"].shape != n:
        raise ValueError("force and displacement are not paths of equal length")
    U = arrays["surface_displacement"]
    if U.ndim != 3 or U.shape[0] != n[0] or U.shape[2] != 3:
        raise ValueError(f"surface_displacement has shape {U.shape}")
    for k in ("force", "displacement", "surface_displacement"):
        if not np.all(np.isfinite(arrays[k])):
            raise ValueError(f"{k} is not finite")
    if not all(isinstance(w, list) and len(w) == 3 for w in meta["warnings"]):
        raise ValueError("stored warnings are not [module, class, message] triples")


def _set_aside(path: Path) -> Path:
    """Move a corrupt entry into ``corrupt/`` beside it, with a UTC time stamp."""
    stamp = _dt.datetime.now(_dt.timezone.utc).strftime("%Y%m%dT%H%M%S.%fZ")
    dest_dir = inside(path.parent, "corrupt")
    dest = dest_dir / f"{stamp}-{path.name}"
    try:
        dest_dir.mkdir(exist_ok=True)
        os.replace(path, dest)
    except OSError:  # another process moved it first, or a read-only cache
        return dest
    return dest


def _warning_class(module: str, qualname: str) -> type[Warning]:
    """The stored warning's class, looked up among the known warning types (a cache file is
    data: nothing named in it is imported); UserWarning when it is not one of them."""
    from heatsim import errors as heatsim_errors
    from reference_fem import errors as fem_errors

    known = {f"{c.__module__}.{c.__qualname__}": c
             for mod in (heatsim_errors, fem_errors) for c in vars(mod).values()
             if isinstance(c, type) and issubclass(c, Warning)}
    known.update({f"builtins.{c.__qualname__}": c for c in (UserWarning, RuntimeWarning)})
    return known.get(f"{module}.{qualname}", UserWarning)
