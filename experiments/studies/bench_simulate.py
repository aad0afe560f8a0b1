"""The simulate benchmark: the per-step cost of the path a user calls, ``model.simulate``,
against the fused kernel it batches (``heatsim bench --suite simulate``; writes
``results/bench/simulate.csv`` atomically).

For each mesh size (about 400, 4,000 and 40,000 nodes: the bench meshes of
experiments.studies.bench_common), closure x heat solve and thread count (1, 2):

* ``path = "simulate"``: ``model.simulate(StepHold(F, k dt))`` with a fixed step
  ``dt = 1 ms`` (the press scenes' step, ``bench_common.step_dt``) and otherwise the default
  options (guards every ``guard_every`` steps, equilibrium checks, drift detection,
  ``record_every = 1``): wall and thread-CPU time of the whole call (reset and setup
  included) per step, and the loop's own ``Trajectory.wall_time_per_step``
  (``loop_seconds_per_step``);
* ``path = "fused"``: ``FusedStepper.advance(F, dt, k)`` on the same model (reset) with the
  same dt and step count: all k steps in one call (the kernel's own cost).

The two paths alternate within each repeat (a shared machine's load hits both alike).
``ratio_to_fused`` is simulate / fused (wall, whole call) on the same row key, ``ratio_cpu``
the same on the calling thread's CPU time, ``ratio_best`` on the fastest repeat of each
(``best_seconds_per_step``: on a loaded machine the least disturbed run); the issue's target
is 1.3 or less. ``threads``
sets the stepper's threads (the parallel phases run from ``PARALLEL_MIN_NODES`` stepped
nodes on; below, the serial ones, ``parallel = False``). Medians over repeats; every row
carries the machine and the 1-minute load average when it was measured.

The automatic step (§5) is not used: on the 400-node bench net under this load it is about
85 ms, at which closure A with relaxation heat trips the speed guard after about 1,300 steps
(a finding of the model, not of the loop; docs/PERFORMANCE.md).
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
#: the fixed step of both paths (s)
DT = 1e-3
#: steps of one timed run by mesh size (about 0.1-0.2 s of stepping each)
_STEPS = {400: 3000, 4_000: 600, 40_000: 150}


def _load(model) -> float:
    """A press of 0.05 L_min through the punch stiffness: |F| = 0.05 K_H L_min (N)."""
    return 0.05 * model.K_H * model.L_min


def _simulate(model, protocol):
    """(trajectory, wall s, thread-CPU s) of one ``model.simulate`` call."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DriftWarning)
        t0, c0 = time.perf_counter(), time.thread_time()
        tr = model.simulate(protocol)
        return tr, time.perf_counter() - t0, time.thread_time() - c0


def _fused(model, fs, F, k):
    """(wall s, thread-CPU s) of k steps of ``fs.advance`` in one call, from rest."""
    model.reset()
    t0, c0 = time.perf_counter(), time.thread_time()
    fs.advance(F, DT, k)
    return time.perf_counter() - t0, time.thread_time() - c0


def run_simulate_bench(quick: bool = False, out_dir: Path | None = None, sizes=None,
                       threads=None, cases=None, repeats: int | None = None) -> pd.DataFrame:
    """Per-step cost of ``model.simulate`` and of the fused kernel (module docstring).
    quick: 400 and 4,000 nodes, closure A with relaxation heat, 3 repeats, a quarter of the
    steps. Writes results/bench/simulate.csv (or ``out_dir``/simulate.csv)."""
    sizes = sizes or (SIMULATE_SIZES[:2] if quick else SIMULATE_SIZES)
    threads = threads or tuple(t for t in (1, 2) if t <= MAX_THREADS)
    cases = cases or (SIMULATE_CASES[:1] if quick else SIMULATE_CASES)
    repeats = repeats or (3 if quick else 5)
    rows = []
    for N in sizes:
        n_steps = _STEPS.get(N, max(20, int(6e6 / N)))
        if quick:
            n_steps = max(20, n_steps // 4)
        for closure, heat in cases:
            model = bench_scene(N, closure, heat, model_options=dict(dt=DT))
            F_mag = _load(model)
            d = -model.rest_normals[model.contact]
            F = F_mag * d
            prot = StepHold(F_mag, hold=n_steps * DT, direction=d)
            for th in threads:
                model.stepper.threads = th
                fs = FusedStepper(model, threads=th)
                _simulate(model, StepHold(F_mag, hold=20 * DT, direction=d))  # compile, warm
                _fused(model, fs, F, 3)
                sims, fused = [], []
                for _ in range(repeats):
                    c0 = int(model.stepper.stats["calls"])
                    sims.append(_simulate(model, prot))
                    calls = int(model.stepper.stats["calls"]) - c0
                    k = int(sims[-1][0].n_steps)
                    fused.append(_fused(model, fs, F, k))
                tr = sims[-1][0]
                k = int(tr.n_steps)
                mach = machine_info()
                sim_wall = float(np.median([s[1] for s in sims])) / k
                sim_cpu = float(np.median([s[2] for s in sims])) / k
                loop = float(np.median([s[0].wall_time_per_step for s in sims]))
                fused_wall = float(np.median([f[0] for f in fused])) / k
                fused_cpu = float(np.median([f[1] for f in fused])) / k
                best = float(min(s[1] for s in sims)) / k
                fused_best = float(min(f[0] for f in fused)) / k
                common = dict(bench="simulate", heat_solve=heat, closure=closure,
                              n_nodes=model.n, threads=th, parallel=fs.parallel, dt=DT,
                              n_steps=k, repeats=repeats, **mach)
                rows.append(dict(path="simulate", seconds_per_step=sim_wall,
                                 cpu_seconds_per_step=sim_cpu, loop_seconds_per_step=loop,
                                 ratio_to_fused=sim_wall / fused_wall,
                                 ratio_cpu=sim_cpu / fused_cpu, best_seconds_per_step=best,
                                 ratio_best=best / fused_best, kernel_calls=calls,
                                 equilibrium=bool(tr.equilibrium), status=tr.status,
                                 **common))
                rows.append(dict(path="fused", seconds_per_step=fused_wall,
                                 cpu_seconds_per_step=fused_cpu, loop_seconds_per_step=fused_wall,
                                 ratio_to_fused=1.0, ratio_cpu=1.0,
                                 best_seconds_per_step=fused_best, ratio_best=1.0, kernel_calls=1,
                                 equilibrium=False, status="ok", **common))
                model.stepper.threads = 1
            del model
    df = pd.DataFrame(rows)
    first = ["path", "heat_solve", "closure", "n_nodes", "threads", "seconds_per_step"]
    df = df[first + [c for c in df.columns if c not in first]]
    write_csv_atomic(df, "simulate", out_dir)
    return df
