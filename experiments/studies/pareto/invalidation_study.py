"""The invalidation study as data: its Study (``study.kind = "invalidation"``) and the
finishing step that derives its tables from the stored runs.

The sweep (experiments/sweeps/pareto_invalidation.toml) crosses the models (``[[variant]]``:
``study.config``, ``study.model`` and the keys that make the model) with the changes
(``study.change``). :func:`finish` writes, next to runs.csv: ``invalidation.csv`` (one row per
model and change, in sweep order), ``invalidation_summary.csv`` (one row per model, the
time to the first accurate update and the converged error after each change) and
``invalidation_best.csv`` (:func:`best_at`: the most accurate answer available a time after
each change, stale or updated).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from experiments.atomic import atomic_write_csv
from experiments.studies.pareto.invalidation import run_invalidation
from experiments.studies.pareto.tables import fmt_time
from experiments.studies.study import Study

__all__ = ["invalidation_rows", "summary", "best_at", "WINDOWS", "finish", "report_section",
           "INVALIDATION"]

_METRICS = ("e_pre", "e_stale", "e_post", "n_steps", "accurate_steps")
_TIMES = ("first_accurate", "within", "rebuild", "step", "reference_before",
          "reference_after")


def invalidation_rows(sweep, store) -> pd.DataFrame:
    """invalidation.csv: one row per invalidation run of ``sweep`` (status ``missing`` for a
    run not stored)."""
    stored = store.stored_ids()
    rows = []
    for scene in sweep.scenes:
        if scene["study.kind"] != "invalidation":
            continue
        row = (store.load_record(scene.run_id)["row"] if scene.run_id in stored
               else {"status": "missing", "message": "not run (rerun the sweep to resume)"})
        r = {"config": scene["study.config"], "model": scene["study.model"],
             "change": scene["study.change"], "status": row["status"],
             "message": row.get("message", "")}
        r.update({k: row.get(f"metric.invalidation.{k}", np.nan) for k in _METRICS})
        r.update({f"time_{k}": row.get(f"time.{k}", np.nan) for k in _TIMES})
        rows.append(r)
    return pd.DataFrame(rows)


def summary(rows: pd.DataFrame) -> pd.DataFrame:
    """One row per model: ``time.<change>`` (the time to the first accurate update, s),
    ``within.<change>`` (to the first update within study.accurate_error), ``error.<change>``
    (the converged error after the change), ``stale.<change>`` (the error of the answer from
    before the change, against the post-change reference), for the runs that are ok."""
    ok = rows[rows["status"] == "ok"]
    out = pd.DataFrame({"config": list(dict.fromkeys(rows["config"]))}).set_index("config")
    for change in dict.fromkeys(rows["change"]):
        c = ok[ok["change"] == change].set_index("config")
        out[f"time.{change}"] = c["time_first_accurate"].reindex(out.index)
        out[f"within.{change}"] = c["time_within"].reindex(out.index)
        out[f"error.{change}"] = c["e_post"].reindex(out.index)
        out[f"stale.{change}"] = c["e_stale"].reindex(out.index)
    return out.reset_index()


#: times after a change (s) at which :func:`best_at` compares the models
WINDOWS = (1e-2, 1e-1, 1.0, 10.0, 100.0)


def best_at(rows: pd.DataFrame, windows=WINDOWS) -> pd.DataFrame:
    """The most accurate answer available a time w after each change: a model shows its
    stale answer (``e_stale``) until its first accurate update, its converged one (``e_post``)
    from then on (a surface model moving towards it counts as stale). One row per change and
    window: ``change``, ``window_s``, ``config``, ``error``, ``updated`` (whether that answer
    is the post-change one) and the best surface model's ``surface_config`` and
    ``surface_error``."""
    ok = rows[rows["status"] == "ok"]
    out = []
    for change in dict.fromkeys(ok["change"]):
        c = ok[ok["change"] == change]
        for w in windows:
            upd = c["time_first_accurate"].astype(float) <= w
            err = np.where(upd, c["e_post"].astype(float), c["e_stale"].astype(float))
            i = int(np.nanargmin(err))
            surf = (c["model"] == "surface").to_numpy()
            j = int(np.flatnonzero(surf)[np.nanargmin(err[surf])]) if surf.any() else None
            out.append({"change": change, "window_s": w, "config": c["config"].iloc[i],
                        "error": float(err[i]), "updated": bool(upd.iloc[i]),
                        "surface_config": c["config"].iloc[j] if j is not None else "",
                        "surface_error": float(err[j]) if j is not None else np.nan})
    return pd.DataFrame(out)


def finish(sweep, store, context) -> dict:
    """Write invalidation.csv, invalidation_summary.csv and invalidation_best.csv from the
    stored runs."""
    rows = invalidation_rows(sweep, store)
    if not len(rows):
        return {"tables": []}
    atomic_write_csv(store.root / "invalidation.csv", rows)
    atomic_write_csv(store.root / "invalidation_summary.csv", summary(rows))
    atomic_write_csv(store.root / "invalidation_best.csv", best_at(rows))
    return {"tables": ["invalidation.csv", "invalidation_summary.csv", "invalidation_best.csv"],
            "n_runs": len(rows)}


def report_section(study_dir) -> str:
    """The ``## Time to the first accurate update after a change`` section of REPORT.md,
    from ``<study_dir>/invalidation_summary.csv`` ('' when missing)."""
    path = Path(study_dir) / "invalidation_summary.csv"
    if not path.exists():
        return ""
    s = pd.read_csv(path)
    changes = [c[len("time."):] for c in s.columns if c.startswith("time.")]
    lines = [f"## Time to the first accurate update after a change (results/"
             f"{Path(study_dir).name})", "",
             "Wall time from the change to the first update that is, with every later one, "
             "within 10 % of the model's converged post-change error of its own converged "
             "answer (docs/SPEED_VS_ERROR.md); in brackets that converged error against the "
             "post-change SVK P2 reference; 'stale': the error of the answer from before the "
             "change against that reference (what the model shows until it is up to date); "
             "'within 5 %': the time to an error below 5 %.", "",
             "| model | " + " | ".join(changes) + " | " +
             " | ".join(f"stale ({c})" for c in changes) + " | " +
             " | ".join(f"within 5 % ({c})" for c in changes) + " |",
             "|---|" + "---|" * (3 * len(changes))]
    for _, r in s.iterrows():
        cells = [f"{fmt_time(r[f'time.{c}'])} ({_pct(r[f'error.{c}'])})" for c in changes]
        cells += [_pct(r.get(f"stale.{c}", np.nan)) for c in changes]
        cells += [fmt_time(r[f"within.{c}"]) if np.isfinite(r[f"within.{c}"]) else "never"
                  for c in changes]
        lines.append(f"| {r['config']} | " + " | ".join(cells) + " |")
    bpath = Path(study_dir) / "invalidation_best.csv"
    if bpath.exists():
        b = pd.read_csv(bpath)
        windows = list(dict.fromkeys(b["window_s"]))
        lines += ["", "The most accurate answer a time after the change (a model shows its "
                  "stale answer until its first accurate update; * = stale), and the best "
                  "surface model's:", "",
                  "| change | " + " | ".join(fmt_time(w) for w in windows) + " |",
                  "|---|" + "---|" * len(windows)]
        for change in dict.fromkeys(b["change"]):
            cells = []
            for w in windows:
                r = b[(b["change"] == change) & (b["window_s"] == w)].iloc[0]
                star = "" if r["updated"] else "*"
                cells.append(f"{r['config']}{star} {_pct(r['error'])}; surface: "
                             f"{r['surface_config']} {_pct(r['surface_error'])}")
            lines.append(f"| {change} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _pct(x) -> str:
    return "-" if not np.isfinite(x) else f"{100 * x:.1f} %"


def preflight(scene, pending=None) -> None:
    """The scene and its post-change scene must be valid scenes (``pending``: the calibration
    records that earlier studies write)."""
    from experiments.run.build import preflight as build_preflight
    from experiments.studies.pareto.changes import post_scene
    from experiments.studies.pareto.measure import reference_scene

    build_preflight(reference_scene(scene), pending)
    build_preflight(post_scene(scene), pending)


INVALIDATION = Study("invalidation", run_invalidation, finish=finish, report=report_section,
                     preflight=preflight,
                     doc="the time to the first accurate update of a model after a change "
                         "that invalidates its precomputation (experiments.studies.pareto)")
