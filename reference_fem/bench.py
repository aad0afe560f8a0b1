"""FEM benchmark: linear solve and one SVK Newton iteration on superquadric meshes.

:func:`run_fem_bench` times, for P1 and P2 on the default superquadric (docs/MODEL.md §7) at two
sizes, the linear stiffness assembly, the constrained linear solve, and one SVK Newton
iteration (F and S, residual, tangent, factorisation and solve) at a loaded state; each is
the median of several repeats (wall clock, ``time.perf_counter``). The full benchmark also
times a 20-step SVK load curve on the reference discretisation (:data:`REFERENCE`).
A benchmark, not a test: numbers depend on the machine and its load.
"""

from __future__ import annotations

import time

import numpy as np
import pandas as pd

from reference_fem.assembler import ElasticityAssembler
from reference_fem.convergence import REFERENCE
from reference_fem.linear import AUTO_DIRECT_MAX_DOFS, linear_stiffness, solve_constrained
from reference_fem.loads import ForceLoad, boundary_conditions, vector_basis
from reference_fem.materials import Material
from reference_fem.newton import TangentSystem
from reference_fem.solid import radial_solid
from reference_fem.svk import solve_svk

__all__ = ["run_fem_bench", "BENCH_FORCE", "BENCH_MATERIAL"]

#: Load and material of the benchmark: 0.1 N down on the top pole patch, soft tissue.
BENCH_FORCE = 0.1
BENCH_MATERIAL = Material(5.0e3, 0.45)


def _median_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def _case(level: int, n_layers: int, order: int, repeats: int) -> dict:
    from heatsim.geometry.shapes import superquadric_trimesh, support_bottom, top_node

    s = superquadric_trimesh(level=level)
    solid = radial_solid(s, n_layers=n_layers)
    basis = vector_basis(solid, order)
    bc = boundary_conditions(solid, basis, support_bottom(s), top_node(s),
                             ForceLoad((0.0, 0.0, -BENCH_FORCE)))
    free = np.ones(basis.N, dtype=bool)
    free[bc.dofs] = False
    K = linear_stiffness(basis, BENCH_MATERIAL)
    u, info = solve_constrained(K, bc.f_ext, bc.dofs, bc.values, "auto", basis)
    t_asm = _median_time(lambda: linear_stiffness(basis, BENCH_MATERIAL), repeats)
    t_solve = _median_time(
        lambda: solve_constrained(K, bc.f_ext, bc.dofs, bc.values, "auto", basis), repeats
    )
    t0 = time.perf_counter()
    asm = ElasticityAssembler(basis, BENCH_MATERIAL)
    t_setup = time.perf_counter() - t0

    def newton_iteration():
        kin = asm.kinematics(u)
        R = asm.internal_force(kin) - bc.f_ext
        lin = TangentSystem(asm.tangent(kin), free, "auto", basis)
        return lin.solve(-R[free])

    t_newton = _median_time(newton_iteration, repeats)
    return {
        "model": f"superquadric_L{level}", "order": order, "level": level,
        "n_layers": n_layers, "n_surface": s.n_nodes, "n_tets": solid.n_tets,
        "n_dofs": int(basis.N), "solver": info["solver"],
        "seconds_linear_assembly": t_asm, "seconds_linear_solve": t_solve,
        "seconds_svk_setup": t_setup, "seconds_newton_iteration": t_newton,
        "repeats": repeats,
    }


def run_fem_bench(quick: bool) -> pd.DataFrame:
    """Benchmark table, one row per (mesh, order); see the module docstring.

    ``quick=True``: the level-0 superquadric (402 surface nodes) with 2 layers (3200 tets),
    P1 and P2, 3 repeats, no load curve. ``quick=False`` adds 3 layers (5600 tets, P1 and P2)
    and the level-1 surface (1602 nodes, 12800 tets, P1), 5 repeats, and the 20-step SVK
    load curve on the reference discretisation (column ``seconds_svk_20_steps``).
    Columns: model, order, level, n_layers, n_surface, n_tets, n_dofs, solver,
    seconds_linear_assembly, seconds_linear_solve, seconds_svk_setup,
    seconds_newton_iteration, repeats, seconds_svk_20_steps, newton_iterations_20_steps.
    """
    cases = [(0, 2, 1), (0, 2, 2)]
    if not quick:
        cases += [(0, 3, 1), (0, 3, 2), (1, 2, 1)]
    repeats = 3 if quick else 5
    rows = [_case(level, layers, order, repeats) for level, layers, order in cases]
    df = pd.DataFrame(rows)
    df["seconds_svk_20_steps"] = np.nan
    df["newton_iterations_20_steps"] = np.nan
    if not quick:
        from heatsim.geometry.shapes import superquadric_trimesh, support_bottom, top_node

        s = superquadric_trimesh(level=0)
        solid = radial_solid(s, n_layers=REFERENCE["n_layers"], grading=REFERENCE["grading"])
        r = solve_svk(solid, BENCH_MATERIAL, support_bottom(s), top_node(s),
                      ForceLoad((0.0, 0.0, -BENCH_FORCE)), order=REFERENCE["order"], n_steps=20)
        ref = {"model": "superquadric_L0_reference", "order": REFERENCE["order"], "level": 0,
               "n_layers": REFERENCE["n_layers"], "n_surface": s.n_nodes, "n_tets": solid.n_tets,
               "n_dofs": r.n_dofs,
               "solver": "direct" if r.n_dofs <= AUTO_DIRECT_MAX_DOFS else "amg",
               "seconds_svk_20_steps": r.wall_time,
               "newton_iterations_20_steps": int(r.newton_iterations.sum()), "repeats": 1}
        df = pd.concat([df, pd.DataFrame([ref])], ignore_index=True)
    return df
