"""One run of the speed-against-error study: a configuration measured on a validation case.

The run's scene is the configuration (``study.model`` and the model.*, geometry.* or
references.* keys it sets) on the case (its load: force or displacement control at the
contact patch). It is measured against the study's FEM reference: the same case with the
``study.reference.*`` settings (model, order, layers, grading), read at the nodes of the
surface net of level ``study.reference.surface_level`` (experiments.calibration.target, so
every configuration of a case shares one cached solve). The surface models are measured by
:mod:`.surface`, the FEM configurations by :mod:`.fem`. A run reports

- the error against the reference (:func:`run_errors`): relative RMS field error at the final
  load (the headline; relative to the reference contact displacement), the contact error and
  the RMS curve error at the reference's load levels (relative to the reference's final
  contact displacement under force control, to its final contact force under displacement
  control: the force error at matched displacement);
- the cost: precompute (s), memory (bytes), time per update, per step and per load curve (s).
"""

from __future__ import annotations

import numpy as np

from experiments.calibration.fit import case_errors
from experiments.calibration.target import Reference, fem_target
from experiments.run.result import RunResult, empty_curves

__all__ = ["reference_scene", "study_reference", "run_errors", "run_pareto"]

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


def _levels(ref: Reference, control: str) -> np.ndarray:
    """The load levels (N or m, magnitudes along the load direction) of the reference."""
    return np.abs(ref.forces) if control == "force" else np.abs(ref.displacement)


def run_errors(control: str, response, U, ref: Reference) -> dict:
    """Errors of a run against ``ref``: ``case_errors`` under force control (``response`` =
    contact displacement at the levels); under displacement control ``response`` is the
    contact force at the levels and ``curve_rms`` / ``contact`` are force errors relative to
    the reference's final force (the field error is still relative to its displacement)."""
    if control == "force":
        return case_errors(response, U, ref)
    e = case_errors(ref.displacement, U, ref)
    f_ref = np.abs(ref.forces)
    fs = float(f_ref[-1])
    r = np.asarray(response, float)
    e["curve_rms"] = float(np.sqrt(np.mean((r - f_ref) ** 2)) / fs)
    e["contact"] = float((r[-1] - f_ref[-1]) / fs)
    return e


def _at_eval_points(X_eval):
    def at_eval(mesh, U):
        """A field on ``mesh`` nodes read at the evaluation points (identity on the same
        mesh)."""
        from experiments.run.metrics import interpolate_on_surface

        P = np.asarray(mesh.points)
        if P.shape == X_eval.shape and np.allclose(P, X_eval):
            return np.asarray(U)
        return interpolate_on_surface(X_eval, P, np.asarray(mesh.faces), np.asarray(U))
    return at_eval


_METRICS = ("equilibrium", "n_steps", "dt", "n_nodes", "curve_rms", "field_rms", "field_max",
            "contact", "memory_bytes", "memory_precompute_bytes", "factorisations")
_TIMES = ("update", "step", "curve", "mesh", "precompute", "reference", "update_general")


def run_pareto(scene) -> RunResult:
    """The run function of ``study.kind = "pareto"``: ``metric.pareto.*`` (the errors, counts
    and memory of :func:`.surface.surface_run` / :func:`.fem.fem_run`) and ``time.update``,
    ``time.step``, ``time.curve``, ``time.precompute``, ``time.reference`` (the reference
    solve's own wall time; ``time.mesh`` for FEM); status ok, no_equilibrium, unstable or
    failed."""
    from experiments.studies.pareto.fem import fem_run
    from experiments.studies.pareto.surface import surface_run

    ref, X_eval = study_reference(scene)
    control = scene["load.control"]
    levels = _levels(ref, control)
    at_eval = _at_eval_points(X_eval)
    if scene["study.model"] == "surface":
        r = surface_run(scene, levels, ref.direction, control, at_eval)
    else:
        r = fem_run(scene, levels, at_eval)
    r.update(run_errors(control, r["response"], r["U"], ref))
    r["time_reference"] = float(ref.meta.get("wall_time", np.nan))
    row = {"status": r["status"], "message": r["message"]}
    row.update({f"metric.pareto.{k}": r[k] for k in _METRICS if k in r})
    row.update({f"time.{k}": r[f"time_{k}"] for k in _TIMES if f"time_{k}" in r})
    return RunResult(row, empty_curves(), {})
