"""Linear elasticity reference and the constrained linear solve (docs/FEM.md §1, §5).

The stiffness is scikit-fem's ``linear_elasticity`` form. Dirichlet DOFs are condensed out
(symmetric, as ``skfem.condense``); the reduced system is solved directly (SuperLU) when
small and by conjugate gradients preconditioned with pyamg smoothed aggregation, whose
near-nullspace is the six rigid-body modes, when large.
"""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from skfem.models.elasticity import lame_parameters, linear_elasticity

from reference_fem.assembler import ElasticityAssembler
from reference_fem.errors import ParameterError, SolverError
from reference_fem.loads import boundary_conditions, vector_basis
from reference_fem.result import FEMResult, readout

__all__ = [
    "AUTO_DIRECT_MAX_DOFS",
    "linear_stiffness",
    "rigid_body_modes",
    "solve_constrained",
    "direct_factor",
    "solve_linear",
]

#: ``solver="auto"`` solves directly up to this many free DOFs, by AMG-CG above.
AUTO_DIRECT_MAX_DOFS = 40_000
#: Relative residual tolerance of AMG-preconditioned CG.
CG_RTOL = 1e-10


def linear_stiffness(basis, material, method: str = "vectorised") -> sp.csr_matrix:
    """Stiffness K (N/m) of isotropic linear elasticity on a vector basis.

    ``method="skfem"`` assembles scikit-fem's ``linear_elasticity`` form (one form call per
    pair of local basis functions, slow for P2); ``"vectorised"`` (default) evaluates the same
    bilinear form with batched products over all elements (the SVK tangent at u = 0). The two
    agree to rounding (tests/reference_fem/test_linear.py).
    """
    if method == "skfem":
        return linear_elasticity(*lame_parameters(material.E, material.nu)).assemble(basis).tocsr()
    if method == "vectorised":
        order = basis.elem.elem.maxdeg
        return ElasticityAssembler(basis, material, intorder=2 * (order - 1) or 1).tangent(None)
    raise ParameterError(f"method must be 'vectorised' or 'skfem', got {method!r}")


def rigid_body_modes(basis) -> np.ndarray:
    """The six rigid-body modes ``(n_dofs, 6)`` (3 translations, 3 rotations about the centroid)."""
    X = basis.doflocs[:, ::3].T  # (n_scalar, 3) node of each scalar DOF
    X = X - X.mean(axis=0)
    n = X.shape[0]
    B = np.zeros((n, 3, 6))
    B[:, [0, 1, 2], [0, 1, 2]] = 1.0
    x, y, z = X.T
    B[:, 1, 3], B[:, 2, 3] = -z, y  # rotation about x
    B[:, 0, 4], B[:, 2, 4] = z, -x  # about y
    B[:, 0, 5], B[:, 1, 5] = -y, x  # about z
    return B.reshape(3 * n, 6)


def solve_constrained(K, f, dofs, values, solver: str = "auto", basis=None, rtol: float = CG_RTOL):
    """Solve K u = f with u[dofs] = values; return ``(u, info)``.

    ``solver``: ``"direct"`` (SuperLU), ``"amg"`` (CG + pyamg smoothed aggregation with the
    rigid-body modes of ``basis`` as near-nullspace), or ``"auto"`` (direct up to
    AUTO_DIRECT_MAX_DOFS free DOFs). Raises SolverError if CG does not converge.
    """
    n = K.shape[0]
    free = np.ones(n, dtype=bool)
    free[dofs] = False
    u = np.zeros(n)
    u[dofs] = values
    K = K.tocsr()
    rhs = f[free] - K[free][:, ~free] @ u[~free]
    Kff = K[free][:, free]
    kind = _choose(solver, int(free.sum()))
    t0 = time.perf_counter()
    if kind == "direct":
        u[free] = direct_factor(Kff).solve(rhs)
        info = {"solver": "direct"}
    else:
        import pyamg

        B = rigid_body_modes(basis)[free] if basis is not None else None
        ml = pyamg.smoothed_aggregation_solver(Kff, B=B, symmetry="symmetric")
        res = []
        x, code = spla.cg(Kff, rhs, rtol=rtol, maxiter=500, M=ml.aspreconditioner(),
                          callback=lambda xk: res.append(1))
        if code != 0:
            raise SolverError(f"AMG-CG did not converge in {len(res)} iterations (code {code})")
        u[free] = x
        info = {"solver": "amg", "cg_iterations": len(res)}
    if not np.isfinite(u).all():
        raise SolverError("linear solve produced non-finite values (singular system?)")
    info["seconds_solve"] = time.perf_counter() - t0
    info["n_free"] = int(free.sum())
    return u, info


def direct_factor(K):
    """SuperLU factorisation of a symmetric matrix (minimum degree on K + K^T, symmetric mode).

    About 5x faster than scipy's default COLAMD ordering on 3-D elasticity stiffnesses.
    """
    return spla.splu(
        K.tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
        options={"SymmetricMode": True},
    )


def _choose(solver: str, n_free: int) -> str:
    if solver not in ("auto", "direct", "amg"):
        raise ParameterError(f"solver must be 'auto', 'direct' or 'amg', got {solver!r}")
    if solver == "auto":
        return "direct" if n_free <= AUTO_DIRECT_MAX_DOFS else "amg"
    return solver


def solve_linear(
    solid, material, supports, contact, load, order: int = 1, n_steps: int = 1, solver: str = "auto"
) -> FEMResult:
    """Linear elastic reference solve; the load path is the solution scaled by 0..1.

    ``supports``: surface node ids fixed (u = 0); ``contact``: ContactPatch, contact surface
    node id, or patch node ids; ``load``: ForceLoad, DisplacementLoad or PointLoad.
    """
    t0 = time.perf_counter()
    basis = vector_basis(solid, order)
    bc = boundary_conditions(solid, basis, supports, contact, load)
    K = linear_stiffness(basis, material)
    u, info = solve_constrained(K, bc.f_ext, bc.dofs, bc.values, solver, basis)
    r = readout(solid, basis, bc, u, K @ u, 1.0)
    s = np.linspace(0.0, 1.0, int(n_steps) + 1)
    info["support_reactions"] = s[:, None, None] * r["support_reactions"][None]
    wall = time.perf_counter() - t0
    return FEMResult(
        force=s * r["force"],
        displacement=s * r["displacement"],
        surface_displacement=s[:, None, None] * r["surface"][None],
        newton_iterations=np.ones(int(n_steps), dtype=np.int64),
        wall_time=wall,
        model="fem_linear",
        load_factors=s,
        contact_reaction=s[:, None] * r["contact_reaction"][None],
        support_reaction=s[:, None] * r["support_reaction"][None],
        step_wall_times=np.full(int(n_steps), wall / int(n_steps)),
        order=order,
        n_dofs=int(basis.N),
        n_tets=solid.n_tets,
        info=info,
        solution=s[:, None] * u[None, :],
        solid=solid,
    )
