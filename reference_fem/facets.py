"""Surface faces of a solid as FEM boundary facets, and the load vector of a dead traction on them.

Shared by the contact loads (reference_fem.loads) and the distributed loads
(reference_fem.supports); docs/FEM.md §1.
"""

from __future__ import annotations

import numpy as np
import skfem
from skfem.helpers import dot

from reference_fem.errors import MeshError

__all__ = ["surface_facets", "traction_vector"]


def surface_facets(solid, faces: np.ndarray) -> np.ndarray:
    """FEM facet indices of surface faces ``(f,)`` (ids into ``solid.surface.faces``)."""
    mesh = solid.mesh
    tri = np.sort(solid.surface_to_fem[np.asarray(solid.surface.faces)[faces]], axis=1)
    n = np.int64(mesh.nvertices)
    bf = mesh.boundary_facets()
    fac = np.sort(mesh.facets[:, bf].T.astype(np.int64), axis=1)
    keys = (fac[:, 0] * n + fac[:, 1]) * n + fac[:, 2]
    order = np.argsort(keys)
    want = (tri[:, 0] * n + tri[:, 1]) * n + tri[:, 2]
    pos = np.clip(np.searchsorted(keys[order], want), 0, len(keys) - 1)
    found = keys[order][pos] == want
    if not found.all():
        bad = int(np.asarray(faces)[~found][0])
        raise MeshError(f"surface face {bad} is not a boundary facet of the solid mesh")
    return bf[order[pos]]


def traction_vector(basis: skfem.Basis, facets: np.ndarray, traction: np.ndarray) -> np.ndarray:
    """Load vector of a uniform dead traction (Pa, (3,)) on the given boundary facets."""
    fb = skfem.FacetBasis(basis.mesh, basis.elem, facets=facets, intorder=2 * basis.elem.maxdeg)
    t = np.asarray(traction, dtype=np.float64)[:, None, None]

    @skfem.LinearForm
    def load(v, w):
        return dot(t, v)

    return load.assemble(fb)
