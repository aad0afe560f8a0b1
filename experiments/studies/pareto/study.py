"""The speed-against-error study as data: its Study (``study.kind = "pareto"``) and the
finishing step that derives its tables from the stored runs.

The sweep (experiments/sweeps/pareto.toml) crosses configurations (``[[variant]]``: a
``study.config`` name, ``study.model`` and the keys that make the configuration) with the
validation cases (a zipped grid of ``study.case`` and the load). After the sweep,
:func:`finish` reads the stored run records and writes, next to runs.csv, with the atomic
writer: ``pareto.csv`` (one row per configuration and case, in sweep order), ``summary.csv``,
``front.csv`` and ``budgets.csv`` (experiments.studies.pareto.tables; budgets per case).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from experiments.atomic import atomic_write_csv
from experiments.studies.pareto.measure import reference_scene, run_pareto
from experiments.studies.pareto.tables import case_budgets, report_section, summarise
from experiments.studies.study import Study

__all__ = ["describe", "pareto_rows", "finish", "PARETO"]

_METRICS = ("equilibrium", "n_steps", "dt", "n_nodes", "memory_bytes", "memory_precompute_bytes",
            "factorisations")
_TIMES = ("update", "step", "curve", "precompute", "reference", "mesh", "update_general")
_ERRORS = ("curve_rms", "field_rms", "field_max", "contact")


def describe(scene) -> dict:
    """The configuration columns of a run (config, kind, closure, calibrated, level, order,
    heat, sweeps, safety, integrator, fem, n_layers) and its case's control."""
    fem = scene["study.model"] != "surface"
    sweeps = scene["model.relaxation_sweeps"]
    model = scene["study.model"]
    return {"config": scene["study.config"], "kind": "fem" if fem else "surface",
            "closure": "" if fem else scene["model.closure"],
            "calibrated": bool(scene["model.calibration"]) and not fem,
            "level": scene["references.level"] if fem else scene["geometry.level"],
            "order": scene["references.order"] if fem else "",
            "heat": scene["model.heat"], "sweeps": "" if sweeps == "auto" else sweeps,
            "safety": scene["model.safety"], "integrator": scene["model.integrator"],
            "fem": (model[4:] if model.startswith("fem_") else model) if fem else "",
            "n_layers": scene["references.n_layers"], "control": scene["load.control"]}


def pareto_rows(sweep, store) -> pd.DataFrame:
    """pareto.csv: one row per pareto run of ``sweep``, in sweep order (status ``missing`` for
    a run not stored, which leaves its configuration incomplete)."""
    stored = store.stored_ids()
    rows = []
    for scene in sweep.scenes:
        if scene["study.kind"] != "pareto":
            continue
        row = (store.load_record(scene.run_id)["row"] if scene.run_id in stored
               else {"status": "missing", "message": "not run (rerun the sweep to resume)"})
        r = {"status": row["status"], "message": row.get("message", "")}
        r.update({k: row.get(f"metric.pareto.{k}", np.nan) for k in _METRICS})
        r.update({f"time_{k}": row.get(f"time.{k}", np.nan) for k in _TIMES})
        r.update({k: row.get(f"metric.pareto.{k}", np.nan) for k in _ERRORS})
        r.update(describe(scene))
        r["scene"] = scene["study.case"]
        r["contact_abs"] = abs(r["contact"]) if r["contact"] is not None else np.nan
        r["error"] = r["field_rms"]
        rows.append(r)
    return pd.DataFrame(rows)


def finish(sweep, store, context) -> dict:
    """Write pareto.csv, summary.csv, front.csv and budgets.csv from the stored runs."""
    df = pareto_rows(sweep, store)
    if not len(df):
        return {"tables": []}
    summary = summarise(df)
    tables = {"pareto.csv": df, "summary.csv": summary,
              "front.csv": summary[summary["front"]], "budgets.csv": case_budgets(df)}
    for name, table in tables.items():
        atomic_write_csv(store.root / name, table)
    return {"tables": sorted(tables), "n_runs": int(len(df))}


def preflight(scene, pending=None) -> None:
    """The reference's scene must be a valid scene too (``pending``: the calibration records
    that earlier studies write)."""
    from experiments.run.build import preflight as build_preflight

    build_preflight(reference_scene(scene), pending)


PARETO = Study("pareto", run_pareto, finish=finish, report=report_section,
               preflight=preflight,
               doc="a configuration of the speed-against-error study on one validation case "
                   "(experiments.studies.pareto)")
