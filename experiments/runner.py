"""One run: scene -> model (+ FEM references) -> metrics; and the fail-safe worker wrapper.

:func:`run_scene` is the real run function (heatsim + reference_fem). :func:`execute_run` is
what executors call in a worker: it rebuilds the Scene, calls a run function, adds the scene
parameters and the run id to the row, and turns any exception into a ``failed`` row, so a
sweep goes on when one run fails.
"""

from __future__ import annotations

import time
import traceback
from dataclasses import dataclass, field

import pandas as pd

from experiments.scene import Scene
from experiments.store import CURVE_COLUMNS

__all__ = ["RunResult", "run_scene", "execute_run", "scene_columns", "CURVE_MODELS"]

#: allowed values of curves.csv's model column
CURVE_MODELS = ("hca", "mass_spring", "fem_linear", "fem_svk")


@dataclass(frozen=True)
class RunResult:
    """What a run function returns.

    row : dict
        ``status`` (ok | failed | unstable), ``message``, ``metric.*`` (deterministic numbers)
        and ``time.*`` (wall-clock seconds, excluded from comparisons).
    curves : DataFrame
        Columns model, time, force, displacement (SI, contact, along the load direction).
    fields : dict
        Arrays of ``fields/<run_id>.npz`` (docs/CONTRACT.md), may be empty.
    """

    row: dict
    curves: pd.DataFrame
    fields: dict = field(default_factory=dict)


def scene_columns(scene: Scene) -> dict:
    """The scene's parameters as dotted columns (SI), plus run_id and name."""
    cols = {"run_id": scene.run_id, "name": scene.name}
    for k, v in scene.values.items():
        if k not in ("name",):
            cols[k] = v
    return cols


def run_scene(scene: Scene) -> RunResult:
    """Run the heat-analogy model for ``scene`` and the FEM references it asks for."""
    from experiments.simulate import simulate_scene

    return simulate_scene(scene)


def execute_run(task) -> dict:
    """Worker entry point: ``task = (run_fn, scene_dict)`` -> plain-data result; never raises.

    The returned dict has ``row`` (scene columns + status, message, metrics, timings),
    ``curves`` (dict of lists, with run_id) and ``fields`` (dict of arrays).
    """
    run_fn, scene_dict = task
    scene = Scene.from_dict(scene_dict)
    row = scene_columns(scene)
    t0 = time.perf_counter()
    try:
        res = run_fn(scene)
        out_row = dict(res.row)
        out_row.setdefault("status", "ok")
        out_row.setdefault("message", "")
        curves = res.curves
        fields = dict(res.fields or {})
    except Exception as exc:  # a failed run is data, not a crash of the sweep
        tb = traceback.extract_tb(exc.__traceback__)
        where = f" [{tb[-1].filename.rsplit('/', 1)[-1]}:{tb[-1].lineno}]" if tb else ""
        out_row = {"status": "failed", "message": f"{type(exc).__name__}: {exc}{where}"}
        curves = pd.DataFrame(columns=CURVE_COLUMNS[1:])
        fields = {}
    out_row["time.total"] = time.perf_counter() - t0
    row.update(out_row)
    if curves is None:
        curves = pd.DataFrame(columns=CURVE_COLUMNS[1:])
    bad = set(curves["model"]) - set(CURVE_MODELS) if len(curves) else set()
    if bad:
        row["status"], row["message"] = "failed", f"unknown curve model(s) {sorted(bad)}"
    cdict = {c: curves[c].tolist() for c in CURVE_COLUMNS[1:]} if len(curves) else {
        c: [] for c in CURVE_COLUMNS[1:]}
    return {"run_id": scene.run_id, "row": row, "curves": cdict, "fields": fields}
