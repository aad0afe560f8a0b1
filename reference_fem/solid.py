"""Tetrahedral meshes whose boundary nodes are exactly a SurfaceMesh's nodes (docs/FEM.md §3).

Three constructors build a :class:`SolidMesh`:

- :func:`radial_solid`: a star-shaped closed surface (superquadric, sphere) filled inward by
  radial layers of prisms (each split into 3 tetrahedra) and a core of tetrahedra joining the
  innermost layer to a centre node;
- :func:`extruded_plate`: an open flat surface (the Fig. 4 plane) extruded through a thickness;
- :func:`solid_from_file`: any tetrahedral mesh read through meshio.

The FEM nodes ``0 .. n_surface-1`` of the layered meshes are the surface nodes in the
SurfaceMesh's order, so ``surface_to_fem`` is the identity there. The one transpose between the
toolkit's ``(n, 3)`` layout and scikit-fem's ``(3, n)`` layout is :func:`to_skfem`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import skfem

from reference_fem.errors import MeshError, ParameterError
from reference_fem.quality import check_positive_volumes, signed_volumes

__all__ = [
    "SolidMesh",
    "to_skfem",
    "radial_solid",
    "extruded_plate",
    "solid_from_file",
    "solid_from_arrays",
]


def to_skfem(points: np.ndarray, tets: np.ndarray) -> skfem.MeshTet:
    """The one place where ``(n, 3)`` points and ``(m, 4)`` tets become a ``skfem.MeshTet``.

    Checks that every tetrahedron has positive volume (MeshError naming the element).
    """
    points = np.ascontiguousarray(points, dtype=np.float64)
    tets = np.ascontiguousarray(tets, dtype=np.int64)
    if points.ndim != 2 or points.shape[1] != 3:
        raise MeshError(f"points must have shape (n, 3), got {points.shape}")
    if tets.ndim != 2 or tets.shape[1] != 4:
        raise MeshError(f"tets must have shape (m, 4), got {tets.shape}")
    check_positive_volumes(points, tets)
    return skfem.MeshTet(points.T.copy(), tets.T.copy())


@dataclass(frozen=True)
class SolidMesh:
    """A tetrahedral solid whose boundary carries the nodes of a surface mesh.

    Attributes
    ----------
    mesh : skfem.MeshTet
        The P1 tetrahedral mesh (scikit-fem layout).
    surface_to_fem : (n_surface,) int64
        FEM node of each surface node.
    surface : SurfaceMesh
        The surface (triangle) net the solid was built from.
    columns : (n_surface, n_layers + 1) int64 or None
        For layered meshes, the FEM nodes on the line below each surface node (column 0 is
        the surface node itself). :meth:`support_fem_nodes` clamps whole columns of a plate.
    kind : str
        ``"radial"``, ``"plate"``, ``"tetgen"``, ``"file"`` or ``"arrays"``.
    """

    mesh: skfem.MeshTet
    surface_to_fem: np.ndarray
    surface: Any
    columns: np.ndarray | None = None
    kind: str = "radial"

    @property
    def points(self) -> np.ndarray:
        """FEM node coordinates ``(n_fem, 3)``."""
        return self.mesh.p.T

    @property
    def tets(self) -> np.ndarray:
        """Tetrahedra ``(n_tets, 4)`` int64."""
        return self.mesh.t.T.astype(np.int64)

    @property
    def n_tets(self) -> int:
        return int(self.mesh.t.shape[1])

    def support_fem_nodes(self, surface_ids) -> np.ndarray:
        """FEM nodes clamped by supports at the given surface nodes.

        For a plate the whole column through the thickness is clamped (a clamped edge);
        otherwise the surface nodes themselves.
        """
        ids = np.asarray(surface_ids, dtype=np.int64).ravel()
        if self.kind == "plate" and self.columns is not None:
            return np.unique(self.columns[ids].ravel())
        return np.unique(self.surface_to_fem[ids])


def _signed_volume_of_surface(points: np.ndarray, faces: np.ndarray) -> float:
    a, b, c = points[faces[:, 0]], points[faces[:, 1]], points[faces[:, 2]]
    return float(np.einsum("ij,ij->", a, np.cross(b, c)) / 6.0)


def _volume_centroid(points: np.ndarray, faces: np.ndarray) -> np.ndarray:
    a, b, c = points[faces[:, 0]], points[faces[:, 1]], points[faces[:, 2]]
    v = np.einsum("ij,ij->i", a, np.cross(b, c)) / 6.0
    return (v[:, None] * (a + b + c) / 4.0).sum(axis=0) / v.sum()


def _prism_tets(faces: np.ndarray, n_per_layer: int, n_prism_layers: int) -> np.ndarray:
    """Split the prisms between node layers k and k+1 into 3 tetrahedra each.

    Layer k holds nodes ``k * n_per_layer + i``. Each surface triangle's vertices are sorted
    by index (a < b < c), and the prism (a, b, c | a', b', c') is cut into
    (a, b, c, c'), (a, b', b, c'), (a, a', b', c'): the diagonal of each side quad starts at its
    lower-index bottom vertex, so the two prisms sharing a quad cut it the same way. The
    orientation follows by construction from the parity of the sort: the outward triangle
    (a, b, c) with an inner apex has negative volume, so even permutations swap two vertices.
    """
    order = np.argsort(faces, axis=1, kind="stable")
    tri = np.take_along_axis(faces, order, axis=1)
    # parity of the sorting permutation: an odd permutation reverses the orientation
    perm_sign = np.where(
        (order == [0, 1, 2]).all(1) | (order == [1, 2, 0]).all(1) | (order == [2, 0, 1]).all(1),
        1,
        -1,
    )
    out = []
    for k in range(n_prism_layers):
        a, b, c = (tri[:, j] + k * n_per_layer for j in range(3))
        a2, b2, c2 = a + n_per_layer, b + n_per_layer, c + n_per_layer
        block = np.stack(
            [
                np.stack([a, b, c, c2], axis=1),
                np.stack([a, b2, b, c2], axis=1),
                np.stack([a, a2, b2, c2], axis=1),
            ],
            axis=1,
        )  # (m, 3, 4)
        # outward (a,b,c) seen from the inner layer is negative: swap where perm_sign > 0
        swap = perm_sign > 0
        block[swap] = block[swap][:, :, [1, 0, 2, 3]]
        out.append(block.reshape(-1, 4))
    return np.concatenate(out, axis=0) if out else np.zeros((0, 4), dtype=np.int64)


def _layer_scales(n_layers: int, grading: float) -> np.ndarray:
    """Radial scales of the node layers, 1 (surface) down to the innermost layer.

    The ``n_layers + 1`` radial intervals (prism layers plus the core) have thicknesses in
    geometric progression with ratio ``grading`` from the surface inward (1 = uniform,
    > 1 thinner near the surface).
    """
    t = grading ** np.arange(n_layers + 1, dtype=np.float64)
    t /= t.sum()
    return 1.0 - np.concatenate([[0.0], np.cumsum(t)[:-1]])


def radial_solid(surface_mesh, n_layers: int = 3, grading: float = 1.0, centre=None) -> SolidMesh:
    """Fill a star-shaped closed surface with tetrahedra by radial layers.

    Parameters
    ----------
    surface_mesh : SurfaceMesh
        Closed, consistently oriented triangle net, star-shaped about ``centre``.
    n_layers : int
        Number of node layers (the surface included) joined by prism layers; the innermost
        layer is joined to the centre node by a core of tetrahedra (face + centre).
    grading : float
        Ratio of successive radial interval thicknesses from the surface inward.
    centre : (3,) or None
        Star centre; default the volume centroid of the enclosed body.

    Returns
    -------
    SolidMesh
        ``n_surface * n_layers + 1`` nodes (centre last), ``3 m (n_layers - 1) + m`` tets.
        Raises MeshError naming the element when a tetrahedron is inverted or flat (the
        surface is not star-shaped about the centre).
    """
    if int(n_layers) < 1:
        raise ParameterError(f"n_layers must be >= 1, got {n_layers}")
    if not (np.isfinite(grading) and grading > 0):
        raise ParameterError(f"grading must be > 0, got {grading}")
    X = np.asarray(surface_mesh.points, dtype=np.float64)
    faces = np.asarray(surface_mesh.faces, dtype=np.int64)
    if _signed_volume_of_surface(X, faces) < 0:  # inward-facing net: flip once
        faces = faces[:, ::-1]
    c = _volume_centroid(X, faces) if centre is None else np.asarray(centre, dtype=np.float64)
    n = X.shape[0]
    scales = _layer_scales(int(n_layers) - 1, grading)  # n_layers node layers
    layers = [c + s * (X - c) for s in scales]
    points = np.concatenate(layers + [c[None, :]], axis=0)
    prisms = _prism_tets(faces, n, int(n_layers) - 1)
    inner = faces + (int(n_layers) - 1) * n
    apex = np.full(len(faces), len(points) - 1)
    core = np.stack([inner[:, 0], inner[:, 2], inner[:, 1], apex], axis=1)
    tets = np.concatenate([prisms, core], axis=0)
    mesh = to_skfem(points, tets)
    columns = (np.arange(n)[:, None] + n * np.arange(int(n_layers))[None, :]).astype(np.int64)
    return SolidMesh(mesh, np.arange(n, dtype=np.int64), surface_mesh, columns, "radial")


def extruded_plate(surface_mesh, thickness: float, n_layers: int = 2) -> SolidMesh:
    """Extrude an open flat surface through ``thickness`` (m) against its normal.

    The surface nodes form the top face (layer 0); ``n_layers`` (>= 2) prism layers go down
    along minus the mean face normal. Supports clamp whole columns
    (:meth:`SolidMesh.support_fem_nodes`).
    """
    if int(n_layers) < 2:
        raise ParameterError(f"n_layers must be >= 2 through the thickness, got {n_layers}")
    if not (np.isfinite(thickness) and thickness > 0):
        raise ParameterError(f"thickness must be > 0 m, got {thickness}")
    X = np.asarray(surface_mesh.points, dtype=np.float64)
    faces = np.asarray(surface_mesh.faces, dtype=np.int64)
    a, b, cc = X[faces[:, 0]], X[faces[:, 1]], X[faces[:, 2]]
    normal = np.cross(b - a, cc - a).sum(axis=0)
    normal /= np.linalg.norm(normal)
    n = X.shape[0]
    depth = np.linspace(0.0, thickness, int(n_layers) + 1)
    points = np.concatenate([X - d * normal for d in depth], axis=0)
    tets = _prism_tets(faces, n, int(n_layers))
    mesh = to_skfem(points, tets)
    columns = (np.arange(n)[:, None] + n * np.arange(int(n_layers) + 1)[None, :]).astype(np.int64)
    return SolidMesh(mesh, np.arange(n, dtype=np.int64), surface_mesh, columns, "plate")


def solid_from_file(path) -> SolidMesh:
    """Read a tetrahedral mesh through meshio; its boundary becomes the SurfaceMesh
    (:func:`solid_from_arrays`)."""
    import meshio

    m = meshio.read(path)
    blocks = [c.data for c in m.cells if c.type == "tetra"]
    if not blocks:
        raise MeshError(f"{path}: no 'tetra' cells (found {[c.type for c in m.cells]})")
    points = np.asarray(m.points, dtype=np.float64)
    if points.shape[1] == 2:
        raise MeshError(f"{path}: points are 2-D, a tetrahedral mesh needs 3-D points")
    return solid_from_arrays(points, np.concatenate(blocks), kind="file")


def solid_from_arrays(points, tets, surface=None, kind: str = "arrays") -> SolidMesh:
    """A SolidMesh from points ``(n, 3)`` (m) and tetrahedra ``(m, 4)`` held in memory.

    Unused points are dropped; tetrahedra of negative orientation are flipped (zero volume
    still fails, MeshError naming the element). Without ``surface`` the boundary becomes the
    SurfaceMesh: its nodes are the boundary nodes in increasing FEM index, its triangles are
    oriented outward (against the opposite vertex of their tetrahedron). With ``surface``
    (a SurfaceMesh whose nodes are FEM nodes ``0 .. n_surface-1``, as the layered and tetgen
    meshes build them), that is checked and kept.
    """
    from heatsim.geometry.mesh import SurfaceMesh

    points = np.asarray(points, dtype=np.float64)
    tets = np.asarray(tets, dtype=np.int64)
    if points.ndim != 2 or points.shape[1] != 3:
        raise MeshError(f"points must have shape (n, 3), got {points.shape}")
    if tets.ndim != 2 or tets.shape[1] != 4:
        raise MeshError(f"tets must have shape (m, 4), got {tets.shape}")
    if tets.size and (tets.min() < 0 or tets.max() >= len(points)):
        bad = int(np.flatnonzero((tets < 0).any(1) | (tets >= len(points)).any(1))[0])
        raise MeshError(f"tetrahedron {bad} has a vertex index out of range: {tets[bad].tolist()}")
    if surface is None:
        used = np.unique(tets)
        remap = np.full(len(points), -1, dtype=np.int64)
        remap[used] = np.arange(len(used))
        points, tets = points[used], remap[tets]
    tets = tets.copy()
    neg = signed_volumes(points, tets) < 0
    tets[neg] = tets[neg][:, [1, 0, 2, 3]]  # orientation convention; zero volume still fails
    mesh = to_skfem(points, tets)
    if surface is not None:
        n = len(surface.points)
        if not np.array_equal(np.sort(mesh.boundary_nodes()), np.arange(n)):
            raise MeshError(f"the boundary nodes of the solid are not the surface nodes 0..{n - 1}")
        if not np.array_equal(points[:n], np.asarray(surface.points)):
            raise MeshError("FEM nodes 0..n_surface-1 do not sit at the surface points")
        return SolidMesh(mesh, np.arange(n, dtype=np.int64), surface, None, kind)
    bf = mesh.boundary_facets()
    tri = mesh.facets[:, bf].T.astype(np.int64)
    opp = mesh.t[:, mesh.f2t[0, bf]].T
    opp_node = opp[_opposite_mask(opp, tri)]
    p = mesh.p.T
    nrm = np.cross(p[tri[:, 1]] - p[tri[:, 0]], p[tri[:, 2]] - p[tri[:, 0]])
    inward = np.einsum("ij,ij->i", nrm, p[opp_node] - p[tri[:, 0]]) > 0
    tri[inward] = tri[inward][:, [0, 2, 1]]
    bnodes = np.unique(tri)
    local = np.full(len(p), -1, dtype=np.int64)
    local[bnodes] = np.arange(len(bnodes))
    surf = SurfaceMesh(p[bnodes].copy(), local[tri])
    return SolidMesh(mesh, bnodes.astype(np.int64), surf, None, kind)


def _opposite_mask(tet_nodes: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """Boolean (m, 4) mask of the vertex of each tet that is not on its boundary triangle."""
    mask = (tet_nodes[:, :, None] != tri[:, None, :]).all(axis=2)
    return mask
