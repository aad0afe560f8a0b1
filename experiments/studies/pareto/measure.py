"""One run of the speed-against-error study: a configuration measured on a validation case.

The run's scene is the configuration (``study.model`` and the model.*, geometry.* or
references.* keys it sets) on the case (its load). It is measured against the study's FEM
reference: the same case with the ``study.reference.*`` settings, read at the nodes of the
surface net of level ``study.reference.surface_level`` (experiments.calibration.target, so
every configuration of a case shares one cached solve). It reports

- the error against the reference: relative RMS field error at the final load (the headline),
  relative contact-displacement error, relative RMS curve error at the reference's load levels;
- wall times per time step, per *update* (from rest to the §4 equilibrium at the final load,
  median of ``study.repeats``; one FEM solve), and per load curve (the quasi-static staircase;
  the FEM load path).
"""

from __future__ import annotations

import time
import warnings

import numpy as np

from experiments.calibration.case_model import CaseModel
from experiments.calibration.fit import case_errors
from experiments.calibration.staircase import Staircase, kinematic_ramp, quasi_static_response
from experiments.calibration.target import Reference, fem_target, load_levels
from experiments.run.result import RunResult, empty_curves

__all__ = ["reference_scene", "study_reference", "surface_run", "fem_run", "run_pareto"]

#: the study.reference.* keys -> the scene keys they set on the reference's scene
_REFERENCE_KEYS = {"study.reference.surface_level": "geometry.level",
                   "study.reference.level": "references.level",
                   "study.reference.order": "references.order",
                   "study.reference.n_layers": "references.n_layers",
                   "study.reference.grading": "references.grading"}


def reference_scene(scene):
    """The scene of the run's FEM reference: its case with the study.reference.* settings
    (a plain scene)."""
    from experiments.scene.scene import load_scene

    given = {k: v for k, v in scene.given.items()
             if not k.startswith("study.") and k not in ("name", "model.calibration")}
    given.update({key: scene[k] for k, key in _REFERENCE_KEYS.items()})
    return load_scene(given, name=f"{scene.name}-reference")


def study_reference(scene) -> tuple[Reference, np.ndarray]:
    """(the reference of the run, the points its errors are taken at (n, 3))."""
    from experiments.run.build import build_mesh

    rsc = reference_scene(scene)
    ref = fem_target(rsc, scene["study.reference.model"], "last_four")
    return ref, np.asarray(build_mesh(rsc).points)


def _at_eval_points(X_eval, mesh, U):
    """A field on ``mesh`` nodes read at the evaluation points (identity on the same mesh)."""
    from experiments.run.metrics import interpolate_on_surface

    P = np.asarray(mesh.points)
    if P.shape == X_eval.shape and np.allclose(P, X_eval):
        return np.asarray(U)
    return interpolate_on_surface(X_eval, P, np.asarray(mesh.faces), np.asarray(U))


def surface_run(scene, ref: Reference, X_eval) -> dict:
    """The surface model of ``scene`` (calibrated by model.calibration when set): its load
    curve through the reference's levels, and ``study.repeats`` timed updates."""
    hold, repeats = scene["study.hold"], scene["study.repeats"]
    cm = CaseModel(scene)
    model = cm.model()
    t0 = time.perf_counter()
    d, _, traj_c = quasi_static_response(model, ref.forces, ref.direction, hold)
    t_curve = time.perf_counter() - t0
    walls, steps = [], []
    traj = None
    F = float(ref.forces[-1])
    for _ in range(repeats):
        model = cm.model()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            t0 = time.perf_counter()
            prot = Staircase((F,), hold, ref.direction, kinematic_ramp(model, (F,)))
            traj = model.simulate(prot, record_every=10 ** 9, on_instability="return")
            walls.append(time.perf_counter() - t0)
        steps.append(traj.wall_time_per_step)
    U = _at_eval_points(X_eval, cm.mesh, np.asarray(traj.final_positions) - model.X)
    ok = traj.status == "ok" and traj_c.status == "ok" and np.all(np.isfinite(U))
    status = "ok" if ok else (traj.status if traj.status != "ok" else traj_c.status)
    if ok and not (traj.equilibrium and traj_c.equilibrium):
        status = "no_equilibrium"
    c = model.contact
    e = case_errors(np.r_[d[:-1], float((traj.final_positions[c] - model.X[c])
                                        @ ref.direction)], U, ref)
    return {"status": status, "message": traj.message[:200],
            "equilibrium": bool(traj.equilibrium), "n_steps": int(traj.n_steps),
            "dt": float(traj.dt), "n_nodes": int(cm.mesh.n_nodes),
            "time_update": float(np.median(walls)), "time_step": float(np.median(steps)),
            "time_curve": t_curve, **e}


def fem_run(scene, ref: Reference, X_eval) -> dict:
    """The FEM solve of ``scene`` (``study.model`` fem_linear, fem_linear_prefactored or
    fem_svk on its references.* keys)."""
    from experiments.run.build import build_contact, build_mesh
    from experiments.run.references import fem_problem, prefactored_solve_time, solve

    kind = scene["study.model"]
    repeats = scene["study.repeats"]
    mesh = build_mesh(scene)
    problem = fem_problem(scene, mesh, build_contact(scene, mesh))
    n = mesh.n_nodes
    F = float(ref.forces[-1])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if kind == "fem_svk":
            res = solve(problem, "svk")
            levels = load_levels(len(res.force) - 1, "last_four")
            disp = np.asarray(res.displacement)
            d = (disp[levels] if len(levels) == len(ref.forces) else
                 np.interp(ref.forces, np.abs(np.asarray(res.force)), disp))
            t_update = t_curve = float(res.wall_time)
            t_step = float(np.median(res.step_wall_times))
        else:  # timed: every repeat is solved, not read from the cache
            walls = []
            for _ in range(repeats):
                res = solve(problem, "linear", cache=False)
                walls.append(res.wall_time)
            d = float(res.displacement[-1]) * ref.forces / F
            t_update = t_curve = t_step = float(np.median(walls))
            if kind == "fem_linear_prefactored":
                t_update = t_step = prefactored_solve_time(problem, repeats)
                t_curve = t_update * len(ref.forces)
    U = np.asarray(res.surface_displacement[-1])[:n]
    e = case_errors(d, U, ref)
    return {"status": "ok", "message": "", "equilibrium": True, "n_steps": 1, "dt": np.nan,
            "n_nodes": int(res.n_dofs // 3), "time_update": t_update, "time_step": t_step,
            "time_curve": t_curve, "time_mesh": problem.mesh_time, **e}


_METRICS = ("equilibrium", "n_steps", "dt", "n_nodes", "curve_rms", "field_rms", "field_max",
            "contact")
_TIMES = ("update", "step", "curve", "mesh")


def run_pareto(scene) -> RunResult:
    """The run function of ``study.kind = "pareto"``: ``metric.pareto.*`` (the errors and
    counts of :func:`surface_run` / :func:`fem_run`) and ``time.update``, ``time.step``,
    ``time.curve`` (and ``time.mesh`` for FEM); status ok, no_equilibrium, unstable or
    failed."""
    ref, X_eval = study_reference(scene)
    if scene["study.model"] == "surface":
        r = surface_run(scene, ref, X_eval)
    else:
        r = fem_run(scene, ref, X_eval)
    row = {"status": r["status"], "message": r["message"]}
    row.update({f"metric.pareto.{k}": r[k] for k in _METRICS})
    row.update({f"time.{k}": r[f"time_{k}"] for k in _TIMES if f"time_{k}" in r})
    return RunResult(row, empty_curves(), {})
