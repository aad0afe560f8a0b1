"""Internal forces from the temperature field (Eq. 14-19, MODEL_SPEC §2, §3 F2/F5, §4 S).

Along edge ij the temperature gradient is (T_j - T_i)/L_ij e_ij (Eq. 16-17), so

    f_ij = k_ij (T_i - T_j) (P_j - P_i) / L_ij^2                  (Eq. 18, conservative)
    f_ij = (k_i T_i - k_j T_j) (P_j - P_i) / L_ij^2               (Eq. 15/18, literal anisotropic)

optionally multiplied by the edge weight w_ij (§8.15). The force is non-reciprocal: f_ji = f_ij
as a vector (F2), so the nodal sum g_i = sum_j f_ij (Eq. 19) adds f_ij to *both* ends:
g = incidence @ f. Every edge quantity is written f_e = c_e (P_j - P_i) with the scalar
coefficient c_e, which keeps the kernels one vectorised pass over the edges.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from heatsim.errors import ParameterError

try:  # numba is a declared dependency; the numpy path is the reference
    from numba import njit
except ImportError:  # pragma: no cover
    njit = None

__all__ = [
    "edge_conductivity",
    "thermal_coefficients",
    "thermal_edge_forces",
    "nodal_sum",
    "thermal_forces",
    "thermal_stiffness",
    "saturate_temperature",
    "clamp_coefficients",
    "signed_incidence",
    "spring_forces",
    "spring_stiffness_of",
    "ThermalForceKernel",
    "BACKENDS",
]

BACKENDS = ("numba", "numpy")


def _fused_thermal(P, T, i, j, k, literal, w, use_w, T0, T_sat, f_max, g, K,
                   use_kappa, kappa, X, Pt):
    """One pass over the edges: c_e (Eq. 18), g += c_e d_e at both ends (Eq. 19, F2),
    K += 2 |c_e| at both ends (§5). Saturation of §4 S when T_sat / f_max > 0. With
    use_kappa, the tether kappa_n (Pt_n - X_n) is added and kappa to K (closure A)."""
    if use_kappa:
        for n in range(g.shape[0]):
            kn = kappa[n]
            g[n, 0] = kn * (Pt[n, 0] - X[n, 0])
            g[n, 1] = kn * (Pt[n, 1] - X[n, 1])
            g[n, 2] = kn * (Pt[n, 2] - X[n, 2])
            K[n] = kn
    else:
        g[:] = 0.0
        K[:] = 0.0
    for e in range(i.shape[0]):
        a = i[e]
        b = j[e]
        d0 = P[b, 0] - P[a, 0]
        d1 = P[b, 1] - P[a, 1]
        d2 = P[b, 2] - P[a, 2]
        L2 = d0 * d0 + d1 * d1 + d2 * d2
        Ta = T[a]
        Tb = T[b]
        if T_sat > 0.0:
            Ta = T0 + min(max(Ta - T0, -T_sat), T_sat)
            Tb = T0 + min(max(Tb - T0, -T_sat), T_sat)
        if literal:
            c = (k[a] * Ta - k[b] * Tb) / L2
        else:
            c = k[e] * (Ta - Tb) / L2
        if use_w:
            c *= w[e]
        if f_max > 0.0:
            lim = f_max / np.sqrt(L2)
            c = min(max(c, -lim), lim)
        f0 = c * d0
        f1 = c * d1
        f2 = c * d2
        g[a, 0] += f0
        g[a, 1] += f1
        g[a, 2] += f2
        g[b, 0] += f0
        g[b, 1] += f1
        g[b, 2] += f2
        ac = 2.0 * abs(c)
        K[a] += ac
        K[b] += ac


_fused_thermal_numba = None if njit is None else njit(cache=True, nogil=True)(_fused_thermal)


def edge_conductivity(k, edges: np.ndarray, anisotropy: str = "conservative") -> np.ndarray:
    """Edge conductivity k_ij, shape (n_e,) (§4 switches, §8.12).

    Conservative: harmonic mean 2 k_i k_j / (k_i + k_j) (equals k for a scalar k). Literal:
    not an edge quantity; returns the node conductivities broadcast to (n,) by the caller.
    """
    if anisotropy not in ("conservative", "literal"):
        raise ParameterError(f"anisotropy: allowed values ['conservative', 'literal'] "
                             f"(MODEL_SPEC §8.12); got {anisotropy!r}")
    k = np.asarray(k, dtype=float)
    if k.ndim == 0:
        return np.full(len(edges), float(k))
    ki, kj = k[edges[:, 0]], k[edges[:, 1]]
    return 2.0 * ki * kj / (ki + kj)


def thermal_coefficients(T: np.ndarray, edges: np.ndarray, L2: np.ndarray, k,
                         anisotropy: str = "conservative", weights: np.ndarray | None = None,
                         out: np.ndarray | None = None) -> np.ndarray:
    """Edge coefficients c_e with f_e = c_e (P_j - P_i) (Eq. 18), shape (n_e,).

    Parameters
    ----------
    T : (n,) temperatures. edges : (n_e, 2), i < j. L2 : (n_e,) squared edge lengths.
    k : (n_e,) edge conductivity (conservative) or (n,) / scalar node conductivity (literal).
    weights : optional (n_e,) w_ij (weighted option, §8.15).
    """
    i, j = edges[:, 0], edges[:, 1]
    if anisotropy == "conservative":
        c = np.subtract(T[i], T[j], out=out)
        c *= k
    else:
        kT = np.asarray(k, dtype=float) * T
        c = np.subtract(kT[i], kT[j], out=out)
    c /= L2
    if weights is not None:
        c *= weights
    return c


def thermal_edge_forces(c: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Edge force vectors f_e = c_e d_e, shape (n_e, 3), with d_e = P_j - P_i (Eq. 18)."""
    return c[:, None] * d


def nodal_sum(incidence: sp.csr_matrix, f: np.ndarray) -> np.ndarray:
    """g_i = sum over the edges touching i of f_e (Eq. 19, non-reciprocal F2), shape (n, 3)."""
    return np.asarray(incidence @ f)


def thermal_forces(T, P, edges, incidence, k, anisotropy="conservative", weights=None):
    """Thermal internal forces g^th (Eq. 17-19) on geometry P (n, 3); returns (n, 3).

    k : scalar or (n,) node conductivity (harmonic edge mean for "conservative").
    """
    if anisotropy == "conservative":
        k = edge_conductivity(k, edges, anisotropy)
    d = P[edges[:, 1]] - P[edges[:, 0]]
    L2 = np.einsum("ij,ij->i", d, d)
    c = thermal_coefficients(T, edges, L2, k, anisotropy, weights)
    return nodal_sum(incidence, thermal_edge_forces(c, d))


def thermal_stiffness(c: np.ndarray, incidence: sp.csr_matrix) -> np.ndarray:
    """Stiffness bound of the thermal forces, 2 sum_j |c_ij| per node, shape (n,) (§5).

    With c_ij = k_ij (T_i - T_j)/L_ij^2 this is 2 sum_j k_ij |T_i - T_j| / L_ij^2: the
    Jacobian of d/|d|^2 has eigenvalues +-1/L^2, counted for both ends (Gershgorin).
    """
    return 2.0 * np.asarray(incidence @ np.abs(c))


def saturate_temperature(T: np.ndarray, T0: float, T_s: float) -> np.ndarray:
    """CNN saturation T <- T0 + T_s sat((T - T0)/T_s), sat(x) = (|x+1| - |x-1|)/2 (§4 S)."""
    return T0 + np.clip(T - T0, -T_s, T_s)


def clamp_coefficients(c: np.ndarray, L: np.ndarray, f_max: float) -> np.ndarray:
    """Clamp |f_ij| = |c_ij| L_ij to f_max in place (§4 S); returns c."""
    lim = f_max / L
    np.clip(c, -lim, lim, out=c)
    return c


def signed_incidence(edges: np.ndarray, n: int) -> sp.csr_matrix:
    """D (n, n_e): -1 at the first node i, +1 at the second node j of each edge."""
    n_e = len(edges)
    rows = np.concatenate([edges[:, 0], edges[:, 1]])
    cols = np.concatenate([np.arange(n_e), np.arange(n_e)])
    vals = np.concatenate([-np.ones(n_e), np.ones(n_e)])
    return sp.csr_matrix((vals, (rows, cols)), shape=(n, n_e))


def spring_forces(d: np.ndarray, L: np.ndarray, L0: np.ndarray, k_s: float,
                  D: sp.csr_matrix) -> np.ndarray:
    """Edge-spring part of g for closure E (§4 E): g_i = -sum_j k_s (L_ij - L0_ij) e_ij.

    With d = P_j - P_i and D the signed incidence: node i gets -s_e, node j gets +s_e,
    s_e = k_s (L - L0) e_ij. Returns (n, 3).
    """
    s = (k_s * (L - L0) / L)[:, None] * d
    return np.asarray(D @ s)


class ThermalForceKernel:
    """Precomputed, allocation-light evaluation of g^th and its stiffness bound (Eq. 17-19).

    Parameters
    ----------
    edges : (n_e, 2) int64; incidence : scipy CSR (n, n_e) of ones.
    conductivity : scalar or (n,); anisotropy : "conservative" | "literal".
    weights : optional (n_e,) fixed w_ij (weighted option on rest geometry); current-geometry
        weights can be passed per call.
    T_sat, f_max, T0 : saturation of closure S (None = off).
    backend : "numba" (fused one-pass kernel, default) or "numpy" (sparse incidence product,
        the reference); both give the same g within 1e-12 relative (tested).
    """

    def __init__(self, edges, incidence, conductivity, anisotropy="conservative",
                 weights=None, T0=0.0, T_sat=None, f_max=None, backend="numba"):
        if backend not in BACKENDS:
            raise ParameterError(f"backend: allowed values {list(BACKENDS)}; got {backend!r}")
        if backend == "numba" and _fused_thermal_numba is None:  # pragma: no cover
            backend = "numpy"
        self.backend = backend
        self.edges = np.ascontiguousarray(edges, dtype=np.int64)
        self.i = np.ascontiguousarray(self.edges[:, 0])
        self.j = np.ascontiguousarray(self.edges[:, 1])
        self.incidence = sp.csr_matrix(incidence)
        self.anisotropy = anisotropy
        if anisotropy == "conservative":
            self.k = edge_conductivity(conductivity, self.edges, anisotropy)
        else:
            self.k = np.asarray(conductivity, dtype=float)
        self.weights = None if weights is None else np.asarray(weights, dtype=float)
        self.T0, self.T_sat, self.f_max = T0, T_sat, f_max
        n_e = len(self.edges)
        self._d = np.empty((n_e, 3))
        self._L2 = np.empty(n_e)
        self._c = np.empty(n_e)
        self._f = np.empty((n_e, 3))
        n = incidence.shape[0]
        self._g = np.empty((n, 3))
        self._K = np.empty(n)
        self._k_arr = np.ascontiguousarray(np.broadcast_to(self.k, (n_e,) if
                                           anisotropy == "conservative" else (n,)), dtype=float)
        self._w_dummy = np.ones(1)
        self._P_dummy = np.zeros((1, 3))
        self._literal = anisotropy == "literal"
        self._T0, self._T_sat, self._f_max = float(T0), float(T_sat or 0.0), float(f_max or 0.0)

    def _fused(self, T, P, weights, kappa=None, X=None, P_tether=None):
        w = self.weights if weights is None else weights
        use_kappa = kappa is not None
        _fused_thermal_numba(P, T, self.i, self.j,
                             self._k_arr, self._literal,
                             self._w_dummy if w is None else w, w is not None,
                             self._T0, self._T_sat, self._f_max, self._g, self._K, use_kappa,
                             kappa if use_kappa else self._w_dummy,
                             X if use_kappa else self._P_dummy,
                             (P if P_tether is None else P_tether) if use_kappa
                             else self._P_dummy)

    def geometry(self, P: np.ndarray):
        """Edge vectors d = P_j - P_i and squared lengths (buffers reused)."""
        np.subtract(np.take(P, self.j, axis=0), np.take(P, self.i, axis=0), out=self._d)
        np.einsum("ij,ij->i", self._d, self._d, out=self._L2)
        return self._d, self._L2

    def coefficients(self, T: np.ndarray, P: np.ndarray, weights=None) -> np.ndarray:
        """c_e of Eq. 18 on geometry P (saturation applied when set)."""
        if self.T_sat is not None:
            T = saturate_temperature(T, self.T0, self.T_sat)
        d, L2 = self.geometry(P)
        w = self.weights if weights is None else weights
        c = thermal_coefficients(T, self.edges, L2, self.k, self.anisotropy, w, out=self._c)
        if self.f_max is not None:
            clamp_coefficients(c, np.sqrt(L2), self.f_max)
        return c

    def __call__(self, T: np.ndarray, P: np.ndarray, weights=None, kappa=None, X=None,
                 P_tether=None) -> np.ndarray:
        """g^th (n, 3) (Eq. 19) on geometry P; with `kappa` (n,) and rest points `X` the tether
        kappa (P_tether - X) of closure A is added (P_tether defaults to P). A new array."""
        T = np.ascontiguousarray(T, dtype=float)
        if self.backend == "numba":
            self._fused(T, P, weights, kappa, X, P_tether)
            return self._g.copy()
        c = self.coefficients(T, P, weights)
        np.multiply(c[:, None], self._d, out=self._f)
        g = self.incidence @ self._f
        if kappa is not None:
            g += kappa[:, None] * ((P if P_tether is None else P_tether) - X)
        return g

    def stiffness(self, T: np.ndarray, P: np.ndarray, weights=None, kappa=None) -> np.ndarray:
        """Per-node stiffness bound 2 sum_j |c_ij| (+ kappa) (§5), shape (n,)."""
        T = np.ascontiguousarray(T, dtype=float)
        if self.backend == "numba":
            self._fused(T, P, weights)
            K = self._K.copy()
        else:
            K = thermal_stiffness(self.coefficients(T, P, weights), self.incidence)
        return K if kappa is None else K + kappa


def spring_stiffness_of(params) -> float:
    """Edge spring k_s (N/m): ``params.spring_stiffness``, or E * h when None (§4 E)."""
    if params.spring_stiffness is not None:
        return float(params.spring_stiffness)
    return float(params.young * params.thickness)
