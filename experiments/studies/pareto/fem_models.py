"""The FEM models of the speed-against-error and invalidation studies as objects with a
precompute and an update (experiments.run.references.FEMProblem in, surface field out).

Each model has ``setup(problem, warm=False)`` (what is precomputed: assembly, factorisation,
compliance columns, element stiffnesses), ``new_contact(problem)`` (what a new contact patch
costs: a new load, new compliance columns, new contact loads), ``update(problem)`` (one new
equilibrium at the problem's load: the surface displacement ``(n_surface, 3)`` in m, in the
FEM surface's node order) and ``memory_bytes`` (what updates need; bytes). The contact force
of the last update is ``force`` (3,) N.

- :class:`PrefactoredLinear`: K_FF factorised (SuperLU); an update is one back-substitution
  (the factor does not depend on the load under force control; a displacement-controlled
  patch is part of the condensation, so there a new patch is a new factorisation).
- :class:`Condensed`: :class:`reference_fem.CondensedLinear`; an update is a product with
  the patch's compliance columns (the factor is kept to prepare new patches), or, folded for
  a fixed load distribution, a (3 n_surface, 3) product (:meth:`Condensed.fuse`).
- :class:`CorotationalFEM`: :class:`reference_fem.Corotational`, quasi-static equilibrium
  from the current state (tangent "auto"); ``warm=True`` keeps the current displacement when
  the DOFs do not change (a material change).
"""

from __future__ import annotations

import numpy as np

__all__ = ["PrefactoredLinear", "Condensed", "CorotationalFEM", "fem_model", "lu_bytes",
           "load_kwargs"]


def lu_bytes(lu) -> int:
    """Memory of a SuperLU factor: values and indices of L and U, permutations (bytes)."""
    return int(sum(a.nbytes for a in (lu.L.data, lu.L.indices, lu.L.indptr, lu.U.data,
                                      lu.U.indices, lu.U.indptr, lu.perm_r, lu.perm_c)))


def load_kwargs(problem) -> dict:
    """The update arguments of the problem's load: ``force=`` or ``displacement=`` and
    ``components=``."""
    from experiments.run.peers import load_vector

    control, vec, comps = load_vector(problem.load)
    return ({"force": vec} if control == "force"
            else {"displacement": vec, "components": comps})


class PrefactoredLinear:
    """Linear FEM with the condensed stiffness factorised in advance."""

    def setup(self, problem, warm: bool = False) -> None:
        from reference_fem.linear import direct_factor, linear_stiffness
        from reference_fem.loads import vector_basis

        self.basis = vector_basis(problem.solid, problem.order)
        self.K = linear_stiffness(self.basis, problem.material).tocsr()
        self.solid = problem.solid
        self._condense(problem)
        self.lu = direct_factor(self.K[self.free][:, self.free])
        self.memory_bytes = lu_bytes(self.lu)

    def _condense(self, problem) -> None:
        from reference_fem.loads import boundary_conditions

        self.bc = boundary_conditions(problem.solid, self.basis, problem.supports,
                                      problem.patch, problem.load)
        self.free = np.ones(self.K.shape[0], dtype=bool)
        self.free[self.bc.dofs] = False
        self.K_fd = self.K[self.free][:, ~self.free]

    def new_contact(self, problem) -> None:
        self._condense(problem)
        if problem.load.__class__.__name__ != "ForceLoad":
            from reference_fem.linear import direct_factor

            self.lu = direct_factor(self.K[self.free][:, self.free])

    def solve(self) -> np.ndarray:
        """The free DOFs of the current load: one back-substitution."""
        return self.lu.solve(self.bc.f_ext[self.free] - self.K_fd @ self.bc.values)

    def update(self, problem) -> np.ndarray:
        u = np.zeros(self.K.shape[0])
        u[~self.free] = self.bc.values
        u[self.free] = self.solve()
        f = self.K @ u
        c = self.bc.contact_dofs
        self.force = np.bincount(c % 3, weights=f[c], minlength=3)
        return u[self.basis.nodal_dofs].T[self.solid.surface_to_fem]


class Condensed:
    """Condensed linear FEM (the precomputed surface compliance).

    ``update(problem)`` is the general update of CondensedLinear (per-DOF patch loads
    possible); :meth:`fuse` folds the operator of the problem's load distribution into three
    columns, ``H`` (3 n_surface, 3), so that :meth:`fused_update` is ``U = H v`` for a load
    vector v (N or m) of any magnitude and direction with that distribution (a uniform
    traction on the patch, or the patch moved rigidly): exact, the same numbers to round-off.
    """

    def setup(self, problem, warm: bool = False) -> None:
        from reference_fem.condensed import CondensedLinear

        self.model = CondensedLinear(problem.solid, problem.material, problem.supports,
                                     problem.order)
        self.patch = self.model.prepare(problem.patch)
        self.memory_bytes = self.model.stats.bytes_columns
        self.H = None

    def new_contact(self, problem) -> None:
        self.patch = self.model.prepare(problem.patch)
        self.H = None

    def update(self, problem) -> np.ndarray:
        U, self.force = self.model.update(**load_kwargs(problem))
        return U

    def fuse(self, problem) -> None:
        """H (3 n_surface, 3) and R (3, 3): U = H v and contact force R v for a load v of the
        problem's distribution (force: R = I; full punch: R = E^T S E; axial punch: the axis
        column only)."""
        p = self.patch
        kw = load_kwargs(problem)
        if "force" in kw:
            self.H, self.R = p.C_load @ p.load, np.eye(3)
        elif kw["components"] == "full":
            sel, C, S = p.prescribed["full"]
            E = np.eye(3)[p.comp[sel]]  # (n_P, 3): d -> d[comp]
            SE = S @ E
            self.H, self.R = C @ SE, E.T @ SE
        else:
            axis = int(np.flatnonzero(kw["displacement"])[0])
            sel, C, S = p.prescribed[axis]
            s1 = S.sum(axis=1)
            self.H = np.zeros((C.shape[0], 3))
            self.H[:, axis] = C @ s1
            self.R = np.zeros((3, 3))
            self.R[axis, axis] = s1.sum()
        self.memory_bytes = int(self.H.nbytes + self.R.nbytes)
        self._v = np.asarray(kw.get("force", kw.get("displacement")), dtype=np.float64)

    def fused_update(self, v=None) -> np.ndarray:
        """U (n_surface, 3) for the load v (3,) (default: the fused problem's)."""
        v = self._v if v is None else v
        self.force = self.R @ v
        return (self.H @ v).reshape(-1, 3)


class CorotationalFEM:
    """Co-rotational linear FEM, quasi-static (tangent "auto")."""

    def __init__(self, density: float = 1000.0, rayleigh=(0.0, 0.0)):
        self.density, self.rayleigh = density, tuple(rayleigh)
        self.cr = None

    def setup(self, problem, warm: bool = False) -> None:
        from reference_fem.corotational_model import Corotational
        from reference_fem.corotational_solve import CorotationalOptions

        old = self.cr.u if (warm and self.cr is not None) else None
        self.cr = Corotational(problem.solid, problem.material, problem.supports,
                               problem.order, density=self.density, rayleigh=self.rayleigh,
                               options=CorotationalOptions(tangent="auto"))
        self.cr.prepare(problem.patch)
        if old is not None and old.shape == self.cr.u.shape:
            self.cr.u = old.copy()

    def new_contact(self, problem) -> None:
        self.cr.prepare(problem.patch)

    def update(self, problem) -> np.ndarray:
        U, self.force = self.cr.equilibrium(**load_kwargs(problem))
        return U

    def step(self, problem, dt: float) -> np.ndarray:
        """One implicit dynamic step to the problem's load."""
        U, self.force = self.cr.step(dt, **load_kwargs(problem))
        return U


def fem_model(kind: str, scene=None):
    """The model object of ``study.model`` = ``kind``."""
    if kind == "fem_linear_prefactored":
        return PrefactoredLinear()
    if kind == "condensed_linear":
        return Condensed()
    if kind == "fem_corotational":
        rayleigh = (0.0, 0.0) if scene is None else tuple(scene["study.fem_rayleigh"])
        density = 1000.0 if scene is None else scene["material.density"]
        return CorotationalFEM(density, rayleigh)
    raise ValueError(f"no precomputing FEM model for study.model = {kind!r}")
