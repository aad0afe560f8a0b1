"""Heat operators of the heat-conduction analogy (Eq. 1-3, 9-12; docs/MODEL.md §2, §3 F5, §5, §6).

Every discretisation is written in one semi-discrete form on the nodes,

.. math::  C \\, dT/dt = -K T + Q, \\qquad C_i = a_i A_i, \\qquad Q_i = q_i A_i,

with ``K`` an ``(n, n)`` CSR matrix (W/K when k is in W/K), ``A_i`` the control area (m^2),
``a`` the capacity per area (J/(K m^2)) and ``q`` the source per area (W/m^2). Each row of ``K``
is a sum over the node's *couplings* (directed neighbour pairs ``r -> c`` with a dimensionless
geometric weight ``omega_rc``: dual length over edge length):

* triangle net, Eq. 11: ``omega_rc = w_rc = 1/2 (cot a + cot b)`` (``mesh.edge_weights``) and
  ``A_i`` the mixed Voronoi area (``mesh.control_areas``), docs/MODEL.md §8.13;
* rectangular net, Eq. 9 as printed: ``a/(2 dt) (T^{n+1} - T^n) = k [halved non-uniform 3-point
  second differences] + q/2``. Multiplied by ``2 A_i`` with ``A_i = 1/4 (dU- + dU+)(dV- + dV+)``
  this is exactly ``omega = (1/2 (dV- + dV+)) / dU+-`` for the u-neighbours (and u <-> v), i.e. the
  node-centred finite-volume form of docs/MODEL.md §2 (9). The rows are not symmetric. A missing
  neighbour (open border) contributes no flux: Neumann, docs/MODEL.md §6.
  ``grid_form="printed"`` (default) is this. On a *curved* net it is inconsistent: the dual
  length of node i is used on both faces, so the metric term of the Laplace-Beltrami operator
  (e.g. ``-tan(eta) dT/deta`` on a sphere) is lost and the error does not fall under refinement
  (tests/heatsim/heat/test_operators.py). ``grid_form="midpoint"`` (not in the paper) takes the
  mean of the two nodes' dual lengths for each coupling: symmetric, identical to "printed" on flat
  tensor nets, and second-order consistent on smooth orthogonal curved nets.

Conductivity forms (``anisotropy``):

* ``"isotropic"`` (Eq. 2, 9, 11): one uniform k; ``K_rc = -k omega_rc``, ``K_rr = sum k omega``.
* ``"conservative"`` (docs/MODEL.md §3 F5, §4 switch table): div(k grad T) with the harmonic-mean
  edge conductivity ``k_rc = 2 k_r k_c / (k_r + k_c)``; symmetric on triangle nets.
* ``"literal"`` (Eq. 10, 12): each term carries its own node's conductivity,
  ``sum_c omega_rc (k_c T_c - k_r T_r)``, i.e. the Laplacian of ``kT`` (not div(k grad T)).

On a rectangular net the conductivity may be given per direction, ``(n, 2)`` columns
``(k_u, k_v)`` (Eq. 1); u-couplings use ``k_u``, v-couplings ``k_v``.

Weights of triangle nets (``weights``, docs/MODEL.md §6): ``"cotan"`` (signed, Eq. 11),
``"clamped"`` (``max(w, 0)``) or ``"intrinsic_delaunay"`` (the cotangent weights of the
intrinsic Delaunay triangulation, nonnegative on every geometry and equal to cotan on a
Delaunay net; its couplings are the mesh edges plus the intrinsic edges of the rest geometry,
``heatsim.geometry.intrinsic``). Negative weights give one MeshQualityWarning per mesh (the
first assembly that meets them), not one per assembly or per heat solve.

The sparsity pattern is fixed at construction; re-assembly on moved points only recomputes
the geometric weights and fills ``K.data`` with one ``bincount`` (no loop over nodes or edges).
"""

from __future__ import annotations

import warnings
import weakref
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from heatsim._compiled import heat as heat_kernels
from heatsim.errors import MeshQualityWarning, ParameterError
from heatsim.heat.dirichlet import DirichletPartition, dirichlet_partition
from heatsim.heat.inputs import (
    ANISOTROPY_FORMS,
    BACKENDS,
    GRID_FORMS,
    MIN_CONDUCTIVITY_RATIO,
    WEIGHT_RULES,
    check_areas,
    check_capacity,
    is_grid,
    normalise_conductivity,
)

#: A weight counts as negative below ``-_NEGATIVE_RTOL * mean |w|`` (a right angle gives
#: cot = O(1e-16) of either sign; those are rounding, not obtuse triangles).
_NEGATIVE_RTOL = 1e-10

__all__ = [
    "ANISOTROPY_FORMS",
    "WEIGHT_RULES",
    "MIN_CONDUCTIVITY_RATIO",
    "HeatOperator",
    "OperatorAssembler",
    "DirichletPartition",
    "heat_operator",
    "explicit_heat_bound",
    "dirichlet_partition",
    "normalise_conductivity",
]
#: meshes that have had their negative-weight warning (one warning per mesh)
_WARNED_MESHES: weakref.WeakSet = weakref.WeakSet()


def _triangle_couplings(mesh, pairs=None):
    e = np.asarray(mesh.edges if pairs is None else pairs, dtype=np.int64)
    rows = np.concatenate((e[:, 0], e[:, 1]))
    cols = np.concatenate((e[:, 1], e[:, 0]))
    return rows, cols, np.zeros(rows.size, dtype=np.int64)


def _grid_couplings(mesh):
    """Couplings of a GridMesh in the order u-, u+, v-, v+ (and the spacing each one uses)."""
    n = mesh.n_nodes
    nodes = np.arange(n, dtype=np.int64)
    rows, cols, spacing_idx, perp_idx, perp_nb, direction = [], [], [], [], [], []
    for d, nb in enumerate((mesh.u_minus, mesh.u_plus, mesh.v_minus, mesh.v_plus)):
        nb = np.asarray(nb, dtype=np.int64)
        m = nb >= 0
        r = nodes[m]
        rows.append(r)
        cols.append(nb[m])
        spacing_idx.append(d * n + r)
        # u-couplings (d < 2) use the v dual length (row 0 of perp), v-couplings row 1
        perp_idx.append((0 if d < 2 else 1) * n + r)
        perp_nb.append((0 if d < 2 else 1) * n + nb[m])
        direction.append(np.full(r.size, 0 if d < 2 else 1, dtype=np.int64))
    cat = np.concatenate
    return (cat(rows), cat(cols), cat(direction), cat(spacing_idx), cat(perp_idx),
            cat(perp_nb))


class OperatorAssembler:
    """Fixed-pattern assembly of ``K`` (Eq. 9-12) for one mesh, conductivity and form.

    Parameters
    ----------
    mesh : SurfaceMesh or GridMesh
    conductivity : float, ``(n,)`` or on grids ``(n, 2)`` (W/K)
    anisotropy : "isotropic" | "conservative" | "literal"
    weights : "cotan" (signed cotangent weights) | "clamped" (``max(w, 0)``) |
        "intrinsic_delaunay" (intrinsic-Delaunay weights; triangle nets, module docstring)
    grid_form : "printed" (Eq. 9/10 exactly, default) | "midpoint" (consistent on curved grid
        nets, see the module docstring); ignored on triangle nets
    backend : "numba" (fused one-pass kernels of ``heatsim._compiled.heat``, default) | "numpy"
        (the mesh's own ``edge_weights``/``control_areas``/``spacings`` and ``np.bincount``;
        the reference the kernels are tested against)

    ``assemble(P)`` returns ``(data, area, omega)``: the CSR values of ``K`` in the fixed
    pattern ``(indptr, indices)``, the control areas ``(n,)`` and the coupling weights.
    """

    def __init__(self, mesh, conductivity=1.0, anisotropy="isotropic", weights="cotan",
                 backend="numba", grid_form="printed"):
        if grid_form not in GRID_FORMS:
            raise ParameterError(f"grid_form: expected one of {GRID_FORMS}, got {grid_form!r}")
        if weights not in WEIGHT_RULES:
            raise ParameterError(f"weights: expected one of {WEIGHT_RULES}, got {weights!r}")
        if backend not in BACKENDS:
            raise ParameterError(f"backend: expected one of {BACKENDS}, got {backend!r}")
        self.backend = backend if heat_kernels.HAVE_NUMBA else "numpy"
        self.mesh = mesh
        self.grid = is_grid(mesh)
        self.n = n = int(mesh.n_nodes)
        self.anisotropy = anisotropy
        self.weights = weights
        self.grid_form = grid_form if self.grid else "printed"
        self.symmetric = anisotropy != "literal" and (not self.grid or grid_form == "midpoint")
        self.k = normalise_conductivity(conductivity, n, anisotropy, self.grid)
        self._intrinsic = None
        if self.grid:
            r, c, d, self._spacing_idx, self._perp_idx, self._perp_nb = _grid_couplings(mesh)
        else:
            if weights == "intrinsic_delaunay":
                from heatsim.geometry.intrinsic import IntrinsicWeights

                self._intrinsic = IntrinsicWeights(mesh)
            r, c, d = _triangle_couplings(
                mesh, None if self._intrinsic is None else self._intrinsic.pairs)
        self.rows, self.cols, self.direction = r, c, d
        kr, kc = self.k[r, d], self.k[c, d]
        if anisotropy == "literal":
            f_off, f_diag = kc, kr
        else:  # harmonic mean; equals k for a uniform k ("isotropic")
            f_off = f_diag = 2.0 * kr * kc / (kr + kc)
        self.f_off, self.f_diag = f_off, f_diag
        # fixed CSR pattern: all couplings plus the whole diagonal
        diag = np.arange(n, dtype=np.int64)
        keys = np.unique(np.concatenate((r * n + c, diag * n + diag)))
        self.indices = (keys % n).astype(np.int32)
        self.indptr = np.zeros(n + 1, dtype=np.int32)
        np.cumsum(np.bincount(keys // n, minlength=n), out=self.indptr[1:])
        self.nnz = keys.size
        self.diag_slot = np.searchsorted(keys, diag * n + diag)
        off_slot = np.searchsorted(keys, r * n + c)
        self._slots = np.concatenate((off_slot, self.diag_slot[r]))
        self._factors = np.concatenate((-f_off, f_diag))
        if self.grid:
            self._nbrs = np.ascontiguousarray(np.stack(
                [np.asarray(a, dtype=np.int64)
                 for a in (mesh.u_minus, mesh.u_plus, mesh.v_minus, mesh.v_plus)]))
        else:
            self._faces = np.ascontiguousarray(mesh.faces, dtype=np.int64)
            self._face_edges = np.ascontiguousarray(mesh.face_edges, dtype=np.int64)

    # -- geometry --------------------------------------------------------------------------
    def geometry(self, P=None):
        """Coupling weights ``omega`` ``(n_c,)`` and control areas ``(n,)`` on points P (m^2)."""
        mesh = self.mesh
        if P is None:
            P = mesh.points
        if self.backend == "numba":
            P = np.ascontiguousarray(P, dtype=np.float64)
            if self.grid:
                return heat_kernels.grid_geometry(P, self._nbrs, self._spacing_idx,
                                                  self._perp_idx, self._perp_nb,
                                                  self.grid_form == "midpoint")
            w, area = heat_kernels.tri_geometry(P, self._faces, self._face_edges,
                                                mesh.n_edges, self.weights == "clamped")
            if self._intrinsic is not None:
                w = self._intrinsic(P)
            return np.concatenate((w, w)), area
        if self.grid:
            S = np.stack(mesh.spacings(P))  # (4, n): dU-, dU+, dV-, dV+ (nan = missing)
            S0 = np.nan_to_num(S, nan=0.0)
            perp = 0.5 * np.stack((S0[2] + S0[3], S0[0] + S0[1]))  # dual lengths (u-, v-edges)
            pf = perp.reshape(-1)
            dual = pf[self._perp_idx]
            if self.grid_form == "midpoint":
                dual = 0.5 * (dual + pf[self._perp_nb])
            omega = dual / S.reshape(-1)[self._spacing_idx]
            area = perp[0] * perp[1]  # 1/4 (dU- + dU+)(dV- + dV+)
        elif self._intrinsic is not None:
            w = self._intrinsic(P)
            omega = np.concatenate((w, w))
            area = np.asarray(mesh.control_areas(P), dtype=np.float64)
        else:
            w = np.asarray(mesh.edge_weights(P), dtype=np.float64)
            if self.weights == "clamped":
                w = np.maximum(w, 0.0)
            omega = np.concatenate((w, w))
            area = np.asarray(mesh.control_areas(P), dtype=np.float64)
        return omega, area

    def assemble(self, P=None):
        """Return ``(data (nnz,), area (n,), omega (n_c,))`` of K on the points P."""
        omega, area = self.geometry(P)
        if self.backend == "numba":
            data = heat_kernels.fill_values(self._slots, self._factors, omega, self.nnz)
            return data, area, omega
        data = np.bincount(self._slots, weights=self._factors * np.concatenate((omega, omega)),
                           minlength=self.nnz)
        return data, area, omega

    def matrix(self, data) -> sp.csr_matrix:
        """The CSR matrix ``K`` ``(n, n)`` with the fixed pattern and the given values."""
        return sp.csr_matrix((data, self.indices, self.indptr), shape=(self.n, self.n))

    def node_bounds(self, data, omega, capacity_area):
        """Per-node explicit step bound ``(n,)`` (s), docs/MODEL.md §5 without the safety factor.

        ``dt_i = C_i / K_ii`` (``a A_i / sum_j k_ij w_ij``; literal: ``k_i`` for ``k_ij``). With
        negative weights this is replaced by the Gershgorin bound ``2 C_i / (K_ii + sum_j |K_ij|)``,
        which still guarantees stability (not positivity) for symmetric K.
        """
        s = data[self.diag_slot]
        if omega.size and omega.min() < 0.0:
            g = np.bincount(self.rows, weights=np.abs(self.f_diag * omega), minlength=self.n)
        else:
            g = s
        with np.errstate(divide="ignore"):
            return np.where(s + g > 0.0, 2.0 * capacity_area / (s + g), np.inf)

    def edge_conductivity(self):
        """Edge conductivity ``(n_e,)`` on ``mesh.edges`` (harmonic mean), None for "literal"."""
        if self.anisotropy == "literal":
            return None
        e = np.asarray(self.mesh.edges, dtype=np.int64)
        if self.grid:
            m = self.mesh
            is_u = (np.asarray(m.u_plus)[e[:, 0]] == e[:, 1]) | (
                np.asarray(m.u_minus)[e[:, 0]] == e[:, 1])
            d = np.where(is_u, 0, 1)
        else:
            d = np.zeros(e.shape[0], dtype=np.int64)
        ki, kj = self.k[e[:, 0], d], self.k[e[:, 1], d]
        return 2.0 * ki * kj / (ki + kj)

    def check_weights(self, omega, where="heat operator", stacklevel=3):
        """Count the negative weights; warn (MeshQualityWarning) naming the count and the worst
        edge, once per mesh (the first call that meets them on that mesh object)."""
        if self.grid or self.weights == "clamped" or omega.size == 0:
            return 0
        w = omega[: omega.size // 2]
        neg = np.flatnonzero(w < -_NEGATIVE_RTOL * np.abs(w).mean())
        if neg.size and self.mesh not in _WARNED_MESHES:
            _WARNED_MESHES.add(self.mesh)
            worst = neg[np.argmin(w[neg])]
            i, j = self.rows[worst], self.cols[worst]
            warnings.warn(
                f"{where}: {neg.size} edge(s) with negative cotangent weight (obtuse triangles); "
                f"worst edge {worst} ({i}, {j}) w = {w[worst]:.4g}. The maximum principle is "
                "lost (docs/MODEL.md §5, §6); use weights='clamped' or 'intrinsic_delaunay' "
                "or mesh.delaunay_flipped() (warned once per mesh)",
                MeshQualityWarning,
                stacklevel=stacklevel,
            )
        return int(neg.size)


@dataclass(frozen=True)
class HeatOperator:
    """Heat operator on one geometry: ``C dT/dt = -K T + Q`` (Eq. 9-12).

    Attributes
    ----------
    K : scipy CSR ``(n, n)``, W/K (rows of a grid net are not symmetric)
    area : ``(n,)`` control areas A_i (m^2); ``C = a * area``, ``Q = q * area``
    conductivity : ``(n, n_dir)`` validated k (``n_dir`` = 2 = (k_u, k_v) on grid nets)
    anisotropy, weights : the options used
    edge_conductivity : ``(n_e,)`` on ``mesh.edges`` (harmonic mean), None for "literal"
    n_negative_weights : number of edges with w_ij < 0 (triangle nets, weights="cotan")
    """

    K: sp.csr_matrix
    area: np.ndarray
    conductivity: np.ndarray
    anisotropy: str
    weights: str
    edge_conductivity: np.ndarray | None
    n_negative_weights: int

    def flux_divergence(self, T) -> np.ndarray:
        """``-(K T)_i / A_i`` ``(n,)``: the discrete ``div(k grad T)`` (or ``Lap(kT)``), W/m^2."""
        return -(self.K @ np.asarray(T, dtype=np.float64)) / self.area


def heat_operator(mesh, P=None, conductivity=1.0, anisotropy="isotropic", weights="cotan",
                  backend="numba", grid_form="printed"):
    """Assemble the heat operator (Eq. 9/10 on grid nets, Eq. 11/12 on triangle nets).

    Parameters
    ----------
    mesh : SurfaceMesh or GridMesh
    P : ``(n, 3)`` current points (m); None = the rest points
    conductivity : float, ``(n,)``, or ``(n, 2)`` = (k_u, k_v) on grid nets (W/K)
    anisotropy : "isotropic" (uniform k) | "conservative" (harmonic edge k, F5) | "literal"
    weights : "cotan" | "clamped" | "intrinsic_delaunay"; negative cotangent weights give a
        MeshQualityWarning (once per mesh)
    backend : "numba" | "numpy" (reference path), see OperatorAssembler
    grid_form : "printed" (Eq. 9/10) | "midpoint" (grid nets only), see the module docstring

    Returns
    -------
    HeatOperator
    """
    asm = OperatorAssembler(mesh, conductivity, anisotropy, weights, backend, grid_form)
    data, area, omega = asm.assemble(P)
    check_areas(area)
    n_neg = asm.check_weights(omega)
    return HeatOperator(
        K=asm.matrix(data), area=area, conductivity=asm.k, anisotropy=anisotropy,
        weights=weights, edge_conductivity=asm.edge_conductivity(), n_negative_weights=n_neg,
    )


def explicit_heat_bound(mesh, P=None, conductivity=1.0, capacity=1.0, anisotropy="isotropic",
                        weights="cotan", nodes=None, backend="numba",
                        grid_form="printed") -> float:
    """Largest stable forward-Euler heat step (s), docs/MODEL.md §5, *without* the safety factor.

    Triangle net: ``min_i a A_i / sum_j k_ij w_ij``; grid net (Eq. 9 as printed):
    ``min a / [2k (1/(dU- dU+) + 1/(dV- dV+))]`` (``a h^2 / (4k)`` on a uniform net); literal
    form: ``k_i`` in place of ``k_ij``. ``nodes`` restricts the minimum (e.g. to free nodes).
    The caller applies theta = 0.9.
    """
    asm = OperatorAssembler(mesh, conductivity, anisotropy, weights, backend, grid_form)
    data, area, omega = asm.assemble(P)
    cap = check_capacity(capacity, asm.n)
    b = asm.node_bounds(data, omega, cap * area)
    return float(b.min() if nodes is None else b[np.asarray(nodes, dtype=np.int64)].min())
