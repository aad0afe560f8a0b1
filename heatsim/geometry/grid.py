"""GridMesh: a rectangular u-v net for the finite differences of Eq. 9/10 (docs/MODEL.md §2, §7).

Frozen and validated on construction. Node ``(i, j)`` has index ``j * n_u + i``; the four
neighbour maps (``u_minus``, ``u_plus``, ``v_minus``, ``v_plus``, ``-1`` where missing) are
cached; spacings, control areas and normals are vectorised functions of the positions ``P``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from heatsim.errors import MeshError
from heatsim.geometry.edge_net import EdgeNet, as_points, check_coincident, readonly
from heatsim.geometry.surface import SurfaceMesh

__all__ = ["GridMesh"]


@dataclass(frozen=True, eq=False)
class GridMesh(EdgeNet):
    """A rectangular u-v net for the finite differences of Eq. 9/10.

    Node ``(i, j)`` has index ``j * n_u + i`` (i along u, j along v). With ``periodic_u`` the
    u-neighbours wrap (i +- 1 mod n_u); with ``pole_wrap`` the v-neighbour past the first or
    last ring is node ``(i + n_u // 2) mod n_u`` of the same ring (docs/MODEL.md §7), so every
    node has four neighbours and Eq. 9 applies everywhere. Without them the border nodes miss
    neighbours (``-1``).
    """

    points: np.ndarray
    shape: tuple[int, int]
    periodic_u: bool = False
    pole_wrap: bool = False

    def __post_init__(self):
        P = as_points(self.points)
        n_u, n_v = (int(s) for s in self.shape)
        if n_u < 2 or n_v < 2:
            raise MeshError(f"a grid net needs at least 2x2 nodes, got shape {(n_u, n_v)}")
        if n_u * n_v != P.shape[0]:
            raise MeshError(f"shape {(n_u, n_v)} needs {n_u * n_v} points, got {P.shape[0]}")
        if self.pole_wrap and (not self.periodic_u or n_u % 2):
            raise MeshError(f"pole_wrap needs a periodic u direction with even n_u, got n_u={n_u}")
        check_coincident(P)
        object.__setattr__(self, "points", readonly(P))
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
        return readonly(np.where(ok, jj * n_u + ii, -1).astype(np.int64))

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
        return readonly(np.unique(e, axis=0).astype(np.int64))

    @cached_property
    def boundary_nodes(self) -> np.ndarray:
        """Nodes that miss a neighbour (open border), sorted."""
        miss = (self.u_minus < 0) | (self.u_plus < 0) | (self.v_minus < 0) | (self.v_plus < 0)
        return readonly(np.flatnonzero(miss).astype(np.int64))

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
        """A_ij = 1/4 (dU- + dU+)(dV- + dV+) (docs/MODEL.md §2, Eq. 9); a missing side counts 0."""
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
        return readonly(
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
