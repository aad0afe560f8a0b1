"""Validation of the heat inputs: conductivity (Eq. 1, docs/MODEL.md §6), capacity, areas.

Shared by ``heatsim.heat.operators`` and ``heatsim.heat.solves``; each check raises the error of
``heatsim.errors`` that names the node and the value.
"""

from __future__ import annotations

import numpy as np

from heatsim.errors import MeshError, ParameterError

__all__ = ["ANISOTROPY_FORMS", "WEIGHT_RULES", "BACKENDS", "GRID_FORMS",
           "MIN_CONDUCTIVITY_RATIO", "is_grid",
           "normalise_conductivity", "check_capacity", "check_areas"]

ANISOTROPY_FORMS = ("isotropic", "conservative", "literal")
#: Edge-weight rules of triangle nets (docs/MODEL.md §6): signed cotangent weights, clamped
#: ``max(w, 0)``, or the intrinsic-Delaunay cotangent weights (``heatsim.geometry.intrinsic``).
WEIGHT_RULES = ("cotan", "clamped", "intrinsic_delaunay")
BACKENDS = ("numba", "numpy")
#: Grid-net forms: Eq. 9/10 exactly, or the consistent midpoint-dual variant (conduction).
GRID_FORMS = ("printed", "midpoint")
#: Smallest allowed k_min / k_max (docs/MODEL.md §6 "Very small k").
MIN_CONDUCTIVITY_RATIO = 1e-6
#: Relative spread below which a per-node k counts as uniform for ``"isotropic"``.
_UNIFORM_RTOL = 1e-12


def is_grid(mesh) -> bool:
    """True for a rectangular u-v net (``GridMesh``: has ``u_minus``), False for a triangle net."""
    return hasattr(mesh, "u_minus")


def normalise_conductivity(conductivity, n_nodes: int, anisotropy: str, grid: bool) -> np.ndarray:
    """Validate k and return it as ``(n, n_dir)`` float64 (``n_dir`` = 2 on grids, else 1).

    Accepts a scalar, ``(n,)`` per node, or on a grid ``(n, 2)`` = ``(k_u, k_v)`` per node (Eq. 1).
    Raises ParameterError for a non-positive or non-finite k, for ``k_min < 1e-6 k_max``
    (docs/MODEL.md §6), and for a non-uniform k with ``anisotropy="isotropic"``.
    """
    if anisotropy not in ANISOTROPY_FORMS:
        raise ParameterError(
            f"anisotropy: expected one of {ANISOTROPY_FORMS}, got {anisotropy!r}"
        )
    n_dir = 2 if grid else 1
    k = np.asarray(conductivity, dtype=np.float64)
    if k.ndim == 0:
        k = np.full((n_nodes, n_dir), float(k))
    elif k.ndim == 1 and k.shape[0] == n_nodes:
        k = np.repeat(k[:, None], n_dir, axis=1)
    elif k.ndim == 2 and k.shape == (n_nodes, 2) and grid:
        k = k.copy()
    else:
        allowed = f"scalar or ({n_nodes},)" + (f" or ({n_nodes}, 2) = (k_u, k_v)" if grid else "")
        raise ParameterError(f"conductivity: expected {allowed}, got shape {k.shape}")
    flat = k.reshape(-1)
    bad = np.flatnonzero(~np.isfinite(flat) | (flat <= 0.0))
    if bad.size:
        node = bad[0] // n_dir
        raise ParameterError(
            f"conductivity: must be finite and > 0; node {node} has {flat[bad[0]]!r}"
        )
    k_max = flat.max()
    i_min = int(np.argmin(flat))
    if flat[i_min] < MIN_CONDUCTIVITY_RATIO * k_max:
        raise ParameterError(
            f"conductivity: k_min >= {MIN_CONDUCTIVITY_RATIO:g} k_max required (docs/MODEL.md §6); "
            f"node {i_min // n_dir} has k = {flat[i_min]:g}, k_max = {k_max:g}"
        )
    if anisotropy == "isotropic" and (k_max - flat[i_min]) > _UNIFORM_RTOL * k_max:
        i_max = int(np.argmax(flat))
        raise ParameterError(
            "conductivity: anisotropy='isotropic' needs one uniform k; "
            f"node {i_min // n_dir} has {flat[i_min]:g}, node {i_max // n_dir} has {k_max:g} "
            "(use 'conservative' or 'literal')"
        )
    return k


def check_areas(area):
    """MeshError when a control area is not positive (docs/MODEL.md §6 "A_i <= 0")."""
    bad = np.flatnonzero(~(area > 0.0))
    if bad.size:
        raise MeshError(f"control area of node {bad[0]} is {area[bad[0]]!r}; must be > 0")


def check_capacity(capacity, n):
    """Capacity a as ``(n,)`` float64 (J/(K m^2)); ParameterError unless finite and > 0."""
    a = np.asarray(capacity, dtype=np.float64)
    if a.ndim == 0:
        a = np.full(n, float(a))
    if a.shape != (n,):
        raise ParameterError(f"capacity: expected scalar or ({n},), got shape {a.shape}")
    bad = np.flatnonzero(~np.isfinite(a) | (a <= 0.0))
    if bad.size:
        raise ParameterError(f"capacity: must be finite and > 0; node {bad[0]} has {a[bad[0]]!r}")
    return a
