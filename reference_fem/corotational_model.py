"""The co-rotational FEM model with a state, for a scene-level runner (``"fem_corotational"``).

:class:`Corotational` holds the displacement and velocity of the body and the load it is in
equilibrium with. :meth:`Corotational.equilibrium` goes quasi-statically from the current
state to a new load (:func:`reference_fem.corotational_solve.continuation`, the new load
reached linearly in ``n_steps`` increments), :meth:`Corotational.step` takes one implicit
dynamic step (:func:`reference_fem.corotational_solve.implicit_step`). Loads are those of
:func:`reference_fem.loads.boundary_conditions`: a total force as a uniform traction on the
contact patch, or a displacement of the patch nodes (docs/FEM.md §4).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from reference_fem.corotational import CorotationalAssembler
from reference_fem.corotational_solve import (
    MODEL_NAME,
    CorotationalOptions,
    _free_mask,
    continuation,
    implicit_step,
)
from reference_fem.errors import ParameterError
from reference_fem.loads import ForceLoad, boundary_conditions, vector_basis

__all__ = ["CorotationalStats", "Corotational"]


@dataclass(frozen=True)
class CorotationalStats:
    """Cost record of a :class:`Corotational` (a snapshot; SI units).

    seconds_setup : element stiffnesses, matrix pattern, mass and contact loads (precompute)
    equilibria, factorisations, iterations, seconds_equilibria : the quasi-static solves
    steps, seconds_steps : implicit dynamic steps (one factorisation each)
    """

    seconds_setup: float
    equilibria: int
    factorisations: int
    iterations: int
    seconds_equilibria: float
    steps: int
    seconds_steps: float


class Corotational:
    """Co-rotational linear FEM (P1/P2) with a state.

    Parameters
    ----------
    solid : SolidMesh
    material : Material
    supports : array_like of int
        Surface node ids fixed (u = 0).
    order : int
        1 (P1) or 2 (P2).
    density : float
        Mass density (kg/m^3) of the dynamic step.
    rayleigh : (alpha, beta)
        Rayleigh damping C = alpha M + beta K_t (1/s, s).
    options : CorotationalOptions or None
        Controls of :meth:`equilibrium` (default ``CorotationalOptions()``).

    Usage::

        model = Corotational(solid, material, supports, order=2)
        model.prepare(contact_patch(surface, node, radius=0.0095))
        U, force = model.equilibrium(force=(0, 0, -0.2))         # quasi-static
        model.reset()
        for k in range(1, n + 1):                               # interactive
            U, force = model.step(1e-2, displacement=(0, 0, -6e-3 * k / n))
    """

    #: the model's name in curves.csv
    model_name = MODEL_NAME

    def __init__(self, solid, material, supports, order: int = 1, density: float = 1000.0,
                 rayleigh=(0.0, 0.0), options: CorotationalOptions | None = None):
        t0 = time.perf_counter()
        self.solid, self.order = solid, int(order)
        self.options = CorotationalOptions() if options is None else options
        self.basis = vector_basis(solid, self.order)
        self.asm = CorotationalAssembler(self.basis, material)
        self.M = self.asm.mass(density)
        self.rayleigh = tuple(float(x) for x in rayleigh)
        if len(self.rayleigh) != 2 or min(self.rayleigh) < 0:
            raise ParameterError(f"rayleigh must be (alpha >= 0, beta >= 0), got {rayleigh}")
        self.supports = supports
        self._patch = None
        self.last_path = None  # the continuation record of the last equilibrium()
        self.reset()
        self._n = {"equilibria": 0, "factorisations": 0, "iterations": 0, "steps": 0}
        self._t = {"setup": time.perf_counter() - t0, "equilibria": 0.0, "steps": 0.0}

    def reset(self) -> None:
        """Back to rest: u = v = 0."""
        self.u = np.zeros(self.asm.n_dofs)
        self.v = np.zeros(self.asm.n_dofs)

    def prepare(self, contact) -> None:
        """Set the contact (a ContactPatch, a node id or patch node ids, as
        boundary_conditions): the consistent loads of unit forces along x, y, z and the patch
        DOFs (timed into ``seconds_setup``)."""
        t0 = time.perf_counter()
        bcs = [boundary_conditions(self.solid, self.basis, self.supports, contact,
                                   ForceLoad(tuple(e))) for e in np.eye(3)]
        self._unit = np.stack([b.f_ext for b in bcs], axis=1)  # (n_dofs, 3) N per N
        self._patch = bcs[0]
        self._t["setup"] += time.perf_counter() - t0

    def _load(self, force, displacement, components):
        """(f_ext (n_dofs,), constrained DOFs, their values) at the requested load."""
        b = self._patch
        if b is None:
            raise ParameterError("no contact prepared (call prepare(contact) first)")
        if (force is None) == (displacement is None):
            raise ParameterError("give exactly one of force= and displacement=")
        sup = b.support_dofs
        vec = np.asarray(force if force is not None else displacement, dtype=np.float64)
        if vec.shape != (3,) or not np.isfinite(vec).all():
            name = "force" if force is not None else "displacement"
            raise ParameterError(f"{name} must be a finite 3-vector, got {vec!r}")
        if force is not None:
            return self._unit @ vec, sup, np.zeros(sup.size)
        d = vec
        if components == "full":
            pd = b.contact_dofs
        elif components == "direction":
            if np.count_nonzero(d) != 1:
                raise ParameterError("components='direction' needs an axis-aligned "
                                     f"displacement, got {tuple(d)}")
            pd = b.contact_dofs[b.contact_dofs % 3 == int(np.flatnonzero(d)[0])]
        else:
            raise ParameterError(f"components must be 'full' or 'direction', got {components!r}")
        dofs = np.concatenate([sup, pd])
        values = np.concatenate([np.zeros(sup.size), d[pd % 3]])
        o = np.argsort(dofs)
        return np.zeros(self.asm.n_dofs), dofs[o], values[o]

    def _out(self, f_ext, prescribed: bool, f_int):
        """(surface displacement (n_surface, 3), contact force (3,)) of the current state."""
        U = self.u[self.basis.nodal_dofs].T[self.solid.surface_to_fem]
        c = self._patch.contact_dofs
        w = f_int[c] if prescribed else f_ext[c]
        return U, np.bincount(c % 3, weights=w, minlength=3)

    def equilibrium(self, force=None, displacement=None, components: str = "full",
                    n_steps: int = 1):
        """Quasi-static equilibrium under a new load, from the current state: ``(U, force)``.

        ``force`` (N, (3,)): total force as a uniform traction on the patch; or
        ``displacement`` (m, (3,)) of the patch nodes (``components`` as DisplacementLoad).
        The load goes linearly from the current one (the internal force of the
        current state on the free DOFs) to the new one in ``n_steps``
        increments (cut back when an increment fails). Returns the surface displacement
        (n_surface, 3) in m and the contact force (3,) in N: the applied force, or the
        reaction on the patch. Raises SolverError naming the increment.
        """
        t0 = time.perf_counter()
        f_new, dofs, values = self._load(force, displacement, components)
        free = _free_mask(self.asm.n_dofs, dofs)
        # the load the current state is in equilibrium with: its internal force on the free
        # DOFs (exact after an equilibrium, whatever the previous control was)
        f_old = np.where(free, self.asm.internal_force(self.u, self.asm.rotations(self.u)), 0.0)
        u_old = self.u[~free]

        def load_at(s):
            return f_old + s * (f_new - f_old), u_old + s * (values - u_old)

        s = np.linspace(0.0, 1.0, int(n_steps) + 1)[1:]
        path = continuation(self.asm, free, self.u, load_at, s, self.options)
        self.u, self.v = path["u"][-1], np.zeros_like(self.u)
        self._n["equilibria"] += 1
        self._n["factorisations"] += int(sum(path["factorisations"]))
        self._n["iterations"] += int(sum(path["iterations"]))
        self._t["equilibria"] += time.perf_counter() - t0
        self.last_path = path
        return self._out(f_new, displacement is not None, path["f_int"][-1])

    def step(self, dt: float, force=None, displacement=None, components: str = "full"):
        """One implicit (linearised backward-Euler) step of ``dt`` s to the given load.

        Returns ``(U, force)`` as :meth:`equilibrium`; under displacement control the force
        is the elastic reaction on the patch as the step linearises it.
        """
        t0 = time.perf_counter()
        f_new, dofs, values = self._load(force, displacement, components)
        self.u, self.v, f_int = implicit_step(self.asm, self.M, self.u, self.v, dt, f_new,
                                              dofs, values, self.rayleigh)
        self._n["steps"] += 1
        self._t["steps"] += time.perf_counter() - t0
        return self._out(f_new, displacement is not None, f_int)

    @property
    def stats(self) -> CorotationalStats:
        n, t = self._n, self._t
        return CorotationalStats(t["setup"], n["equilibria"], n["factorisations"],
                                 n["iterations"], t["equilibria"], n["steps"], t["steps"])
