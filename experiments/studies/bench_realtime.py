"""Real-time benchmarks: per-step scaling, the haptic loop, the active region, dense Gauss.

Each ``run_*_bench(quick)`` returns a DataFrame and writes ``results/bench/<name>.csv``
atomically (temporary file + ``os.replace``). Times are medians over repeats of batches, in
both wall time and thread CPU time (``time.thread_time``: the machine may be shared; CPU time
is the single-core cost without the time the thread waited for a core). Every row carries the
machine (CPU model, logical CPUs) and the 1-minute load average when it was measured.

Scenes: the superquadric triangle net of MODEL_SPEC §7 (``resolution_for_nodes``), supports
the bottom rings, contact the top node, the default parameters (SI), closure A or L. Meshes
above 5,000 nodes are renumbered by reverse Cuthill-McKee (a locality order for the kernels;
the model is the same up to the node numbering).
"""

from __future__ import annotations

import gc
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import scipy.linalg as sla
import scipy.sparse as sp
from scipy.sparse.csgraph import reverse_cuthill_mckee

from experiments.catalogue import REPO_ROOT
from heatsim.errors import MeshQualityWarning, StabilityError
from heatsim.geometry.mesh import SurfaceMesh
from heatsim.geometry.shapes import (
    resolution_for_nodes,
    superquadric_trimesh,
    support_bottom,
    top_node,
)
from heatsim.heat.solves import make_heat_solve
from heatsim.model import HeatAnalogyModel
from heatsim.model.parameters import ModelOptions, ModelParameters
from heatsim.realtime.active_region import ActiveRegion
from heatsim.realtime.fused import FusedStepper
from heatsim.realtime.haptic import HapticSession

__all__ = ["run_scaling_bench", "run_haptic_bench", "run_active_region_bench",
           "run_dense_gauss_bench",
           "machine_info", "bench_scene", "write_csv_atomic", "BENCH_DIR"]

BENCH_DIR = REPO_ROOT / "results" / "bench"


# ------------------------------------------------------------------------------ helpers
def machine_info() -> dict:
    """CPU model, logical CPUs and the 1-minute load average."""
    model = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    model = line.split(":", 1)[1].strip()
                    break
    except OSError:  # pragma: no cover
        pass
    try:
        load = os.getloadavg()[0]
    except OSError:  # pragma: no cover
        load = float("nan")
    return dict(cpu=model, n_cpus=os.cpu_count(), loadavg_1min=round(load, 2))


def write_csv_atomic(df: pd.DataFrame, name: str, out_dir: Path | None = None) -> Path:
    """Write ``<out_dir>/<name>.csv`` through a temporary file and ``os.replace``."""
    out = Path(out_dir or BENCH_DIR)
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{name}.csv"
    fd, tmp = tempfile.mkstemp(dir=out, prefix=f".{name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as f:
            df.to_csv(f, index=False)
        os.chmod(tmp, 0o644)  # mkstemp creates 0600
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def _rcm(mesh: SurfaceMesh) -> SurfaceMesh:
    n = mesh.n_nodes
    e = mesh.edges
    A = sp.csr_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n))
    perm = np.asarray(reverse_cuthill_mckee((A + A.T).tocsr(), symmetric_mode=True))
    inv = np.empty(n, dtype=np.int64)
    inv[perm] = np.arange(n)
    return SurfaceMesh(mesh.points[perm], inv[mesh.faces])


_MESHES: dict[int, SurfaceMesh] = {}


def bench_mesh(n_nodes: int) -> SurfaceMesh:
    """The superquadric net of about n_nodes nodes (400: the 20 x 20 paper net), cached."""
    if n_nodes not in _MESHES:
        if n_nodes <= 402:
            mesh = superquadric_trimesh()
        else:
            mesh = superquadric_trimesh(**resolution_for_nodes(n_nodes))
            if n_nodes > 5000:
                mesh = _rcm(mesh)
        _MESHES[n_nodes] = mesh
    return _MESHES[n_nodes]


def bench_scene(n_nodes: int, closure="A", heat="relaxation", heat_geometry="current",
                refresh_tol=0.05, **heat_options) -> HeatAnalogyModel:
    """Model on the bench mesh; heat on the rest geometry when ``heat_geometry="rest"``."""
    mesh = bench_mesh(n_nodes)
    sup, c = support_bottom(mesh), top_node(mesh)
    params = ModelParameters()
    ho = dict(refresh_tol=refresh_tol, **heat_options)
    opts = ModelOptions(closure=closure, heat=heat, heat_options=ho)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MeshQualityWarning)
        hs = None
        if heat_geometry == "rest":
            hs = make_heat_solve(heat, mesh, params.conductivity, params.capacity, sup,
                                 T0=params.T0, anisotropy="isotropic", geometry="rest", **ho)
        return HeatAnalogyModel(mesh, sup, c, params, opts, heat_solve=hs)


def _step_dt(model) -> float:
    """A step of the press scenes: 1 ms, or one heat sub-step for explicit heat."""
    if model.heat_kind == "explicit":
        return 0.9 * model.options.safety * model.heat.explicit_bound()
    return 1e-3


def _time_batches(fn, repeats: int) -> tuple[float, float]:
    """Median wall and thread-CPU time of fn() over repeats."""
    w, c = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.thread_time()
        fn()
        c.append(time.thread_time() - c0)
        w.append(time.perf_counter() - t0)
    return float(np.median(w)), float(np.median(c))


def _force(model, frac=0.05):
    """A small compressive force: K_H * frac * L_min along the inward normal."""
    return -model.K_H * frac * model.L_min * model.rest_normals[model.contact]


# ------------------------------------------------------------------------------ scaling
def _dense_gauss_step(model, repeats: int) -> tuple[float, float]:
    """One step of the paper's scheme: dense Gaussian elimination of the steady heat system
    on the current geometry (LU factor + solve, no reuse; the seed's O(N^3) bottleneck).
    Returns the median wall and *process* CPU time (all BLAS threads counted, so the figure
    is the single-core-equivalent cost)."""
    heat = model.heat
    f = heat._free
    K = heat._K.toarray()[np.ix_(f, f)]
    b = np.zeros(f.size)
    b[np.searchsorted(f, model.contact)] = 1.0
    w, c = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        sla.lu_solve(sla.lu_factor(K, overwrite_a=False, check_finite=False), b,
                     check_finite=False)
        c.append(time.process_time() - c0)
        w.append(time.perf_counter() - t0)
    return float(np.median(w)), float(np.median(c))


def _dense_gauss_one_thread(n_nodes: int, heat: str, repeats: int) -> tuple[float, float]:
    """`_dense_gauss_step` in a child process with BLAS limited to one thread (set before
    numpy loads; a multi-threaded BLAS on a loaded machine spins and inflates its CPU time
    ~70x at 281 unknowns). Returns (wall, CPU) seconds."""
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1",
               MKL_NUM_THREADS="1")
    code = ("import json, warnings; warnings.simplefilter('ignore');"
            "from experiments.studies.bench_realtime import bench_scene, _dense_gauss_step;"
            f"m = bench_scene({int(n_nodes)}, 'A', {heat!r});"
            f"print(json.dumps(_dense_gauss_step(m, {int(repeats)})))")
    root = REPO_ROOT
    out = subprocess.run([sys.executable, "-c", code], env=env, cwd=root, check=True,
                         capture_output=True, text=True).stdout
    w, c = json.loads(out.strip().splitlines()[-1])
    return float(w), float(c)


def run_dense_gauss_bench(quick: bool = False, out_dir: Path | None = None) -> pd.DataFrame:
    """Fused step vs the paper's dense Gaussian elimination per step at the paper's 400
    nodes and at 3,200 nodes, in one run (closure A; steady and relaxation heat), both on
    one core (BLAS in a one-thread child process). Writes results/bench/dense_gauss.csv."""
    rows = []
    mach = machine_info()
    for N in (400, 3_200):
        for heat in ("steady", "relaxation"):
            model = bench_scene(N, "A", heat)
            fs = FusedStepper(model)
            F = _force(model)
            fs.advance(F, 1e-3, 3)
            k = 5000 if N == 400 else 500

            def batch(fs=fs, F=F, k=k):
                fs.advance(F, 1e-3, k)
            w, c = [], []
            for _ in range(3 if quick else 5):
                t0, c0 = time.perf_counter(), time.process_time()
                batch()
                c.append(time.process_time() - c0)
                w.append(time.perf_counter() - t0)
            cpu, wall = float(np.median(c)) / k, float(np.median(w)) / k
            w_g, c_g = _dense_gauss_one_thread(N, heat, 3 if (quick or N > 400) else 15)
            rows.append(dict(bench="dense_gauss", n_nodes=model.n, n_free=int(model.free.sum()),
                             closure="A", heat=heat, fused_cpu_per_step_s=cpu,
                             fused_wall_per_step_s=wall, dense_gauss_cpu_per_step_s=c_g,
                             dense_gauss_wall_per_step_s=w_g,
                             ratio_cpu=c_g / cpu, ratio_wall=w_g / wall, **mach))
    df = pd.DataFrame(rows)
    write_csv_atomic(df, "dense_gauss", out_dir)
    return df


def run_scaling_bench(quick: bool = False, out_dir: Path | None = None) -> pd.DataFrame:
    """Per-step cost of the fused step vs N (relaxation / explicit x A / L, and steady up to
    40,000 nodes) and the model.step reference up to 40,000 nodes. Writes
    results/bench/scaling.csv. The dense-Gauss ratio: `run_dense_gauss_bench`."""
    sizes = [400, 10_000, 40_000] if quick else [400, 3_200, 10_000, 40_000, 160_000,
                                                  640_000, 1_000_000]
    rows = []
    mach = machine_info()
    for N in sizes:
        cases = [("A", "relaxation"), ("L", "relaxation"), ("A", "explicit"), ("L", "explicit")]
        if N <= 40_000:
            cases.append(("A", "steady"))
        for closure, heat in cases:
            model = bench_scene(N, closure, heat)
            fs = FusedStepper(model)
            dt = _step_dt(model)
            F = _force(model)
            k = max(5, min(2000, int(4e6 / model.n)))
            fs.advance(F, dt, 3)  # compile / warm
            reps = 3 if (quick or N >= 640_000) else 5
            wall, cpu = _time_batches(lambda fs=fs, F=F, dt=dt, k=k: fs.advance(F, dt, k), reps)
            row = dict(bench="fused", n_nodes=model.n, closure=closure, heat=heat,
                       steps_per_batch=k, wall_per_step_s=wall / k, cpu_per_step_s=cpu / k,
                       us_per_1000_nodes_cpu=cpu / k * 1e6 / (model.n / 1000),
                       steps_per_s_cpu=k / cpu, refreshes=fs.stats["refreshes"], **mach)
            # the reference path (model.step) where it is affordable
            if N <= 40_000:
                ref = bench_scene(N, closure, heat)
                kr = max(3, min(200, int(2e5 / model.n)))
                ref.step(F, dt=dt)
                _, cpu_r = _time_batches(
                    lambda ref=ref, F=F, dt=dt, kr=kr: [ref.step(F, dt=dt) for _ in range(kr)],
                    3)
                row["model_step_cpu_per_step_s"] = cpu_r / kr
                row["speedup_vs_model_step"] = (cpu_r / kr) / (cpu / k)
            rows.append(row)
            del model, fs
    df = pd.DataFrame(rows)
    write_csv_atomic(df, "scaling", out_dir)
    return df


# ------------------------------------------------------------------------------ haptic
def synthetic_probe_path(session: HapticSession, n_frames: int, depth_frac: float = 0.25,
                         circle_frac: float = 0.1) -> np.ndarray:
    """(n_frames, 3) probe path at 1 kHz: a raised-cosine press to depth_frac * L_min along
    the inward normal over the first 30%, a circle of radius circle_frac * L_min in the
    tangent plane (one turn) over the next 50%, then a hold."""
    m = session.model
    c = m.contact
    nrm = m.rest_normals[c]
    t1 = np.cross(nrm, [1.0, 0.0, 0.0])
    if np.linalg.norm(t1) < 1e-6:
        t1 = np.cross(nrm, [0.0, 1.0, 0.0])
    t1 /= np.linalg.norm(t1)
    t2 = np.cross(nrm, t1)
    s = np.arange(1, n_frames + 1) / n_frames
    depth = depth_frac * m.L_min * 0.5 * (1 - np.cos(np.pi * np.clip(s / 0.3, 0, 1)))
    phi = 2 * np.pi * np.clip((s - 0.3) / 0.5, 0, 1)
    rad = circle_frac * m.L_min * np.sin(np.pi * np.clip((s - 0.3) / 0.5, 0, 1))
    return (session.X_c[None] - depth[:, None] * nrm[None]
            + (rad * np.cos(phi))[:, None] * t1[None] + (rad * np.sin(phi))[:, None] * t2[None])


def run_haptic_bench(quick: bool = False, out_dir: Path | None = None) -> pd.DataFrame:
    """The haptic loop on a 40,000-node superquadric (quick: 10,000): probe path at 1 kHz,
    achieved rate and worst update. Heat on the rest geometry (no O(N) re-assembly inside an
    update) and on the current geometry (refresh_tol 0.05); relaxation with clamped weights
    plus one row with the signed ones. Writes results/bench/haptic.csv."""
    N = 10_000 if quick else 40_000
    n_frames = 300 if quick else 2000
    rows = []
    mach = machine_info()
    # relaxation with clamped weights: with the signed cotangent weights of this net (about
    # 20,000 negative at 40k nodes) Jacobi is not guaranteed to converge and diverges slowly
    # at a node far from the contact (the last row shows it; docs/PERFORMANCE.md)
    for closure, heat, geom, weights in (("A", "relaxation", "rest", "clamped"),
                                         ("L", "relaxation", "rest", "clamped"),
                                         ("A", "relaxation", "current", "clamped"),
                                         ("A", "steady", "rest", "cotan"),
                                         ("A", "relaxation", "rest", "cotan")):
        model = bench_scene(N, closure, heat, heat_geometry=geom, weights=weights)
        s = HapticSession(model, max_depth=model.L_min)
        path = synthetic_probe_path(s, n_frames)
        for p in path[:20]:  # warm (compile, caches), then start again from rest
            s.update(p)
        s = HapticSession(model, max_depth=model.L_min)
        gc_was = gc.isenabled()
        gc.disable()
        c0 = time.thread_time()
        status, message, F = "ok", "", []
        try:
            for p in path:
                F.append(s.update(p))
        except StabilityError as err:  # closure A snap-through (§4 A) is a result, not a crash
            status, message = "unstable", str(err)
        finally:
            if gc_was:
                gc.enable()
        F = np.array(F)
        cpu = time.thread_time() - c0
        summ = s.summary(skip=0)
        rows.append(dict(bench="haptic", n_nodes=model.n, closure=closure, heat=heat,
                         heat_geometry=geom, weights=weights, frames=len(F), dt_substep_s=s.dt,
                         substeps_mean=summ["substeps_mean"], median_update_s=summ["median_s"],
                         p99_update_s=summ["p99_s"], worst_update_s=summ["worst_s"],
                         rate_hz_wall=summ["rate_hz"], deadline_misses=summ["deadline_misses"],
                         cpu_median_update_s=summ["cpu_median_s"],
                         cpu_p99_update_s=summ["cpu_p99_s"],
                         cpu_worst_update_s=summ["cpu_worst_s"], rate_hz_cpu=len(F) / cpu,
                         cpu_deadline_misses=summ["cpu_deadline_misses"],
                         refreshes=s.stepper.stats["refreshes"] if s.stepper else -1,
                         max_force_N=float(np.abs(F).max()), status=status,
                         message=message, **mach))
    df = pd.DataFrame(rows)
    write_csv_atomic(df, "haptic", out_dir)
    return df


# ------------------------------------------------------------------------------ active region
def run_active_region_bench(quick: bool = False, out_dir: Path | None = None) -> pd.DataFrame:
    """Active region vs the full model on a 160,000-node superquadric (quick: 10,000) under a
    local displacement-controlled press (0.3 L_min in 150 ms, then a hold; 300 steps of 1 ms):
    speed-up, contact-force and position errors. Writes results/bench/active_region.csv."""
    N = 10_000 if quick else 160_000
    n_steps = 100 if quick else 300
    rows = []
    mach = machine_info()
    for geom in ("rest", "current"):
        for tol in (1e-4, 1e-3):
            full = bench_scene(N, "A", "relaxation", heat_geometry=geom)
            act = bench_scene(N, "A", "relaxation", heat_geometry=geom)
            fs = FusedStepper(full)
            ar = ActiveRegion(act, tol=tol)
            c = full.contact
            X = full.X[c].copy()
            nrm = full.rest_normals[c]
            dt = 1e-3
            path = X[None] - (0.3 * full.L_min * np.minimum(1.0, np.arange(1, n_steps + 1)
                                                            / (0.5 * n_steps)))[:, None] * nrm

            def press(stepper, model, k_max, path=path, X=X, dt=dt, c=c):
                out = []
                for p in path[:k_max]:
                    out.append(stepper.advance(model.K_H * (p - X), dt, target=p,
                                               target_velocity=(p - model.P[c]) / dt))
                return np.array(out)
            press(fs, full, 3)
            press(ar, act, 3)  # warm (compile)
            full.reset()
            ar.reset()
            c0, w0 = time.thread_time(), time.perf_counter()
            Ff = press(fs, full, n_steps)
            cpu_f, wall_f = time.thread_time() - c0, time.perf_counter() - w0
            c0, w0 = time.thread_time(), time.perf_counter()
            Fa = press(ar, act, n_steps)
            cpu_a, wall_a = time.thread_time() - c0, time.perf_counter() - w0
            e_F = float(np.abs(Fa - Ff).max() / np.abs(Ff).max())
            e_F_end = float(np.linalg.norm(Fa[-1] - Ff[-1]) / np.linalg.norm(Ff[-1]))
            e_P = float(np.abs(act.P - full.P).max() / np.abs(full.P - full.X).max())
            rows.append(dict(bench="active_region", n_nodes=full.n, heat_geometry=geom,
                             tol=tol, steps=n_steps, n_active_final=ar.n_active,
                             growths=ar.stats["growths"], cpu_full_s=cpu_f, cpu_active_s=cpu_a,
                             speedup_cpu=cpu_f / cpu_a, speedup_wall=wall_f / wall_a,
                             contact_force_rel_err_max=e_F, contact_force_rel_err_final=e_F_end,
                             position_rel_err=e_P, refreshes_full=fs.stats["refreshes"],
                             refreshes_active=ar.stepper.stats["refreshes"], **mach))
    df = pd.DataFrame(rows)
    write_csv_atomic(df, "active_region", out_dir)
    return df


if __name__ == "__main__":  # pragma: no cover
    q = "--quick" in sys.argv
    for fn in (run_haptic_bench, run_active_region_bench, run_scaling_bench,
               run_dense_gauss_bench):
        if len(sys.argv) > 1 and sys.argv[-1] not in ("--quick", fn.__name__):
            continue
        t = time.time()
        df = fn(quick=q)
        print(fn.__name__, f"({time.time() - t:.0f} s)")
        print(df.to_string())
