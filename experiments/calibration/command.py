"""``heatsim calibrate SCENE_OR_SWEEP``: the calibration study of one scene or sweep.

The command writes the calibration runs (one per closure, ``study.kind = "calibration"``) as
a sweep and runs it through the sweep driver like every other sweep, into
``<out>/<scene name>/`` (runs.csv, metadata.json, runs/); the study's finishing step writes
``<out>/<scene>-<closure>.json`` (out default results/calibration). FEM solves are cached in
``<out>/fem_cache`` with ``--out``, else in the shared results/fem_cache.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from experiments.calibration.cases import as_table, standard_cases
from experiments.calibration.records import CALIBRATION_DIR, load_calibration
from experiments.calibration.study import record_name
from experiments.errors import RunFailed
from experiments.run.context import RunContext
from experiments.scene.scene import load_scene, read_toml
from experiments.sweep.sweep import Sweep, file_hash

__all__ = ["QUICK_CASES", "calibration_sweep", "calibrate_command"]

#: the cases of ``--quick``
QUICK_CASES = ("small", "large", "other_direction")


def _sweep_cases(scenes) -> list[dict]:
    """A sweep's scenes as fitted cases of its first scene (each its whole given table)."""
    return [{"name": f"{sc.name}-{i}",
             "set": {k: v for k, v in sc.given.items()
                     if k != "name" and not k.startswith("study.")}}
            for i, sc in enumerate(scenes)]


def calibration_sweep(path, quick: bool = False, closures=None,
                      reference_level: int | None = None) -> Sweep:
    """The calibration runs of a scene or sweep file: one per closure (default the scene's).

    A scene gives the cases of :func:`~experiments.calibration.cases.standard_cases` (quick:
    :data:`QUICK_CASES`); a sweep's scenes are all fitted, the held-out cases derive from its
    first scene. ``reference_level`` sets references.level of every case. ``quick``: the final
    load only, 12 residual evaluations (else 40).
    """
    data = read_toml(path)
    fit_given = None
    if "scene" in data and ("grid" in data or "set" in data):
        from experiments.sweep.sweep import load_sweep

        scenes = list(load_sweep(path, quick=quick).scenes)
        base = scenes[0]
        fit_given = _sweep_cases(scenes)
    else:
        base = load_scene(path, quick=quick)
    cases = standard_cases(base)
    if quick:
        cases = [c for c in cases if c.name in QUICK_CASES]
    fit = fit_given or [as_table(c) for c in cases if c.role == "fit"]
    held = [as_table(c) for c in cases if c.role == "held_out"]
    if reference_level is not None:
        for c in fit + held:
            c["set"]["references.level"] = reference_level
    study = {"study.kind": "calibration", "study.fit": fit, "study.held_out": held,
             "study.levels": "final" if quick else "last_four",
             "study.max_evaluations": 12 if quick else 40}
    given = {k: v for k, v in base.given.items() if k != "name"}
    if reference_level is not None:
        given["references.level"] = reference_level
    runs = tuple(replace(load_scene(dict(given, **study, **{"model.closure": cl}),
                                    name=base.name), source=str(path), quick=quick)
                 for cl in (closures or [base["model.closure"]]))
    return Sweep(base.name, runs, {"model.closure": [sc["model.closure"] for sc in runs]},
                 str(path), str(path), file_hash(path), quick, kind="calibration")


def calibrate_command(path, quick: bool = False, out=None, closures=None,
                      progress: bool = True, reference_level: int | None = None) -> list[dict]:
    """``heatsim calibrate SCENE_OR_SWEEP``: calibrate each closure against the FEM reference of
    the scene (study.reference.model, SVK by default); returns the
    records written (``<out>/<scene>-<closure>.json``, out default results/calibration)."""
    from experiments.sweep.driver import preflight_sweep, run_sweep

    sweep = calibration_sweep(path, quick, closures, reference_level)
    preflight_sweep(sweep)
    cal_dir = Path(out) if out is not None else CALIBRATION_DIR
    cache = cal_dir / "fem_cache" if out is not None else Path("results") / "fem_cache"
    context = RunContext(cal_dir, cache)
    runs = run_sweep(sweep, cal_dir / sweep.name, progress=progress, context=context)
    ok = set(runs.loc[runs["status"] == "ok", "run_id"]) if len(runs) else set()
    bad = [sc for sc in sweep.scenes if sc.run_id not in ok]
    if bad:
        rows = runs.set_index("run_id") if len(runs) else None
        msgs = [f"{sc['model.closure']}: " + (str(rows.loc[sc.run_id, "message"])
                                              if rows is not None and sc.run_id in rows.index
                                              else "not finished") for sc in bad]
        raise RunFailed(f"calibration of {path} failed ({'; '.join(msgs)}); see "
                        f"{cal_dir / sweep.name / 'runs.csv'}")
    return [load_calibration(record_name(sc), cal_dir) for sc in sweep.scenes]
