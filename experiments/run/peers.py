"""The peers a practitioner would pick instead of the FEM references, solved as references of
a scene (docs/FEM.md "Peers a practitioner would pick instead").

``references.models`` entries and their curves.csv models:

- ``"condensed_linear"`` -> ``condensed_linear``: :class:`reference_fem.CondensedLinear`, the
  precomputed surface compliance of the P1/P2 linear stiffness (Bro-Nielsen & Cotin 1996).
  One factorisation, the compliance columns of the contact patch, one update at the peak
  load: the exact linear-FEM equilibrium (force control: the uniform traction of
  :class:`reference_fem.ForceLoad`; displacement control: the patch prescribed as
  :class:`reference_fem.DisplacementLoad`). The load path is linear, ``n_steps = 1``.
- ``"corotational"`` -> ``fem_corotational``: :func:`reference_fem.solve_corotational`, the
  quasi-static co-rotational solve along ``references.corotational_steps`` equal load
  steps, tangent ``"auto"`` (the factorised tangent is kept while the residual falls by 4x
  per iteration; the equilibrium is the same to the solver's rtol 1e-8 with any tangent).

Both return a :class:`reference_fem.FEMResult` like the other references (cached by
experiments.run.fem_cache). ``info`` carries the cost: for the condensed peer
``seconds_precompute`` and ``bytes_precompute`` (assembly + factorisation + columns; the LU
factor and the columns), for the co-rotational peer its ``factorisations``.
"""

from __future__ import annotations

import time

import numpy as np

__all__ = ["PEER_KINDS", "CURVE_NAMES", "reference_name", "solve_peer", "solve_condensed",
           "solve_corotational_reference", "load_vector"]

#: ``references.models`` entries solved here
PEER_KINDS = ("condensed_linear", "corotational")
#: reference kind -> its curves.csv model (every other kind ``k``: ``fem_<k>``)
CURVE_NAMES = {"condensed_linear": "condensed_linear", "corotational": "fem_corotational"}


def reference_name(kind: str) -> str:
    """The curves.csv model (and the ``metric.<name>.*`` prefix) of reference ``kind``."""
    return CURVE_NAMES.get(kind, f"fem_{kind}")


def load_vector(load) -> tuple[str, np.ndarray, str]:
    """(control "force" | "displacement", the load vector (3,) in N or m, components)."""
    if hasattr(load, "force"):
        return "force", np.asarray(load.force, float), "full"
    return "displacement", np.asarray(load.displacement, float), load.components


def solve_condensed(problem):
    """Condensed linear FEM at the peak load of ``problem`` (FEMResult ``condensed_linear``).

    The contact force is the applied force (force control) or the patch reaction
    (displacement control); the support reaction is its opposite (linear equilibrium with
    dead loads only; the compliance has no support rows)."""
    from reference_fem.condensed import CondensedLinear
    from reference_fem.result import FEMResult

    t0 = time.perf_counter()
    model = CondensedLinear(problem.solid, problem.material, problem.supports, problem.order)
    model.prepare(problem.patch)
    control, vec, comps = load_vector(problem.load)
    d = vec / np.linalg.norm(vec)
    t1 = time.perf_counter()
    if control == "force":
        U, f = model.update(force=vec)
    else:
        U, f = model.update(displacement=vec, components=comps)
    t_update = time.perf_counter() - t1
    st = model.stats
    s = np.array([0.0, 1.0])
    c = problem.patch.node
    info = {"seconds_precompute": st.seconds_precompute, "seconds_assembly": st.seconds_assembly,
            "seconds_factorisation": st.seconds_factorisation,
            "seconds_columns": st.seconds_columns, "seconds_update": t_update,
            "bytes_factor": st.bytes_factor, "bytes_columns": st.bytes_columns,
            "bytes_precompute": st.bytes_factor + st.bytes_columns,
            "n_columns": st.n_columns, "control": control, "solver": "direct"}
    wall = time.perf_counter() - t0
    return FEMResult(
        force=s * float(f @ d), displacement=s * float(U[c] @ d),
        surface_displacement=s[:, None, None] * U[None], newton_iterations=np.ones(1, np.int64),
        wall_time=wall, model="condensed_linear", load_factors=s,
        contact_reaction=s[:, None] * f[None], support_reaction=-s[:, None] * f[None],
        step_wall_times=np.array([wall]), order=problem.order, n_dofs=int(model.basis.N),
        n_tets=problem.solid.n_tets, info=info)


def solve_corotational_reference(problem):
    """The quasi-static co-rotational solve of ``problem`` (FEMResult ``fem_corotational``)."""
    from reference_fem.corotational_solve import CorotationalOptions, solve_corotational

    return solve_corotational(problem.solid, problem.material, problem.supports, problem.patch,
                              problem.load, order=problem.order,
                              n_steps=problem.corotational_steps,
                              options=CorotationalOptions(tangent="auto"))


def solve_peer(problem, kind: str):
    """Solve ``problem`` by the peer ``kind`` (one of :data:`PEER_KINDS`)."""
    if kind == "condensed_linear":
        return solve_condensed(problem)
    if kind == "corotational":
        return solve_corotational_reference(problem)
    raise ValueError(f"peer kind must be one of {PEER_KINDS}, got {kind!r}")
