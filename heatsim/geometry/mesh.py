"""Surface nets of the heat analogy: triangle nets (Eq. 11/12) and rectangular u-v nets (Eq. 9/10).

Both classes are frozen and validated on construction. Topology (edges, incidence,
neighbours) is computed once and cached; geometry (lengths, cotangent weights, control areas,
normals) is a vectorised function of the current positions ``P`` ``(n_nodes, 3)``, so the same
mesh serves the rest and the deformed configuration (MODEL_SPEC §8 item 11).

Layout: points ``(n, 3)`` float64, faces ``(m, 3)`` int64, edges ``(n_e, 2)`` int64 with
``i < j`` sorted lexicographically. Units are those of the points (SI: metres).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree

from heatsim.errors import MeshError

__all__ = ["SurfaceMesh", "GridMesh", "MIN_ANGLE_DEG", "MIN_AREA_RATIO"]

#: Smallest admissible triangle angle, degrees (MODEL_SPEC §6).
MIN_ANGLE_DEG = 1.0
#: Smallest admissible triangle area relative to the squared mean edge length (MODEL_SPEC §6).
MIN_AREA_RATIO = 1e-12
#: Two nodes closer than this fraction of the bounding-box diagonal are coincident.
COINCIDENT_TOL = 1e-9


def _as_points(points) -> np.ndarray:
    P = np.array(
        points, dtype=np.float64, order="C", copy=True
    )  # own the data: it is made read-only
    if P.ndim != 2 or P.shape[1] != 3:
        raise MeshError(f"points must have shape (n_nodes, 3), got {P.shape}")
    if P.shape[0] == 0:
        raise MeshError("points is empty")
    bad = np.flatnonzero(~np.isfinite(P).all(axis=1))
    if bad.size:
        raise MeshError(f"node {bad[0]} has a non-finite coordinate {P[bad[0]].tolist()}")
    return P


def _check_coincident(P: np.ndarray) -> None:
    diag = float(np.linalg.norm(P.max(axis=0) - P.min(axis=0)))
    if diag == 0.0:
        if P.shape[0] > 1:
            raise MeshError("nodes 0 and 1 are coincident (all nodes at one point)")
        return
    pairs = cKDTree(P).query_pairs(COINCIDENT_TOL * diag, output_type="ndarray")
    if len(pairs):
        i, j = sorted(pairs[0].tolist())
        raise MeshError(
            f"nodes {i} and {j} are coincident (distance {np.linalg.norm(P[i] - P[j]):.3g}, "
            f"tolerance {COINCIDENT_TOL * diag:.3g}); merge them (e.g. duplicated pole nodes)"
        )


def _readonly(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


class _EdgeNet:
    """Geometry shared by both nets; subclasses define ``points`` and ``edges``."""

    points: np.ndarray

    @property
    def n_nodes(self) -> int:
        return self.points.shape[0]

    @property
    def n_edges(self) -> int:
        return self.edges.shape[0]

    @cached_property
    def incidence(self) -> sp.csr_matrix:
        """Unsigned node-edge incidence ``(n, n_e)``: ``incidence @ f`` adds f_e to both ends."""
        e = self.edges
        rows = e.T.ravel()
        cols = np.tile(np.arange(self.n_edges), 2)
        return sp.csr_matrix((np.ones(rows.size), (rows, cols)), shape=(self.n_nodes, self.n_edges))

    @cached_property
    def neighbours(self) -> tuple[np.ndarray, np.ndarray]:
        """Adjacency in CSR form ``(indptr, indices)``.

        The neighbours of i are ``indices[indptr[i]:indptr[i+1]]``.
        """
        e = self.edges
        A = sp.csr_matrix(
            (np.ones(2 * self.n_edges), (np.r_[e[:, 0], e[:, 1]], np.r_[e[:, 1], e[:, 0]])),
            shape=(self.n_nodes, self.n_nodes),
        )
        A.sort_indices()
        return _readonly(A.indptr.astype(np.int64)), _readonly(A.indices.astype(np.int64))

    @cached_property
    def degree(self) -> np.ndarray:
        """Number of edge neighbours of each node ``(n,)``."""
        return _readonly(np.diff(self.neighbours[0]))

    def _P(self, P) -> np.ndarray:
        if P is None:
            return self.points
        P = np.asarray(P, dtype=np.float64)
        if P.shape != self.points.shape:
            raise MeshError(f"positions have shape {P.shape}, the mesh has {self.points.shape}")
        return P

    def edge_vectors(self, P=None) -> np.ndarray:
        """Edge vectors ``P[j] - P[i]`` ``(n_e, 3)``."""
        P = self._P(P)
        return P[self.edges[:, 1]] - P[self.edges[:, 0]]

    def edge_lengths(self, P=None) -> np.ndarray:
        """Edge lengths L_ij ``(n_e,)``."""
        d = self.edge_vectors(P)
        return np.sqrt(np.einsum("ij,ij->i", d, d))

    def mean_edge_length(self, P=None) -> float:
        """Mean edge length L-bar."""
        return float(self.edge_lengths(P).mean())

    def min_edge_length(self, P=None) -> float:
        """Shortest edge length L_min."""
        return float(self.edge_lengths(P).min())

    def nodes_below(self, z: float) -> np.ndarray:
        """Nodes with height ``points[:, 2] <= z``, sorted."""
        return np.flatnonzero(self.points[:, 2] <= z).astype(np.int64)

    def nearest_node(self, x) -> int:
        """The node nearest the point ``x`` (3,) in the rest configuration."""
        x = np.asarray(x, dtype=np.float64).reshape(3)
        return int(np.argmin(np.linalg.norm(self.points - x, axis=1)))


@dataclass(frozen=True, eq=False)
class SurfaceMesh(_EdgeNet):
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
        P = _as_points(self.points)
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
        _check_coincident(P)
        object.__setattr__(self, "points", _readonly(P))
        object.__setattr__(self, "faces", _readonly(Fc))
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
        return _readonly(self._edge_table[0].copy())

    @cached_property
    def face_edges(self) -> np.ndarray:
        """Edge id opposite vertex k of face f ``(m, 3)``."""
        return _readonly(self._edge_table[1].reshape(-1, 3).copy())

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
        return _readonly(out)

    @cached_property
    def boundary_edges(self) -> np.ndarray:
        """Edges with a single face (open border)."""
        return _readonly(np.flatnonzero(self._edge_table[2] == 1).astype(np.int64))

    @cached_property
    def boundary_nodes(self) -> np.ndarray:
        """Nodes on an open border, sorted."""
        return _readonly(np.unique(self.edges[self.boundary_edges]).astype(np.int64))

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
        pi (obtuse, non-Delaunay; MODEL_SPEC §6). Used by Eq. 11/12.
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

    def delaunay_flipped(self, max_flips: int | None = None) -> SurfaceMesh:
        """Lawson edge flips until every interior edge has w_ij >= 0 (MODEL_SPEC §6).

        The flips are *extrinsic*: the nodes stay where they are and the new edges are chords
        of the embedded surface, because Eq. 18 needs real edge vectors P_j - P_i. On a flat
        net this is exactly the intrinsic Delaunay triangulation; on a curved one it is the
        closest embedded equivalent. Setup-time only (a loop over the few flipped edges).
        Border edges and flips that would create a duplicate edge are left alone.
        """
        faces = np.array(self.faces, copy=True)
        limit = max_flips if max_flips is not None else 10 * self.n_edges
        for it in range(limit):
            mesh = SurfaceMesh(self.points, faces) if it else self
            w = mesh.edge_weights()
            ef = mesh.edge_faces
            cand = np.flatnonzero((w < -1e-12) & (ef[:, 1] >= 0))
            if cand.size == 0:
                return mesh
            e = cand[np.argmin(w[cand])]
            i, j = mesh.edges[e]
            f0, f1 = ef[e]
            k0 = int(np.setdiff1d(faces[f0], [i, j])[0])
            k1 = int(np.setdiff1d(faces[f1], [i, j])[0])
            if np.any((mesh.edges[:, 0] == min(k0, k1)) & (mesh.edges[:, 1] == max(k0, k1))):
                return mesh
            # orient the two new faces like f0: f0 = (i, j, k0) up to rotation
            r = int(np.flatnonzero(faces[f0] == k0)[0])
            a, b = faces[f0][(r + 1) % 3], faces[f0][(r + 2) % 3]  # edge a->b is the flipped one
            faces[f0] = [k0, a, k1]
            faces[f1] = [k1, b, k0]
        raise MeshError(f"delaunay_flipped: no convergence after {limit} flips")


@dataclass(frozen=True, eq=False)
class GridMesh(_EdgeNet):
    """A rectangular u-v net for the finite differences of Eq. 9/10.

    Node ``(i, j)`` has index ``j * n_u + i`` (i along u, j along v). With ``periodic_u`` the
    u-neighbours wrap (i +- 1 mod n_u); with ``pole_wrap`` the v-neighbour past the first or
    last ring is node ``(i + n_u // 2) mod n_u`` of the same ring (MODEL_SPEC §7), so every
    node has four neighbours and Eq. 9 applies everywhere. Without them the border nodes miss
    neighbours (``-1``).
    """

    points: np.ndarray
    shape: tuple[int, int]
    periodic_u: bool = False
    pole_wrap: bool = False

    def __post_init__(self):
        P = _as_points(self.points)
        n_u, n_v = (int(s) for s in self.shape)
        if n_u < 2 or n_v < 2:
            raise MeshError(f"a grid net needs at least 2x2 nodes, got shape {(n_u, n_v)}")
        if n_u * n_v != P.shape[0]:
            raise MeshError(f"shape {(n_u, n_v)} needs {n_u * n_v} points, got {P.shape[0]}")
        if self.pole_wrap and (not self.periodic_u or n_u % 2):
            raise MeshError(f"pole_wrap needs a periodic u direction with even n_u, got n_u={n_u}")
        _check_coincident(P)
        object.__setattr__(self, "points", _readonly(P))
        object.__setattr__(self, "shape", (n_u, n_v))
        short = np.flatnonzero(self.edge_lengths() <= 0)
        if short.size:
            raise MeshError(f"edge {self.edges[short[0]].tolist()} has zero length")

    @cached_property
    def _ij(self):
        n_u, n_v = self.shape
        j, i = np.divmod(np.arange(n_u * n_v), n_u)
        return i, j

    def _nbr(self, di: int, dj: int) -> np.ndarray:
        n_u, n_v = self.shape
        i, j = self._ij
        ii, jj = i + di, j + dj
        ok = np.ones(i.size, bool)
        if self.periodic_u:
            ii = ii % n_u
        else:
            ok &= (ii >= 0) & (ii < n_u)
        across = (jj < 0) | (jj >= n_v)
        if self.pole_wrap:
            ii = np.where(across, (i + n_u // 2) % n_u, ii)
            jj = np.where(across, j, jj)
        else:
            ok &= ~across
        return _readonly(np.where(ok, jj * n_u + ii, -1).astype(np.int64))

    @cached_property
    def u_minus(self) -> np.ndarray:
        return self._nbr(-1, 0)

    @cached_property
    def u_plus(self) -> np.ndarray:
        return self._nbr(1, 0)

    @cached_property
    def v_minus(self) -> np.ndarray:
        return self._nbr(0, -1)

    @cached_property
    def v_plus(self) -> np.ndarray:
        return self._nbr(0, 1)

    @cached_property
    def edges(self) -> np.ndarray:
        """Unique undirected edges of the 4-neighbourhood ``(n_e, 2)``."""
        k = np.arange(self.n_nodes)
        pairs = [np.stack([k, nb], 1)[nb >= 0] for nb in (self.u_plus, self.v_plus, self.v_minus)]
        e = np.concatenate(pairs)
        e = np.sort(e, axis=1)
        return _readonly(np.unique(e, axis=0).astype(np.int64))

    @cached_property
    def boundary_nodes(self) -> np.ndarray:
        """Nodes that miss a neighbour (open border), sorted."""
        miss = (self.u_minus < 0) | (self.u_plus < 0) | (self.v_minus < 0) | (self.v_plus < 0)
        return _readonly(np.flatnonzero(miss).astype(np.int64))

    @property
    def is_closed(self) -> bool:
        return self.boundary_nodes.size == 0

    def spacings(self, P=None):
        """Chord spacings ``(dU_minus, dU_plus, dV_minus, dV_plus)`` of Eq. 9.

        Each is ``(n,)``; nan where the neighbour is missing.
        """
        P = self._P(P)
        out = []
        for nb in (self.u_minus, self.u_plus, self.v_minus, self.v_plus):
            d = np.linalg.norm(P[np.maximum(nb, 0)] - P, axis=1)
            out.append(np.where(nb >= 0, d, np.nan))
        return tuple(out)

    def control_areas(self, P=None) -> np.ndarray:
        """A_ij = 1/4 (dU- + dU+)(dV- + dV+) (MODEL_SPEC §2, Eq. 9); a missing side counts 0."""
        um, up, vm, vp = (np.nan_to_num(s) for s in self.spacings(P))
        return 0.25 * (um + up) * (vm + vp)

    def vertex_normals(self, P=None) -> np.ndarray:
        """Unit normals from central (one-sided at borders) differences, x_u x x_v."""
        P = self._P(P)
        k = np.arange(self.n_nodes)

        def diff(minus, plus):
            hi = np.where(plus >= 0, plus, k)
            lo = np.where(minus >= 0, minus, k)
            return P[hi] - P[lo]

        nrm = np.cross(diff(self.u_minus, self.u_plus), diff(self.v_minus, self.v_plus))
        return nrm / np.linalg.norm(nrm, axis=1, keepdims=True)

    @cached_property
    def quads(self) -> np.ndarray:
        """Quadrilaterals ``(m, 4)`` between neighbouring rings, for drawing."""
        n_u, n_v = self.shape
        i_max = n_u if self.periodic_u else n_u - 1
        i, j = np.meshgrid(np.arange(i_max), np.arange(n_v - 1), indexing="xy")
        i, j = i.ravel(), j.ravel()
        i1 = (i + 1) % n_u
        return _readonly(
            np.stack([j * n_u + i, j * n_u + i1, (j + 1) * n_u + i1, (j + 1) * n_u + i], 1)
        )

    def triangulated(self) -> SurfaceMesh:
        """A triangle net on the same nodes for drawing and export (checkerboard split).

        With ``pole_wrap`` each pole ring is closed by a fan from its first node, so the
        result is a closed surface on exactly the grid's nodes.
        """
        q = self.quads
        n_u, _ = self.shape
        i = q[:, 0] % n_u
        j = q[:, 0] // n_u
        even = (i + j) % 2 == 0
        t1 = np.where(even[:, None], q[:, [0, 1, 2]], q[:, [0, 1, 3]])
        t2 = np.where(even[:, None], q[:, [0, 2, 3]], q[:, [1, 2, 3]])
        tris = [t1, t2]
        if self.pole_wrap:
            n = self.n_nodes
            ring0 = np.arange(n_u)
            ringN = np.arange(n - n_u, n)
            r = np.arange(1, n_u - 1)
            tris.append(np.stack([np.full(r.size, ring0[0]), ring0[r + 1], ring0[r]], 1))
            tris.append(np.stack([np.full(r.size, ringN[0]), ringN[r], ringN[r + 1]], 1))
        return SurfaceMesh(self.points, np.concatenate(tris))
