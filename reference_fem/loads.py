"""Supports, contact patches and loads on a vector P1/P2 space (docs/FEM.md §1, §4).

A contact is a patch of surface triangles, never a single node by default: a point load on
a 3-D solid is singular (docs/FEM.md §4, Johnson 1985 ch. 3). Force control puts a uniform dead
traction F / A_patch on the patch triangles (total force F); displacement control prescribes
the displacement of the patch nodes (the full vector, or only its component along the load
direction). :class:`PointLoad` puts F on the contact node and warns (PointLoadWarning).

:func:`boundary_conditions` turns (supports, contact, load) into the constrained DOFs, their
values and the external force vector at full load; the solvers scale both by the load factor.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import skfem
from skfem.helpers import dot

from reference_fem.errors import MeshError, ParameterError, PointLoadWarning

__all__ = [
    "ContactPatch",
    "contact_patch",
    "ForceLoad",
    "DisplacementLoad",
    "PointLoad",
    "BoundaryConditions",
    "boundary_conditions",
    "node_set_dofs",
    "surface_facets",
    "traction_vector",
    "vector_basis",
]


def vector_basis(solid, order: int = 1, intorder: int | None = None) -> skfem.Basis:
    """Vector Lagrange basis of ``order`` 1 or 2 on the solid (default quadrature 2 * order)."""
    if order not in (1, 2):
        raise ParameterError(f"order must be 1 or 2, got {order}")
    elem = skfem.ElementTetP1() if order == 1 else skfem.ElementTetP2()
    return skfem.Basis(solid.mesh, skfem.ElementVector(elem), intorder=intorder or 2 * order)


@dataclass(frozen=True)
class ContactPatch:
    """A contact patch on the surface (surface node and face ids).

    Attributes
    ----------
    node : int
        The contact node (surface id); its displacement is the contact displacement.
    nodes : (k,) int64
        Patch nodes (sorted surface ids).
    faces : (f,) int64
        Loaded surface faces (every vertex in ``nodes``).
    area : float
        Rest area of the loaded faces (m^2).
    radius : float
        Contact radius used to select the nodes (m).
    """

    node: int
    nodes: np.ndarray
    faces: np.ndarray
    area: float
    radius: float


def contact_patch(surface, node: int, radius: float | None = None) -> ContactPatch:
    """The contact node, its one-ring, and every node within ``radius`` of it.

    ``radius=None`` uses r_c = sqrt(A_c / pi), A_c the control area of the contact node
    (``surface.control_areas()``). The loaded faces are the faces whose three vertices are in
    the patch; they always include the contact node's fan.
    """
    X = np.asarray(surface.points, dtype=np.float64)
    faces = np.asarray(surface.faces, dtype=np.int64)
    node = int(node)
    if not 0 <= node < len(X):
        raise ParameterError(f"contact node must be in [0, {len(X)}), got {node}")
    if radius is None:
        radius = float(np.sqrt(np.asarray(surface.control_areas())[node] / np.pi))
    if not (np.isfinite(radius) and radius >= 0):
        raise ParameterError(f"contact radius must be >= 0 m, got {radius}")
    fan = (faces == node).any(axis=1)
    near = np.linalg.norm(X - X[node], axis=1) <= radius
    near[np.unique(faces[fan])] = True
    loaded = np.flatnonzero(near[faces].all(axis=1))
    a, b, c = X[faces[loaded, 0]], X[faces[loaded, 1]], X[faces[loaded, 2]]
    area = float(0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1).sum())
    return ContactPatch(node, np.flatnonzero(near).astype(np.int64), loaded, area, float(radius))


@dataclass(frozen=True)
class ForceLoad:
    """Force control: total force ``force`` (N, (3,)) as a uniform traction on the patch."""

    force: tuple

    def __post_init__(self):
        _check_vector("ForceLoad.force", self.force)


@dataclass(frozen=True)
class DisplacementLoad:
    """Displacement control: the patch nodes move by ``displacement`` (m, (3,)).

    ``components="full"`` prescribes the whole vector (a sticking punch); ``"direction"``
    prescribes only the component along the displacement (lateral sliding is free).
    """

    displacement: tuple
    components: str = "full"

    def __post_init__(self):
        _check_vector("DisplacementLoad.displacement", self.displacement)
        if self.components not in ("full", "direction"):
            raise ParameterError(
                "DisplacementLoad.components must be 'full' or 'direction', "
                f"got {self.components!r}"
            )


@dataclass(frozen=True)
class PointLoad:
    """A nodal force ``force`` (N) on the contact node: singular in 3-D, warns."""

    force: tuple

    def __post_init__(self):
        _check_vector("PointLoad.force", self.force)


def _check_vector(name, v):
    a = np.asarray(v, dtype=np.float64)
    if a.shape != (3,) or not np.isfinite(a).all() or np.linalg.norm(a) == 0:
        raise ParameterError(f"{name} must be a finite non-zero 3-vector, got {v!r}")


def node_set_dofs(basis: skfem.Basis, fem_nodes: np.ndarray) -> np.ndarray:
    """DOFs ``(3, k)`` (rows x, y, z) of the given vertices and, for P2, of the edges joining two.

    The basis must be a vector basis with interleaved DOFs (``nodal_dofs[k, i] = 3 i + k``).
    """
    fem_nodes = np.unique(np.asarray(fem_nodes, dtype=np.int64))
    dofs = [basis.nodal_dofs[:, fem_nodes]]
    if basis.edge_dofs.size:
        inset = np.zeros(basis.mesh.nvertices, dtype=bool)
        inset[fem_nodes] = True
        both = inset[basis.mesh.edges].all(axis=0)
        dofs.append(basis.edge_dofs[:, both])
    return np.concatenate(dofs, axis=1).astype(np.int64)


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


@dataclass(frozen=True)
class BoundaryConditions:
    """Constrained DOFs, their values and the external force, all at full load (factor 1).

    Attributes
    ----------
    dofs : (k,) int64, sorted unique
    values : (k,) float64, prescribed displacement (m) at full load
    f_ext : (n_dofs,) float64, dead external force (N) at full load
    support_dofs, contact_dofs : int64 arrays (subsets of ``dofs`` or free DOFs)
    contact_node_dofs : (3,) DOFs of the contact node
    direction : (3,) unit load direction
    control : "force" or "displacement"
    """

    dofs: np.ndarray
    values: np.ndarray
    f_ext: np.ndarray
    support_dofs: np.ndarray
    contact_dofs: np.ndarray
    contact_node_dofs: np.ndarray
    direction: np.ndarray
    control: str


def boundary_conditions(solid, basis, supports, contact, load) -> BoundaryConditions:
    """Supports (u = 0 on the support surface nodes), contact patch and load on ``basis``.

    ``contact`` is a ContactPatch, a surface node id (default patch) or an array of surface
    node ids (the patch; the contact node is the one nearest the patch centroid).
    """
    supports = _check_supports(supports, len(solid.surface_to_fem))
    patch = _as_patch(solid.surface, contact)
    if np.isin(patch.node, supports):
        raise ParameterError(f"contact: node {patch.node} is a support (u = 0 there)")
    sup = node_set_dofs(basis, solid.support_fem_nodes(supports)).ravel()
    cnode = int(solid.surface_to_fem[patch.node])
    cdofs = node_set_dofs(basis, solid.surface_to_fem[patch.nodes])  # (3, k)
    f_ext = np.zeros(basis.N)
    if isinstance(load, ForceLoad):
        vec = np.asarray(load.force, dtype=np.float64)
        if patch.faces.size == 0 or patch.area <= 0:
            raise ParameterError("the contact patch has no loaded faces")
        facets = surface_facets(solid, patch.faces)
        f_ext = traction_vector(basis, facets, vec / patch.area)
        dofs, values, control = sup, np.zeros(sup.size), "force"
    elif isinstance(load, PointLoad):
        warnings.warn(
            f"nodal point load on FEM node {cnode}: singular in 3-D, the loaded node's "
            "displacement grows without bound under refinement (docs/FEM.md §4)",
            PointLoadWarning,
            stacklevel=2,
        )
        vec = np.asarray(load.force, dtype=np.float64)
        f_ext[basis.nodal_dofs[:, cnode]] = vec
        dofs, values, control = sup, np.zeros(sup.size), "force"
    elif isinstance(load, DisplacementLoad):
        vec = np.asarray(load.displacement, dtype=np.float64)
        if load.components == "full":
            pd, pv = cdofs.ravel(), np.repeat(vec, cdofs.shape[1])
        else:
            axis = int(np.argmax(np.abs(vec)))
            if np.count_nonzero(vec) != 1:
                raise ParameterError(
                    "DisplacementLoad(components='direction') needs an axis-aligned "
                    f"displacement, got {tuple(vec)}"
                )
            pd, pv = cdofs[axis], np.full(cdofs.shape[1], vec[axis])
        overlap = np.intersect1d(pd, sup)
        if overlap.size:
            raise ParameterError(f"contact patch DOF {int(overlap[0])} is also a support DOF")
        dofs = np.concatenate([sup, pd])
        values = np.concatenate([np.zeros(sup.size), pv])
        control = "displacement"
    else:
        raise ParameterError(f"load must be ForceLoad, DisplacementLoad or PointLoad, got {load!r}")
    order = np.argsort(dofs)
    dofs, values = dofs[order], values[order]
    if np.unique(dofs).size != dofs.size:
        raise ParameterError("a DOF is constrained twice")
    return BoundaryConditions(
        dofs=dofs,
        values=values,
        f_ext=f_ext,
        support_dofs=np.unique(sup),
        contact_dofs=np.unique(cdofs.ravel()),
        contact_node_dofs=basis.nodal_dofs[:, cnode].astype(np.int64),
        direction=vec / np.linalg.norm(vec),
        control=control,
    )


def _check_supports(supports, n_surface: int) -> np.ndarray:
    """Support surface node ids as a sorted unique int64 array; ParameterError if empty or
    out of range (a solid without supports is singular under a force load)."""
    ids = np.unique(np.asarray(supports, dtype=np.int64).ravel())
    if ids.size == 0:
        raise ParameterError("supports: empty (the solid needs fixed surface nodes)")
    bad = ids[(ids < 0) | (ids >= n_surface)]
    if bad.size:
        raise ParameterError(f"supports: node {int(bad[0])} out of range [0, {n_surface})")
    return ids


def _as_patch(surface, contact) -> ContactPatch:
    if isinstance(contact, ContactPatch):
        return contact
    arr = np.asarray(contact)
    if arr.ndim == 0:
        return contact_patch(surface, int(arr))
    nodes = np.unique(arr.astype(np.int64))
    X = np.asarray(surface.points)
    faces = np.asarray(surface.faces, dtype=np.int64)
    inset = np.zeros(len(X), dtype=bool)
    inset[nodes] = True
    loaded = np.flatnonzero(inset[faces].all(axis=1))
    node = int(nodes[np.argmin(np.linalg.norm(X[nodes] - X[nodes].mean(0), axis=1))])
    a, b, c = X[faces[loaded, 0]], X[faces[loaded, 1]], X[faces[loaded, 2]]
    area = float(0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1).sum())
    radius = float(np.linalg.norm(X[nodes] - X[node], axis=1).max())
    return ContactPatch(node, nodes, loaded, area, radius)
