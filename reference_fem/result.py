"""FEMResult: the load path of a linear or hyperelastic reference solve (docs/CONTRACT.md).

Besides the contact curve and the surface displacements, a result keeps the full solution
(every DOF of every recorded state) and its solid, so that :meth:`FEMResult.displacement_at`
evaluates the displacement at any point of the body (docs/FEM.md §1: ``basis.interpolator``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["FEMResult"]


@dataclass(frozen=True)
class FEMResult:
    """Contact force against contact displacement along the load path.

    Attributes
    ----------
    force : (n_steps + 1,)
        Contact force along the load direction (N), starting at 0. Force control: the applied
        force; displacement control: the reaction on the patch.
    displacement : (n_steps + 1,)
        Contact displacement along the load direction (m), starting at 0. Force control: the
        contact node's displacement; displacement control: the prescribed value.
    surface_displacement : (n_steps + 1, n_surface, 3)
        Displacement of every surface node (m), in the SurfaceMesh node order.
    newton_iterations : (n_steps,)
        Newton iterations per load step (1 per step for the linear solve).
    wall_time : float
        Total wall time of the solve (s), assembly included.
    model : str
        ``"fem_linear"``, ``"fem_svk"``, ``"fem_neo_hookean"`` (``"fem_<law>"``).
    load_factors : (n_steps + 1,)
        Load factor of each recorded state, 0 .. 1.
    contact_reaction, support_reaction : (n_steps + 1, 3)
        Resultant internal (reaction) force on the contact patch DOFs and on the support DOFs
        (N). At equilibrium ``support_reaction + applied force = 0``.
    step_wall_times : (n_steps,)
        Wall time of each load step (s).
    order, n_dofs, n_tets : int
        Element order, number of DOFs, number of tetrahedra.
    info : dict
        Solver details (solver used, cut-backs, minimum det F, limit-point flag) and
        ``support_reactions`` ``(n_steps + 1, n_supports, 3)``: the reaction of each
        :class:`reference_fem.supports.Support` given (empty for plain support ids).
    solution : (n_steps + 1, n_dofs) or None
        The full DOF vector of every recorded state (m; interleaved, DOF 3 i + k), or None.
    solid : SolidMesh or None
        The solid the solution lives on (needed by :meth:`displacement_at`).
    """

    force: np.ndarray
    displacement: np.ndarray
    surface_displacement: np.ndarray
    newton_iterations: np.ndarray
    wall_time: float
    model: str
    load_factors: np.ndarray
    contact_reaction: np.ndarray
    support_reaction: np.ndarray
    step_wall_times: np.ndarray
    order: int
    n_dofs: int
    n_tets: int
    info: dict = field(default_factory=dict)
    solution: np.ndarray | None = field(default=None, repr=False, compare=False)
    solid: object = field(default=None, repr=False, compare=False)

    @property
    def final_surface_displacement(self) -> np.ndarray:
        """Surface displacement ``(n_surface, 3)`` at the final load."""
        return self.surface_displacement[-1]

    @property
    def contact_stiffness(self) -> float:
        """Secant stiffness of the first load step, force / displacement (N/m)."""
        return float(self.force[1] / self.displacement[1])


    def displacement_at(self, points, step: int = -1) -> np.ndarray:
        """Displacement ``(k, 3)`` (m) at points ``(k, 3)`` of the undeformed body, state ``step``.

        Evaluates the P1/P2 field (``skfem`` basis interpolator); ParameterError when the
        result has no stored solution or a point lies outside the mesh.
        """
        from reference_fem.errors import ParameterError
        from reference_fem.loads import vector_basis

        if self.solution is None or self.solid is None:
            raise ParameterError("this FEMResult keeps no full solution (solution/solid unset)")
        X = np.asarray(points, dtype=np.float64)
        if X.ndim != 2 or X.shape[1] != 3:
            raise ParameterError(f"points must have shape (k, 3), got {X.shape}")
        basis = vector_basis(self.solid, self.order)
        try:
            return np.asarray(basis.interpolator(self.solution[step])(X.T)).T
        except ValueError as exc:  # skfem: "Point is outside of the mesh."
            raise ParameterError(f"displacement_at: a point is outside the solid ({exc})") from exc


def readout(solid, basis, bc, u: np.ndarray, f_int: np.ndarray, load_factor: float) -> dict:
    """Contact force and displacement, surface displacement and reactions of one state.

    ``f_int`` is the internal force vector (N) at ``u``; on constrained DOFs, less the dead
    load applied there, it is the reaction the constraint exerts on the body. Vector DOFs
    are interleaved (DOF ``3 i + k``).
    """
    d = bc.direction
    f_int = f_int.copy()  # on constrained DOFs the reaction is f_int minus the dead load there
    f_int[bc.dofs] -= load_factor * bc.f_ext[bc.dofs]
    comp_c = bc.contact_dofs % 3
    contact_reaction = np.bincount(comp_c, weights=f_int[bc.contact_dofs], minlength=3)
    support_reaction = np.bincount(bc.support_dofs % 3, weights=f_int[bc.support_dofs], minlength=3)
    if bc.control == "displacement":
        force = float(contact_reaction @ d)
    else:
        f_c = bc.f_ext if getattr(bc, "f_contact", None) is None else bc.f_contact
        force = float(load_factor * (_total(f_c) @ d))
    U = u[basis.nodal_dofs].T  # (n_vertices, 3)
    cd = bc.contact_node_dofs
    groups = getattr(bc, "support_groups", ())
    per_support = np.array([np.bincount(g % 3, weights=f_int[g], minlength=3) for g in groups])
    return {
        "support_reactions": per_support.reshape(len(groups), 3),
        "force": force,
        "displacement": float(u[cd] @ d) if cd.size else float("nan"),
        "surface": U[solid.surface_to_fem],
        "contact_reaction": contact_reaction,
        "support_reaction": support_reaction,
    }


def _total(f: np.ndarray) -> np.ndarray:
    """Resultant (3,) of an interleaved nodal force vector."""
    return np.bincount(np.arange(f.size) % 3, weights=f, minlength=3)


def path_readouts(solid, basis, bc, path: dict, s: np.ndarray) -> list[dict]:
    """:func:`readout` of the rest state and of every converged state of a load path
    (``path["u"]``, ``path["f_int"]``) at load factors ``s`` (0 first)."""
    zero = readout(solid, basis, bc, np.zeros(basis.N), np.zeros(basis.N), 0.0)
    return [zero] + [readout(solid, basis, bc, u, f, si)
                     for u, f, si in zip(path["u"], path["f_int"], s[1:], strict=True)]


def path_fem_result(mesh, basis, path: dict, reads: list[dict], s: np.ndarray, *, model: str,
                    order: int, wall: float, info: dict, **extra) -> FEMResult:
    """The FEMResult of a load path on the solid ``mesh`` from its :func:`path_readouts`
    (``extra``: further FEMResult fields, e.g. the solution and the solid)."""
    return FEMResult(
        force=np.array([r["force"] for r in reads]),
        displacement=np.array([r["displacement"] for r in reads]),
        surface_displacement=np.stack([r["surface"] for r in reads]),
        newton_iterations=np.asarray(path["iterations"], dtype=np.int64),
        wall_time=wall,
        model=model,
        load_factors=s,
        contact_reaction=np.stack([r["contact_reaction"] for r in reads]),
        support_reaction=np.stack([r["support_reaction"] for r in reads]),
        step_wall_times=np.asarray(path["seconds"]),
        order=order,
        n_dofs=int(basis.N),
        n_tets=mesh.n_tets,
        info=info,
        **extra,
    )
