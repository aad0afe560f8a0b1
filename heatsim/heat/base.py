"""The heat-solve protocol and the common state of the assembled solves (docs/MODEL.md §4 switch
"heat", §5).

* `HeatSolve` (ABC) is the protocol the model uses: ``T``, ``stats``, ``reset(T=None)``,
  ``advance(P, q, dt) -> T``, ``explicit_bound(P=None)`` and the declaration ``fused_form``
  (how ``heatsim.realtime.fused.FusedStepper`` covers the solve: ``"jacobi"``,
  ``"gauss_seidel"``, ``"explicit"``, ``"steady"``, or None = not covered). The no-op
  ``heatsim.heat.null.NullHeatSolve`` implements it; the model also accepts any other object
  with the five members (it is then stepped by the model's reference stepper, never fused).
* `AssembledHeatSolve` holds what the four assembled solves share: the fixed-pattern operator on
  the current or rest geometry, its refresh rule, the Dirichlet split (Eq. 3) and the free-node
  block ``K_II`` for factorisation (see ``heatsim.heat.solves``), and the public seam a stepper
  uses instead of private fields: ``operator`` (a frozen `HeatOperatorView`), ``refresh(P)``,
  ``theta`` / ``set_theta``, ``record_steps``.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu

from heatsim._compiled import heat as heat_kernels
from heatsim.errors import ParameterError, SolverError
from heatsim.heat.dirichlet import dirichlet_partition
from heatsim.heat.inputs import check_areas, check_capacity
from heatsim.heat.operators import OperatorAssembler

__all__ = ["HeatSolve", "AssembledHeatSolve", "HeatOperatorView", "FUSED_HEAT_FORMS",
           "DEFAULT_SAFETY", "DEFAULT_REFRESH_TOL"]


#: Safety factor theta on the explicit heat bound (docs/MODEL.md §5).
DEFAULT_SAFETY = 0.9
#: Default refresh tolerance (fraction of the mean edge length) of the factorised solves.
DEFAULT_REFRESH_TOL = 0.05
#: The heat phases of the fused whole step a solve may declare as its ``fused_form``.
FUSED_HEAT_FORMS = ("jacobi", "gauss_seidel", "explicit", "steady", "none")


class HeatSolve(ABC):
    """The heat-solve protocol of the model (docs/CONTRACT.md): the field T on the nodes.

    Members: ``T`` ``(n,)`` current field (K; the supports hold T0); ``stats`` dict of counters
    (at least ``steps``); ``reset(T=None)``; ``advance(P, q, dt) -> T`` (positions P
    ``(n, 3)`` m, source q per area scalar or ``(n,)``, step dt s); ``explicit_bound(P=None)``
    (stable explicit step, s; inf when unconditionally stable); class attribute ``kind``; and
    ``fused_form`` (one of `FUSED_HEAT_FORMS`, or None: the fused stepper does not cover it).
    """

    kind = "base"
    #: how the fused whole step covers this solve (None: not covered)
    fused_form: str | None = None
    stats: dict

    @property
    @abstractmethod
    def T(self) -> np.ndarray:
        """Current temperature ``(n,)`` (K)."""

    @abstractmethod
    def reset(self, T=None):
        """Set the field to T ``(n,)`` or to T0 everywhere."""

    @abstractmethod
    def advance(self, P, q, dt):
        """Advance the field on positions P with source q (per area) over dt; return T (n,)."""

    def explicit_bound(self, P=None) -> float:
        """Stable forward-Euler step (s) on the free nodes, docs/MODEL.md §5, no safety factor.

        inf for the implicit, steady and relaxation solves.
        """
        return math.inf


@dataclass(frozen=True, eq=False)
class HeatOperatorView:
    """Read-only view of an assembled solve's operator for one geometry version (Eq. 9-12).

    ``C dT/dt = -K T + Q`` on the free nodes. Valid while ``version`` equals the solve's
    ``operator.version``: the next refresh writes new values into ``K.data`` (same pattern).

    Attributes
    ----------
    K : CSR ``(n, n)`` (W/K), fixed sparsity pattern (int32 ``indptr``, ``indices``)
    diag_slot : ``(n,)`` int64, position of ``K_ii`` in ``K.data``
    free : ``(n,)`` bool, the free nodes I (False on the Dirichlet supports B, Eq. 3)
    areas : ``(n,)`` control areas A_i (m^2) on the assembly geometry
    capacity : ``(n,)`` C_i = a_i A_i (J/K)
    version : int, incremented at each re-assembly
    P_ref : ``(n, 3)`` positions of the last assembly (m)
    mean_edge_length : Lbar of the rest net (m); refresh_tol : fraction of Lbar
    geometry : "current" | "rest"; T0 : Dirichlet temperature (K)
    """

    K: sp.csr_matrix
    diag_slot: np.ndarray
    free: np.ndarray
    areas: np.ndarray
    capacity: np.ndarray
    version: int
    P_ref: np.ndarray
    mean_edge_length: float
    refresh_tol: float
    geometry: str
    T0: float

    @property
    def refresh_distance2(self) -> float:
        """``(refresh_tol * Lbar)^2`` (m^2): a node moving farther than this triggers a
        re-assembly; inf on the rest geometry (never)."""
        if self.geometry == "rest":
            return math.inf
        return (self.refresh_tol * self.mean_edge_length) ** 2


class AssembledHeatSolve(HeatSolve):
    """Common state and geometry handling of the four assembled heat solves (not used directly).

    Parameters
    ----------
    mesh : SurfaceMesh or GridMesh
    conductivity : float, ``(n,)`` or ``(n, 2)`` on grid nets (W/K)
    capacity : a, float or ``(n,)`` (J/(K m^2)); ``C_i = a_i A_i``
    supports : node ids of B (Dirichlet, T = T0, Eq. 3)
    T0 : boundary temperature (K); must be 0 with ``anisotropy="literal"`` (docs/MODEL.md §4)
    anisotropy : "isotropic" | "conservative" (default, docs/MODEL.md §4) | "literal"
    geometry : "current" (re-assemble on P) | "rest"
    weights : "cotan" | "clamped"
    refresh_tol : re-assembly threshold as a fraction of the mean edge length
    backend : "numba" (compiled kernels, default) | "numpy" (reference paths)
    grid_form : "printed" (Eq. 9/10, default) | "midpoint" (grid nets; see heatsim.heat.operators)
    """

    default_refresh_tol = 0.0

    def __init__(self, mesh, conductivity, capacity, supports, T0=0.0, anisotropy="conservative",
                 geometry="current", weights="cotan", refresh_tol=None, backend="numba",
                 grid_form="printed"):
        if geometry not in ("current", "rest"):
            raise ParameterError(f"geometry: expected 'current' or 'rest', got {geometry!r}")
        T0 = float(T0)
        if not math.isfinite(T0):
            raise ParameterError(f"T0: must be finite, got {T0!r}")
        if anisotropy == "literal" and T0 != 0.0:
            raise ParameterError(
                f"T0: the literal anisotropic form (Eq. 10/12) requires T0 = 0, got {T0!r} "
                "(docs/MODEL.md §4 switches, §6 'zero load must give zero motion')"
            )
        tol = self.default_refresh_tol if refresh_tol is None else float(refresh_tol)
        if not (tol >= 0.0 and math.isfinite(tol)):
            raise ParameterError(f"refresh_tol: must be finite and >= 0, got {refresh_tol!r}")
        self.mesh = mesh
        self.T0 = T0
        self.geometry = geometry
        self.refresh_tol = tol
        self.anisotropy = anisotropy
        self._asm = asm = OperatorAssembler(mesh, conductivity, anisotropy, weights, backend,
                                             grid_form)
        self.backend = asm.backend
        self.n = asm.n
        self._cap = check_capacity(capacity, asm.n)
        rest = np.ascontiguousarray(mesh.points, dtype=np.float64)
        data, area, omega = asm.assemble(rest)
        check_areas(area)
        self._warned = asm.check_weights(omega, where=f"{self.kind} heat solve",
                                         stacklevel=5) > 0
        self._K = asm.matrix(data)
        self.partition = dirichlet_partition(self._K, supports)
        self._free = self.partition.free
        self._free_f = self.partition.free_mask.astype(np.float64)
        self._lbar = float(np.mean(mesh.edge_lengths(rest)))
        self._P_ref = rest.copy()
        self._version = 0
        self._view = None
        self._theta = np.zeros(self.n)
        self.stats = dict(steps=0, assemblies=1, factorisations=0, reuses=0, sweeps=0,
                          substeps=0)
        self._set_values(data, area, omega)

    # -- public seam (FusedStepper, benchmarks) ---------------------------------------------
    @property
    def operator(self) -> HeatOperatorView:
        """The operator of the current geometry version (a `HeatOperatorView`)."""
        v = self._view
        if v is None or v.version != self._version:
            v = self._view = HeatOperatorView(
                K=self._K, diag_slot=self._asm.diag_slot, free=self.partition.free_mask,
                areas=self._area, capacity=self._C, version=self._version, P_ref=self._P_ref,
                mean_edge_length=self._lbar, refresh_tol=self.refresh_tol,
                geometry=self.geometry, T0=self.T0)
        return v

    @property
    def version(self) -> int:
        """Geometry version of the operator (incremented at each re-assembly)."""
        return self._version

    @property
    def theta(self) -> np.ndarray:
        """The field ``theta = T - T0`` ``(n,)`` (0 on the supports). The solve's own array:
        read it, do not write into it (use `set_theta`)."""
        return self._theta

    def set_theta(self, theta) -> None:
        """Adopt ``theta`` ``(n,)`` float64 as the field ``T - T0`` (no copy; the supports must
        hold 0): for a stepper that advanced the field outside `advance`."""
        self._theta = theta

    def refresh(self, P) -> bool:
        """Re-assemble on P ``(n, 3)`` when a node moved more than ``refresh_tol * Lbar``
        since the last assembly (docs/MODEL.md §5); True if it did (``version`` then grows)."""
        return self._update_geometry(P)

    def record_steps(self, n_steps: int, n_sub: int = 1) -> None:
        """Count ``n_steps`` steps taken outside `advance` (by the fused kernel) in ``stats``
        as `advance` counts them (``n_sub``: explicit sub-steps per step)."""
        self.stats["steps"] += n_steps

    # -- operator state --------------------------------------------------------------------
    def _set_values(self, data, area, omega):
        self._K.data = data
        self._area = area
        self._omega = omega
        self._C = self._cap * area

    def _update_geometry(self, P):
        """Re-assemble on P when a node moved more than refresh_tol * Lbar; True if it did."""
        if self.geometry == "rest" or P is None:
            return False
        P = np.asarray(P, dtype=np.float64)
        if P.shape != self._P_ref.shape:
            raise ParameterError(f"P: expected shape {self._P_ref.shape}, got {P.shape}")
        if self.backend == "numba":
            disp2 = heat_kernels.max_disp2(np.ascontiguousarray(P), self._P_ref)
        else:
            disp2 = heat_kernels.max_disp2_numpy(P, self._P_ref)
        if not disp2 > (self.refresh_tol * self._lbar) ** 2:
            return False
        data, area, omega = self._asm.assemble(P)
        if not area.min() > 0.0:
            check_areas(area)
        if not self._warned and omega.size and omega.min() < 0.0:
            self._warned = self._asm.check_weights(omega, where=f"{self.kind} heat solve",
                                                   stacklevel=4) > 0
        self._set_values(data, area, omega)
        self._P_ref = P.copy()
        self._version += 1
        self.stats["assemblies"] += 1
        return True

    def _source(self, q):
        """``Q = q A`` ``(n,)`` (W); q per area, scalar or ``(n,)`` (only q_c != 0 in the model)."""
        q = np.asarray(q, dtype=np.float64)
        if q.ndim and q.shape != (self.n,):
            raise ParameterError(f"q: expected scalar or ({self.n},), got shape {q.shape}")
        return q * self._area

    def _sub_csc(self):
        """Fixed CSC pattern of ``K_II`` and the map from K.data slots into it (built lazily)."""
        if not hasattr(self, "_ii"):
            asm, f = self._asm, self._free
            tags = sp.csr_matrix((np.arange(1, asm.nnz + 1, dtype=np.float64), asm.indices,
                                  asm.indptr), shape=(asm.n, asm.n))
            sub = tags[f][:, f].tocsc()
            sub.sort_indices()
            col = np.repeat(np.arange(f.size), np.diff(sub.indptr))
            self._ii = (sub.data.astype(np.int64) - 1, sub.indices, sub.indptr,
                        np.flatnonzero(sub.indices == col))
        return self._ii

    def _factor(self, diag_shift=None):
        """splu of ``K_II (+ diag_shift)``; symmetric ordering when K is symmetric.

        Raises SolverError naming the solve when the system is singular.
        """
        slot, indices, indptr, dpos = self._sub_csc()
        data = self._K.data[slot]
        if diag_shift is not None:
            data[dpos] += diag_shift
        nI = self._free.size
        A = sp.csc_matrix((data, indices, indptr), shape=(nI, nI))
        try:
            if self._asm.symmetric:
                lu = splu(A, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                          options=dict(SymmetricMode=True))
            else:
                lu = splu(A)
        except RuntimeError as err:  # SuperLU: "Factor is exactly singular"
            what = "K_II + C_I/dt" if diag_shift is not None else "K_II"
            raise SolverError(
                f"{self.kind} heat solve: {what} ({nI} free nodes, geometry version "
                f"{self._version}) cannot be factorised: {err} (docs/MODEL.md §6)") from err
        self.stats["factorisations"] += 1
        return lu

    # -- protocol --------------------------------------------------------------------------
    @property
    def T(self) -> np.ndarray:
        """Current temperature ``(n,)`` (K); the supports hold T0."""
        return self.T0 + self._theta

    def reset(self, T=None):
        """Set the field to T (``(n,)``, supports forced to T0) or to T0 everywhere.

        Caches (assembled operator, factorisations) and stats are kept.
        """
        if T is None:
            self._theta = np.zeros(self.n)
        else:
            T = np.asarray(T, dtype=np.float64)
            if T.shape != (self.n,):
                raise ParameterError(f"T: expected shape ({self.n},), got {T.shape}")
            self._theta = (T - self.T0) * self._free_f

    def _bound_on(self, P=None):
        if P is None or self.geometry == "rest":
            data, omega, C = self._K.data, self._omega, self._C
        else:
            data, area, omega = self._asm.assemble(np.asarray(P, dtype=np.float64))
            C = self._cap * area
        b = self._asm.node_bounds(data, omega, C)[self._free]
        i = int(np.argmin(b))
        return float(b[i]), int(self._free[i])
