"""The real run function: one scene through the heat-analogy model and its FEM references.

:func:`simulate_scene` (the run function of ``study.kind = "scene"``) builds the model
(experiments.run.build), runs the load protocol, solves the linear, SVK and/or neo-Hookean
references (``references.models``) at the peak load (experiments.run.references, through the
FEM cache of the run context; under displacement control the patch is a rigid punch,
``references.punch``), and returns a RunResult with

- row: ``status`` (of the HCA run: ok, unstable, failed), ``status.fem_<kind>`` (ok or
  failed: a reference that cannot be solved, e.g. SVK past its limit point, is reported
  there and in the message, naming the step and the limit stretch, and the HCA result is
  kept; the converged part of its path is still a curve, with
  ``metric.fem_<kind>.reached_displacement``), ``metric.hca.*`` (contact
  displacement at the peak, peak force, steps, dt, nonlinearity
  index, equilibrium/drift flags), ``metric.<ref>.*`` (field RMS/max error, curve L2
  error, stiffness ratio, nonlinearity, contact displacement, Newton iterations; for the
  co-rotational peer its factorisations) and ``time.*`` (setup, solve, per_step, <ref>)
  wall times, where ``<ref>`` is ``fem_<kind>`` or, for the peers of experiments.run.peers,
  ``condensed_linear`` / ``fem_corotational``; the condensed peer adds its precompute
  ``time.condensed_linear.precompute`` (s) and ``metric.condensed_linear.memory_bytes``;
- curves: ``hca`` (time, force, displacement) and ``<ref>`` (pseudo-time = load factor
  times the loading time);
- fields: the arrays of ``fields/<run_id>.npz`` (docs/CONTRACT.md).
"""

from __future__ import annotations

import time
import warnings

import numpy as np
import pandas as pd

from experiments.run import metrics as M
from experiments.run.build import build_model, build_protocol, conductivity_field, load_direction
from experiments.run.peers import CURVE_NAMES, reference_name
from experiments.run.references import check_path_keys, run_reference
from experiments.run.result import RunResult
from experiments.scene.scene import Scene
from experiments.studies.study import Study

__all__ = ["simulate_scene", "compare_time", "SCENE"]


def compare_time(protocol) -> float:
    """End of loading and hold (before unloading): where HCA is compared with FEM."""
    t, t_end = 0.0, 0.0
    for seg in protocol.segments:
        if seg.kind == "unload":
            break
        t += seg.duration
        t_end = t
    return t_end


def _warning_text(caught) -> str:
    seen = []
    for w in caught:
        txt = f"{w.category.__name__}: {w.message}"
        if txt not in seen:
            seen.append(txt)
    text = "; ".join(seen)
    return text if len(text) < 500 else text[:497] + "..."


def simulate_scene(scene: Scene) -> RunResult:
    """Run ``scene`` (model + requested references); see the module docstring."""
    t0 = time.perf_counter()
    row: dict = {}
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        model, mesh, supports, contact = build_model(scene)
        protocol = build_protocol(scene)
        t_cmp = compare_time(protocol)
        n_snap = scene["model.snapshots"]
        snap_times = list(np.linspace(0.0, protocol.duration, n_snap + 1)[1:]) if n_snap else []
        outs = sorted(set(snap_times + [t_cmp]))
        row["time.setup"] = time.perf_counter() - t0
        t1 = time.perf_counter()
        traj = model.simulate(protocol, output_times=outs,
                              record_every=scene["model.record_every"],
                              on_instability="return")
        row["time.solve"] = time.perf_counter() - t1
    status = {"ok": "ok", "unstable": "unstable"}.get(traj.status, "failed")
    messages = [f"{traj.status}: {traj.message}" if status == "failed" else traj.message]
    X = np.asarray(traj.rest_points if traj.rest_points is not None else mesh.points)
    P_cmp = _positions_at(traj, t_cmp)
    u_hca = P_cmp - X
    d_hat = load_direction(scene)
    d_cmp = float(u_hca[contact] @ d_hat)
    f = np.asarray(traj.force)
    d = np.asarray(traj.displacement)
    row.update({
        "metric.hca.contact_displacement": d_cmp,
        "metric.hca.peak_force": float(np.max(np.abs(f))) if len(f) else float("nan"),
        "metric.hca.final_displacement": float(d[-1]) if len(d) else float("nan"),
        "metric.hca.max_displacement": float(np.max(np.linalg.norm(u_hca, axis=1))),
        "metric.hca.max_temperature": float(np.max(traj.temperature)),
        "metric.hca.n_steps": int(traj.n_steps),
        "metric.hca.dt": float(traj.dt),
        "metric.hca.equilibrium": int(bool(traj.equilibrium)),
        "metric.hca.drifting": int(bool(traj.drifting)),
        "metric.hca.nonlinearity": M.nonlinearity_index(d, f),
        "metric.hca.n_nodes": int(mesh.n_nodes),
        "time.per_step": float(traj.wall_time_per_step),
    })
    curves = [pd.DataFrame({"model": "hca", "time": traj.times, "force": f,
                            "displacement": d})]
    fields = _fields(scene, model, traj, mesh, contact, supports, snap_times)
    baseline = None
    if scene["references.mass_spring"]:
        baseline = _run_mass_spring(scene, model, mesh, supports, contact, protocol, t_cmp,
                                    outs, row, caught)
        if baseline is not None:
            curves.append(baseline[0])
            fields["mass_spring_displacement"] = np.asarray(baseline[1])
    if status != "failed":
        for kind in scene["references.models"]:
            key = reference_name(kind)
            t2 = time.perf_counter()
            with warnings.catch_warnings(record=True) as caught_fem:
                warnings.simplefilter("always")
                try:
                    res, _, u_ref = run_reference(scene, kind, mesh, contact, partial=True)
                except Exception as exc:  # the HCA result stays; the reference is reported
                    row[f"status.{key}"] = "failed"
                    messages.append(f"{key}: {type(exc).__name__}: {exc}")
                    continue
                finally:
                    caught.extend(caught_fem)
            row[f"time.{key}"] = time.perf_counter() - t2
            row.update(_cost_columns(key, res))
            fd, ff = np.asarray(res.displacement), np.asarray(res.force)
            lf = np.asarray(getattr(res, "load_factors", np.linspace(0, 1, len(fd))))
            if res.info.get("stopped"):  # its converged states are kept as its curve
                row[f"status.{key}"] = "failed"
                row[f"metric.{key}.reached_displacement"] = float(fd[-1])
                messages.append(f"{key}: SolverError: {res.info['stopped']}")
                curves.append(pd.DataFrame({"model": key, "time": lf * t_cmp, "force": ff,
                                            "displacement": fd}))
                continue
            row[f"status.{key}"] = "ok"
            rms, mx = M.field_errors(u_hca, u_ref, fd[-1])
            row.update({
                f"metric.{key}.contact_displacement": float(fd[-1]),
                f"metric.{key}.disp_rms": rms,
                f"metric.{key}.disp_max": mx,
                f"metric.{key}.curve_l2": M.curve_l2_error(d, f, fd, ff),
                f"metric.{key}.stiffness_ratio": M.stiffness_ratio(d, f, fd, ff),
                f"metric.{key}.nonlinearity": M.nonlinearity_index(fd, ff),
                f"metric.{key}.newton_iterations": int(np.sum(res.newton_iterations)),
            })
            row.update({f"metric.{key}.{k}": v
                        for k, v in res.info.get("mesh_quality", {}).items()})
            curves.append(pd.DataFrame({"model": key, "time": lf * t_cmp, "force": ff,
                                        "displacement": fd}))
            fields[f"{key}_displacement"] = np.asarray(u_ref)
            if baseline is not None:
                c_ms, u_ms = baseline
                rms_ms, mx_ms = M.field_errors(u_ms, u_ref, fd[-1])
                row.update({
                    f"metric.mass_spring.{key}_disp_rms": rms_ms,
                    f"metric.mass_spring.{key}_disp_max": mx_ms,
                    f"metric.mass_spring.{key}_curve_l2": M.curve_l2_error(
                        c_ms["displacement"], c_ms["force"], fd, ff),
                })
    messages.append(_warning_text(caught))
    row["status"] = status
    row["message"] = "; ".join(m for m in messages if m)
    return RunResult(row, pd.concat(curves, ignore_index=True), fields)


def _cost_columns(key: str, res) -> dict:
    """The precompute cost of a peer reference (experiments.run.peers) as columns:
    ``time.<key>.precompute`` (s), ``metric.<key>.memory_bytes`` (bytes kept between
    updates: LU factor and compliance columns), and the factorisations of a co-rotational
    solve as ``metric.<key>.factorisations`` (solver costs: their golden tolerance is loose)."""
    info = res.info or {}
    out = {}
    if "seconds_precompute" in info:
        out[f"time.{key}.precompute"] = float(info["seconds_precompute"])
    if "bytes_precompute" in info:
        out[f"metric.{key}.memory_bytes"] = int(info["bytes_precompute"])
    if "factorisations" in info and key in CURVE_NAMES.values():  # the peers only
        out[f"metric.{key}.factorisations"] = int(info["factorisations"])
    return out


def _run_mass_spring(scene, model, mesh, supports, contact, protocol, t_cmp, outs, row,
                     caught):
    """The mass-spring baseline (heatsim closure M) on the same scene; (curve, u at t_cmp)."""
    from heatsim.model.mass_spring import mass_spring_model

    t0 = time.perf_counter()
    try:
        ms = mass_spring_model(mesh, supports, contact, model.params, model.options)
        with warnings.catch_warnings(record=True) as w:
            warnings.simplefilter("always")
            tr = ms.simulate(protocol, output_times=outs,
                             record_every=scene["model.record_every"], on_instability="return")
        caught.extend(w)
    except Exception as exc:  # reported, the HCA result stays
        row["status.mass_spring"] = "failed"
        row["message.mass_spring"] = f"{type(exc).__name__}: {exc}"
        return None
    row["time.mass_spring"] = time.perf_counter() - t0
    row["status.mass_spring"] = {"ok": "ok", "unstable": "unstable"}.get(tr.status, "failed")
    f, d = np.asarray(tr.force), np.asarray(tr.displacement)
    u = _positions_at(tr, t_cmp) - np.asarray(mesh.points)
    row.update({
        "metric.mass_spring.contact_displacement": float(u[contact] @ load_direction(scene)),
        "metric.mass_spring.n_steps": int(tr.n_steps),
        "metric.mass_spring.nonlinearity": M.nonlinearity_index(d, f),
    })
    curve = pd.DataFrame({"model": "mass_spring", "time": tr.times, "force": f,
                          "displacement": d})
    return curve, u


def _positions_at(traj, t: float) -> np.ndarray:
    keys = np.asarray(sorted(traj.positions))
    k = keys[np.argmin(np.abs(keys - t))]
    return np.asarray(traj.positions[float(k)])


def _fields(scene, model, traj, mesh, contact, supports, snap_times) -> dict:
    X = np.asarray(mesh.points)
    k = np.broadcast_to(np.asarray(conductivity_field(scene, mesh), float), (len(X),))
    faces = traj.faces if traj.faces is not None else np.zeros((0, 3), np.int64)
    out = {
        "rest_points": X,
        "points": np.asarray(traj.final_positions),
        "faces": np.asarray(faces, dtype=np.int64),
        "temperature": np.asarray(traj.temperature),
        "conductivity": np.ascontiguousarray(k),
        "supports": np.asarray(supports, dtype=np.int64),
        "contact": np.asarray(contact, dtype=np.int64),
    }
    if snap_times:
        keys = sorted(t for t in traj.positions)
        ts = [min(keys, key=lambda x, t=t: abs(x - t)) for t in snap_times]
        out["snapshots_times"] = np.asarray(ts)
        out["snapshots_points"] = np.stack([traj.positions[t] for t in ts])
        temps = getattr(traj, "temperatures", {}) or {}
        if all(t in temps for t in ts):
            out["snapshots_temperature"] = np.stack([temps[t] for t in ts])
    return out


def _scene_preflight(scene, pending=None) -> None:
    """The references.* keys of the load path are consistent (check_path_keys)."""
    check_path_keys(scene)


#: the study of ``study.kind = "scene"``
SCENE = Study("scene", simulate_scene, preflight=_scene_preflight,
              doc="the surface model and the FEM references the scene asks for "
                  "(experiments.run.simulate)")
