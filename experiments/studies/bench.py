"""`heatsim bench`: cost per step of the heat-analogy model, and the paper's dense solve.

Times `HeatAnalogyModel.step` (one Eq. 20-22 step with the heat solve, force kernel, update and
motion guard) for each heat solve (steady, implicit, explicit, relaxation) x closure (A, L) on
superquadric triangle nets of about 400, 4,000, 40,000 and 160,000 nodes, and the seed's
"refined Gaussian elimination" (docs/MODEL.md §0, §8.5): a dense `numpy.linalg.solve` of the
free-node heat system assembled on the current geometry every step (``heat_solve =
dense_gauss``) at 400, 1,600 and 3,200 nodes. Medians over repeats; the table is printed and
written atomically to ``<out>/heatsim.csv``. Timings are wall-clock on whatever machine runs it.
"""

from __future__ import annotations

import os
import platform
import statistics
import time
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

from experiments.atomic import atomic_write_csv
from heatsim.errors import MeshQualityWarning
from heatsim.geometry.shapes import (
    resolution_for_nodes,
    superquadric_trimesh,
    support_bottom,
    top_node,
)
from heatsim.heat.operators import heat_operator
from heatsim.model import HeatAnalogyModel
from heatsim.model.parameters import ModelOptions, ModelParameters

__all__ = ["run_bench", "fit_exponent", "DenseGaussHeatSolve"]

HEAT_SOLVES = ("steady", "implicit", "explicit", "relaxation")
CLOSURES = ("A", "L")
SIZES = (400, 4_000, 40_000, 160_000)
DENSE_SIZES = (400, 1_600, 3_200)
PARAMS = ModelParameters(mass=1e-3, damping=0.5, conductivity=0.4)
#: load as a fraction of Lbar K_H: the contact displacement S_H = 0.02 Lbar stays inside the
#: heat solves' 0.05 Lbar refresh tolerance, so closure A times the factorisation-reuse path;
#: L drifts and pays its refreshes (re-assembly + re-factorisation), which its rows show.
LOAD_FRACTION = 0.02
HEAT_OPTIONS = {"weights": "clamped"}
EXPLICIT_MAX_NODES = {True: 500, False: 5_000}  # quick, full


class DenseGaussHeatSolve:
    """The seed's heat solve (docs/MODEL.md §8.5): steady Eq. 11 on the current geometry, assembled
    and solved densely by Gaussian elimination (`numpy.linalg.solve`) at every step.

    Implements the HeatSolve protocol (reset, advance(P, q, dt), T, stats, explicit_bound).
    """

    def __init__(self, mesh, conductivity, supports, T0=0.0):
        self.mesh, self.k, self.T0 = mesh, conductivity, float(T0)
        free = np.ones(mesh.n_nodes, bool)
        free[np.asarray(supports)] = False
        self.free = np.flatnonzero(free)
        self.T = np.full(mesh.n_nodes, self.T0)
        self.stats = {"steps": 0, "dense_solves": 0}

    def reset(self, T=None):
        self.T = np.full(self.mesh.n_nodes, self.T0) if T is None else np.array(T, float)

    def advance(self, P, q, dt=None):
        op = heat_operator(self.mesh, P, self.k, "isotropic", "clamped")
        f = self.free
        K = op.K[f][:, f].toarray()
        theta = np.linalg.solve(K, q[f] * op.area[f])
        self.T[:] = self.T0
        self.T[f] += theta
        self.stats["steps"] += 1
        self.stats["dense_solves"] += 1
        return self.T

    def explicit_bound(self, P=None):
        return np.inf


def single_thread_blas() -> bool:
    """Pin the OpenBLAS libraries bundled with numpy and scipy to one thread (the "one core"
    targets; threaded BLAS on a shared machine is erratic). True if any library was pinned."""
    import ctypes
    import glob

    import scipy

    done = False
    for pkg in (np, scipy):
        libdir = Path(pkg.__file__).parent.parent / f"{pkg.__name__}.libs"
        for lib in glob.glob(str(libdir / "*openblas*")):
            try:
                cdll = ctypes.CDLL(lib)
            except OSError:
                continue
            for sym in ("scipy_openblas_set_num_threads64_", "scipy_openblas_set_num_threads",
                        "openblas_set_num_threads64_", "openblas_set_num_threads"):
                fn = getattr(cdll, sym, None)
                if fn is not None:
                    fn(1)
                    done = True
                    break
    return done


def _mesh(n_nodes):
    return superquadric_trimesh(**resolution_for_nodes(n_nodes))


def _time_steps(model, n_steps, repeats, force):
    """Median seconds per `model.step` over `repeats` consecutive windows of n_steps, after a
    warm-up (JIT, first factorisation, the first transient). A run that trips a guard (the
    literal closure drifts until faces invert) is reset and the window repeated."""
    from heatsim.errors import StabilityError

    F = np.array([0.0, 0.0, -force])
    dt = model.time_step_bound(force)[0]
    model.reset()
    for _ in range(min(20, max(n_steps, 2))):
        model.step(force=F, dt=dt)
    times, cpu = [], []
    tries = trips = 0
    while len(times) < repeats and tries < 3 * repeats:
        tries += 1
        done = 0
        t0, c0 = time.perf_counter(), time.process_time()
        try:
            for _ in range(n_steps):
                model.step(force=F, dt=dt)
                done += 1
        except StabilityError:  # L drifts until faces invert: keep the steps done, restart
            trips += 1
            model.reset()
        if done:
            times.append((time.perf_counter() - t0) / done)
            cpu.append((time.process_time() - c0) / done)
    return statistics.median(times), statistics.median(cpu), dt, trips


def _steps_for(n_nodes, quick):
    budget = 0.3 if quick else 2.0  # seconds of stepping per configuration and repeat
    est = 40e-6 + 1.5e-6 * n_nodes  # rough cost model, only to pick a step count
    return int(np.clip(budget / est, 5, 3000))


def fit_exponent(df: pd.DataFrame, n_min=4_000) -> pd.DataFrame:
    """Log-log slope of the cost per step against n_nodes for n_nodes >= n_min, per
    (heat_solve, closure): wall clock and CPU time."""
    rows = []
    d = df[(df.n_nodes >= 0.9 * n_min) & df.seconds_per_step.notna()]
    for (h, c), g in d.groupby(["heat_solve", "closure"]):
        if g.n_nodes.nunique() >= 2:
            p = np.polyfit(np.log(g.n_nodes), np.log(g.seconds_per_step), 1)
            q = np.polyfit(np.log(g.n_nodes), np.log(g.cpu_seconds_per_step), 1)
            rows.append({"heat_solve": h, "closure": c, "exponent_wall": p[0],
                         "exponent_cpu": q[0],
                         "n_range": f"{g.n_nodes.min()}-{g.n_nodes.max()}"})
    return pd.DataFrame(rows)


def run_bench(quick: bool = False, out: Path | str = Path("results/bench"),
              progress: bool = True) -> pd.DataFrame:
    """Run the benchmark; print the table; write ``<out>/heatsim.csv``; return the table.

    quick: sizes 400 and 4,000 only (dense_gauss at 400 and 1,600), short timings (< 1 min).
    """
    out = Path(out)
    blas_pinned = single_thread_blas()
    sizes = SIZES[:2] if quick else SIZES
    dense_sizes = DENSE_SIZES[:2] if quick else DENSE_SIZES
    heat_solves = HEAT_SOLVES
    repeats = 3 if quick else 5
    rows = []
    machine = f"{platform.machine()} {os.cpu_count()} cpu"

    def record(heat, closure, mesh, model, n_steps, note=""):
        reps = repeats if mesh.n_nodes < 20_000 else 3
        if closure == "L" and mesh.n_nodes >= 20_000:  # refreshes: a re-factorisation per step
            reps, n_steps = 1, 3
        if heat == "explicit" and mesh.n_nodes > 1_000:  # ~N heat sub-steps per step
            reps, n_steps = 1, 2
        force = LOAD_FRACTION * model.L_bar * model.K_H
        sps, cps, dt, trips = _time_steps(model, n_steps, reps, force)
        stats = dict(getattr(model.heat, "stats", {}) or {})
        rows.append({"heat_solve": heat, "closure": closure,
                     "mesh": f"superquadric_trimesh(level={mesh_level(mesh)})",
                     "n_nodes": mesh.n_nodes, "n_edges": mesh.n_edges, "steps": n_steps,
                     "repeats": reps, "seconds_per_step": sps,
                     "ns_per_node": 1e9 * sps / mesh.n_nodes, "steps_per_second": 1.0 / sps,
                     "cpu_seconds_per_step": cps,
                     "force": force, "dt": dt, "backend": model.options.backend, "machine": machine,
                     "blas_threads": 1 if blas_pinned else "default", "guard_trips": trips,
                     "factorisations": stats.get("factorisations", np.nan),
                     "note": note})
        if progress:
            r = rows[-1]
            print(f"  {heat:>10s} {closure} N={r['n_nodes']:>7d}  {1e6 * sps:10.1f} us/step  "
                  f"{r['ns_per_node']:8.1f} ns/node  (cpu {1e6 * cps:10.1f} us/step)", flush=True)

    meshes = {}

    def mesh_level(mesh):
        return meshes.get(mesh.n_nodes, ("?",))[0]

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MeshQualityWarning)
        for N in sorted(set(sizes) | set(dense_sizes)):
            res = resolution_for_nodes(N)
            mesh = _mesh(N)
            meshes[mesh.n_nodes] = (res["level"],)
            sup, c = support_bottom(mesh), top_node(mesh)
            n_steps = _steps_for(mesh.n_nodes, quick)
            in_sizes = N in sizes
            for heat in heat_solves if in_sizes else ("steady",):
                for closure in CLOSURES if in_sizes else ("A",):
                    opts = ModelOptions(closure=closure, heat=heat,
                                        heat_options=HEAT_OPTIONS)
                    model = HeatAnalogyModel(mesh, sup, c, PARAMS, opts)
                    ns = n_steps
                    if heat == "explicit":
                        if mesh.n_nodes > EXPLICIT_MAX_NODES[quick]:
                            rows.append({"heat_solve": heat, "closure": closure,
                                         "mesh": f"superquadric_trimesh(level={res['level']})",
                                         "n_nodes": mesh.n_nodes, "n_edges": mesh.n_edges,
                                         "seconds_per_step": np.nan, "ns_per_node": np.nan,
                                         "note": "not run: explicit heat sub-steps ~ N, so the "
                                                 "cost per mechanical step ~ N^2"})
                            continue
                        ns = max(3, n_steps // 10)  # sub-stepped heat: cap the work
                    record(heat, closure, mesh, model, ns)
            if N in dense_sizes:
                hs = DenseGaussHeatSolve(mesh, PARAMS.conductivity, sup)
                model = HeatAnalogyModel(mesh, sup, c, PARAMS,
                                         ModelOptions(closure="A", heat_options=HEAT_OPTIONS),
                                         heat_solve=hs)
                record("dense_gauss", "A", mesh, model,
                       max(3, min(n_steps, int((0.3 if quick else 2.0) / (1e-9 * N**2.5
                                                                             + 1e-4)))),
                       note="numpy.linalg.solve of the dense free-node system every step")
    df = pd.DataFrame(rows)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_csv(out / "heatsim.csv", df)
    if progress:
        with pd.option_context("display.width", 200, "display.max_columns", 30):
            print(df[["heat_solve", "closure", "mesh", "n_nodes", "seconds_per_step",
                      "ns_per_node", "steps_per_second", "cpu_seconds_per_step"]]
                  .to_string(index=False))
        fit = fit_exponent(df)
        if len(fit):
            print("\nfitted exponent of seconds_per_step ~ N^p (N >= 4,000):")
            print(fit.to_string(index=False))
        for N in dense_sizes:
            d = df[(df.heat_solve == "dense_gauss") & (abs(df.n_nodes - N) < 0.2 * N)]
            s = df[(df.heat_solve == "steady") & (df.closure == "A")
                   & (abs(df.n_nodes - N) < 0.2 * N)]
            if len(d) and len(s):
                print(f"dense_gauss / steady (A) at N={int(d.n_nodes.iloc[0])}: "
                      f"{d.seconds_per_step.iloc[0] / s.seconds_per_step.iloc[0]:.1f}x")
        print(f"wrote {out / 'heatsim.csv'}")
    return df
