"""One run of the large-deformation study: a model driven through the states of the FEM path.

The run's scene poses one FEM load path (``references.*``: the rigid punch of
``references.punch`` pushed to ``load.peak`` along ``load.direction``, every state at
``references.load_factors`` recorded) and names the model (``model.closure``, optionally
``model.calibration``; closure M is the mass-spring baseline). The run

1. solves (or reads from the FEM cache: every run of a direction poses the same problem, so
   one solve per reference law serves them all) each reference of ``references.models``
   along the path; a path that stops early (SVK past its compressive limit stretch) keeps
   its converged states, ``status.fem_<kind> = failed`` and the SolverError in the message;
2. drives the model through the path's states quasi-statically
   (experiments.calibration.staircase.level_states): by the states' contact displacements
   (``study.control = "displacement"``) or by the contact forces of the reference
   ``study.reference.model`` at those states (``"force"``), each level held to the §4
   equilibrium or ``study.hold`` s;
3. compares the model with every reference at every state (experiments.run.metrics.
   level_errors): field RMS error and contact-force error at matched displacement,
   contact-displacement error at matched force; and measures each curve's non-linearity
   (experiments.run.metrics.secant_ratio: secant stiffness at the last state reached over
   that at the first).

The row has the headline numbers (``metric.hca.*``, ``metric.fem_<kind>.*``); the fields
file has every state (``levels``, ``compression``, ``hca_*`` and ``ref_<kind>_*`` arrays,
``err_<kind>_*`` per state) for the finishing step (experiments.studies.large_deformation.
tables); the curves are the states (time = the load factor of the path's state).
"""

from __future__ import annotations

import time
import warnings

import numpy as np
import pandas as pd

from experiments.errors import SceneError
from experiments.run import metrics as M
from experiments.run.result import RunResult

__all__ = ["ERROR_KINDS", "run_large_deformation", "preflight", "body_height"]

#: the per-state errors of :func:`experiments.run.metrics.level_errors`
ERROR_KINDS = ("field_rms", "force_error", "displacement_error")


def body_height(points) -> float:
    """Height of the body along z (m): the compression levels are fractions of it."""
    return float(np.ptp(np.asarray(points, float)[:, 2]))


def _reference_states(problem, mesh, res, n_levels: int) -> dict:
    """A reference path as states: displacement, force (n_levels,), field (n_levels, n, 3) at
    the surface net's nodes; NaN for the states the path did not reach."""
    from experiments.run.references import surface_field

    n = np.asarray(mesh.points).shape[0]
    k = len(res.force) - 1
    out = {"displacement": np.full(n_levels, np.nan), "force": np.full(n_levels, np.nan),
           "field": np.full((n_levels, n, 3), np.nan)}
    out["displacement"][:k] = np.asarray(res.displacement, float)[1:]
    out["force"][:k] = np.asarray(res.force, float)[1:]
    for j in range(k):
        out["field"][j] = surface_field(problem, mesh, res, j + 1)
    return out


def _reached(states: dict) -> tuple[int, float]:
    ok = np.flatnonzero(np.isfinite(states["displacement"]))
    return int(ok.size), (float(abs(states["displacement"][ok[-1]])) if ok.size else 0.0)


def run_large_deformation(scene) -> RunResult:
    """The run function of ``study.kind = "large_deformation"`` (module docstring)."""
    from experiments.calibration.case_model import CaseModel
    from experiments.calibration.staircase import level_states
    from experiments.run.build import load_direction
    from experiments.run.references import fem_problem, path_factors, solve
    from experiments.scene.schema import AUTO

    t0 = time.perf_counter()
    changes = {}
    if scene["study.equilibrium_force_tol"] != AUTO:
        changes["equilibrium_force_tol"] = scene["study.equilibrium_force_tol"]
    row: dict = {}
    messages: list[str] = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        cm = CaseModel(scene, option_changes=changes or None)
        model = cm.model()
        mesh, contact = cm.mesh, cm.contact
        problem = fem_problem(scene, mesh, contact)
        factors = path_factors(problem, "neo_hookean")[1:]
        n_levels = len(factors)
        height = body_height(mesh.points)
        refs, curves = {}, []
        for kind in scene["references.models"]:
            key = f"fem_{kind}"
            t1 = time.perf_counter()
            try:
                res = solve(problem, kind, partial=True)
            except Exception as exc:  # nothing converged: reported, the run goes on
                row[f"status.{key}"] = "failed"
                messages.append(f"{key}: {type(exc).__name__}: {exc}")
                continue
            row[f"time.{key}"] = time.perf_counter() - t1
            stopped = res.info.get("stopped")
            row[f"status.{key}"] = "failed" if stopped else "ok"
            if stopped:
                messages.append(f"{key}: SolverError: {stopped}")
            refs[kind] = _reference_states(problem, mesh, res, n_levels)
            row[f"metric.{key}.newton_iterations"] = int(np.sum(res.newton_iterations))
            curves.append(pd.DataFrame({"model": key, "time": np.asarray(res.load_factors),
                                        "force": np.asarray(res.force),
                                        "displacement": np.asarray(res.displacement)}))
        control = scene["study.control"]
        d_hat = load_direction(scene)
        if control == "displacement":
            levels = np.abs(factors * _path_peak(problem))
        else:
            driver = scene["study.reference.model"]
            if driver not in refs:
                raise SceneError(f"study.control = 'force' needs the forces of "
                                 f"study.reference.model = {driver!r}, whose path is missing")
            levels = np.abs(refs[driver]["force"])
            levels = levels[np.isfinite(levels)]
        t2 = time.perf_counter()
        st = level_states(model, levels, control, d_hat, scene["study.hold"])
        row["time.solve"] = time.perf_counter() - t2
    hca = _padded(st, n_levels)
    traj = st.trajectory
    status = {"ok": "ok", "unstable": "unstable"}.get(traj.status, "failed")
    if traj.status != "ok":
        messages.insert(0, f"{traj.status}: {traj.message}")
    n_hca, d_max = _reached(hca)
    row.update({
        "metric.hca.levels_reached": n_hca,
        "metric.hca.compression_reached": d_max / height,
        "metric.hca.secant_ratio": M.secant_ratio(hca["displacement"], hca["force"]),
        "metric.hca.equilibrium": int(bool(traj.equilibrium)),
        "metric.hca.n_steps": int(traj.n_steps),
        "metric.hca.dt": float(traj.dt),
        "metric.hca.n_nodes": int(mesh.n_nodes),
        "time.per_step": float(traj.wall_time_per_step),
    })
    if scene["load.control"] == "displacement":  # the punch's depth at each state
        depth = np.abs(factors * _path_peak(problem))
    else:  # a force path: the driving reference's contact displacement
        depth = refs.get(scene["study.reference.model"], {}).get(
            "displacement", np.full(n_levels, np.nan))
    fields = {"levels": np.asarray(factors, float), "compression": depth / height,
              "height": np.asarray(height),
              "hca_displacement": hca["displacement"], "hca_force": hca["force"],
              "hca_fields": hca["field"]}
    for kind, ref in refs.items():
        key = f"fem_{kind}"
        n_ref, d_ref = _reached(ref)
        row[f"metric.{key}.levels_reached"] = n_ref
        row[f"metric.{key}.compression_reached"] = d_ref / height
        row[f"metric.{key}.secant_ratio"] = M.secant_ratio(ref["displacement"], ref["force"])
        errs = M.level_errors(hca, ref)
        for e in ERROR_KINDS:
            fields[f"err_{kind}_{e}"] = errs[e]
            vals = errs[e][np.isfinite(errs[e])]
            row[f"metric.{key}.{e}_last"] = float(vals[-1]) if vals.size else float("nan")
        row[f"metric.{key}.field_rms_max"] = float(np.nanmax(errs["field_rms"])) if np.any(
            np.isfinite(errs["field_rms"])) else float("nan")
        fields.update({f"ref_{kind}_displacement": ref["displacement"],
                       f"ref_{kind}_force": ref["force"], f"ref_{kind}_fields": ref["field"]})
    time_of = np.r_[0.0, factors]
    curves.insert(0, pd.DataFrame({"model": "hca", "time": time_of[:n_hca + 1],
                                   "force": np.r_[0.0, hca["force"][:n_hca]],
                                   "displacement": np.r_[0.0, hca["displacement"][:n_hca]]}))
    X = np.asarray(model.X)
    fields.update({"rest_points": X, "points": np.asarray(traj.final_positions),
                   "faces": np.asarray(traj.faces if traj.faces is not None
                                       else np.zeros((0, 3)), dtype=np.int64),
                   "temperature": np.asarray(traj.temperature),
                   "supports": np.asarray(cm.supports, dtype=np.int64),
                   "contact": np.asarray(contact, dtype=np.int64)})
    row["status"] = status
    row["message"] = "; ".join(m for m in messages if m)[:2000]
    row["time.setup"] = time.perf_counter() - t0 - row["time.solve"]
    return RunResult(row, pd.concat(curves, ignore_index=True), fields)


def _path_peak(problem) -> float:
    """The magnitude of the path's peak (the punch depth in m, or the force in N)."""
    load = problem.load
    return float(np.linalg.norm(getattr(load, "displacement", getattr(load, "force", 0.0))))


def _padded(st, n: int) -> dict:
    """The staircase states padded with NaN to the path's ``n`` states."""
    k = len(st.displacement)
    out = {"displacement": np.full(n, np.nan), "force": np.full(n, np.nan),
           "field": np.full((n,) + st.field.shape[1:], np.nan)}
    out["displacement"][:k] = np.abs(st.displacement)
    out["force"][:k] = np.abs(st.force)
    out["field"][:k] = st.field
    return out


def preflight(scene, pending=None) -> None:
    """A path with recorded states, its references consistent, the force driver among them."""
    from experiments.run.references import check_path_keys

    where = f"{scene.source or scene.name}: "
    check_path_keys(scene)
    if not scene["references.load_factors"]:
        raise SceneError(f"{where}references.load_factors must list the states of the path "
                         "for study.kind = 'large_deformation', got []")
    if not scene["references.models"]:
        raise SceneError(f"{where}references.models must name at least one reference for "
                         "study.kind = 'large_deformation', got []")
    if scene["study.control"] == "force" and (
            scene["study.reference.model"] not in scene["references.models"]):
        raise SceneError(f"{where}study.control = 'force' takes its levels from "
                         f"study.reference.model = {scene['study.reference.model']!r}, which "
                         f"must be one of references.models {scene['references.models']}")
