"""Dirichlet supports of the heat problem (Eq. 3, docs/MODEL.md §3 F2, §6): the split into
support nodes B (T = T0) and free nodes I, with the checks that make the steady problem
well posed (no empty B, no isolated node, no component without a support)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from heatsim.errors import MeshError, ParameterError

__all__ = ["DirichletPartition", "dirichlet_partition"]


@dataclass(frozen=True)
class DirichletPartition:
    """Split of the nodes into supports B (T = T0, Eq. 3) and free nodes I (sorted int64)."""

    n_nodes: int
    supports: np.ndarray
    free: np.ndarray
    free_mask: np.ndarray


def dirichlet_partition(K, supports) -> DirichletPartition:
    """Validate the support set against the coupling graph of K (docs/MODEL.md §2 (3), §6).

    ``supports``: node ids (any order, duplicates allowed) or a boolean node mask ``(n,)``.

    Errors: empty supports or an index out of range (ParameterError, key ``supports``); an
    isolated free node (MeshError naming it); a connected component (over couplings with
    ``K_ij != 0``) without any support (ParameterError naming its smallest node and size).
    """
    n = K.shape[0]
    s = np.asarray(supports)
    if s.size == 0:
        raise ParameterError(
            "supports: empty; a Dirichlet set T = T0 is required (docs/MODEL.md §6: no steady "
            "solution and the body drifts)"
        )
    if s.dtype == bool and s.shape == (n,):  # a node mask
        s = np.flatnonzero(s)
    if s.size == 0:
        raise ParameterError("supports: empty mask; a Dirichlet set T = T0 is required")
    if not np.issubdtype(s.dtype, np.integer):
        raise ParameterError(f"supports: expected integer node ids, got dtype {s.dtype}")
    s = np.unique(s.astype(np.int64).reshape(-1))
    if s[0] < 0 or s[-1] >= n:
        bad = s[0] if s[0] < 0 else s[-1]
        raise ParameterError(f"supports: node {bad} out of range [0, {n})")
    A = sp.csr_matrix(K, copy=True)
    A.setdiag(0.0)
    A.eliminate_zeros()
    n_comp, labels = connected_components(A, directed=False)
    has_support = np.bincount(labels[s], minlength=n_comp) > 0
    if not has_support.all():
        bad_nodes = np.flatnonzero(~has_support[labels])
        node = int(bad_nodes[0])
        size = int(np.count_nonzero(labels == labels[node]))
        if size == 1:
            raise MeshError(
                f"node {node} is isolated (no coupling with k w != 0) and not a support; "
                "its temperature is undetermined (docs/MODEL.md §6)"
            )
        raise ParameterError(
            f"supports: the connected component of node {node} ({size} nodes) holds no "
            "Dirichlet node; the steady heat problem is singular (docs/MODEL.md §6)"
        )
    mask = np.ones(n, dtype=bool)
    mask[s] = False
    return DirichletPartition(n_nodes=n, supports=s, free=np.flatnonzero(mask), free_mask=mask)
