r"""Intrinsic-Delaunay cotangent weights on a fixed pattern (docs/MODEL.md §6, heat weights).

The intrinsic Delaunay triangulation of a triangle net has the same vertices and the same
piecewise-flat surface, but its edges are geodesics chosen by intrinsic edge flips so that
every edge has opposite angles summing to at most pi; its cotangent Laplacian therefore has
nonnegative weights ``w_ij = 1/2 (cot a + cot b) >= 0`` on every surface, and on a net that is
already Delaunay it *is* the cotangent Laplacian (Bobenko & Springborn 2007). The
``robust-laplacian`` package (Sharp & Crane 2020, "A Laplacian for nonmanifold triangle
meshes", MIT) computes it: ``mesh_laplacian(points, faces)`` returns ``L`` with
``L_ij = -w_ij`` on the intrinsic edges (and a tufted cover for non-manifold input, which
``SurfaceMesh`` refuses anyway).

An intrinsic edge need not be a mesh edge: a flipped edge joins the two vertices opposite a
mesh edge. The heat operator keeps a fixed sparsity pattern (factorisations, compiled
kernels), so :class:`IntrinsicWeights` fixes its *pairs* at construction: the mesh edges and the
intrinsic edges of the rest geometry. At each evaluation on positions P the intrinsic Laplacian
of P is computed and read on these pairs (a flipped-away mesh edge has weight 0). An intrinsic
edge of P that is not a pair (a flip the deformation created) is dropped with its diagonal
term: the operator stays symmetric with zero row sums and nonnegative weights (so the maximum
principle holds), and loses the weight of that edge, which is 0 where the flip happens (the
Delaunay Laplacian is continuous across a flip) and small for moderate deformation;
``last_dropped`` reports the count and the largest dropped weight of the last evaluation (the
README example, 0.2 N on the cushion: 48 dropped, the largest 0.0054, against a mean weight of
about 0.6). robust-laplacian's flip test has a tolerance, so weights of about -1e-7 can remain
on nearly cocircular pairs of a deformed net; they are set to 0.

Cost: one C++ call per evaluation (about 3 ms for 400 nodes); only the couplings change, the
control areas stay the mesh's own (Meyer's mixed areas), so on a Delaunay net the whole heat
operator equals the cotangent one.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from heatsim.errors import ParameterError

__all__ = ["intrinsic_laplacian", "IntrinsicWeights"]


def intrinsic_laplacian(points, faces) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Upper off-diagonal entries of the intrinsic Delaunay Laplacian: ``(i, j, w)`` with
    ``i < j`` and ``w = -L_ij`` (dimensionless cotangent weights)."""
    try:
        import robust_laplacian
    except ImportError as exc:  # pragma: no cover - a declared dependency
        raise ParameterError("weights='intrinsic_delaunay' needs the package robust-laplacian "
                             "(pip install robust-laplacian)") from exc
    P = np.ascontiguousarray(points, dtype=np.float64)
    F = np.ascontiguousarray(faces, dtype=np.int64)
    L, _ = robust_laplacian.mesh_laplacian(P, F, mollify_factor=0.0)
    C = sp.coo_matrix(L)
    C.sum_duplicates()
    up = C.row < C.col
    return C.row[up].astype(np.int64), C.col[up].astype(np.int64), -C.data[up]


class IntrinsicWeights:
    """Intrinsic-Delaunay weights of ``mesh`` read on a fixed set of node pairs (module doc).

    Attributes
    ----------
    pairs : ``(n_p, 2)`` int64, ``i < j``: the mesh edges (first, in ``mesh.edges`` order),
        then the intrinsic edges of the rest geometry that are not mesh edges
    n_extra : number of those extra pairs
    last_dropped : ``(count, largest weight)`` of the intrinsic edges of the last evaluation
        that are not pairs
    """

    def __init__(self, mesh):
        self.mesh = mesh
        self.n = n = int(mesh.n_nodes)
        self.faces = np.ascontiguousarray(mesh.faces, dtype=np.int64)
        edges = np.asarray(mesh.edges, dtype=np.int64)
        i, j, _ = intrinsic_laplacian(mesh.points, self.faces)
        mesh_keys = edges[:, 0] * n + edges[:, 1]
        keys = i * n + j
        extra = np.setdiff1d(keys, mesh_keys)
        self.pairs = np.concatenate([edges, np.stack([extra // n, extra % n], 1)])
        self.n_extra = int(extra.size)
        all_keys = self.pairs[:, 0] * n + self.pairs[:, 1]
        self._order = np.argsort(all_keys, kind="stable")
        self._sorted = all_keys[self._order]
        self.last_dropped = (0, 0.0)

    def __call__(self, P=None) -> np.ndarray:
        """Weights ``(n_p,)`` on the pairs for positions P ``(n, 3)`` (None: the rest points)."""
        P = self.mesh.points if P is None else P
        i, j, w = intrinsic_laplacian(P, self.faces)
        keys = i * self.n + j
        pos = np.searchsorted(self._sorted, keys)
        pos = np.minimum(pos, self._sorted.size - 1)
        inside = self._sorted[pos] == keys
        out = np.zeros(self.pairs.shape[0])
        out[self._order[pos[inside]]] = w[inside]
        lost = w[~inside]
        self.last_dropped = (int(lost.size), float(lost.max()) if lost.size else 0.0)
        # robust-laplacian flips with a tolerance: weights of about -1e-7 (relative to the mean
        # weight) can remain on nearly cocircular pairs; they are rounding and are set to 0
        return np.maximum(out, 0.0)
