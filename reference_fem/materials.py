"""Isotropic materials: linear elasticity and St Venant-Kirchhoff (docs/FEM.md §1, §2, §4).

.. math::

    E = \\tfrac12 (F^T F - I), \\quad S = \\lambda\\,\\mathrm{tr}(E) I + 2\\mu E, \\quad P = F S,
    \\quad W = \\tfrac{\\lambda}{2} (\\mathrm{tr} E)^2 + \\mu E:E.

Stress functions take deformation gradients of shape ``(..., 3, 3)`` and are vectorised over
the leading axes. The closed forms of docs/FEM.md §4 (uniaxial bar, hydrostatic dead pressure)
live here too, so the tests and the solver share one statement of them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from reference_fem.errors import ParameterError

__all__ = [
    "Material",
    "green_lagrange",
    "svk_second_pk",
    "svk_first_pk",
    "svk_energy_density",
    "svk_uniaxial_stress",
    "svk_uniaxial_lateral_stretch",
    "svk_hydrostatic_stretch",
]


@dataclass(frozen=True)
class Material:
    """Isotropic elastic material.

    Attributes
    ----------
    E : float
        Young's modulus (Pa), > 0.
    nu : float
        Poisson's ratio, in (-1, 0.5).
    """

    E: float
    nu: float

    def __post_init__(self):
        if not (np.isfinite(self.E) and self.E > 0):
            raise ParameterError(f"Material.E must be > 0 Pa, got {self.E}")
        if not (np.isfinite(self.nu) and -1.0 < self.nu < 0.5):
            raise ParameterError(f"Material.nu must lie in (-1, 0.5), got {self.nu}")

    @property
    def lame(self) -> tuple[float, float]:
        """Lamé parameters ``(lambda, mu)`` in Pa (skfem.models.elasticity.lame_parameters)."""
        lam = self.E * self.nu / ((1.0 + self.nu) * (1.0 - 2.0 * self.nu))
        mu = self.E / (2.0 * (1.0 + self.nu))
        return lam, mu

    @property
    def bulk_modulus(self) -> float:
        """K = lambda + 2 mu / 3 (Pa)."""
        lam, mu = self.lame
        return lam + 2.0 * mu / 3.0


def _mm33(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Batched 3x3 product A B over leading axes (faster than matmul for many 3x3 blocks)."""
    return (A[..., :, 0, None] * B[..., None, 0, :] + A[..., :, 1, None] * B[..., None, 1, :]
            + A[..., :, 2, None] * B[..., None, 2, :])


def det3(F: np.ndarray) -> np.ndarray:
    """Batched 3x3 determinant by the explicit formula, shape ``F.shape[:-2]``."""
    return (F[..., 0, 0] * (F[..., 1, 1] * F[..., 2, 2] - F[..., 1, 2] * F[..., 2, 1])
            - F[..., 0, 1] * (F[..., 1, 0] * F[..., 2, 2] - F[..., 1, 2] * F[..., 2, 0])
            + F[..., 0, 2] * (F[..., 1, 0] * F[..., 2, 1] - F[..., 1, 1] * F[..., 2, 0]))


def green_lagrange(F: np.ndarray) -> np.ndarray:
    """E = (F^T F - I) / 2 for ``F`` of shape ``(..., 3, 3)``."""
    return 0.5 * (_mm33(np.swapaxes(F, -1, -2), F) - np.eye(3))


def svk_second_pk(F: np.ndarray, material: Material) -> np.ndarray:
    """Second Piola-Kirchhoff stress S (Pa), shape ``(..., 3, 3)``."""
    lam, mu = material.lame
    E = green_lagrange(F)
    tr = np.trace(E, axis1=-2, axis2=-1)
    return lam * tr[..., None, None] * np.eye(3) + 2.0 * mu * E


def svk_first_pk(F: np.ndarray, material: Material) -> np.ndarray:
    """First Piola-Kirchhoff stress P = F S (Pa), shape ``(..., 3, 3)``."""
    return _mm33(F, svk_second_pk(F, material))


def svk_energy_density(F: np.ndarray, material: Material) -> np.ndarray:
    """Stored energy W (J/m^3), shape ``F.shape[:-2]``."""
    lam, mu = material.lame
    E = green_lagrange(F)
    tr = np.trace(E, axis1=-2, axis2=-1)
    return 0.5 * lam * tr**2 + mu * np.einsum("...ij,...ij->...", E, E)


def svk_uniaxial_stress(stretch, material: Material):
    """Uniaxial SVK nominal stress with free lateral faces: P11 = (E/2) l (l^2 - 1) (Pa).

    docs/FEM.md §2: S22 = 0 gives E22 = -nu E11 exactly, so S11 = E_Y E11. Peaks in compression
    at l = 1/sqrt(3) with |P11| = E/(3 sqrt 3).
    """
    lam1 = np.asarray(stretch, dtype=np.float64)
    return 0.5 * material.E * lam1 * (lam1**2 - 1.0)


def svk_uniaxial_lateral_stretch(stretch, material: Material):
    """Lateral stretch of the uniaxial SVK bar: l2 = sqrt(1 - nu (l1^2 - 1)) (docs/FEM.md §2)."""
    lam1 = np.asarray(stretch, dtype=np.float64)
    return np.sqrt(1.0 - material.nu * (lam1**2 - 1.0))


def svk_hydrostatic_stretch(pressure: float, material: Material) -> float:
    """Stretch alpha of an SVK body under dead pressure p (Pa, > 0 compresses).

    Solves (3K/2) alpha (alpha^2 - 1) = -p on the stable branch alpha > 1/sqrt(3)
    (docs/FEM.md §4). No solution exists for p > K/sqrt(3): ParameterError.
    """
    K = material.bulk_modulus
    if pressure > K / np.sqrt(3.0):
        raise ParameterError(
            f"dead pressure {pressure:.6g} Pa exceeds the SVK limit K/sqrt(3) = "
            f"{K / np.sqrt(3.0):.6g} Pa: no hydrostatic equilibrium"
        )
    roots = np.roots([1.5 * K, 0.0, -1.5 * K, pressure])
    real = roots[np.abs(roots.imag) < 1e-9].real
    return float(real[real >= 1.0 / np.sqrt(3.0) - 1e-12].max())


@dataclass(frozen=True)
class Kinematics:
    """Deformation at the quadrature points of one iterate: F, S, det F, each ``(M, Q, ...)``."""

    F: np.ndarray
    S: np.ndarray
    detF: np.ndarray


class ElasticityAssembler:
    """Vectorised SVK residual and consistent tangent on a vector P1/P2 tetrahedral basis.

    F and S are computed once per iterate at every quadrature point (:meth:`kinematics`) and
    the element arrays are formed with batched matrix products over all elements at once
    (docs/FEM.md §2 "Assembly cost"); the global CSR pattern and the scatter map are built once.
    With a = (local node, component), A_ai = (F grad phi_a)_i, the tangent is

    .. math::

        K_{ai,bk} = \\int \\lambda A_{ai} A_{bk}
                   + \\mu [ (F F^T)_{ik} \\nabla\\phi_a\\cdot\\nabla\\phi_b
                   + A_{bi} A_{ak} ] + \\delta_{ik} \\nabla\\phi_a \\cdot S \\nabla\\phi_b \\, dX,

    which at F = I, S = 0 is the linear elasticity stiffness.

    Parameters
    ----------
    basis : skfem.CellBasis
        Vector basis ``ElementVector(ElementTetP1|P2)`` (interleaved DOFs).
    material : Material
    intorder : int or None
        Quadrature order; default 1 for P1 (F is constant per element) and 4 for P2 (exact
        for the SVK integrands).
    """

    def __init__(self, basis, material: Material, intorder: int | None = None):
        import skfem

        scalar = basis.elem.elem
        order = scalar.maxdeg
        self.material = material
        self.n_dofs = int(basis.N)
        sb = skfem.Basis(basis.mesh, scalar, intorder=intorder or (1 if order == 1 else 4))
        grads = np.stack([sb.basis[a][0].grad for a in range(sb.Nbfun)])  # (N, 3, M, Q)
        self.dphi = np.ascontiguousarray(grads.transpose(2, 3, 0, 1))  # (M, Q, N, 3)
        self.dx = np.ascontiguousarray(sb.dx)  # (M, Q)
        self.n_local = sb.Nbfun
        sd = sb.element_dofs.T.astype(np.int64)  # (M, N) scalar DOFs
        self.edofs = (3 * sd[:, :, None] + np.arange(3)).reshape(len(sd), -1)  # (M, 3N)
        rows = np.broadcast_to(self.edofs[:, :, None], (len(sd), 3 * sb.Nbfun, 3 * sb.Nbfun))
        cols = np.broadcast_to(self.edofs[:, None, :], rows.shape)
        keys = rows.ravel() * self.n_dofs + cols.ravel()
        ukeys, self._scatter = np.unique(keys, return_inverse=True)
        self._indices = (ukeys % self.n_dofs).astype(np.int32)
        self._indptr = np.searchsorted(ukeys // self.n_dofs, np.arange(self.n_dofs + 1)).astype(
            np.int32
        )
        self._nnz = ukeys.size

    def kinematics(self, u: np.ndarray) -> Kinematics:
        """F = I + grad u, S(F) and det F at every quadrature point of every element."""
        U = u[self.edofs].reshape(len(self.edofs), self.n_local, 3)  # (M, N, 3)
        G = np.matmul(U.transpose(0, 2, 1)[:, None], self.dphi)  # (M, Q, 3, 3)
        F = G + np.eye(3)
        return Kinematics(F, svk_second_pk(F, self.material), det3(F))

    def internal_force(self, kin: Kinematics) -> np.ndarray:
        """Internal force vector R_int(u) = int P : grad v dX (N), ``(n_dofs,)``."""
        P = _mm33(kin.F, kin.S) * self.dx[:, :, None, None]
        Re = np.matmul(self.dphi, P.transpose(0, 1, 3, 2)).sum(axis=1)  # (M, N, 3)
        return np.bincount(self.edofs.ravel(), weights=Re.ravel(), minlength=self.n_dofs)

    def energy(self, kin: Kinematics) -> float:
        """Stored energy int W dX (J)."""
        lam, mu = self.material.lame
        E = green_lagrange(kin.F)
        tr = np.trace(E, axis1=-2, axis2=-1)
        W = 0.5 * lam * tr**2 + mu * np.einsum("mqij,mqij->mq", E, E)
        return float((W * self.dx).sum())

    def tangent(self, kin: Kinematics | None = None):
        """Consistent tangent (N/m) as scipy CSR; ``kin=None`` gives the linear stiffness."""
        import scipy.sparse as sp

        lam, mu = self.material.lame
        M, Q, N, _ = self.dphi.shape
        n3 = 3 * N
        w = self.dx[:, :, None, None]
        gg = np.matmul(self.dphi, self.dphi.transpose(0, 1, 3, 2))  # (M, Q, N, N)
        if kin is None:
            A = np.broadcast_to(self.dphi, (M, Q, N, 3))  # F = I
            B = np.broadcast_to(np.eye(3), (M, Q, 3, 3))
            gSg = None
        else:
            A = np.matmul(self.dphi, kin.F.transpose(0, 1, 3, 2))  # (M, Q, N, 3): F grad phi_a
            B = np.matmul(kin.F, kin.F.transpose(0, 1, 3, 2))
            gSg = np.matmul(np.matmul(self.dphi, kin.S), self.dphi.transpose(0, 1, 3, 2))
        Am = A.reshape(M, Q, n3)
        AA = np.matmul((Am * self.dx[:, :, None]).transpose(0, 2, 1), Am).reshape(M, N, 3, N, 3)
        Ke = (lam + 0.0) * AA + mu * AA.transpose(0, 1, 4, 3, 2)
        Bgg = np.matmul(
            (B * w).reshape(M, Q, 9).transpose(0, 2, 1), gg.reshape(M, Q, N * N)
        ).reshape(M, 3, 3, N, N)
        Ke += mu * Bgg.transpose(0, 3, 1, 4, 2)
        if gSg is not None:
            geo = (gSg * w).sum(axis=1)  # (M, N, N)
            idx = np.arange(3)
            Ke[:, :, idx, :, idx] += geo[None]
        data = np.bincount(self._scatter, weights=Ke.reshape(-1), minlength=self._nnz)
        return sp.csr_matrix((data, self._indices, self._indptr), shape=(self.n_dofs, self.n_dofs))
