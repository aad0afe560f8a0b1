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

from reference_fem.errors import ParameterError, PointLoadWarning
from reference_fem.facets import surface_facets, traction_vector
from reference_fem.supports import (
    DISTRIBUTED_LOADS,
    BodyForce,
    Pressure,
    Support,
    SurfaceTraction,
    check_one_id,
    check_surface_ids,
    distributed_load_vector,
)

__all__ = [
    "as_patch",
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
    "Support",
    "SurfaceTraction",
    "Pressure",
    "BodyForce",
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
    node = check_one_id("contact", node, len(X))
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


@dataclass(frozen=True)
class BoundaryConditions:
    """Constrained DOFs, their values and the external force, all at full load (factor 1).

    Attributes
    ----------
    dofs : (k,) int64, sorted unique
    values : (k,) float64, prescribed displacement (m) at full load
    f_ext : (n_dofs,) float64, dead external force (N) at full load (all loads)
    support_dofs, contact_dofs : int64 arrays (subsets of ``dofs`` or free DOFs)
    contact_node_dofs : (3,) DOFs of the contact node (empty without a contact)
    direction : (3,) unit load direction
    control : "force" or "displacement"
    f_contact : (n_dofs,) or None, the contact load's part of ``f_ext`` (None: all of it)
    support_groups : tuple of int64 arrays, the DOFs of each :class:`Support` given (their
        reactions are read out one by one: ``FEMResult.info["support_reactions"]``)
    """

    dofs: np.ndarray
    values: np.ndarray
    f_ext: np.ndarray
    support_dofs: np.ndarray
    contact_dofs: np.ndarray
    contact_node_dofs: np.ndarray
    direction: np.ndarray
    control: str
    f_contact: np.ndarray | None = None
    support_groups: tuple = ()


_CONTACT_LOADS = (ForceLoad, DisplacementLoad, PointLoad)


def _split_loads(load):
    if load is None:
        return None, []
    loads = list(load) if isinstance(load, (list, tuple)) else [load]
    contact = [x for x in loads if isinstance(x, _CONTACT_LOADS)]
    other = [x for x in loads if isinstance(x, DISTRIBUTED_LOADS)]
    bad = [x for x in loads if not isinstance(x, _CONTACT_LOADS + DISTRIBUTED_LOADS)]
    if bad:
        raise ParameterError(
            "load must be ForceLoad, DisplacementLoad, PointLoad, SurfaceTraction, Pressure or "
            f"BodyForce (or a list of them), got {bad[0]!r}"
        )
    if len(contact) > 1:
        raise ParameterError(f"at most one contact load (ForceLoad, DisplacementLoad, "
                             f"PointLoad) per solve, got {len(contact)}")
    return (contact[0] if contact else None), other


def _support_dofs(solid, basis, supports):
    """(dofs, values) of the supports: surface ids (clamped) or Support objects."""
    n_surface = len(solid.surface_to_fem)
    if isinstance(supports, Support):
        supports = [supports]
    if isinstance(supports, (list, tuple)) and supports and all(
            isinstance(x, Support) for x in supports):
        dofs, values, groups = [], [], []
        for k, sup in enumerate(supports):
            ids = check_surface_ids(f"supports[{k}]", sup.nodes, n_surface)
            nd = node_set_dofs(basis, solid.support_fem_nodes(ids))  # (3, m)
            for c in sup.components:
                dofs.append(nd[c])
                values.append(np.full(nd.shape[1], sup.displacement[c]))
            groups.append(np.unique(nd[list(sup.components)].ravel()))
        dofs, values = np.concatenate(dofs), np.concatenate(values)
        order = np.argsort(dofs, kind="stable")
        dofs, values = dofs[order], values[order]
        dup = np.flatnonzero(np.diff(dofs) == 0)
        if dup.size and np.any(values[dup] != values[dup + 1]):
            j = dup[np.flatnonzero(values[dup] != values[dup + 1])[0]]
            raise ParameterError(f"supports: DOF {int(dofs[j])} is prescribed twice with "
                                 f"different displacements")
        keep = np.r_[True, np.diff(dofs) != 0]
        return dofs[keep], values[keep], None, tuple(groups)
    ids = check_surface_ids("supports", supports, n_surface)
    sup = node_set_dofs(basis, solid.support_fem_nodes(ids)).ravel()
    return sup, np.zeros(sup.size), ids, ()


def boundary_conditions(solid, basis, supports, contact, load) -> BoundaryConditions:
    """Supports, contact patch and loads on ``basis`` (all at full load).

    ``supports``: surface node ids (clamped, u = 0), a :class:`Support` or a list of them
    (per-component, non-zero prescribed displacements). ``contact``: a ContactPatch, a
    surface node id (default patch), an array of surface node ids (the patch; the contact
    node is the one nearest the patch centroid), or None when no contact load is given.
    ``load``: one load or a list of loads: at most one contact load (ForceLoad,
    DisplacementLoad, PointLoad) plus any SurfaceTraction, Pressure and BodyForce; or None
    when supports prescribe a displacement. Node ids are checked (ParameterError naming the
    id).
    """
    sup, sup_values, clamped, groups = _support_dofs(solid, basis, supports)
    main, extra = _split_loads(load)
    if main is None and not extra and not np.any(sup_values):
        raise ParameterError("load: no load given (and no support prescribes a displacement)")
    f_ext = np.zeros(basis.N)
    f_contact = None
    if main is None:
        if contact is not None:
            as_patch(solid.surface, contact)  # still validated
        dofs, values, control = sup, sup_values, "force"
        cnode_dofs = np.zeros(0, dtype=np.int64)
        cdofs = np.zeros((3, 0), dtype=np.int64)
        vec = None
    else:
        if contact is None:
            raise ParameterError(f"contact: None, but {type(main).__name__} needs a contact patch")
        patch = as_patch(solid.surface, contact)
        if clamped is not None and np.isin(patch.node, clamped):
            raise ParameterError(f"contact: node {patch.node} is a support (u = 0 there)")
        cnode = int(solid.surface_to_fem[patch.node])
        cnode_dofs = basis.nodal_dofs[:, cnode].astype(np.int64)
        cdofs = node_set_dofs(basis, solid.surface_to_fem[patch.nodes])  # (3, k)
        dofs, values, control, vec, f_contact = _contact_load(solid, basis, patch, cnode, cdofs,
                                                              main, sup, sup_values)
        f_ext += f_contact
    for x in extra:
        f_ext = f_ext + distributed_load_vector(solid, basis, x)
    if vec is None:  # no contact load: the resultant dead load, or the largest support motion
        tot = _resultant(f_ext)
        if not np.any(tot) and np.any(sup_values):
            tot = np.zeros(3)
            k = int(np.argmax(np.abs(sup_values)))
            tot[sup[k] % 3] = sup_values[k]
        vec = tot if np.any(tot) else np.array([0.0, 0.0, -1.0])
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
        contact_node_dofs=cnode_dofs,
        direction=vec / np.linalg.norm(vec),
        control=control,
        f_contact=f_contact if extra else (np.zeros(basis.N) if main is None else None),
        support_groups=groups,
    )


def _resultant(f):
    return np.bincount(np.arange(f.size) % 3, weights=f, minlength=3)


def _contact_load(solid, basis, patch, cnode, cdofs, load, sup, sup_values):
    """(dofs, values, control, direction, f_contact) of the contact load."""
    f = np.zeros(basis.N)
    if isinstance(load, ForceLoad):
        vec = np.asarray(load.force, dtype=np.float64)
        if patch.faces.size == 0 or patch.area <= 0:
            raise ParameterError("the contact patch has no loaded faces")
        facets = surface_facets(solid, patch.faces)
        f = traction_vector(basis, facets, vec / patch.area)
        return sup, sup_values, "force", vec, f
    if isinstance(load, PointLoad):
        warnings.warn(
            f"nodal point load on FEM node {cnode}: singular in 3-D, the loaded node's "
            "displacement grows without bound under refinement (docs/FEM.md §4)",
            PointLoadWarning,
            stacklevel=4,
        )
        vec = np.asarray(load.force, dtype=np.float64)
        f[basis.nodal_dofs[:, cnode]] = vec
        return sup, sup_values, "force", vec, f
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
    return (np.concatenate([sup, pd]), np.concatenate([sup_values, pv]), "displacement", vec,
            f)


def as_patch(surface, contact) -> ContactPatch:
    if isinstance(contact, ContactPatch):
        n = len(surface.points)
        check_surface_ids("contact", np.r_[contact.node, contact.nodes], n)
        return contact
    arr = np.asarray(contact)
    if arr.ndim == 0:
        return contact_patch(surface, check_one_id("contact", contact, len(surface.points)))
    nodes = check_surface_ids("contact", arr, len(surface.points))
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

