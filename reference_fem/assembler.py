"""Vectorised residual, tangent and energy of a hyperelastic law on P1/P2 tets (docs/FEM.md §2).

F is computed once per iterate at every quadrature point of every element
(:meth:`ElasticityAssembler.kinematics`); the law (:mod:`reference_fem.laws`) gives P, W and
dP/dF there, and the element arrays come from batched matrix products over all elements at
once (docs/FEM.md §2 "Assembly cost"); the global CSR pattern and the scatter map are built
once. With test function v = phi_a e_i and trial function du = phi_b e_k,

.. math::

    R_{ai} = \\int P_{iJ}\\, \\partial_J\\phi_a \\, dX, \\qquad
    K_{ai,bk} = \\int \\partial_J \\phi_a\\, \\frac{\\partial P_{iJ}}{\\partial F_{kL}}\\,
        \\partial_L\\phi_b \\, dX, \\qquad \\Pi_{int} = \\int W \\, dX.

For the structured tangent (:class:`reference_fem.laws.TangentTerms`), with
A_ai = (M grad phi_a)_i,

.. math::

    K_{ai,bk} = \\int \\alpha A_{ai} A_{bk} + \\beta A_{ak} A_{bi}
        + \\delta_{ik}\\, \\nabla\\phi_a\\cdot G \\nabla\\phi_b
        + B_{ik}\\, \\nabla\\phi_a\\cdot\\nabla\\phi_b \\, dX;

a law that gives only the full moduli is contracted in element chunks.
"""

from __future__ import annotations

import numpy as np

from reference_fem.laws import ConstitutiveLaw, get_law
from reference_fem.materials import Material, det3
from reference_fem.sparsity import BlockPattern

__all__ = ["Kinematics", "ElasticityAssembler"]

#: elements per chunk of the full-moduli tangent (bounds the (chunk, Q, N, 27) temporary)
_CHUNK = 1024


class Kinematics:
    """Deformation of one iterate at the quadrature points: F ``(M, Q, 3, 3)``, det F ``(M, Q)``.

    The law's stress and per-point data are evaluated on first use (``P``, ``data``), so a
    trial state rejected for det F <= 0 costs only F and det F.
    """

    __slots__ = ("F", "detF", "law", "_data", "_P")

    def __init__(self, F: np.ndarray, law: ConstitutiveLaw):
        self.F = F
        self.detF = det3(F)
        self.law = law
        self._data = None
        self._P = None

    @property
    def data(self) -> dict:
        if self._data is None:
            self._data = self.law.evaluate(self.F)
        return self._data

    @property
    def P(self) -> np.ndarray:
        """First Piola-Kirchhoff stress (Pa), ``(M, Q, 3, 3)``."""
        if self._P is None:
            self._P = self.law.first_pk(self.F, self.data)
        return self._P

    @property
    def S(self) -> np.ndarray:
        """Second Piola-Kirchhoff stress F^-1 P (Pa) (kept for the SVK callers)."""
        if "S" in self.data:
            return self.data["S"]
        return np.linalg.solve(self.F, self.P)


class ElasticityAssembler:
    """Residual, consistent tangent and stored energy of ``law`` on a vector P1/P2 basis.

    Parameters
    ----------
    basis : skfem.CellBasis
        Vector basis ``ElementVector(ElementTetP1|P2)`` (interleaved DOFs).
    material : Material or ConstitutiveLaw
        E and nu; or a law instance (then ``law`` is ignored).
    intorder : int or None
        Quadrature order; default 1 for P1 (F is constant per element) and 4 for P2 (exact
        for the SVK integrands, and for every law on affine fields).
    law : str, law class or law instance
        ``"svk"`` (default, as before), ``"neo_hookean"``, ``"linear"`` or any registered
        law (:func:`reference_fem.laws.register_law`).
    """

    def __init__(self, basis, material, intorder: int | None = None, law="svk"):
        import skfem

        if isinstance(material, ConstitutiveLaw):
            self.law = material
        else:
            self.law = get_law(law, material)
        self.material: Material = self.law.material
        scalar = basis.elem.elem
        order = scalar.maxdeg
        self.n_dofs = int(basis.N)
        sb = skfem.Basis(basis.mesh, scalar, intorder=intorder or (1 if order == 1 else 4))
        grads = np.stack([sb.basis[a][0].grad for a in range(sb.Nbfun)])  # (N, 3, M, Q)
        self.dphi = np.ascontiguousarray(grads.transpose(2, 3, 0, 1))  # (M, Q, N, 3)
        self.dx = np.ascontiguousarray(sb.dx)  # (M, Q)
        self.n_local = sb.Nbfun
        sd = sb.element_dofs.T.astype(np.int64)  # (M, N) scalar DOFs
        self.edofs = (3 * sd[:, :, None] + np.arange(3)).reshape(len(sd), -1)  # (M, 3N)
        M, Q, N = self.dx.shape + (sb.Nbfun,)
        # the gradients laid out for one product per element over (q, J): [m, a, (q, J)]
        self._dphi_a = np.ascontiguousarray(self.dphi.transpose(0, 2, 1, 3).reshape(M, N, 3 * Q))
        self.pattern = BlockPattern.from_elements(sd, int(sb.N))

    def kinematics(self, u: np.ndarray) -> Kinematics:
        """F = I + grad u and det F at every quadrature point of every element."""
        M, Q, N, _ = self.dphi.shape
        U = u[self.edofs].reshape(M, N, 3)
        G = np.matmul(U.transpose(0, 2, 1), self._dphi_a).reshape(M, 3, Q, 3)  # [m, i, q, J]
        F = np.empty((M, Q, 3, 3))
        np.add(G.transpose(0, 2, 1, 3), np.eye(3), out=F)
        return Kinematics(F, self.law)

    def internal_force(self, kin: Kinematics) -> np.ndarray:
        """Internal force vector R_int(u) = int P : grad v dX (N), ``(n_dofs,)``."""
        M, Q, N, _ = self.dphi.shape
        Pw = (kin.P * self.dx[:, :, None, None]).transpose(0, 1, 3, 2).reshape(M, 3 * Q, 3)
        Re = np.matmul(self._dphi_a, Pw)  # (M, N, 3): sum over (q, J) in one product
        return np.bincount(self.edofs.ravel(), weights=Re.ravel(), minlength=self.n_dofs)

    def energy(self, kin: Kinematics) -> float:
        """Stored energy int W dX (J)."""
        return float((self.law.energy_density(kin.F, kin.data) * self.dx).sum())

    def element_energies(self, kin: Kinematics) -> np.ndarray:
        """Stored energy of each element (J), ``(M,)``."""
        return (self.law.energy_density(kin.F, kin.data) * self.dx).sum(axis=1)

    def tangent(self, kin: Kinematics | None = None, method: str = "auto"):
        """Consistent tangent (N/m) as scipy CSR; ``kin=None`` gives the linear stiffness.

        ``method="auto"`` uses the law's structured terms when it has them, ``"moduli"``
        always contracts the full fourth-order tensor (slower; the two agree to rounding).
        The CSR arrays ``indptr`` / ``indices`` are those of :attr:`pattern` (built once);
        only ``data`` is new (:meth:`tangent_data`).
        """
        return self.pattern.matrix(self.tangent_data(kin, method))

    def tangent_data(self, kin: Kinematics | None = None, method: str = "auto") -> np.ndarray:
        """``data (nnz,)`` of :meth:`tangent` on :attr:`pattern` (the scatter of Ke)."""
        if kin is None:
            F = np.broadcast_to(np.eye(3), self.dphi.shape[:2] + (3, 3))
            terms = _linear_terms(self.material)
            data = None
        else:
            F, data = kin.F, kin.data
            terms = self.law.tangent_terms(F, data) if method == "auto" else None
        if terms is None:
            Ke = self._moduli_elements(self.law.moduli(F, data))
        else:
            Ke = self._structured_elements(terms)
        return self.pattern.assemble(Ke)

    def _structured_elements(self, t) -> np.ndarray:
        """Ke ``(M, N, 3, N, 3)`` of the structured tangent (module docstring)."""
        M, Q, N, _ = self.dphi.shape
        n3 = 3 * N
        A = np.matmul(self.dphi, np.swapaxes(np.broadcast_to(t.M, (M, Q, 3, 3)), -1, -2))
        Am = A.reshape(M, Q, n3)  # A[m, q, (a, i)] = (M grad phi_a)_i

        def outer(c):  # sum_q w c A[(a, i)] A[(b, k)]  -> (M, N, 3, N, 3)
            wc = self.dx * np.asarray(c, dtype=np.float64)
            return np.matmul((Am * wc[:, :, None]).transpose(0, 2, 1), Am).reshape(M, N, 3, N, 3)

        if np.ndim(t.alpha) == 0 and np.ndim(t.beta) == 0:  # one product serves both terms
            AA = outer(1.0)
            Ke = float(t.alpha) * AA
            Ke += float(t.beta) * AA.transpose(0, 1, 4, 3, 2)
        else:
            Ke = outer(t.alpha)
            Ke += outer(t.beta).transpose(0, 1, 4, 3, 2)
        w = self.dx[:, :, None, None]
        if t.B is not None:
            gg = np.matmul(self.dphi, self.dphi.transpose(0, 1, 3, 2))  # (M, Q, N, N)
            Bgg = np.matmul(
                (np.broadcast_to(t.B, (M, Q, 3, 3)) * w).reshape(M, Q, 9).transpose(0, 2, 1),
                gg.reshape(M, Q, N * N),
            ).reshape(M, 3, 3, N, N)
            Ke += Bgg.transpose(0, 3, 1, 4, 2)
        if t.G is not None:
            G = np.broadcast_to(t.G, (M, Q, 3, 3))
            H = np.matmul(self.dphi, G) * w  # H[m, q, a, J] = w sum_L dphi[a, L] G[L, J]
            Hm = H.transpose(0, 2, 1, 3).reshape(M, N, 3 * Q)  # [m, a, (q, J)]
            geo = np.matmul(Hm, self._dphi_a.transpose(0, 2, 1))  # (M, N, N)
            for i in range(3):  # the three diagonal blocks i = k (components, not elements)
                Ke[:, :, i, :, i] += geo
        return Ke

    def _moduli_elements(self, C: np.ndarray) -> np.ndarray:
        """Ke[m, a, i, b, k] = sum_q w dphi[a, J] C[i, J, k, L] dphi[b, L], in element chunks."""
        M, Q, N, _ = self.dphi.shape
        C = np.broadcast_to(C, (M, Q, 3, 3, 3, 3))
        out = np.empty((M, N, 3, N, 3))
        for s in range(0, M, _CHUNK):  # chunks of elements, not a loop over elements
            e = slice(s, min(s + _CHUNK, M))
            m = e.stop - e.start
            d = self.dphi[e]
            Cj = C[e].transpose(0, 1, 3, 2, 4, 5).reshape(m, Q, 3, 27)  # [J, (i, k, L)]
            T = np.matmul(d, Cj).reshape(m, Q, N, 3, 3, 3)  # [a, i, k, L]
            T = T.transpose(0, 2, 3, 4, 1, 5).reshape(m, N * 9, Q * 3)
            wd = (d * self.dx[e][:, :, None, None]).reshape(m, Q, N, 3)
            wd = wd.transpose(0, 1, 3, 2).reshape(m, Q * 3, N)
            Kc = np.matmul(T, wd).reshape(m, N, 3, 3, N)  # [a, i, k, b]
            out[e] = Kc.transpose(0, 1, 2, 4, 3)
        return out


def _linear_terms(material: Material):
    from reference_fem.laws import LinearLaw

    F = np.eye(3)
    return LinearLaw(material).tangent_terms(F)

