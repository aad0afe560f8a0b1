"""Real-time benchmarks of interaction: the haptic loop at 1 kHz, and the active region
against the full model under a local press (``heatsim bench --suite haptic`` and ``--suite
active_region``); each writes ``results/bench/<suite>.csv`` atomically. Set-up and timing:
experiments.studies.bench_common.
"""

from __future__ import annotations

import gc
import time
from pathlib import Path

import numpy as np
import pandas as pd

from experiments.studies.bench_common import bench_scene, machine_info, write_csv_atomic
from heatsim._compiled._jit import MAX_THREADS
from heatsim.errors import StabilityError
from heatsim.realtime.active_region import ActiveRegion
from heatsim.realtime.fused import FusedStepper
from heatsim.realtime.haptic import HapticSession

__all__ = ["synthetic_probe_path", "run_haptic_bench", "run_active_region_bench"]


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


#: (closure, heat, heat geometry, weights, threads) of the haptic rows; the first configuration
#: also on 2 threads (the kernel's parallel phases; the same results)
HAPTIC_CONFIGS = (("A", "relaxation", "rest", "clamped", 1),
                  ("A", "relaxation", "rest", "clamped", 2),
                  ("L", "relaxation", "rest", "clamped", 1),
                  ("A", "relaxation", "current", "clamped", 1),
                  ("A", "steady", "rest", "cotan", 1),
                  ("A", "relaxation", "rest", "cotan", 1))


def run_haptic_bench(quick: bool = False, out_dir: Path | None = None, configs=None,
                     n_frames: int | None = None) -> pd.DataFrame:
    """The haptic loop on a 40,000-node superquadric (quick: 10,000): probe path at 1 kHz,
    achieved rate and worst update. Heat on the rest geometry (no O(N) re-assembly inside an
    update) and on the current geometry (refresh_tol 0.05); relaxation with clamped weights
    plus one row with the signed ones. Writes results/bench/haptic.csv."""
    N = 10_000 if quick else 40_000
    n_frames = n_frames or (300 if quick else 2000)
    rows = []
    mach = machine_info()
    # relaxation with clamped weights: with the signed cotangent weights of this net (about
    # 20,000 negative at 40k nodes) Jacobi is not guaranteed to converge and diverges slowly
    # at a node far from the contact (the last row shows it; docs/PERFORMANCE.md)
    for closure, heat, geom, weights, threads in configs or HAPTIC_CONFIGS:
        threads = min(threads, MAX_THREADS)
        model = bench_scene(N, closure, heat, heat_geometry=geom, weights=weights)
        s = HapticSession(model, max_depth=model.L_min, threads=threads)
        path = synthetic_probe_path(s, n_frames)
        for p in path[:20]:  # warm (compile, caches), then start again from rest
            s.update(p)
        s = HapticSession(model, max_depth=model.L_min, threads=threads)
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
                         heat_geometry=geom, weights=weights, threads=threads,
                         parallel=bool(s.stepper.parallel) if s.stepper else False,
                         frames=len(F), dt_substep_s=s.dt,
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
