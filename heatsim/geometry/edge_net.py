"""What both surface nets share: point validation and the edge-net geometry (docs/MODEL.md §8.11).

`EdgeNet` is the base of ``SurfaceMesh`` (triangle net, ``heatsim.geometry.surface``) and
``GridMesh`` (u-v net, ``heatsim.geometry.grid``): cached topology from the edges (incidence,
neighbours, degree) and the edge geometry as vectorised functions of the positions ``P``
``(n_nodes, 3)``, so the same mesh serves the rest and the deformed configuration.

Layout: points ``(n, 3)`` float64, edges ``(n_e, 2)`` int64 with ``i < j`` sorted
lexicographically. Units are those of the points (SI: metres).
"""

from __future__ import annotations

from functools import cached_property

import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree

from heatsim.errors import MeshError, ParameterError

__all__ = ["EdgeNet", "COINCIDENT_TOL", "as_points", "check_coincident", "readonly"]

#: Two nodes closer than this fraction of the bounding-box diagonal are coincident.
COINCIDENT_TOL = 1e-9


def as_points(points) -> np.ndarray:
    """Points as an owned C-contiguous ``(n, 3)`` float64 array; MeshError naming the first
    bad node for a wrong shape, an empty set or a non-finite coordinate."""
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


def check_coincident(P: np.ndarray) -> None:
    """MeshError naming two nodes closer than ``COINCIDENT_TOL`` of the bounding-box diagonal."""
    span = P.max(axis=0) - P.min(axis=0)
    with np.errstate(over="ignore"):
        diag = float(np.linalg.norm(span))
    if not np.isfinite(diag):
        raise MeshError(f"coordinates too large: the bounding box spans {span.tolist()}, "
                        "whose diagonal overflows a double; scale the mesh")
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


def readonly(a: np.ndarray) -> np.ndarray:
    """``a`` made read-only (returned for chaining)."""
    a.setflags(write=False)
    return a


class EdgeNet:
    """Geometry shared by both nets; subclasses define ``points`` ``(n, 3)`` and ``edges``
    ``(n_e, 2)``."""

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
        return readonly(A.indptr.astype(np.int64)), readonly(A.indices.astype(np.int64))

    @cached_property
    def degree(self) -> np.ndarray:
        """Number of edge neighbours of each node ``(n,)``."""
        return readonly(np.diff(self.neighbours[0]))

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
        if not np.all(np.isfinite(x)):
            raise ParameterError(f"point: must be 3 finite coordinates; got {x.tolist()}")
        P = self.points
        with np.errstate(over="ignore", invalid="ignore"):
            d = P - x
            d2 = np.einsum("ij,ij->i", d, d)
        if np.all(np.isfinite(d2)):
            return int(np.argmin(d2))
        # a point so far that |P - x|^2 overflows: minimise |P|^2 - 2 P.x (|x|^2 dropped),
        # divided by s = max |x_k| so that nothing overflows
        s = float(np.max(np.abs(x)))
        return int(np.argmin(np.einsum("ij,ij->i", P, P) / s - 2.0 * (P @ (x / s))))
