"""Internal forces from the temperature field (Eq. 14-19, docs/MODEL.md §2, §3 F2/F5, §4 S).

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

from heatsim._compiled import forces as compiled
from heatsim.errors import ParameterError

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
    "SpringNet",
    "ThermalForce",
    "ThermalForceKernel",
    "BACKENDS",
]

BACKENDS = ("numba", "numpy")


def edge_conductivity(k, edges: np.ndarray, anisotropy: str = "conservative") -> np.ndarray:
    """Edge conductivity k_ij, shape (n_e,) (§4 switches, §8.12).

    Conservative: harmonic mean 2 k_i k_j / (k_i + k_j) (equals k for a scalar k). Literal:
    not an edge quantity; returns the node conductivities broadcast to (n,) by the caller.
    """
    if anisotropy not in ("conservative", "literal"):
        raise ParameterError(f"anisotropy: allowed values ['conservative', 'literal'] "
                             f"(docs/MODEL.md §8.12); got {anisotropy!r}")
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
    backend : "numba" (``heatsim._compiled.forces.thermal_pass``, one pass over the edges,
        default) or "numpy" (the functions above and the sparse incidence product: the
        reference, i.e. the kernel's numpy twin); both give the same g within 1e-12 relative
        (tests/heatsim/dynamics/test_forces.py).
    """

    def __init__(self, edges, incidence, conductivity, anisotropy="conservative",
                 weights=None, T0=0.0, T_sat=None, f_max=None, backend="numba"):
        if backend not in BACKENDS:
            raise ParameterError(f"backend: allowed values {list(BACKENDS)}; got {backend!r}")
        if backend == "numba" and not compiled.HAVE_NUMBA:  # pragma: no cover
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
        k_arr = np.broadcast_to(self.k, (n_e,) if anisotropy == "conservative" else (n,))
        self._net = compiled.edge_net(self.edges)
        self._law = compiled.force_law(k_arr, anisotropy == "literal", self.weights, T0, T_sat,
                                       f_max)
        self._no_tether = compiled.tether_group()

    def _fused(self, T, P, weights, kappa=None, X=None, P_tether=None):
        law = self._law
        if weights is not None:
            k, literal, _, _, T0, T_sat, f_max = law
            law = (k, literal, np.ascontiguousarray(weights, dtype=np.float64), True, T0, T_sat,
                   f_max)
        tether = (self._no_tether if kappa is None  # compiled.tether_group, inline
                  else (True, kappa, X, P if P_tether is None else P_tether))
        compiled.thermal_pass(P, T, self._net, law, tether, self._g, self._K)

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


class ThermalForce:
    """The model's thermal force g^th (Eq. 17-19) and its stiffness bound (§5): the kernel on
    the force geometry (the current P, or the rest X with ``geometry="rest"``) with the w_ij
    of the weighted option (§8.15), fixed at rest or evaluated on P.

    Parameters
    ----------
    kernel : ThermalForceKernel; X : (n, 3) rest points (m)
    rest_geometry : evaluate Eq. 18 on X (heat and forces on the rest geometry)
    rest_weights : (n_e,) w_ij at rest, or None (unweighted, Eq. 19 as printed)
    weights_of : callable P -> (n_e,) w_ij on P (the mesh's ``edge_weights``), or None
    """

    def __init__(self, kernel: ThermalForceKernel, X, rest_geometry: bool, rest_weights=None,
                 weights_of=None):
        self.kernel = kernel
        self.X = X
        self.rest_geometry = bool(rest_geometry)
        self.rest_weights = rest_weights
        self._weights_of = weights_of

    @property
    def edges(self) -> np.ndarray:
        """(n_e, 2) int64 edges of the net."""
        return self.kernel.edges

    @property
    def incidence(self) -> sp.csr_matrix:
        """(n, n_e) unsigned node-edge incidence."""
        return self.kernel.incidence

    def geometry(self, P):
        """The positions Eq. 18 is evaluated on: X (rest geometry) or P."""
        return self.X if self.rest_geometry else P

    def weights_at(self, P):
        """w_ij for the weighted option (§8.15): fixed at rest, or on the current P; None when
        unweighted."""
        if self.rest_weights is None:
            return None
        if self.rest_geometry or P is self.X:
            return self.rest_weights
        return np.asarray(self._weights_of(P))

    def __call__(self, P, T, kappa=None) -> np.ndarray:
        """g^th (n, 3) on P (N); with ``kappa`` (n,) the tether kappa (P - X) of closure A
        (on the current P) is added in the same pass."""
        Pg = self.X if self.rest_geometry else P
        w = None if self.rest_weights is None else self.weights_at(Pg)
        if kappa is None:
            return self.kernel(T, Pg, w)
        return self.kernel(T, Pg, w, kappa=kappa, X=self.X, P_tether=P)

    def stiffness(self, P, T) -> np.ndarray:
        """Per-node bound 2 sum_j |c_ij| (N/m) on the force geometry, shape (n,)."""
        Pg = self.X if self.rest_geometry else P
        w = None if self.rest_weights is None else self.weights_at(Pg)
        return self.kernel.stiffness(T, Pg, w)


class SpringNet:
    """Edge springs on the heat net (closures E and M, docs/MODEL.md §4 E): the one set-up of the
    signed incidence D, the rest lengths L0 and the per-node stiffness bound K_s.

    Parameters
    ----------
    edges : (n_e, 2) int64; incidence : CSR (n, n_e) of ones; X : (n, 3) rest points (m);
    k_s : spring stiffness (N/m, `spring_stiffness_of`).

    Attributes
    ----------
    D : signed incidence (n, n_e); L0 : (n_e,) rest lengths (m); K_s : (n,) = 2 k_s deg_i
    (N/m), the Gershgorin bound of the spring Jacobian (§5).
    """

    def __init__(self, edges, incidence, X, k_s: float):
        self.edges = np.asarray(edges)
        self.k_s = float(k_s)
        self._i, self._j = self.edges[:, 0], self.edges[:, 1]
        self.D = signed_incidence(self.edges, len(X))
        d0 = X[self._j] - X[self._i]
        self.L0 = np.sqrt(np.einsum("ij,ij->i", d0, d0))
        self.K_s = 2.0 * self.k_s * np.asarray(incidence.sum(axis=1)).ravel()

    def forces(self, P) -> np.ndarray:
        """g_i = -sum_j k_s (L_ij - L0_ij) e_ij on positions P (n, 3); returns (n, 3) (N)."""
        d = P[self._j] - P[self._i]
        L = np.sqrt(np.einsum("ij,ij->i", d, d))
        return spring_forces(d, L, self.L0, self.k_s, self.D)


def spring_stiffness_of(params) -> float:
    """Edge spring k_s (N/m): ``params.spring_stiffness``, or E * h when None (§4 E)."""
    if params.spring_stiffness is not None:
        return float(params.spring_stiffness)
    return float(params.young * params.thickness)
