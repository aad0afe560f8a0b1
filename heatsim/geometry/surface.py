"""SurfaceMesh: a validated, oriented, manifold triangle net (Eq. 11/12; docs/MODEL.md §1, §6).

Frozen and validated on construction (non-finite points, index range, repeated or duplicate
faces, unused or coincident nodes, degenerate or sliver faces, non-manifold edges, inconsistent
orientation). Topology (edges, face edges, edge faces, borders) is computed once and cached;
geometry (areas, normals, cotangents, the Eq. 11 weights w_ij, Meyer's mixed control areas) is
a vectorised function of the positions ``P``. Transforms (``with_points``, ``refined``,
``reordered``, ``delaunay_flipped``, ...) return new meshes.

Layout: points ``(n, 3)`` float64, faces ``(m, 3)`` int64 counter-clockwise seen from outside,
edges ``(n_e, 2)`` int64 with ``i < j`` sorted lexicographically.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.sparse as sp

from heatsim.errors import MeshError
from heatsim.geometry.edge_net import EdgeNet, as_points, check_coincident, readonly

__all__ = ["SurfaceMesh", "MIN_ANGLE_DEG", "MIN_AREA_RATIO"]

#: Smallest admissible triangle angle, degrees (docs/MODEL.md §6).
MIN_ANGLE_DEG = 1.0
#: Smallest admissible triangle area relative to the squared mean edge length (docs/MODEL.md §6).
MIN_AREA_RATIO = 1e-12


@dataclass(frozen=True, eq=False)
class SurfaceMesh(EdgeNet):
    """A validated, oriented, manifold triangle net.

    Parameters
    ----------
    points : array_like, shape (n_nodes, 3)
        Rest positions (m).
    faces : array_like, shape (n_faces, 3)
        Vertex indices, counter-clockwise seen from outside.

    Raises
    ------
    MeshError
        Non-finite coordinates, indices out of range, repeated vertices in a face, duplicate
        faces, nodes in no face, coincident nodes, degenerate or sliver faces (area below
        ``MIN_AREA_RATIO * Lbar**2`` or an angle below ``MIN_ANGLE_DEG``), non-manifold edges,
        inconsistent orientation. The message names the face, edge or node.
    """

    points: np.ndarray
    faces: np.ndarray

    def __post_init__(self):
        P = as_points(self.points)
        Fc = np.asarray(self.faces)
        if Fc.ndim != 2 or Fc.shape[1] != 3 or Fc.shape[0] == 0:
            raise MeshError(f"faces must have shape (n_faces, 3), got {Fc.shape}")
        if not np.issubdtype(Fc.dtype, np.integer):
            if not np.all(np.mod(Fc, 1) == 0):
                raise MeshError("faces must hold integer node indices")
        Fc = np.array(Fc, dtype=np.int64, order="C", copy=True)
        n = P.shape[0]
        out = np.flatnonzero((Fc < 0).any(axis=1) | (Fc >= n).any(axis=1))
        if out.size:
            raise MeshError(
                f"face {out[0]} has a node index out of range [0, {n}): {Fc[out[0]].tolist()}"
            )
        rep = np.flatnonzero(
            (Fc[:, 0] == Fc[:, 1]) | (Fc[:, 1] == Fc[:, 2]) | (Fc[:, 0] == Fc[:, 2])
        )
        if rep.size:
            raise MeshError(f"face {rep[0]} repeats a node: {Fc[rep[0]].tolist()}")
        used = np.zeros(n, bool)
        used[Fc.ravel()] = True
        if not used.all():
            raise MeshError(f"node {np.flatnonzero(~used)[0]} belongs to no face (isolated node)")
        sf = np.sort(Fc, axis=1)
        _, first, counts = np.unique(sf, axis=0, return_index=True, return_counts=True)
        if (counts > 1).any():
            f = first[np.argmax(counts > 1)]
            raise MeshError(f"face {f} {Fc[f].tolist()} is duplicated")
        check_coincident(P)
        object.__setattr__(self, "points", readonly(P))
        object.__setattr__(self, "faces", readonly(Fc))
        self._check_topology()
        self._check_shape()

    # ---------------------------------------------------------------- topology
    @cached_property
    def _half_edges(self) -> tuple[np.ndarray, np.ndarray]:
        Fc = self.faces
        a = Fc[:, [1, 2, 0]].ravel()  # half-edge opposite vertex k: (f[k+1], f[k+2])
        b = Fc[:, [2, 0, 1]].ravel()
        return a, b

    @cached_property
    def _edge_table(self):
        a, b = self._half_edges
        und = np.stack([np.minimum(a, b), np.maximum(a, b)], axis=1)
        edges, inverse, counts = np.unique(und, axis=0, return_inverse=True, return_counts=True)
        return edges.astype(np.int64), inverse.reshape(-1).astype(np.int64), counts

    def _check_topology(self) -> None:
        edges, inv, counts = self._edge_table
        bad = np.flatnonzero(counts > 2)
        if bad.size:
            e = edges[bad[0]]
            raise MeshError(
                f"edge {bad[0]} ({e[0]}, {e[1]}) is non-manifold: shared by {counts[bad[0]]} faces"
            )
        a, b = self._half_edges
        forward = np.bincount(inv, weights=(a < b).astype(float), minlength=len(edges))
        flipped = np.flatnonzero((counts == 2) & (forward != 1))
        if flipped.size:
            e = edges[flipped[0]]
            f = np.flatnonzero(inv == flipped[0]) // 3
            raise MeshError(
                f"inconsistent orientation across edge ({e[0]}, {e[1]}) between faces "
                f"{f.tolist()}: flip one of them"
            )

    def _check_shape(self) -> None:
        area = self.face_areas()
        lbar = self.mean_edge_length()
        small = np.flatnonzero(area < MIN_AREA_RATIO * lbar**2)
        if small.size:
            raise MeshError(
                f"face {small[0]} {self.faces[small[0]].tolist()} is degenerate: "
                f"area {area[small[0]]:.3g} "
                f"< {MIN_AREA_RATIO:g} * Lbar^2 = {MIN_AREA_RATIO * lbar**2:.3g}"
            )
        ang = np.degrees(self.angles())
        thin = np.flatnonzero(ang.min(axis=1) < MIN_ANGLE_DEG)
        if thin.size:
            f = thin[0]
            raise MeshError(
                f"face {f} {self.faces[f].tolist()} is a sliver: "
                f"smallest angle {ang[f].min():.3g} deg "
                f"< {MIN_ANGLE_DEG} deg"
            )

    @property
    def n_faces(self) -> int:
        return self.faces.shape[0]

    @cached_property
    def edges(self) -> np.ndarray:
        """Unique undirected edges ``(n_e, 2)``, ``i < j``, sorted."""
        return readonly(self._edge_table[0].copy())

    @cached_property
    def face_edges(self) -> np.ndarray:
        """Edge id opposite vertex k of face f ``(m, 3)``."""
        return readonly(self._edge_table[1].reshape(-1, 3).copy())

    @cached_property
    def edge_faces(self) -> np.ndarray:
        """The one or two faces of each edge ``(n_e, 2)``; ``-1`` marks an open border."""
        inv = self._edge_table[1]
        order = np.argsort(inv, kind="stable")
        faces_of = order // 3
        counts = self._edge_table[2]
        start = np.r_[0, np.cumsum(counts)[:-1]]
        out = np.full((self.n_edges, 2), -1, dtype=np.int64)
        out[:, 0] = faces_of[start]
        two = counts == 2
        out[two, 1] = faces_of[start[two] + 1]
        return readonly(out)

    @cached_property
    def boundary_edges(self) -> np.ndarray:
        """Edges with a single face (open border)."""
        return readonly(np.flatnonzero(self._edge_table[2] == 1).astype(np.int64))

    @cached_property
    def boundary_nodes(self) -> np.ndarray:
        """Nodes on an open border, sorted."""
        return readonly(np.unique(self.edges[self.boundary_edges]).astype(np.int64))

    @property
    def is_closed(self) -> bool:
        return self.boundary_edges.size == 0

    # ---------------------------------------------------------------- geometry
    def _corners(self, P):
        P = self._P(P)
        Fc = self.faces
        return P[Fc[:, 0]], P[Fc[:, 1]], P[Fc[:, 2]]

    def _face_cross(self, P=None) -> np.ndarray:
        p0, p1, p2 = self._corners(P)
        return np.cross(p1 - p0, p2 - p0)

    def face_areas(self, P=None) -> np.ndarray:
        """Triangle areas ``(m,)``."""
        c = self._face_cross(P)
        return 0.5 * np.sqrt(np.einsum("ij,ij->i", c, c))

    def face_normals(self, P=None) -> np.ndarray:
        """Unit face normals ``(m, 3)`` (right-hand rule on the vertex order)."""
        c = self._face_cross(P)
        return c / np.linalg.norm(c, axis=1, keepdims=True)

    def signed_volume(self, P=None) -> float:
        """Enclosed volume by the divergence theorem (positive for outward orientation)."""
        p0, p1, p2 = self._corners(P)
        return float(np.einsum("ij,ij->i", p0, np.cross(p1, p2)).sum() / 6.0)

    def cotangents(self, P=None) -> np.ndarray:
        """Cotangent of the angle at vertex k of face f ``(m, 3)``."""
        p = self._corners(P)
        out = np.empty((self.n_faces, 3))
        for k in range(3):  # three corners, each vectorised over all faces
            u = p[(k + 1) % 3] - p[k]
            v = p[(k + 2) % 3] - p[k]
            out[:, k] = np.einsum("ij,ij->i", u, v) / np.linalg.norm(np.cross(u, v), axis=1)
        return out

    def angles(self, P=None) -> np.ndarray:
        """Interior angles (rad) at vertex k of face f ``(m, 3)``."""
        return np.arctan2(1.0, self.cotangents(P))

    def edge_weights(self, P=None) -> np.ndarray:
        r"""Dual-edge weights of Eq. 11.

        :math:`w_{ij} = \ell_{ij}/L_{ij} = \tfrac12(\cot\alpha_{ij} + \cot\beta_{ij})`,

        ``(n_e,)``; a border edge has one term. Negative where the opposite angles sum above
        pi (obtuse, non-Delaunay; docs/MODEL.md §6). Used by Eq. 11/12.
        """
        cot = self.cotangents(P)
        return 0.5 * np.bincount(
            self.face_edges.ravel(), weights=cot.ravel(), minlength=self.n_edges
        )

    def control_areas(self, P=None) -> np.ndarray:
        r"""Voronoi control areas A_i ``(n,)`` with Meyer's mixed rule for obtuse triangles.

        Non-obtuse face:
        :math:`A_i \mathrel{+}= \tfrac18 (|e_{ij}|^2 \cot\gamma_k + |e_{ik}|^2 \cot\gamma_j)`;
        obtuse face: half its area to the obtuse vertex, a quarter to each other (Meyer et al.
        2003). The areas sum to the surface area (Eq. 11: A_0 = A_abcdef).
        """
        p = self._corners(P)
        cot = self.cotangents(P)
        area = self.face_areas(P)
        contrib = np.empty((self.n_faces, 3))
        for k in range(3):  # corners, vectorised over faces
            e1 = p[(k + 1) % 3] - p[k]
            e2 = p[(k + 2) % 3] - p[k]
            contrib[:, k] = 0.125 * (
                np.einsum("ij,ij->i", e1, e1) * cot[:, (k + 2) % 3]
                + np.einsum("ij,ij->i", e2, e2) * cot[:, (k + 1) % 3]
            )
        obtuse = cot < 0.0  # angle > 90 deg
        any_obtuse = obtuse.any(axis=1)
        mixed = np.where(obtuse, 0.5, 0.25) * area[:, None]
        contrib[any_obtuse] = mixed[any_obtuse]
        return np.bincount(self.faces.ravel(), weights=contrib.ravel(), minlength=self.n_nodes)

    def vertex_normals(self, P=None) -> np.ndarray:
        """Area-weighted unit vertex normals ``(n, 3)``."""
        c = self._face_cross(P)
        nrm = np.stack(
            [
                np.bincount(
                    self.faces.ravel(), weights=np.repeat(c[:, d], 3), minlength=self.n_nodes
                )
                for d in range(3)
            ],
            axis=1,
        )
        return nrm / np.linalg.norm(nrm, axis=1, keepdims=True)

    # ---------------------------------------------------------------- transforms
    def with_points(self, P) -> SurfaceMesh:
        """The same connectivity on new positions (validated again)."""
        return SurfaceMesh(np.asarray(P, dtype=np.float64), self.faces)

    def reordered(self, keep_last: int = 0) -> tuple[SurfaceMesh, np.ndarray]:
        """The same surface with the nodes in reverse Cuthill-McKee order (a locality order:
        neighbours get nearby indices, so the per-step kernels stay in cache); the last
        `keep_last` nodes (e.g. the two superquadric poles) keep their place at the end.
        Returns (mesh, perm) with ``new.points = old.points[perm]``."""
        from scipy.sparse.csgraph import reverse_cuthill_mckee

        n = self.n_nodes
        head = n - int(keep_last)
        e = self.edges
        A = sp.csr_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n))
        A = (A + A.T).tocsr()[:head, :head]
        perm = np.r_[
            np.asarray(reverse_cuthill_mckee(A, symmetric_mode=True)), np.arange(head, n)
        ].astype(np.int64)
        inv = np.empty(n, dtype=np.int64)
        inv[perm] = np.arange(n)
        return SurfaceMesh(self.points[perm], inv[self.faces]), perm

    def translated(self, v) -> SurfaceMesh:
        return self.with_points(self.points + np.asarray(v, dtype=np.float64).reshape(1, 3))

    def scaled(self, s) -> SurfaceMesh:
        return self.with_points(self.points * np.asarray(s, dtype=np.float64))

    def refined(self, project=None) -> SurfaceMesh:
        """1-to-4 midpoint subdivision; edge e's midpoint becomes node ``n_nodes + e``.

        ``project`` maps ``(k, 3)`` points onto the exact surface (e.g.
        ``Superquadric.project_radially``); the old nodes keep their index and position.
        """
        n = self.n_nodes
        mid = 0.5 * (self.points[self.edges[:, 0]] + self.points[self.edges[:, 1]])
        if project is not None:
            mid = np.asarray(project(mid), dtype=np.float64)
        fe = self.face_edges + n  # midpoint opposite vertex k
        a, b, c = self.faces.T
        m_bc, m_ca, m_ab = fe[:, 0], fe[:, 1], fe[:, 2]
        faces = np.concatenate(
            [
                np.stack([a, m_ab, m_ca], 1),
                np.stack([b, m_bc, m_ab], 1),
                np.stack([c, m_ca, m_bc], 1),
                np.stack([m_ab, m_bc, m_ca], 1),
            ]
        )
        return SurfaceMesh(np.vstack([self.points, mid]), faces)

    def delaunay_flipped(self, max_rounds: int = 200) -> SurfaceMesh:
        """Lawson edge flips until every interior edge has w_ij >= 0 (docs/MODEL.md §6).

        The flips are *extrinsic*: the nodes stay where they are and the new edges are chords
        of the embedded surface, because Eq. 18 needs real edge vectors P_j - P_i. On a flat
        net this is exactly the intrinsic Delaunay triangulation; on a curved one it is the
        closest embedded equivalent. Each round flips, most negative first, every negative
        interior edge whose two faces no earlier flip of the round touched, then rebuilds the
        net once (setup-time: a loop over the round's candidate edges only). Border edges and
        flips that would create an existing edge are left alone; the result is deterministic.
        """
        faces = np.array(self.faces, copy=True)
        mesh = self
        n = self.n_nodes
        for _ in range(max_rounds):
            w = mesh.edge_weights()
            ef = mesh.edge_faces
            cand = np.flatnonzero((w < -1e-12) & (ef[:, 1] >= 0))
            if cand.size == 0:
                return mesh
            cand = cand[np.argsort(w[cand], kind="stable")]  # most negative first
            rank = np.arange(cand.size)
            f0, f1 = ef[cand, 0], ef[cand, 1]
            # a candidate flips this round when it is the most negative one on both its faces
            best = np.full(mesh.n_faces, cand.size)
            np.minimum.at(best, f0, rank)
            np.minimum.at(best, f1, rank)
            ok = (best[f0] == rank) & (best[f1] == rank)
            i, j = mesh.edges[cand, 0], mesh.edges[cand, 1]
            F0, F1 = faces[f0], faces[f1]
            k0 = F0.sum(axis=1) - i - j  # the vertex of f0 off the edge
            k1 = F1.sum(axis=1) - i - j
            key = np.minimum(k0, k1) * n + np.maximum(k0, k1)
            edges = mesh.edges
            ok &= ~np.isin(key, edges[:, 0] * n + edges[:, 1])
            sel = np.flatnonzero(ok)
            _, first = np.unique(key[sel], return_index=True)  # two flips, one new edge
            sel = np.sort(sel[first])
            if sel.size == 0:
                return mesh
            # orient the two new faces like f0: f0 = (k0, a, b) up to rotation, a->b flipped
            F0s, k0s, k1s = F0[sel], k0[sel], k1[sel]
            r = np.argmax(F0s == k0s[:, None], axis=1)
            rows = np.arange(sel.size)
            a, b = F0s[rows, (r + 1) % 3], F0s[rows, (r + 2) % 3]
            faces[f0[sel]] = np.stack([k0s, a, k1s], 1)
            faces[f1[sel]] = np.stack([k1s, b, k0s], 1)
            mesh = SurfaceMesh(self.points, faces.copy())
        raise MeshError(f"delaunay_flipped: negative weights left after {max_rounds} rounds")
