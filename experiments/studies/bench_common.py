"""Shared set-up of the real-time benchmarks (experiments.studies.bench_scaling,
experiments.studies.bench_haptic): the machine a row was measured on, the benchmark meshes and
models, batch timing, and the CSV writer.

Scenes: the superquadric triangle net of docs/MODEL.md §7 (``resolution_for_nodes``), supports
the bottom rings, contact the top node, the default parameters (SI), closure A or L. Meshes
above 5,000 nodes are renumbered by reverse Cuthill-McKee (a locality order for the kernels;
the model is the same up to the node numbering). Times are medians over repeats of batches,
in wall time and thread CPU time (``time.thread_time``: the machine may be shared; CPU time is
the single-core cost without the time the thread waited for a core); every row carries the
machine (CPU model, logical CPUs) and the 1-minute load average when it was measured.
"""

from __future__ import annotations

import os
import platform
import time
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import scipy.sparse as sp
from scipy.sparse.csgraph import reverse_cuthill_mckee

from experiments.atomic import atomic_write_csv
from experiments.catalogue import REPO_ROOT
from experiments.paths import inside
from heatsim.errors import MeshQualityWarning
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

__all__ = ["BENCH_DIR", "machine_info", "write_csv_atomic", "bench_mesh", "bench_scene",
           "step_dt", "time_batches", "press_force"]

BENCH_DIR = REPO_ROOT / "results" / "bench"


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
    """Write ``<out_dir>/<name>.csv`` (default results/bench) with the atomic writer."""
    out = Path(out_dir or BENCH_DIR)
    out.mkdir(parents=True, exist_ok=True)
    return atomic_write_csv(inside(out, f"{name}.csv"), df)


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
                refresh_tol=0.05, model_options: dict | None = None,
                **heat_options) -> HeatAnalogyModel:
    """Model on the bench mesh; heat on the rest geometry when ``heat_geometry="rest"``;
    ``model_options``: further ModelOptions fields (e.g. a fixed ``dt``)."""
    mesh = bench_mesh(n_nodes)
    sup, c = support_bottom(mesh), top_node(mesh)
    params = ModelParameters()
    ho = dict(refresh_tol=refresh_tol, **heat_options)
    opts = ModelOptions(closure=closure, heat=heat, heat_options=ho, **(model_options or {}))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MeshQualityWarning)
        hs = None
        if heat_geometry == "rest":
            hs = make_heat_solve(heat, mesh, params.conductivity, params.capacity, sup,
                                 T0=params.T0, anisotropy="isotropic", geometry="rest", **ho)
        return HeatAnalogyModel(mesh, sup, c, params, opts, heat_solve=hs)


def step_dt(model) -> float:
    """A step of the press scenes: 1 ms, or one heat sub-step for explicit heat."""
    if model.heat_kind == "explicit":
        return 0.9 * model.options.safety * model.heat.explicit_bound()
    return 1e-3


def time_batches(fn, repeats: int) -> tuple[float, float]:
    """Median wall and thread-CPU time of fn() over repeats."""
    w, c = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.thread_time()
        fn()
        c.append(time.thread_time() - c0)
        w.append(time.perf_counter() - t0)
    return float(np.median(w)), float(np.median(c))


def press_force(model, frac=0.05):
    """A small compressive force: K_H * frac * L_min along the inward normal."""
    return -model.K_H * frac * model.L_min * model.rest_normals[model.contact]
