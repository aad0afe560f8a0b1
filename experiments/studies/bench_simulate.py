"""The simulate benchmark: the per-step cost of the path a user calls, ``model.simulate``,
against the fused kernel it batches (``heatsim bench --suite simulate``; writes
``results/bench/simulate.csv`` atomically).

For each mesh size (about 400, 4,000 and 40,000 nodes: the bench meshes of
experiments.studies.bench_common), closure x heat solve and thread count (1, 2):

* ``path = "simulate"``: ``model.simulate(StepHold(F, hold))`` with the default options
  (automatic dt with its rechecks, guards, equilibrium checks, ``record_every = 1``): the
  loop's wall time per step (``Trajectory.wall_time_per_step``) and its thread CPU time per
  step (the whole call, setup included);
* ``path = "fused"``: ``FusedStepper.advance(F, dt, k)`` on a fresh model of the same scene
  with the same dt and step count, k steps per call (the kernel's own cost).

``ratio_to_fused`` is simulate / fused (wall) on the same row key; the issue's target is
1.3 or less. ``threads = 2`` sets the fused stepper's threads (the parallel phases run from
``PARALLEL_MIN_NODES`` nodes on; below, the serial ones, ``parallel = False``). Medians over
repeats; every row carries the machine and the 1-minute load average when it was measured.
"""

from __future__ import annotations

import time
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

from experiments.studies.bench_common import bench_scene, machine_info, write_csv_atomic
from heatsim._compiled._jit import MAX_THREADS
from heatsim.errors import DriftWarning
from heatsim.model.protocols import StepHold
from heatsim.realtime.fused import FusedStepper

__all__ = ["run_simulate_bench", "SIMULATE_SIZES", "SIMULATE_CASES"]

SIMULATE_SIZES = (400, 4_000, 40_000)
#: (closure, heat solve) pairs timed at every size
SIMULATE_CASES = (("A", "relaxation"), ("A", "steady"), ("L", "relaxation"))
#: steps of one timed run by mesh size (about 0.1-0.3 s of stepping each)
_STEPS = {400: 4000, 4_000: 800, 40_000: 150}


def _load(model) -> float:
    """A press of 0.05 L_min through the punch stiffness: |F| = 0.05 K_H L_min (N)."""
    return 0.05 * model.K_H * model.L_min


def _simulate_run(N, closure, heat, threads, n_steps):
    """(trajectory, thread CPU seconds of the call) for one simulate run of about n_steps."""
    model = bench_scene(N, closure, heat)
    model.stepper.threads = threads
    F = _load(model)
    dt = model.time_step_bound(F)[0]
    prot = StepHold(F, hold=n_steps * dt * 0.999, direction=-model.rest_normals[model.contact])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DriftWarning)
        c0 = time.thread_time()
        tr = model.simulate(prot)
        cpu = time.thread_time() - c0
    return tr, cpu, model


def run_simulate_bench(quick: bool = False, out_dir: Path | None = None, sizes=None,
                       threads=None, cases=None, repeats: int | None = None) -> pd.DataFrame:
    """Per-step cost of ``model.simulate`` and of the fused kernel (module docstring).
    quick: 400 and 4,000 nodes, closure A with relaxation heat, 3 repeats. Writes
    results/bench/simulate.csv (or ``out_dir``/simulate.csv)."""
    sizes = sizes or (SIMULATE_SIZES[:2] if quick else SIMULATE_SIZES)
    threads = threads or tuple(t for t in (1, 2) if t <= MAX_THREADS)
    cases = cases or (SIMULATE_CASES[:1] if quick else SIMULATE_CASES)
    repeats = repeats or (3 if quick else 5)
    rows = []
    for N in sizes:
        n_steps = _STEPS.get(N, max(20, int(1.6e6 / N)))
        if quick:
            n_steps = max(20, n_steps // 4)
        for closure, heat in cases:
            for th in threads:
                _simulate_run(N, closure, heat, th, 20)  # compile, warm the caches
                sims = [_simulate_run(N, closure, heat, th, n_steps) for _ in range(repeats)]
                tr, _, model = sims[0]
                k = int(tr.n_steps)
                dt = float(tr.dt)
                F = -_load(model) * model.rest_normals[model.contact]
                fused_m = bench_scene(N, closure, heat)
                fs = FusedStepper(fused_m, threads=th)
                fs.advance(F, dt, 3)
                walls, cpus = [], []
                for _ in range(repeats):
                    fused_m.reset()
                    t0, c0 = time.perf_counter(), time.thread_time()
                    fs.advance(F, dt, k)
                    cpus.append(time.thread_time() - c0)
                    walls.append(time.perf_counter() - t0)
                mach = machine_info()
                sim_wall = float(np.median([s[0].wall_time_per_step for s in sims]))
                sim_cpu = float(np.median([s[1] / max(s[0].n_steps, 1) for s in sims]))
                fused_wall = float(np.median(walls)) / k
                fused_cpu = float(np.median(cpus)) / k
                common = dict(bench="simulate", heat_solve=heat, closure=closure,
                              n_nodes=model.n, threads=th, parallel=fs.parallel, dt=dt,
                              n_steps=k, repeats=repeats, **mach)
                rows.append(dict(path="simulate", seconds_per_step=sim_wall,
                                 cpu_seconds_per_step=sim_cpu,
                                 ratio_to_fused=sim_wall / fused_wall,
                                 kernel_calls=int(model.stepper.stats["calls"]),
                                 equilibrium=bool(tr.equilibrium), status=tr.status, **common))
                rows.append(dict(path="fused", seconds_per_step=fused_wall,
                                 cpu_seconds_per_step=fused_cpu, ratio_to_fused=1.0,
                                 kernel_calls=int(fs.stats["calls"]), equilibrium=False,
                                 status="ok", **common))
                del model, fused_m, fs, sims
    df = pd.DataFrame(rows)
    first = ["path", "heat_solve", "closure", "n_nodes", "threads", "seconds_per_step"]
    df = df[first + [c for c in df.columns if c not in first]]
    write_csv_atomic(df, "simulate", out_dir)
    return df
