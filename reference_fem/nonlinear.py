"""Nonlinear (hyperelastic) reference solves: SVK, neo-Hookean, any registered law (docs/FEM.md §2).

:func:`solve_nonlinear` builds the basis, the boundary conditions and the vectorised
assembler of the chosen law and follows ``n_steps`` equal load steps with
:func:`reference_fem.newton.newton_path` (energy line search, cut-backs, budget). The result
is a :class:`FEMResult` whose ``model`` is ``"fem_<law name>"`` (``fem_svk``,
``fem_neo_hookean``). :func:`solve_neo_hookean` is the neo-Hookean shorthand;
``reference_fem.svk.solve_svk`` the SVK one.
"""

from __future__ import annotations

import time

import numpy as np

from reference_fem.assembler import ElasticityAssembler
from reference_fem.errors import ParameterError
from reference_fem.laws import get_law
from reference_fem.loads import boundary_conditions, vector_basis
from reference_fem.newton import DEFAULT_OPTIONS, NewtonOptions, newton_path
from reference_fem.result import FEMResult, path_fem_result, path_readouts

__all__ = ["solve_nonlinear", "solve_neo_hookean", "path_result"]


def solve_nonlinear(
    solid,
    material,
    supports,
    contact,
    load,
    order: int = 1,
    n_steps: int = 20,
    options: NewtonOptions = DEFAULT_OPTIONS,
    material_model="svk",
    load_factors=None,
) -> FEMResult:
    """Hyperelastic reference solve along ``n_steps`` equal load steps (or ``load_factors``).

    Arguments as :func:`reference_fem.linear.solve_linear`; ``material_model`` is a
    registered law name (``"svk"``, ``"neo_hookean"``, ``"linear"``), a law class or a law
    instance (:mod:`reference_fem.laws`). ``load_factors`` (increasing, in (0, 1], ending at
    1) replaces the equal steps. ``info`` of the result holds the cut-backs, sub-steps,
    minimum det F and principal-stretch range per step, the load-path stiffness and
    ``limit_point`` (first step whose stiffness fell below ``options.limit_ratio`` of the
    initial, or None). Raises SolverError naming the load step when Newton cannot go on.
    """
    t0 = time.perf_counter()
    law = get_law(material_model, material)
    if load_factors is None:
        if int(n_steps) < 1:
            raise ParameterError(f"n_steps must be >= 1, got {n_steps}")
        s = np.linspace(0.0, 1.0, int(n_steps) + 1)
    else:
        lf = np.asarray(load_factors, dtype=np.float64).ravel()
        if lf.size == 0 or np.any(np.diff(lf) <= 0) or lf[0] <= 0 or lf[-1] > 1:
            raise ParameterError(f"load_factors must increase within (0, 1], got {lf.tolist()}")
        s = np.concatenate([[0.0], lf])
    basis = vector_basis(solid, order)
    bc = boundary_conditions(solid, basis, supports, contact, load)
    asm = ElasticityAssembler(basis, law)
    path = newton_path(asm, bc, s[1:], basis, options)
    return path_result(solid, basis, bc, path, s, f"fem_{law.name}", order, options,
                       time.perf_counter() - t0)


def path_result(solid, basis, bc, path, s, model, order, options, wall) -> FEMResult:
    """FEMResult of a :func:`newton_path` run at load factors ``s`` (0 first)."""
    reads = path_readouts(solid, basis, bc, path, s)
    comp = np.asarray(path["stiffness"])
    c0 = path["initial_stiffness"]
    soft = np.flatnonzero(comp < options.limit_ratio * c0) if c0 is not None else np.zeros(0)
    info = {
        "cutbacks": path["cutbacks"],
        "substeps": path["substeps"],
        "min_detF": path["min_detF"],
        "principal_stretch": path["stretch"],
        "path_stiffness": comp,
        "relative_residual": path["residual"],
        "limit_point": int(soft[0]) + 1 if soft.size else None,
        "solver": options.solver,
        "factorisations": path["factorisations"],
        "support_reactions": np.stack([r["support_reactions"] for r in reads]),
    }
    return path_fem_result(solid, basis, path, reads, s, model=model, order=order, wall=wall,
                           info=info, solution=np.stack([np.zeros(basis.N)] + list(path["u"])),
                           solid=solid)


def solve_neo_hookean(solid, material, supports, contact, load, order: int = 1,
                      n_steps: int = 20, options: NewtonOptions = DEFAULT_OPTIONS,
                      load_factors=None) -> FEMResult:
    """Compressible neo-Hookean reference solve (model ``"fem_neo_hookean"``); see
    :func:`solve_nonlinear`."""
    return solve_nonlinear(solid, material, supports, contact, load, order, n_steps, options,
                           "neo_hookean", load_factors)
