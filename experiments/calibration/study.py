"""The calibration study (``study.kind = "calibration"``): one run fits one closure.

A run's scene is the base of its load cases (``study.fit``, ``study.held_out``); the closure
fitted is ``model.closure``. The run solves the FEM target of every case (the law
``study.reference.model``, SVK by default; through the FEM cache,
experiments.run.references: cases that share ``references.peak`` and the load path share one
solve, each read up to its own ``load.peak``), fits the closure's free parameters
(experiments.calibration.fit) and returns the record: its headline numbers as
``metric.calibration.*`` columns and the whole record in the run's fields file. The finishing
step writes each stored record to ``<calibration folder>/<study.record>.json`` (the run
context's folder, default results/calibration), where ``model.calibration`` finds it.
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

from experiments.atomic import json_default
from experiments.calibration.case_model import CaseModel
from experiments.calibration.cases import case_scene, scene_cases
from experiments.calibration.fit import FREE_PARAMETERS, calibrate
from experiments.calibration.records import save_calibration
from experiments.calibration.target import fem_target
from experiments.errors import SceneError
from experiments.run.result import RunResult, empty_curves
from experiments.scene.schema import AUTO
from experiments.studies.study import Study

__all__ = ["record_name", "run_calibration", "finish", "report_section", "CALIBRATION"]

#: the fields-file entry holding the record (JSON text)
RECORD_FIELD = "calibration_record"


def record_name(scene) -> str:
    """The record a calibration run writes: ``study.record``, or ``<scene>-<closure>``."""
    return scene["study.record"] or f"{scene.name}-{scene['model.closure']}"


#: study.reference.model -> how records name the law of the targets
LAW_NAMES = {"linear": "linear", "svk": "SVK", "neo_hookean": "neo-Hookean"}


def _describe_reference(scene) -> str:
    punch = (f", {scene['references.punch']} punch" if scene["load.control"] == "displacement"
             else "")
    return (f"{LAW_NAMES[scene['study.reference.model']]} FEM, surface level "
            f"{scene['references.level']}, {scene['references.n_layers']} radial layers "
            f"(grading {scene['references.grading']:g}), P{scene['references.order']}{punch}")


def run_calibration(scene) -> RunResult:
    """Fit ``model.closure`` to the FEM targets (``study.reference.model``) of the scene's
    load cases."""
    closure = scene["model.closure"]
    law = scene["study.reference.model"]
    changes = {}
    if scene["study.equilibrium_force_tol"] != AUTO:
        changes["equilibrium_force_tol"] = scene["study.equilibrium_force_tol"]
    fit, held = [], []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for case in scene_cases(scene):
            sc = case_scene(scene, case)
            pair = (CaseModel(sc, closure, changes or None),
                    fem_target(sc, law, levels=scene["study.levels"]))
            (fit if case.role == "fit" else held).append(pair)
        rec = calibrate(closure, fit, held, max_evaluations=scene["study.max_evaluations"],
                        hold=scene["study.hold"], name=record_name(scene))
    rec["scene"] = scene.source
    rec["reference"] = _describe_reference(scene)
    held_rms = [e["field_rms"] for e in rec["held_out_errors"].values()]
    row = {"status": "ok", "message": f"fit {rec['status']}: {rec['message']}",
           "metric.calibration.cost": rec["cost"],
           "metric.calibration.evaluations": rec["evaluations"],
           "metric.calibration.fit_field_rms": float(np.mean(
               [e["field_rms"] for e in rec["residuals"].values()])),
           "metric.calibration.held_out_field_rms": float(np.mean(held_rms)) if held_rms
           else float("nan"),
           "time.fit": rec["wall_time"]}
    row.update({f"metric.calibration.{k}": v for k, v in rec["parameters"].items()})
    fields = {RECORD_FIELD: np.array(json.dumps(rec, sort_keys=True, default=json_default))}
    return RunResult(row, empty_curves(), fields)


def finish(sweep, store, context) -> dict:
    """Write the record of every stored, successful calibration run of ``sweep``."""
    written, missing = [], []
    stored = store.stored_ids()
    for scene in sweep.scenes:
        if scene["study.kind"] != "calibration":
            continue
        rid = scene.run_id
        if rid not in stored or store.load_record(rid)["row"].get("status") != "ok":
            missing.append(record_name(scene))
            continue
        rec = json.loads(str(store.load_fields(rid)[RECORD_FIELD]))
        written.append(str(save_calibration(rec, context.calibration_dir)))
    return {"records": written, "not_written": missing}


def report_section(results_dir) -> str:
    """A table of the calibration runs stored in ``results_dir`` ('' without runs.csv)."""
    path = Path(results_dir) / "runs.csv"
    if not path.exists():
        return ""
    runs = pd.read_csv(path)
    if "study.kind" not in runs:
        return ""
    runs = runs[runs["study.kind"] == "calibration"]
    if not len(runs):
        return ""
    lines = [f"## Calibration ({Path(results_dir).name})", "",
             "Free parameters fitted to FEM (experiments.calibration; the law is in each "
             "record's reference); errors relative to "
             "the target's contact displacement.", "",
             "| record | closure | status | fitted parameters | fit field RMS | held-out field "
             "RMS |", "|---|---|---|---|---|---|"]
    for _, r in runs.iterrows():
        params = ", ".join(f"{c.rsplit('.', 1)[1]} = {r[c]:.4g}" for c in runs.columns
                           if c.startswith("metric.calibration.") and pd.notna(r[c])
                           and c.rsplit(".", 1)[1] in _PARAMETER_KEYS)
        rec = r["study.record"] if isinstance(r.get("study.record"), str) and r[
            "study.record"] else f"{r['name']}-{r['model.closure']}"
        lines.append(f"| {rec} | {r['model.closure']} | {r['status']} | {params} | "
                     f"{_pct(r.get('metric.calibration.fit_field_rms'))} | "
                     f"{_pct(r.get('metric.calibration.held_out_field_rms'))} |")
    return "\n".join(lines) + "\n"


_PARAMETER_KEYS = sorted({p.key for ps in FREE_PARAMETERS.values() for p in ps})


def _pct(x) -> str:
    return "-" if x is None or not np.isfinite(x) else f"{100 * x:.1f} %"


def preflight(scene, pending=None) -> None:
    """A calibratable closure, at least one fitted case, every case scene valid."""
    from experiments.run.build import preflight as build_preflight
    from experiments.run.references import check_path_keys

    where = f"{scene.source or scene.name}: "
    if scene["model.closure"] not in FREE_PARAMETERS:
        raise SceneError(f"{where}model.closure must be one of {sorted(FREE_PARAMETERS)} for "
                         f"study.kind = 'calibration' (L and W have no static equilibrium), "
                         f"got {scene['model.closure']!r}")
    cases = scene_cases(scene)
    if not any(c.role == "fit" for c in cases):
        raise SceneError(f"{where}study.fit must list at least one load case for study.kind = "
                         "'calibration', got []")
    for case in cases:
        try:
            sc = case_scene(scene, case)
            build_preflight(sc, pending)
            check_path_keys(sc)
        except SceneError as exc:
            raise SceneError(f"{where}load case {case.name!r}: {exc}") from exc


def provides(scene) -> dict:
    """{record name: closure} of the record this run writes."""
    return {record_name(scene): scene["model.closure"]}


CALIBRATION = Study("calibration", run_calibration, finish=finish, report=report_section,
                    preflight=preflight, provides=provides,
                    doc="one closure fitted to FEM (experiments.calibration)")
