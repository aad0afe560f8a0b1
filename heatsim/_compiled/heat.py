"""Compiled kernels of the heat operator assembly and of the heat solves' updates (Eq. 9-12).

Each kernel is one pass over faces, nodes or couplings and reproduces a numpy twin to
rounding (tests/heatsim/heat/test_operators.py and test_solves.py compare them):

* ``tri_geometry``: cotangent edge weights ``w_ij = 1/2 (cot a + cot b)`` and Meyer's mixed
  Voronoi areas (reference: ``SurfaceMesh.edge_weights`` / ``control_areas``; Eq. 11,
  docs/MODEL.md §1, §6);
* ``grid_geometry``: chord spacings, dual lengths ``1/2 (dV- + dV+)`` and control areas of
  Eq. 9 (reference: ``GridMesh.spacings`` / ``control_areas``);
* ``fill_values``: ``K.data`` from the coupling weights (reference: ``np.bincount``);
* ``max_disp2``: ``max_i |P_i - R_i|^2`` (twin ``max_disp2_numpy``);
* ``explicit_substeps``: ``n_sub`` forward-Euler steps ``theta += g (Q - K theta)`` (Eq. 9-12;
  twin ``explicit_substeps_numpy``);
* ``sor_sweeps``: in-place Gauss-Seidel / SOR row sweeps on ``A x = b`` (reference:
  ``heatsim.heat.relaxation.sor_sweeps_numpy``, sparse triangular solves).
"""

from __future__ import annotations

import numpy as np

from heatsim._compiled._jit import HAVE_NUMBA, jit

__all__ = ["HAVE_NUMBA", "tri_geometry", "grid_geometry", "fill_values", "max_disp2",
           "max_disp2_numpy", "explicit_substeps", "explicit_substeps_numpy", "sor_sweeps"]


@jit
def tri_geometry(P, faces, face_edges, n_edges, clamp):  # pragma: no cover - compiled
    """Edge weights ``(n_e,)`` and mixed control areas ``(n,)`` of a triangle net on P.

    Per face: the edge vectors d_k opposite corner k, ``2A = |d_2 x d_1|`` and
    ``cot_k = -d_{k+1} . d_{k+2} / (2A)``; ``w[face_edges[f, k]] += cot_k / 2``; areas by
    Meyer's mixed rule (``1/8 sum |e|^2 cot`` if no angle is obtuse, else ``A/2`` to the
    obtuse corner and ``A/4`` to the others).
    """
    n = P.shape[0]
    w = np.zeros(n_edges)
    area = np.zeros(n)
    d = np.empty((3, 3))
    cot = np.empty(3)
    e2 = np.empty(3)
    for f in range(faces.shape[0]):
        a = faces[f, 0]
        b = faces[f, 1]
        c = faces[f, 2]
        for x in range(3):
            d[0, x] = P[c, x] - P[b, x]
            d[1, x] = P[a, x] - P[c, x]
            d[2, x] = P[b, x] - P[a, x]
        cx = d[2, 1] * d[1, 2] - d[2, 2] * d[1, 1]
        cy = d[2, 2] * d[1, 0] - d[2, 0] * d[1, 2]
        cz = d[2, 0] * d[1, 1] - d[2, 1] * d[1, 0]
        A2 = np.sqrt(cx * cx + cy * cy + cz * cz)
        dot01 = d[0, 0] * d[1, 0] + d[0, 1] * d[1, 1] + d[0, 2] * d[1, 2]
        dot12 = d[1, 0] * d[2, 0] + d[1, 1] * d[2, 1] + d[1, 2] * d[2, 2]
        dot20 = d[2, 0] * d[0, 0] + d[2, 1] * d[0, 1] + d[2, 2] * d[0, 2]
        cot[0] = -dot12 / A2
        cot[1] = -dot20 / A2
        cot[2] = -dot01 / A2
        obtuse = False
        for k in range(3):
            e2[k] = d[k, 0] * d[k, 0] + d[k, 1] * d[k, 1] + d[k, 2] * d[k, 2]
            w[face_edges[f, k]] += 0.5 * cot[k]
            if cot[k] < 0.0:
                obtuse = True
        if obtuse:
            A = 0.5 * A2
            for k in range(3):
                area[faces[f, k]] += (0.5 if cot[k] < 0.0 else 0.25) * A
        else:
            # corner k: edges to k+1 (opposite k+2) and to k+2 (opposite k+1)
            area[a] += 0.125 * (e2[2] * cot[2] + e2[1] * cot[1])
            area[b] += 0.125 * (e2[0] * cot[0] + e2[2] * cot[2])
            area[c] += 0.125 * (e2[1] * cot[1] + e2[0] * cot[0])
    if clamp:
        for e in range(n_edges):
            if w[e] < 0.0:
                w[e] = 0.0
    return w, area


@jit
def grid_geometry(P, nbrs, spacing_idx, perp_idx, perp_idx_nb, midpoint):  # pragma: no cover
    """Coupling weights ``(n_c,)`` and control areas ``(n,)`` of a grid net (Eq. 9) on P.

    nbrs: ``(4, n)`` = u_minus, u_plus, v_minus, v_plus (-1 = missing). ``midpoint``: the dual
    length of a coupling is the mean of both nodes' dual lengths (grid_form="midpoint").
    """
    n = P.shape[0]
    S = np.empty((4, n))
    perp = np.empty((2, n))
    area = np.empty(n)
    for i in range(n):
        for d in range(4):
            j = nbrs[d, i]
            if j >= 0:
                dx = P[j, 0] - P[i, 0]
                dy = P[j, 1] - P[i, 1]
                dz = P[j, 2] - P[i, 2]
                S[d, i] = np.sqrt(dx * dx + dy * dy + dz * dz)
            else:
                S[d, i] = 0.0
        perp[0, i] = 0.5 * (S[2, i] + S[3, i])
        perp[1, i] = 0.5 * (S[0, i] + S[1, i])
        area[i] = perp[0, i] * perp[1, i]
    Sf = S.reshape(-1)
    pf = perp.reshape(-1)
    omega = np.empty(spacing_idx.size)
    for c in range(spacing_idx.size):
        if midpoint:
            omega[c] = 0.5 * (pf[perp_idx[c]] + pf[perp_idx_nb[c]]) / Sf[spacing_idx[c]]
        else:
            omega[c] = pf[perp_idx[c]] / Sf[spacing_idx[c]]
    return omega, area


@jit
def fill_values(slots, factors, omega, nnz):  # pragma: no cover - compiled
    """``data[slots[s]] += factors[s] * omega[s % n_c]`` (the bincount of the numpy path)."""
    data = np.zeros(nnz)
    n_c = omega.size
    for s in range(n_c):
        data[slots[s]] += factors[s] * omega[s]
    for s in range(n_c):
        data[slots[n_c + s]] += factors[n_c + s] * omega[s]
    return data


@jit
def max_disp2(P, R):  # pragma: no cover - compiled
    """``max_i |P_i - R_i|^2`` for ``(n, 3)`` arrays."""
    m = 0.0
    for i in range(P.shape[0]):
        dx = P[i, 0] - R[i, 0]
        dy = P[i, 1] - R[i, 1]
        dz = P[i, 2] - R[i, 2]
        d = dx * dx + dy * dy + dz * dz
        if d > m:
            m = d
    return m


@jit
def explicit_substeps(indptr, indices, data, g, Q, theta, n_sub):  # pragma: no cover
    """``n_sub`` forward-Euler steps ``theta <- theta + g (Q - K theta)``; returns theta.

    g = h / C on free nodes and 0 on the supports (which then keep theta = 0).
    """
    n = theta.size
    x = theta.copy()
    y = np.empty(n)
    for _ in range(n_sub):
        for i in range(n):
            if g[i] == 0.0:
                y[i] = x[i]
                continue
            r = Q[i]
            for p in range(indptr[i], indptr[i + 1]):
                r -= data[p] * x[indices[p]]
            y[i] = x[i] + g[i] * r
        x, y = y, x
    return x


def max_disp2_numpy(P, R) -> float:
    """Numpy twin of :func:`max_disp2`."""
    d = P - R
    return float(np.einsum("ij,ij->i", d, d).max())


def explicit_substeps_numpy(K, g, Q, theta, n_sub):
    """Numpy twin of :func:`explicit_substeps` (K a CSR matrix); returns the new theta."""
    x = theta.copy()
    for _ in range(n_sub):
        x += g * (Q - K @ x)
    return x


@jit
def sor_sweeps(indptr, indices, data, diag_pos, b, x, sweeps, omega):  # pragma: no cover
    """``sweeps`` Gauss-Seidel (omega = 1) / SOR sweeps on ``A x = b`` in place, rows in order.

    A: CSR arrays ``(indptr, indices, data)`` ``(n, n)``; diag_pos ``(n,)``: position of
    ``A_ii`` in ``data``; b, x ``(n,)``. Returns x.
    ``x_i <- (1 - omega) x_i + omega (b_i - sum_{j != i} A_ij x_j) / A_ii``.
    """
    n = x.size
    for _ in range(sweeps):
        for i in range(n):
            acc = b[i]
            for p in range(indptr[i], indptr[i + 1]):
                j = indices[p]
                if j != i:
                    acc -= data[p] * x[j]
            x[i] = (1.0 - omega) * x[i] + omega * acc / data[diag_pos[i]]
    return x
