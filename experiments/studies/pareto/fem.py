"""An FEM configuration measured in the speed-against-error study (``study.model``).

Every configuration solves the problem of its scene (experiments.run.references.fem_problem:
the solid of ``references.*``, the contact patch, force or displacement control at the
patch) and reports, besides the errors:

- ``time_precompute`` (s): what is paid once before the first update;
- ``memory_bytes``: what the model keeps between updates for them (bytes);
- ``time_update`` (s): one new equilibrium at the final load, from rest;
- ``time_step`` (s): one step of interactive use;
- ``time_curve`` (s): the load curve through the reference's levels.

Per ``study.model`` (precompute; update; step):

- fem_linear: none; assembly, factorisation, solve (median of ``study.repeats``); = update;
- fem_linear_prefactored: assembly and SuperLU factorisation of K_FF; one back-substitution
  (median of 20); = update;
- condensed_linear: CondensedLinear's assembly, factorisation and the patch's compliance
  columns, folded for the case's load distribution into three columns
  (experiments.studies.pareto.fem_models.Condensed.fuse); the fused update U = H v (median
  of 200; the general per-DOF update is ``time_update_general``); = update;
- fem_corotational: element stiffnesses, pattern, mass, contact loads; the quasi-static
  equilibrium from rest (tangent "auto"); one implicit dynamic step (dt = ``study.fem_dt``);
- fem_svk, fem_neo_hookean: none; the whole load path (``references.svk_steps`` steps);
  one load step (median).

Memory: the LU factor (values and indices of L and U, SuperLU) for fem_linear_prefactored;
the fused operator H for condensed_linear (the compliance columns and the factor, kept to
prepare new contacts, are ``memory_precompute_bytes``); for fem_corotational the numpy arrays
of its set-up (tracemalloc: element stiffnesses, pattern, mass, bases); it keeps no factor
between updates but builds one the size of fem_linear_prefactored's at each factorisation;
none for the from-scratch and nonlinear solves.

The linear models answer linearly: the response at the reference's levels is the final one
scaled. The co-rotational curve is a staircase of equilibria (each level from the previous
state) when ``study.fem_curve`` is true, else not measured (NaN).
"""

from __future__ import annotations

import time
import tracemalloc
import warnings

import numpy as np

from experiments.studies.pareto.fem_models import Condensed, PrefactoredLinear

__all__ = ["FEM_MODELS", "fem_run"]

#: the FEM values of ``study.model``
FEM_MODELS = ("fem_linear", "fem_linear_prefactored", "condensed_linear", "fem_corotational",
              "fem_svk", "fem_neo_hookean")


def _median_time(fn, n: int) -> float:
    walls = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        walls.append(time.perf_counter() - t0)
    return float(np.median(walls))


def _control(problem):
    from experiments.run.peers import load_vector

    return load_vector(problem.load)


def _linear_response(final: float, levels, peak: float) -> np.ndarray:
    return final * np.asarray(levels, float) / peak


def _prefactored(problem, repeats):
    """(U, contact force, time precompute, time update, LU bytes) of linear FEM
    prefactored."""
    model = PrefactoredLinear()
    t0 = time.perf_counter()
    model.setup(problem)
    t_pre = time.perf_counter() - t0
    U = model.update(problem)
    return U, model.force, t_pre, _median_time(model.solve, max(repeats, 20)), \
        model.memory_bytes


def _condensed(problem, repeats):
    """Condensed linear FEM at the final load: (U, contact force, time precompute, time of
    the fused update, time of the general update, bytes for updates, bytes kept)."""
    model = Condensed()
    t0 = time.perf_counter()
    model.setup(problem)
    model.fuse(problem)
    t_pre = time.perf_counter() - t0
    n = max(repeats, 200)
    t_general = _median_time(lambda: model.update(problem), n)
    U = model.fused_update()
    t_up = _median_time(model.fused_update, n)
    st = model.model.stats
    return (U, model.force, t_pre, t_up, t_general, model.memory_bytes,
            st.bytes_factor + st.bytes_columns)


def _corotational(scene, problem, levels, peak):
    """The co-rotational model: its update, step, curve, cost."""
    from reference_fem.corotational_model import Corotational
    from reference_fem.corotational_solve import CorotationalOptions
    control, vec, comps = _control(problem)
    unit = vec / peak
    opts = CorotationalOptions(tangent="auto")
    tracemalloc.start()
    try:
        a0 = tracemalloc.get_traced_memory()[0]
        t0 = time.perf_counter()
        cr = Corotational(problem.solid, problem.material, problem.supports, problem.order,
                          density=scene["material.density"], options=opts,
                          rayleigh=(scene["study.fem_rayleigh"][0],
                                    scene["study.fem_rayleigh"][1]))
        cr.prepare(problem.patch)
        t_pre = time.perf_counter() - t0
        a1 = tracemalloc.get_traced_memory()[0]
    finally:
        tracemalloc.stop()

    def load(x):
        return ({"force": unit * x} if control == "force"
                else {"displacement": unit * x, "components": comps})

    t0 = time.perf_counter()
    U, f = cr.equilibrium(**load(peak))
    t_up = time.perf_counter() - t0
    st = cr.stats
    resp = np.full(len(levels), np.nan)
    t_curve = np.nan
    if scene["study.fem_curve"]:
        cr.reset()
        t0 = time.perf_counter()
        for k, x in enumerate(levels):
            Uk, fk = cr.equilibrium(**load(float(x)))
            resp[k] = _response(control, Uk, fk, problem, unit)
        t_curve = time.perf_counter() - t0
    resp[-1] = _response(control, U, f, problem, unit)
    cr.reset()
    t0 = time.perf_counter()
    cr.step(scene["study.fem_dt"], **load(peak))
    t_step = time.perf_counter() - t0
    return {"U": U, "response": resp, "time_update": t_up, "time_step": t_step,
            "time_curve": t_curve, "time_precompute": t_pre,
            "memory_bytes": int(a1 - a0), "factorisations": st.factorisations,
            "iterations": st.iterations}


def _response(control, U, f, problem, unit) -> float:
    """Contact displacement (force control) or force (displacement control) along the load."""
    d = unit / np.linalg.norm(unit)
    if control == "force":
        return float(U[problem.patch.node] @ d)
    return float(f @ d)


def _path_response(res, levels, control) -> np.ndarray:
    """The response of a load-path result at the levels (interpolated on its path)."""
    f, d = np.abs(np.asarray(res.force)), np.abs(np.asarray(res.displacement))
    if control == "force":
        return np.sign(res.displacement[-1]) * np.interp(levels, f, d)
    return np.sign(res.force[-1]) * np.interp(levels, d, f)


def fem_run(scene, levels, at_eval) -> dict:
    """Measure the FEM configuration ``study.model`` of ``scene`` at the reference's
    ``levels`` (N or m): the response at the levels, the final surface field ``U`` (read by
    ``at_eval(fem surface, U)`` at the evaluation points), times, memory."""
    from experiments.run.build import build_contact, build_mesh
    from experiments.run.references import fem_problem, solve

    kind = scene["study.model"]
    repeats = scene["study.repeats"]
    mesh = build_mesh(scene)
    problem = fem_problem(scene, mesh, build_contact(scene, mesh))
    control, vec, _ = _control(problem)
    peak = float(np.linalg.norm(vec))
    out = {"status": "ok", "message": "", "equilibrium": True, "n_steps": 1, "dt": np.nan,
           "time_precompute": 0.0, "memory_bytes": np.nan, "memory_precompute_bytes": np.nan,
           "time_mesh": problem.mesh_time, "factorisations": np.nan}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if kind in ("fem_svk", "fem_neo_hookean"):
            res = solve(problem, kind[4:])
            resp = _path_response(res, levels, control)
            out.update(time_update=float(res.wall_time), time_curve=float(res.wall_time),
                       time_step=float(np.median(res.step_wall_times)),
                       n_steps=int(len(res.step_wall_times)))
            U = res.surface_displacement[-1]
        elif kind == "fem_corotational":
            r = _corotational(scene, problem, levels, peak)
            U, resp = r.pop("U"), r.pop("response")
            out.update(r)
        elif kind == "condensed_linear":
            U, f, t_pre, t_up, t_gen, b_up, b_all = _condensed(problem, repeats)
            final = _response(control, U, f, problem, vec / peak)
            resp = _linear_response(final, levels, peak)
            out.update(time_precompute=t_pre, time_update=t_up, time_step=t_up,
                       time_curve=t_up * len(levels), time_update_general=t_gen,
                       memory_bytes=b_up, memory_precompute_bytes=b_all)
        elif kind == "fem_linear_prefactored":
            U, f, t_pre, t_up, b = _prefactored(problem, repeats)
            final = _response(control, U, f, problem, vec / peak)
            resp = _linear_response(final, levels, peak)
            out.update(time_precompute=t_pre, time_update=t_up, time_step=t_up,
                       time_curve=t_up * len(levels), memory_bytes=b,
                       memory_precompute_bytes=b)
        elif kind == "fem_linear":
            walls = []
            for _ in range(repeats):
                res = solve(problem, "linear", cache=False)
                walls.append(res.wall_time)
            final = float(res.displacement[-1] if control == "force" else res.force[-1])
            resp = _linear_response(final, levels, peak)
            U = res.surface_displacement[-1]
            t = float(np.median(walls))
            out.update(time_update=t, time_step=t, time_curve=t)
        else:
            raise ValueError(f"study.model {kind!r} is not an FEM model {FEM_MODELS}")
    out["U"] = at_eval(mesh, np.asarray(U)[: mesh.n_nodes])  # the net's nodes come first
    out["response"] = np.asarray(resp, float)
    m = problem.solid.mesh  # FEM nodes: vertices, and for P2 the edges
    out["n_nodes"] = int(m.p.shape[1] + (m.edges.shape[1] if problem.order == 2 else 0))
    return out
