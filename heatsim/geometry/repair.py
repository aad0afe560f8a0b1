"""Explicit repairs and body checks of triangle soups read from files (docs/MODEL.md §6, §7).

A repair is applied only when asked for by name (:data:`REPAIRS`); without one a defect is a
MeshError naming it (``SurfaceMesh`` validates the rest):

- ``"merge_duplicates"``: nodes closer than ``tol`` times the bounding-box diagonal become one
  node (the first by index keeps its position); faces that collapse to an edge or a point are
  removed, and so are repeated copies of one face.
- ``"orient"``: each connected component is oriented consistently by propagating the
  orientation of its first face across shared edges (a breadth-first walk of the face graph),
  then a closed component with a negative signed volume is flipped as a whole, so that its
  normals point outward (signed volume > 0). A non-orientable component (a Moebius strip) is a
  MeshError naming the edge.

:func:`check_closed_body` refuses an open surface (naming the number of border edges and the
first one) and an inward-oriented closed one; :func:`star_violations` tells whether a closed
net is star-shaped about a centre (every face seen from the centre from inside), the
condition of the radial FEM fill (docs/FEM.md §3).

Setup-time code: the orientation walk loops over faces in Python (about 1 s per million faces).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import breadth_first_order, connected_components
from scipy.spatial import cKDTree

from heatsim.errors import MeshError, ParameterError

__all__ = ["REPAIRS", "DEFAULT_MERGE_TOL", "merge_duplicates", "orient_faces", "repair_soup",
           "compact", "check_closed_body", "star_violations"]

#: the repair names a caller (or a scene's ``geometry.repair``) may ask for, in their order
REPAIRS = ("merge_duplicates", "orient")
#: default merge tolerance, a fraction of the bounding-box diagonal
DEFAULT_MERGE_TOL = 1e-6


def compact(points: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Drop the points no face uses (they are not part of the surface); keep the order."""
    used = np.zeros(len(points), bool)
    used[faces.ravel()] = True
    if used.all():
        return points, faces
    new = np.cumsum(used) - 1
    return points[used], new[faces]


def merge_duplicates(points, faces, tol: float = DEFAULT_MERGE_TOL):
    """Merge nodes closer than ``tol`` x the bounding-box diagonal.

    Returns ``(points, faces, n_merged, n_faces_removed)``; the surviving nodes keep their
    order, collapsed and repeated faces are removed.
    """
    if not (np.isfinite(tol) and tol >= 0):
        raise ParameterError(f"merge tolerance must be finite and >= 0, got {tol!r}")
    P = np.asarray(points, dtype=np.float64)
    F = np.asarray(faces, dtype=np.int64)
    diag = float(np.linalg.norm(P.max(axis=0) - P.min(axis=0)))
    pairs = cKDTree(P).query_pairs(tol * diag, output_type="ndarray") if diag > 0 else \
        np.array([[i, 0] for i in range(1, len(P))], dtype=np.int64).reshape(-1, 2)
    n = len(P)
    target = np.arange(n)
    if len(pairs):
        g = sp.coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
        _, label = connected_components(g, directed=False)
        # the representative of each group is its smallest node index
        rep = np.full(label.max() + 1, n, dtype=np.int64)
        np.minimum.at(rep, label, np.arange(n))
        target = rep[label]
    F2 = target[F]
    keep = (F2[:, 0] != F2[:, 1]) & (F2[:, 1] != F2[:, 2]) & (F2[:, 0] != F2[:, 2])
    F2 = F2[keep]
    _, first = np.unique(np.sort(F2, axis=1), axis=0, return_index=True)
    F2 = F2[np.sort(first)]
    P2, F3 = compact(P, F2)
    return P2, F3, int(n - len(P2)), int(len(F) - len(F3))


def _face_adjacency(F: np.ndarray):
    """Pairs of faces sharing an undirected edge, and whether they traverse it the same way."""
    a = F[:, [1, 2, 0]].ravel()
    b = F[:, [2, 0, 1]].ravel()
    face = np.repeat(np.arange(len(F)), 3)
    und = np.stack([np.minimum(a, b), np.maximum(a, b)], 1)
    _, inv, counts = np.unique(und, axis=0, return_inverse=True, return_counts=True)
    inv = inv.reshape(-1)
    order = np.argsort(inv, kind="stable")
    start = np.r_[0, np.cumsum(counts)[:-1]]
    two = np.flatnonzero(counts == 2)
    h0, h1 = order[start[two]], order[start[two] + 1]
    same = a[h0] == a[h1]  # same direction: the two faces disagree
    return face[h0], face[h1], same, und[h0], counts


def orient_faces(points, faces) -> tuple[np.ndarray, int]:
    """Consistent orientation per component, outward for closed components (module doc).

    Returns ``(faces, n_flipped)``. Edges shared by more than two faces are left to the
    validation (non-manifold).
    """
    P = np.asarray(points, dtype=np.float64)
    F = np.array(faces, dtype=np.int64, copy=True)
    m = len(F)
    f0, f1, same, edge, counts = _face_adjacency(F)
    if (counts > 2).any():
        return F, 0  # non-manifold: the validation names the edge
    g = sp.coo_matrix((np.r_[same, same].astype(float) + 1.0, (np.r_[f0, f1], np.r_[f1, f0])),
                      shape=(m, m)).tocsr()
    n_comp, label = connected_components(g, directed=False)
    flip = np.zeros(m, bool)
    for c in range(n_comp):  # setup-time walk, one tree per component
        root = int(np.flatnonzero(label == c)[0])
        order, pred = breadth_first_order(g, root, directed=False, return_predecessors=True)
        rel = np.asarray(g[order[1:], pred[order[1:]]]).ravel() == 2.0  # 2: same direction
        for f, p, r in zip(order[1:].tolist(), pred[order[1:]].tolist(), rel.tolist(),
                           strict=True):
            flip[f] = flip[p] ^ r
    F[flip] = F[flip][:, ::-1]
    # non-orientable: an edge whose two faces still traverse it the same way
    f0, f1, same, edge, _ = _face_adjacency(F)
    if same.any():
        k = int(np.flatnonzero(same)[0])
        raise MeshError(f"the surface is not orientable (a Moebius-like component): edge "
                        f"({edge[k, 0]}, {edge[k, 1]}) between faces {int(f0[k])} and "
                        f"{int(f1[k])} cannot be made consistent")
    # outward: flip closed components of negative signed volume
    p0, p1, p2 = P[F[:, 0]], P[F[:, 1]], P[F[:, 2]]
    vol = np.bincount(label, weights=np.einsum("ij,ij->i", p0, np.cross(p1, p2)) / 6.0,
                      minlength=n_comp)
    a = F[:, [1, 2, 0]].ravel()
    b = F[:, [2, 0, 1]].ravel()
    und = np.stack([np.minimum(a, b), np.maximum(a, b)], 1)
    _, inv, cnt = np.unique(und, axis=0, return_inverse=True, return_counts=True)
    open_comp = np.zeros(n_comp, bool)
    open_comp[label[np.repeat(np.arange(m), 3)[cnt[inv.reshape(-1)] == 1]]] = True
    inward = (vol < 0) & ~open_comp
    flip2 = inward[label]
    F[flip2] = F[flip2][:, ::-1]
    return F, int((flip ^ flip2).sum())


def repair_soup(points, faces, repair=(), tol: float = DEFAULT_MERGE_TOL):
    """Apply the named repairs in the order of :data:`REPAIRS`; ``(points, faces, log)`` with
    ``log`` a dict of counts (merged nodes, removed faces, flipped faces)."""
    unknown = [r for r in repair if r not in REPAIRS]
    if unknown:
        raise ParameterError(f"repair: unknown repair {unknown[0]!r}; expected some of "
                             f"{list(REPAIRS)}")
    P = np.asarray(points, dtype=np.float64)
    F = np.asarray(faces, dtype=np.int64)
    log: dict = {}
    if "merge_duplicates" in repair:
        P, F, n_merged, n_removed = merge_duplicates(P, F, tol)
        log.update(merged_nodes=n_merged, removed_faces=n_removed)
    if "orient" in repair:
        F, n_flipped = orient_faces(P, F)
        log.update(flipped_faces=n_flipped)
    return P, F, log


def check_closed_body(mesh, where: str = "") -> None:
    """MeshError unless ``mesh`` is closed and oriented outward (signed volume > 0)."""
    be = np.asarray(mesh.boundary_edges)
    if be.size:
        i, j = np.asarray(mesh.edges)[be[0]]
        raise MeshError(f"{where}the surface is open: {be.size} border edge(s), the first "
                        f"({i}, {j}); a body needs a closed surface")
    vol = mesh.signed_volume()
    if not vol > 0:
        raise MeshError(f"{where}the faces are oriented inward (signed volume {vol:.4g} m^3 "
                        "< 0); reverse them (repair 'orient')")


def star_violations(mesh, centre=None) -> tuple[np.ndarray, np.ndarray]:
    """Whether a closed outward net is star-shaped about ``centre`` (default: the volume
    centroid): ``(centre (3,), faces (k,))`` with the faces whose plane does not have the
    centre strictly on its inner side, i.e. the tetrahedron (centre, face) has volume <= 0
    (empty: star-shaped; every ray from the centre then crosses the surface once)."""
    P = np.asarray(mesh.points)
    F = np.asarray(mesh.faces)
    p0, p1, p2 = P[F[:, 0]], P[F[:, 1]], P[F[:, 2]]
    if centre is None:
        v = np.einsum("ij,ij->i", p0, np.cross(p1, p2)) / 6.0
        centre = ((p0 + p1 + p2) / 4.0 * v[:, None]).sum(axis=0) / v.sum()
    c = np.asarray(centre, dtype=np.float64).reshape(3)
    vol = np.einsum("ij,ij->i", p0 - c, np.cross(p1 - c, p2 - c)) / 6.0
    scale = np.abs(vol).mean()
    return c, np.flatnonzero(vol <= 1e-9 * scale)
