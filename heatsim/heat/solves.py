"""Time advance of the heat field: explicit, implicit, steady and relaxation solves
(Eq. 3, 9-12; docs/MODEL.md §4 switch "heat", §5, §8.5).

All four work on ``theta = T - T0`` on the free nodes I of the semi-discrete system
``C dT/dt = -K T + Q`` (``heatsim.heat.operators``). Because ``K 1 = 0`` for the isotropic and
conservative forms, and the literal form (Eq. 10/12) requires ``T0 = 0``, the Dirichlet nodes
B (Eq. 3) simply hold ``theta = 0`` and drop out: ``C_I dtheta_I/dt = -K_II theta_I + Q_I``.

Geometry: with ``geometry="current"`` the operator is re-assembled on the points P passed to
``advance`` once any node has moved more than ``refresh_tol * Lbar`` (``Lbar`` = mean rest edge
length) since the last assembly; otherwise the previous operator (and its factorisation) is
reused, **an approximation** (docs/MODEL.md §5; the tolerance is a fraction of the mean edge
length, not of L_min). ``refresh_tol=0`` re-assembles whenever P changes at all.
``geometry="rest"`` assembles once on the rest points and ignores P.

The protocol (``heatsim.heat.base.HeatSolve``, docs/CONTRACT.md): ``.reset(T=None)``,
``.advance(P, q, dt) -> T (n,)``, ``.T``, ``.stats`` (steps, assemblies, factorisations,
reuses, sweeps, substeps), ``.explicit_bound(P)``, ``.fused_form``; the assembled solves add
the operator seam of ``heatsim.heat.base.AssembledHeatSolve``.

Options: every kind takes `COMMON_OPTIONS`, plus its own `KIND_OPTIONS` (`split_heat_options`).
"""

from __future__ import annotations

import math
from types import MappingProxyType

import numpy as np
import scipy.sparse as sp

from heatsim._compiled import heat as heat_kernels
from heatsim.errors import ParameterError, TimeStepError
from heatsim.heat.base import (
    DEFAULT_REFRESH_TOL,
    DEFAULT_SAFETY,
    AssembledHeatSolve,
    HeatOperatorView,
    HeatSolve,
)
from heatsim.heat.relaxation import (
    RELAXATION_METHODS,
    jacobi_sweeps,
    sor_sweeps_numba,
    sor_sweeps_numpy,
)

__all__ = [
    "HEAT_SOLVE_KINDS",
    "COMMON_OPTIONS",
    "KIND_OPTIONS",
    "split_heat_options",
    "HeatSolve",
    "AssembledHeatSolve",
    "HeatOperatorView",
    "SteadyHeatSolve",
    "ImplicitHeatSolve",
    "ExplicitHeatSolve",
    "RelaxationHeatSolve",
    "make_heat_solve",
]


class SteadyHeatSolve(AssembledHeatSolve):
    """Steady state ``K_II theta_I = Q_I`` by sparse direct solve (docs/MODEL.md §4 A, §8.5).

    The factorisation (splu; symmetric ordering on triangle nets with isotropic/conservative
    k, LU for grid and literal rows) is reused until the geometry is re-assembled (see the
    module docstring); ``stats`` counts ``factorisations`` and ``reuses``. dt is ignored.
    """

    kind = "steady"
    fused_form = "steady"
    default_refresh_tol = DEFAULT_REFRESH_TOL

    def __init__(self, *args, **kw):
        super().__init__(*args, **kw)
        self._lu = None
        self._lu_version = -1
        self._unit = (None, -1, None)  # (node, version, K_II^-1 A_node e_node)
        self.stats["unit_solves"] = 0

    def _factorised(self, P):
        """Refresh on P and (re)factorise K_II for a new geometry version, else count a reuse."""
        self._update_geometry(P)
        if self._lu_version != self._version:
            self._lu = self._factor()
            self._lu_version = self._version
        else:
            self.stats["reuses"] += 1

    def _unit_for(self, c: int) -> np.ndarray:
        node, version, u = self._unit
        if node != c or version != self._version:
            e = np.zeros(self.n)
            e[c] = 1.0
            u = np.zeros(self.n)
            u[self._free] = self._lu.solve(self._source(e)[self._free])
            self._unit = (c, self._version, u)
            self.stats["unit_solves"] += 1
        return u

    def unit_response(self, node: int, P=None) -> np.ndarray:
        """The steady unit response ``u`` ``(n,)`` (K per W/m^2) of a unit source at `node`:
        ``K_II u_I = A_node e_node``, u = 0 on the supports, on the geometry of P (refreshed as
        `advance` does; the factorisation is reused). The field itself is not changed.

        For a point source theta = q u (Eq. 4: only q_c != 0); the solve's own array, do not
        write into it.
        """
        self._factorised(P)
        return self._unit_for(int(node))

    def record_steps(self, n_steps: int, n_sub: int = 1) -> None:
        """Steps of the fused kernel (theta = q_c u): each counts as a step and a reuse."""
        self.stats["steps"] += n_steps
        self.stats["reuses"] += n_steps

    def advance(self, P, q, dt=None):
        """Solve for the steady field on P with source q (per area); returns T ``(n,)``.

        A point source (one non-zero q_c, the model's case, Eq. 4) costs one scaling:
        theta = q_c u with the unit response u = K_II^{-1} A_c e_c solved once per geometry
        version (``stats["unit_solves"]``).
        """
        self._factorised(P)
        q = np.asarray(q, dtype=np.float64)
        nz = np.flatnonzero(q) if q.ndim else None
        if nz is not None and nz.size == 1:
            c = int(nz[0])
            self._theta = q[c] * self._unit_for(c)
            self.stats["steps"] += 1
            return self.T
        Q = self._source(q)
        theta = np.zeros(self.n)
        theta[self._free] = self._lu.solve(Q[self._free])
        self._theta = theta
        self.stats["steps"] += 1
        return self.T


class ImplicitHeatSolve(AssembledHeatSolve):
    """Backward Euler ``(C_I/dt + K_II) theta^{n+1} = C_I theta^n / dt + Q_I`` (docs/MODEL.md §4).

    Unconditionally stable; the factorisation is cached per (geometry version, dt).
    """

    kind = "implicit"
    default_refresh_tol = DEFAULT_REFRESH_TOL

    def __init__(self, *args, **kw):
        super().__init__(*args, **kw)
        self._lu = None
        self._key = None

    def advance(self, P, q, dt):
        """One backward-Euler step of length dt (s); returns T ``(n,)``."""
        dt = float(dt)
        if not (dt > 0.0 and math.isfinite(dt)):
            raise ParameterError(f"dt: must be finite and > 0, got {dt!r}")
        self._update_geometry(P)
        f = self._free
        key = (self._version, dt)
        if key != self._key:
            self._lu = self._factor(diag_shift=self._C[f] / dt)
            self._key = key
        else:
            self.stats["reuses"] += 1
        Q = self._source(q)
        theta = np.zeros(self.n)
        theta[f] = self._lu.solve(self._C[f] * self._theta[f] / dt + Q[f])
        self._theta = theta
        self.stats["steps"] += 1
        return self.T


class ExplicitHeatSolve(AssembledHeatSolve):
    """Forward Euler exactly as Eq. 9-12, sub-stepped to the stable bound (docs/MODEL.md §5).

    ``theta <- theta + h/C (Q - K theta)`` on the free nodes with the geometry of the start
    of the step. If dt > safety * bound, dt is split into ``ceil(dt / (safety * bound))``
    equal sub-steps (``on_large_dt="substep"``, default), or TimeStepError is raised
    (``"raise"``), or the step is taken as is (``"allow"``, may blow up; for checking the bound).

    Options: ``safety`` (theta, default 0.9), ``on_large_dt``. The operator is re-assembled
    once a node moved more than ``refresh_tol * Lbar`` (default 0.05, docs/MODEL.md §5).
    """

    kind = "explicit"
    fused_form = "explicit"
    default_refresh_tol = DEFAULT_REFRESH_TOL

    def __init__(self, *args, safety=DEFAULT_SAFETY, on_large_dt="substep", **kw):
        safety = float(safety)
        if not 0.0 < safety <= 1.0:
            raise ParameterError(f"safety: expected 0 < safety <= 1, got {safety!r}")
        if on_large_dt not in ("substep", "raise", "allow"):
            raise ParameterError(
                f"on_large_dt: expected 'substep', 'raise' or 'allow', got {on_large_dt!r}")
        super().__init__(*args, **kw)
        self.safety = safety
        self.on_large_dt = on_large_dt
        self._bound_version = -1

    def explicit_bound(self, P=None) -> float:
        """Stable step (s) on P (None: the current operator), no safety factor (MODEL.md §5)."""
        if P is None:
            return self._current_bound()[0]
        return self._bound_on(P)[0]

    def _current_bound(self):
        if self._bound_version != self._version:
            self._bound = self._bound_on(None)
            self._bound_version = self._version
        return self._bound

    def substeps_for(self, dt: float) -> int:
        """Sub-steps of a step dt (s) on the current operator: 1, or
        ``ceil(dt / (safety * bound))`` above the bound with ``on_large_dt="substep"``; raises
        TimeStepError (naming the node, C and K_ii) with ``"raise"``; 1 with ``"allow"``."""
        bound, node = self._current_bound()
        h_max = self.safety * bound
        n_sub = 1
        if dt > h_max * (1.0 + 1e-12):
            if self.on_large_dt == "raise":
                raise TimeStepError(
                    f"dt: {dt:g} s exceeds the explicit heat bound safety*bound = {h_max:g} s "
                    f"(node {node}, C = {self._C[node]:g}, K_ii = "
                    f"{self._K.data[self._asm.diag_slot[node]]:g}; docs/MODEL.md §5)")
            if self.on_large_dt == "substep":
                n_sub = math.ceil(dt / h_max)
        return n_sub

    def record_steps(self, n_steps: int, n_sub: int = 1) -> None:
        """Steps of the fused kernel, each of ``n_sub`` sub-steps."""
        self.stats["steps"] += n_steps
        self.stats["substeps"] += n_steps * n_sub

    def advance(self, P, q, dt):
        """Advance by dt (s) with source q (per area); returns T ``(n,)``."""
        dt = float(dt)
        if not (dt > 0.0 and math.isfinite(dt)):
            raise ParameterError(f"dt: must be finite and > 0, got {dt!r}")
        self._update_geometry(P)
        n_sub = self.substeps_for(dt)
        h = dt / n_sub
        Q = self._source(q)
        g = (h * self._free_f) / self._C
        K = self._K
        if self.backend == "numba":
            theta = heat_kernels.explicit_substeps(K.indptr, K.indices, K.data, g, Q,
                                                   self._theta, n_sub)
        else:
            theta = heat_kernels.explicit_substeps_numpy(K, g, Q, self._theta, n_sub)
        self._theta = theta
        self.stats["substeps"] += n_sub
        self.stats["steps"] += 1
        return self.T


class RelaxationHeatSolve(AssembledHeatSolve):
    """A fixed number of relaxation sweeps toward the steady field per step (O(N) per step).

    Options: ``sweeps`` (int >= 1, default 1), ``method`` "jacobi" (vectorised) |
    "gauss_seidel" (SOR with ``omega``; numba kernel or numpy triangular solves,
    ``backend="numba"|"numpy"``), ``omega`` (default 1: plain Jacobi / Gauss-Seidel).
    Warm-started from the last field; dt is ignored (a step is a pseudo-time unit). The
    operator is re-assembled once a node moved more than ``refresh_tol * Lbar`` (default
    0.05, docs/MODEL.md §5).
    """

    kind = "relaxation"
    default_refresh_tol = DEFAULT_REFRESH_TOL

    def __init__(self, *args, sweeps=1, method="jacobi", omega=1.0, **kw):
        if method not in RELAXATION_METHODS:
            raise ParameterError(f"method: expected one of {RELAXATION_METHODS}, got {method!r}")
        if int(sweeps) != sweeps or sweeps < 1:
            raise ParameterError(f"sweeps: expected an integer >= 1, got {sweeps!r}")
        omega = float(omega)
        hi = 1.0 if method == "jacobi" else 2.0
        if not (0.0 < omega <= hi) or (method == "gauss_seidel" and omega >= 2.0):
            raise ParameterError(f"omega: expected 0 < omega {'<=' if hi == 1 else '<'} {hi} "
                                 f"for {method}, got {omega!r}")
        super().__init__(*args, **kw)
        self.sweeps, self.method, self.omega = int(sweeps), method, omega
        self._sub_version = -1

    @property
    def fused_form(self) -> str:
        """The fused kernel's heat phase: the relaxation method ("jacobi" | "gauss_seidel")."""
        return self.method

    def record_steps(self, n_steps: int, n_sub: int = 1) -> None:
        """Steps of the fused kernel, each of ``sweeps`` sweeps."""
        self.stats["steps"] += n_steps
        self.stats["sweeps"] += n_steps * self.sweeps

    def _system(self):
        """CSR ``K_II`` (fixed pattern, values refreshed per geometry version) and its diagonal."""
        if not hasattr(self, "_csr_map"):
            asm, f = self._asm, self._free
            tags = sp.csr_matrix((np.arange(1, asm.nnz + 1, dtype=np.float64), asm.indices,
                                  asm.indptr), shape=(asm.n, asm.n))
            sub = tags[f][:, f].tocsr()
            sub.sort_indices()
            row = np.repeat(np.arange(f.size), np.diff(sub.indptr))
            self._csr_map = sub.data.astype(np.int64) - 1
            self._A = sp.csr_matrix((np.zeros(sub.nnz), sub.indices, sub.indptr), shape=sub.shape)
            self._dpos = np.flatnonzero(sub.indices == row)
        if self._sub_version != self._version:
            self._A.data = self._K.data[self._csr_map]
            self._sub_version = self._version
        return self._A

    def advance(self, P, q, dt=None):
        """``sweeps`` sweeps toward ``K_II theta_I = Q_I`` on P; returns T ``(n,)``."""
        self._update_geometry(P)
        f = self._free
        A = self._system()
        b = self._source(q)[f]
        x = self._theta[f]
        if self.method == "jacobi":
            x = jacobi_sweeps(A, A.data[self._dpos], b, x, self.sweeps, self.omega)
        elif self.backend == "numba":
            x = sor_sweeps_numba(A, self._dpos, b, x, self.sweeps, self.omega)
        else:
            x = sor_sweeps_numpy(A, self._dpos, b, x, self.sweeps, self.omega)
        theta = np.zeros(self.n)
        theta[f] = x
        self._theta = theta
        self.stats["sweeps"] += self.sweeps
        self.stats["steps"] += 1
        return self.T


HEAT_SOLVE_KINDS = {
    "steady": SteadyHeatSolve,
    "implicit": ImplicitHeatSolve,
    "explicit": ExplicitHeatSolve,
    "relaxation": RelaxationHeatSolve,
}

#: options every heat solve takes (``make_heat_solve`` keyword options)
COMMON_OPTIONS = ("weights", "refresh_tol", "backend", "grid_form")
#: kind-specific options of ``make_heat_solve``
KIND_OPTIONS = MappingProxyType({
    "steady": (),
    "implicit": (),
    "explicit": ("safety", "on_large_dt"),
    "relaxation": ("sweeps", "method", "omega"),
})


def split_heat_options(kind: str, options) -> tuple[dict, dict]:
    """Split a mapping of ``make_heat_solve`` options into ``(common, kind_specific)``.

    common: the `COMMON_OPTIONS` present (valid for every kind, e.g. for a steady probe solve);
    kind_specific: the options of `KIND_OPTIONS[kind]` present. Raises ParameterError naming
    the first option that is neither (allowed values listed).
    """
    if kind not in HEAT_SOLVE_KINDS:
        raise ParameterError(f"kind: expected one of {tuple(HEAT_SOLVE_KINDS)}, got {kind!r}")
    own = KIND_OPTIONS[kind]
    allowed = COMMON_OPTIONS + own
    unknown = sorted(set(options) - set(allowed))
    if unknown:
        raise ParameterError(
            f"{unknown[0]}: not an option of the {kind!r} heat solve (allowed: {allowed})")
    return ({k: v for k, v in options.items() if k in COMMON_OPTIONS},
            {k: v for k, v in options.items() if k in own})


def make_heat_solve(kind, mesh, conductivity, capacity, supports, T0=0.0,
                    anisotropy="conservative", geometry="current", **kind_options):
    """Build a heat solve (docs/MODEL.md §4 switch "heat"; Eq. 3, 9-12).

    Parameters
    ----------
    kind : "steady" | "implicit" | "explicit" | "relaxation"
    mesh : SurfaceMesh (Eq. 11/12) or GridMesh (Eq. 9/10)
    conductivity : k, float, ``(n,)`` or ``(n, 2)`` = (k_u, k_v) on grid nets (W/K)
    capacity : a, float or ``(n,)`` (J/(K m^2))
    supports : Dirichlet node ids B (T = T0)
    T0 : boundary temperature; 0 required for ``anisotropy="literal"``
    anisotropy : "isotropic" | "conservative" | "literal"
    geometry : "current" | "rest"
    kind_options : `COMMON_OPTIONS` ``weights`` ("cotan" | "clamped"), ``refresh_tol``,
        ``backend`` ("numba" | "numpy"), ``grid_form`` ("printed" | "midpoint", grid nets);
        `KIND_OPTIONS`: explicit ``safety``, ``on_large_dt``; relaxation ``sweeps``,
        ``method``, ``omega``.

    Returns
    -------
    AssembledHeatSolve (the HeatSolve protocol: ``.reset``, ``.advance(P, q, dt)``, ``.T``,
    ``.stats``, ``.explicit_bound``, ``.fused_form``; plus ``.operator``, ``.refresh``, ...).
    """
    split_heat_options(kind, kind_options)  # validates the kind and every option name
    return HEAT_SOLVE_KINDS[kind](mesh, conductivity, capacity, supports, T0=T0,
                                  anisotropy=anisotropy, geometry=geometry, **kind_options)
