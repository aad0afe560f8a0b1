"""Co-rotational linear elasticity on P1/P2 tetrahedra: element rotations, forces, tangent.

The element formulation of SOFA's ``TetrahedronFEMForceField`` (method "polar"/"svd"; Felippa's
element-independent co-rotation; Mueller & Gross 2004 "stiffness warping"; Nesme et al. 2005),
docs/FEM.md §6. Each element keeps its linear stiffness K_e (the small-strain stiffness of
docs/FEM.md §1, computed once) in a frame that rotates with it:

.. math::

    f_e = R_e K_e (R_e^T \\bar x_e - \\bar X_e), \\qquad
    K_t = \\textstyle\\sum_e R_e K_e R_e^T ,

with x_e, X_e the current and rest positions of the element's nodes (relative to their mean,
which K_e annihilates), and R_e the rotation of the polar decomposition F = R U of the element
deformation gradient (batched SVD with a det correction, :func:`polar_rotation`). The tangent
K_t is the usual co-rotational one: it ignores the derivative of R_e. It is the linear
stiffness at u = 0, so the model equals linear FEM to first order in the load.

P2: one rotation per element, from the element's volume-mean deformation gradient
F_bar = (1/V_e) int F dV (not one per quadrature point). The element then keeps the SOFA
structure R_e K_e R_e^T with K_e precomputed, the rotation of a rigid motion is recovered
exactly (F_bar = R), and the small-load limit is linear FEM exactly. The price is a small
non-conservative part of the force (of the order of the rotation's variation inside an
element) that a per-quadrature-point rotation (the corotated-linear material) would not have;
on meshes that resolve the deformation that variation is small.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import skfem

from reference_fem.errors import ParameterError

__all__ = ["polar_rotation", "CorotationalAssembler"]


def polar_rotation(F: np.ndarray) -> np.ndarray:
    """Rotation factor R of the polar decomposition F = R U, batched over ``(..., 3, 3)``.

    From the SVD F = W diag(s) V^T: R = W diag(1, 1, det(W V^T)) V^T, the proper rotation
    closest to F in the Frobenius norm; for an inverted F (det F < 0) the direction of the
    smallest singular value is flipped (Irving, Teran & Fedkiw 2004), so R stays a rotation.
    """
    W, _, Vt = np.linalg.svd(F)
    d = np.sign(np.linalg.det(W) * np.linalg.det(Vt))
    d[d == 0] = 1.0
    W = W.copy()
    W[..., :, 2] *= d[..., None]
    return np.matmul(W, Vt)


class CorotationalAssembler:
    """Co-rotational internal force and tangent on a vector P1/P2 tetrahedral basis.

    Parameters
    ----------
    basis : skfem.CellBasis
        Vector basis ``ElementVector(ElementTetP1|P2)`` (interleaved DOFs, ``3 i + k``).
    material : Material
        Isotropic linear elastic constants (E, nu).

    Attributes
    ----------
    Ke : (M, 3N, 3N)
        Element linear stiffness (N/m), N = 4 (P1) or 10 (P2) local nodes; rows (node, comp).
    edofs : (M, 3N) int64
        Global DOFs of each element's rows.
    X : (M, N, 3)
        Rest positions of the element nodes relative to their mean (m).
    Dbar : (M, N, 3)
        Volume-mean shape-function gradients (1/m): F_bar = sum_a x_a Dbar_a^T.
    round_off : (n_dofs,)
        eps sum_e |K_e| |X_bar_e| (N): the size of the rounding error of f_int, which is
        evaluated from positions, not displacements. Under a very small load it bounds the
        attainable residual (a solve's floor), e.g. 1e-9 of a 1e-4 N load on the cushion.
    n_dofs : int
    """

    def __init__(self, basis, material):
        scalar = basis.elem.elem
        order = scalar.maxdeg
        if order not in (1, 2):
            raise ParameterError(f"CorotationalAssembler: order must be 1 or 2, got {order}")
        self.material = material
        self.n_dofs = int(basis.N)
        self._mesh, self._scalar = basis.mesh, scalar
        # quadrature exact for grad . grad of the element's polynomials (as linear_stiffness)
        sb = skfem.Basis(basis.mesh, scalar, intorder=2 * (order - 1) or 1)
        self.n_local = N = sb.Nbfun
        grads = np.stack([sb.basis[a][0].grad for a in range(N)])  # (N, 3, M, Q)
        dphi = grads.transpose(2, 3, 0, 1)  # (M, Q, N, 3)
        dx = sb.dx  # (M, Q)
        M = dphi.shape[0]
        sd = sb.element_dofs.T.astype(np.int64)  # (M, N) scalar DOFs
        self.edofs = (3 * sd[:, :, None] + np.arange(3)).reshape(M, 3 * N)
        X = sb.doflocs.T[sd]  # (M, N, 3)
        self.X = X - X.mean(axis=1, keepdims=True)
        self.volume = dx.sum(axis=1)
        self.Dbar = np.einsum("mq,mqaj->maj", dx, dphi) / self.volume[:, None, None]
        self.Ke = _element_stiffness(dphi, dx, material)
        self._pattern(M, N)
        # rounding of f_int: positions enter relative to the element mean, |x_bar| ~ |X_bar|
        scale = np.matmul(np.abs(self.Ke), np.abs(self.X).reshape(M, 3 * N, 1))[:, :, 0]
        self.round_off = np.finfo(np.float64).eps * np.bincount(
            self.edofs.ravel(), weights=scale.ravel(), minlength=self.n_dofs)

    def _pattern(self, M: int, N: int) -> None:
        """CSR pattern of the global matrix and the scatter of element entries into it."""
        n, n3 = self.n_dofs, 3 * N
        rows = np.broadcast_to(self.edofs[:, :, None], (M, n3, n3))
        cols = np.broadcast_to(self.edofs[:, None, :], (M, n3, n3))
        keys = rows.ravel() * n + cols.ravel()
        ukeys, self._scatter = np.unique(keys, return_inverse=True)
        self._indices = (ukeys % n).astype(np.int32)
        self._indptr = np.searchsorted(ukeys // n, np.arange(n + 1)).astype(np.int32)
        self._nnz = ukeys.size

    def assemble(self, Ke: np.ndarray) -> sp.csr_matrix:
        """Global CSR matrix (n_dofs, n_dofs) from element matrices ``(M, 3N, 3N)``."""
        data = np.bincount(self._scatter, weights=Ke.reshape(-1), minlength=self._nnz)
        return sp.csr_matrix((data, self._indices, self._indptr), shape=(self.n_dofs,) * 2)

    def element_displacements(self, u: np.ndarray) -> np.ndarray:
        """``(M, N, 3)`` element nodal displacements (m) of the global vector ``u``."""
        return u[self.edofs].reshape(len(self.edofs), self.n_local, 3)

    def deformation_gradient(self, u: np.ndarray) -> np.ndarray:
        """Volume-mean deformation gradient F_bar = I + (1/V) int grad u dV, ``(M, 3, 3)``."""
        U = self.element_displacements(u)
        return np.eye(3) + np.matmul(U.transpose(0, 2, 1), self.Dbar)

    def rotations(self, u: np.ndarray) -> np.ndarray:
        """Element rotations ``(M, 3, 3)``: polar factor of F_bar (:func:`polar_rotation`)."""
        return polar_rotation(self.deformation_gradient(u))

    def _strain_displacement(self, u: np.ndarray, R: np.ndarray) -> np.ndarray:
        """Unrotated element displacement e = R^T x_bar - X_bar, ``(M, 3N)`` (m)."""
        U = self.element_displacements(u)
        x = self.X + U - U.mean(axis=1, keepdims=True)
        return (np.matmul(x, R) - self.X).reshape(len(R), -1)

    def internal_force(self, u: np.ndarray, R: np.ndarray) -> np.ndarray:
        """f_int = sum_e R_e K_e (R_e^T x_e - X_e) (N), ``(n_dofs,)``."""
        e = self._strain_displacement(u, R)
        g = np.matmul(self.Ke, e[:, :, None])[:, :, 0].reshape(len(R), self.n_local, 3)
        fe = np.matmul(g, R.transpose(0, 2, 1))  # rows: R g_a
        return np.bincount(self.edofs.ravel(), weights=fe.ravel(), minlength=self.n_dofs)

    def energy(self, u: np.ndarray, R: np.ndarray) -> float:
        """Stored energy (1/2) sum_e e^T K_e e (J) with the given rotations."""
        e = self._strain_displacement(u, R)
        return float(0.5 * np.einsum("mi,mij,mj->", e, self.Ke, e))

    def tangent(self, R: np.ndarray | None = None) -> sp.csr_matrix:
        """K_t = sum_e R_e K_e R_e^T (N/m) as CSR; ``R=None`` gives the linear stiffness."""
        if R is None:
            return self.assemble(self.Ke)
        M, n3 = self.Ke.shape[:2]
        N = self.n_local
        K1 = np.matmul(R[:, None], self.Ke.reshape(M, N, 3, n3))  # R over the row component
        K2 = np.matmul(K1.reshape(M, n3 * N, 3), R.transpose(0, 2, 1))  # and the column
        return self.assemble(K2.reshape(M, n3, n3))

    def consistent_tangent(self, u: np.ndarray, R: np.ndarray) -> sp.csr_matrix:
        """The exact derivative of f_int (N/m, CSR; nonsymmetric for P2), rotation included.

        With y_a = R^T x_bar_a, g = K_e e, the element rotation varies as dR = R [omega]_x with

        .. math::

            \\omega = (\\mathrm{tr}(S) I - S)^{-1} \\sum_b \\bar D_b \\times R^T dx_b,
            \\qquad S = R^T \\bar F

        (the derivative of the polar decomposition), so that
        df_a = R [K_ab R^T dx_b + (sum_c K_ac [y_c]_x - [g_a]_x) omega]: the usual tangent plus
        a rotational (geometric) part that vanishes at rest. For P1 it is the Hessian of the
        co-rotated energy (symmetric).
        """
        M, n3 = self.Ke.shape[:2]
        N = self.n_local
        Fb = self.deformation_gradient(u)
        S = np.matmul(R.transpose(0, 2, 1), Fb)
        S = 0.5 * (S + S.transpose(0, 2, 1))
        G = np.trace(S, axis1=1, axis2=2)[:, None, None] * np.eye(3) - S
        Rt = R.transpose(0, 2, 1)
        Dx = np.matmul(_cross_matrix(self.Dbar), Rt[:, None])  # (M, N, 3, 3): [D_b]_x R^T
        Omega = np.linalg.solve(G[:, None], Dx).transpose(0, 2, 1, 3).reshape(M, 3, n3)
        U = self.element_displacements(u)
        y = np.matmul(self.X + U - U.mean(axis=1, keepdims=True), R)  # (M, N, 3): R^T x_bar
        e = (y - self.X).reshape(M, n3)
        g = np.matmul(self.Ke, e[:, :, None])[:, :, 0].reshape(M, N, 3)
        Yx = _cross_matrix(y).reshape(M, n3, 3)
        H = np.matmul(self.Ke, Yx) - _cross_matrix(g).reshape(M, n3, 3)  # (M, 3N, 3)
        geo = np.matmul(H, Omega).reshape(M, N, 3, n3)
        geo = np.matmul(R[:, None], geo).reshape(M, n3, n3)
        K1 = np.matmul(R[:, None], self.Ke.reshape(M, N, 3, n3))
        Kr = np.matmul(K1.reshape(M, n3 * N, 3), Rt).reshape(M, n3, n3)
        return self.assemble(Kr + geo)

    def mass(self, density: float) -> sp.csr_matrix:
        """Consistent mass matrix (kg), ``kron(M_scalar, I_3)`` on the interleaved DOFs."""
        if not (np.isfinite(density) and density > 0):
            raise ParameterError(f"density must be > 0 kg/m^3, got {density}")
        order = self._scalar.maxdeg
        basis = skfem.Basis(self._mesh, self._scalar, intorder=2 * order)
        Ms = skfem.BilinearForm(lambda u, v, w: density * u * v).assemble(basis).tocsr()
        return sp.kron(Ms, sp.identity(3, format="csr"), format="csr")


def _cross_matrix(v: np.ndarray) -> np.ndarray:
    """[v]_x with [v]_x w = v x w, batched: ``(..., 3) -> (..., 3, 3)``."""
    C = np.zeros(v.shape + (3,))
    C[..., 0, 1], C[..., 0, 2] = -v[..., 2], v[..., 1]
    C[..., 1, 0], C[..., 1, 2] = v[..., 2], -v[..., 0]
    C[..., 2, 0], C[..., 2, 1] = -v[..., 1], v[..., 0]
    return C


def _element_stiffness(dphi: np.ndarray, dx: np.ndarray, material) -> np.ndarray:
    """Linear element stiffness ``(M, 3N, 3N)`` (N/m) of isotropic elasticity.

    .. math::

        K_{ai,bk} = \\int \\lambda\\,\\partial_i\\phi_a \\partial_k\\phi_b
            + \\mu\\,(\\delta_{ik} \\nabla\\phi_a\\cdot\\nabla\\phi_b
            + \\partial_k\\phi_a \\partial_i\\phi_b)\\, dX .
    """
    lam, mu = material.lame
    M, Q, N, _ = dphi.shape
    A = dphi.reshape(M, Q, 3 * N)
    AA = np.matmul((A * dx[:, :, None]).transpose(0, 2, 1), A).reshape(M, N, 3, N, 3)
    gg = np.einsum("mq,mqaj,mqbj->mab", dx, dphi, dphi)  # (M, N, N)
    Ke = lam * AA + mu * AA.transpose(0, 1, 4, 3, 2)
    idx = np.arange(3)
    Ke[:, :, idx, :, idx] += mu * gg[None]
    return Ke.reshape(M, 3 * N, 3 * N)
