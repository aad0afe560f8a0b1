"""Real-time benchmarks of the stepping cost: the fused step's scaling to 10^6 nodes, and the
fused step against the paper's dense Gaussian elimination per step (``heatsim bench --suite
scaling`` and ``--suite dense_gauss``); each writes ``results/bench/<suite>.csv`` atomically.
Set-up and timing: experiments.studies.bench_common.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import scipy.linalg as sla

from experiments.catalogue import REPO_ROOT
from experiments.studies.bench_common import (
    bench_scene,
    machine_info,
    press_force,
    step_dt,
    time_batches,
    write_csv_atomic,
)
from heatsim.realtime.fused import FusedStepper

__all__ = ["run_scaling_bench", "run_dense_gauss_bench"]


def _dense_gauss_step(model, repeats: int) -> tuple[float, float]:
    """One step of the paper's scheme: dense Gaussian elimination of the steady heat system
    on the current geometry (LU factor + solve, no reuse; the seed's O(N^3) bottleneck).
    Returns the median wall and *process* CPU time (all BLAS threads counted, so the figure
    is the single-core-equivalent cost)."""
    heat = model.heat
    f = heat.partition.free
    K = heat.operator.K.toarray()[np.ix_(f, f)]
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
            "from experiments.studies.bench_common import bench_scene;"
            "from experiments.studies.bench_scaling import _dense_gauss_step;"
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
            F = press_force(model)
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
            dt = step_dt(model)
            F = press_force(model)
            k = max(5, min(2000, int(4e6 / model.n)))
            fs.advance(F, dt, 3)  # compile / warm
            reps = 3 if (quick or N >= 640_000) else 5
            wall, cpu = time_batches(lambda fs=fs, F=F, dt=dt, k=k: fs.advance(F, dt, k), reps)
            row = dict(bench="fused", n_nodes=model.n, closure=closure, heat=heat,
                       steps_per_batch=k, wall_per_step_s=wall / k, cpu_per_step_s=cpu / k,
                       us_per_1000_nodes_cpu=cpu / k * 1e6 / (model.n / 1000),
                       steps_per_s_cpu=k / cpu, refreshes=fs.stats["refreshes"], **mach)
            # the reference path (model.step) where it is affordable
            if N <= 40_000:
                ref = bench_scene(N, closure, heat)
                kr = max(3, min(200, int(2e5 / model.n)))
                ref.step(F, dt=dt)
                _, cpu_r = time_batches(
                    lambda ref=ref, F=F, dt=dt, kr=kr: [ref.step(F, dt=dt) for _ in range(kr)],
                    3)
                row["model_step_cpu_per_step_s"] = cpu_r / kr
                row["speedup_vs_model_step"] = (cpu_r / kr) / (cpu / k)
            rows.append(row)
            del model, fs
    df = pd.DataFrame(rows)
    write_csv_atomic(df, "scaling", out_dir)
    return df
