"""Supports by component and the distributed dead loads of a solve (docs/FEM.md §1, §4).

- :class:`Support`: surface nodes whose listed displacement components are prescribed
  (zero by default: a clamp, a roller, a symmetry plane; or a non-zero displacement, scaled
  by the load factor with the other prescribed values).
- :class:`SurfaceTraction`: a uniform dead traction t (Pa) on the surface faces whose three
  vertices are in ``nodes``; :class:`Pressure`: a dead pressure p (Pa, > 0 pushes inward)
  on such faces, t = -p N with N the *reference* outward normal (a dead load: it does not
  follow the deforming surface); :class:`BodyForce`: a body force density b (N/m^3) on the
  whole solid. The load vectors are ``int t . v dA`` and ``int b . v dX`` (skfem
  ``LinearForm`` on a FacetBasis / the cell basis).

Several of these go into one solve beside the contact load (``load=[ForceLoad(...),
BodyForce(...), ...]`` in :func:`reference_fem.loads.boundary_conditions`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import skfem
from skfem.helpers import dot

from reference_fem.errors import ParameterError
from reference_fem.facets import surface_facets, traction_vector

__all__ = ["Support", "SurfaceTraction", "Pressure", "BodyForce", "check_surface_ids",
           "check_one_id", "DISTRIBUTED_LOADS"]

_AXES = {"x": 0, "y": 1, "z": 2}


def check_surface_ids(name: str, ids, n_surface: int, allow_empty: bool = False) -> np.ndarray:
    """Surface node ids as a sorted unique int64 array; ParameterError naming ``name`` and
    the first bad id when empty, negative, out of range or not integral."""
    arr = np.asarray(ids)
    if arr.size and not np.issubdtype(arr.dtype, np.integer):
        if not np.all(np.isfinite(arr.astype(float))) or np.any(arr != np.round(arr)):
            raise ParameterError(f"{name}: node ids must be integers, got {arr.ravel()[:5]}")
    ids = np.unique(arr.astype(np.int64).ravel())
    if ids.size == 0 and not allow_empty:
        raise ParameterError(f"{name}: empty (no surface node ids given)")
    bad = ids[(ids < 0) | (ids >= n_surface)]
    if bad.size:
        raise ParameterError(f"{name}: node {int(bad[0])} out of range [0, {n_surface})")
    return ids


def check_one_id(name, node, n) -> int:
    """One surface node id, checked: ParameterError naming it when not an integer in [0, n)."""
    try:
        f = float(node)
    except (TypeError, ValueError):
        raise ParameterError(f"{name}: node id must be an integer, got {node!r}") from None
    if not np.isfinite(f) or f != int(f):
        raise ParameterError(f"{name}: node id must be an integer, got {node!r}")
    if not 0 <= int(f) < n:
        raise ParameterError(f"{name}: node {int(f)} out of range [0, {n})")
    return int(f)


def _components(spec) -> tuple:
    if isinstance(spec, str):
        if not spec or any(c not in _AXES for c in spec.lower()):
            raise ParameterError(f"Support.components must be letters of 'xyz', got {spec!r}")
        comps = [_AXES[c] for c in spec.lower()]
    else:
        comps = [int(c) for c in np.atleast_1d(spec)]
        if not comps or any(c not in (0, 1, 2) for c in comps):
            raise ParameterError(f"Support.components must be in 0..2, got {spec!r}")
    if len(set(comps)) != len(comps):
        raise ParameterError(f"Support.components repeats a component: {spec!r}")
    return tuple(sorted(comps))


@dataclass(frozen=True)
class Support:
    """Prescribed displacement components of surface nodes.

    Attributes
    ----------
    nodes : sequence of int
        Surface node ids (for a plate: whole columns through the thickness).
    components : str or sequence of int
        ``"xyz"`` (clamp, default), e.g. ``"z"`` (a roller on a z-plane) or ``(0,)``
        (a symmetry plane x = const).
    displacement : (3,) float
        Prescribed displacement at full load (m); only the listed components are used.
    """

    nodes: tuple
    components: object = "xyz"
    displacement: tuple = (0.0, 0.0, 0.0)

    def __post_init__(self):
        object.__setattr__(self, "nodes", tuple(int(i) for i in np.ravel(self.nodes)))
        object.__setattr__(self, "components", _components(self.components))
        d = np.asarray(self.displacement, dtype=np.float64)
        if d.shape != (3,) or not np.isfinite(d).all():
            raise ParameterError(f"Support.displacement must be a finite 3-vector, got "
                                 f"{self.displacement!r}")
        object.__setattr__(self, "displacement", tuple(float(x) for x in d))


def _check_vec(name, v, nonzero=True):
    a = np.asarray(v, dtype=np.float64)
    if a.shape != (3,) or not np.isfinite(a).all() or (nonzero and not np.any(a)):
        raise ParameterError(f"{name} must be a finite non-zero 3-vector, got {v!r}")
    return tuple(float(x) for x in a)


@dataclass(frozen=True)
class SurfaceTraction:
    """Uniform dead traction ``traction`` (Pa, (3,)) on the faces spanned by ``nodes``."""

    nodes: tuple
    traction: tuple

    def __post_init__(self):
        object.__setattr__(self, "nodes", tuple(int(i) for i in np.ravel(self.nodes)))
        object.__setattr__(self, "traction", _check_vec("SurfaceTraction.traction",
                                                        self.traction))


@dataclass(frozen=True)
class Pressure:
    """Dead pressure ``pressure`` (Pa; > 0 pushes inward) on the faces spanned by ``nodes``."""

    nodes: tuple
    pressure: float

    def __post_init__(self):
        object.__setattr__(self, "nodes", tuple(int(i) for i in np.ravel(self.nodes)))
        p = float(self.pressure)
        if not np.isfinite(p) or p == 0:
            raise ParameterError(f"Pressure.pressure must be finite and non-zero, got {p}")
        object.__setattr__(self, "pressure", p)


@dataclass(frozen=True)
class BodyForce:
    """Body force density ``density`` (N/m^3, (3,)) on the whole solid (e.g. rho g)."""

    density: tuple

    def __post_init__(self):
        object.__setattr__(self, "density", _check_vec("BodyForce.density", self.density))


DISTRIBUTED_LOADS = (SurfaceTraction, Pressure, BodyForce)


def faces_of(surface, nodes: np.ndarray, name: str) -> np.ndarray:
    """Surface faces whose three vertices are in ``nodes``; ParameterError if none."""
    faces = np.asarray(surface.faces, dtype=np.int64)
    inset = np.zeros(len(surface.points), dtype=bool)
    inset[nodes] = True
    loaded = np.flatnonzero(inset[faces].all(axis=1))
    if loaded.size == 0:
        raise ParameterError(f"{name}: the nodes span no surface face")
    return loaded


def distributed_load_vector(solid, basis, load) -> np.ndarray:
    """Consistent nodal load (N) of a SurfaceTraction, Pressure or BodyForce at full load."""
    name = type(load).__name__
    if isinstance(load, BodyForce):
        b = np.asarray(load.density)[:, None, None]

        @skfem.LinearForm
        def body(v, w):
            return dot(b, v)

        return body.assemble(basis)
    ids = check_surface_ids(name, load.nodes, len(solid.surface_to_fem))
    facets = surface_facets(solid, faces_of(solid.surface, ids, name))
    if isinstance(load, SurfaceTraction):
        return traction_vector(basis, facets, np.asarray(load.traction))
    fb = skfem.FacetBasis(basis.mesh, basis.elem, facets=facets, intorder=2 * basis.elem.maxdeg)
    p = load.pressure

    @skfem.LinearForm
    def pressure(v, w):
        return -p * dot(w.n, v)

    return pressure.assemble(fb)
