"""Speed against error: every surface model and the coarser FEM solves against the finest
St Venant-Kirchhoff reference (docs/SPEED_VS_ERROR.md).

Validation scenes: the superquadric cushion of ``experiments/scenes/validation_superquadric``
with a fixed contact radius (the patch is the same physical area at every mesh level), loaded
compressive and tensile at a small and a large force. For each configuration (closure,
calibrated parameter set, mesh level, heat solve, time step, integrator; or FEM kind, level,
layers) and each scene the study measures

- the error against the finest SVK reference at the level-0 surface nodes (models on other
  meshes are read at those points by closest-point interpolation): relative RMS field error at
  the final load (the headline ``error``), relative contact-displacement error, relative RMS
  curve error at the reference's load levels;
- wall times: per time step, per *update* (from rest to the §4 equilibrium at the final load,
  median of ``repeats``; one FEM solve), and per load curve (the quasi-static staircase; the
  FEM load path).

:func:`run_study` writes ``results/pareto/pareto.csv`` (one row per configuration and scene),
``summary.csv`` (one row per configuration: median times, mean and max errors over scenes)
and ``front.csv`` (the Pareto-optimal configurations, update time against mean error), all
atomically, and ``metadata.json``. :func:`budget_table` gives the most accurate configuration
for each time budget per update, as Markdown for ``results/REPORT.md``.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from experiments.calibration.calibration import (
    CaseModel,
    Reference,
    Staircase,
    calibrate,
    case_errors,
    case_scene,
    kinematic_ramp,
    quasi_static_response,
    save_calibration,
    standard_cases,
    svk_reference,
)
from experiments.catalogue import REPO_ROOT, SHIPPED_SCENES

__all__ = [
    "SCENE",
    "CONTACT_RADIUS",
    "BUDGETS",
    "Configuration",
    "base_scene",
    "validation_cases",
    "configurations",
    "pareto_front",
    "summarise",
    "budget_table",
    "budget_markdown",
    "report_section",
    "run_study",
]

SCENE = SHIPPED_SCENES / "validation_superquadric.toml"
#: contact patch radius (m): just past the level-0 contact one-ring (8.4-9.3 mm), so the FEM
#: patch is the same physical area (the level-0 fan) on the refined FEM surfaces
CONTACT_RADIUS = 0.0095
#: time budgets per update (s) of the REPORT.md table
BUDGETS = (1e-3, 1e-2, 1e-1, 1.0)
#: small and large load (N): about 1 % and 5-10 % of the cushion height at the contact
SMALL, LARGE = 0.05, 0.2
#: closures calibrated (E has no equilibrium under a normal point load on the flat top: its
#: springs resist only to second order and the thermal push snaps it, docs/SPEED_VS_ERROR.md)
CALIBRATED = ("A", "T", "M")
#: equilibrium force tolerance of the calibration runs (the §4 value 1e-6 costs 2x for T)
CALIBRATION_FORCE_TOL = 1e-5


def base_scene(quick: bool = False):
    """The validation scene with the fixed contact radius and 8 SVK load steps (``quick``: the
    10 x 10 ring net)."""
    from experiments.scene.scene import load_scene

    # P1, uniform layers: the FEM configurations and the level-1 "finest SVK" reference of
    # docs/SPEED_VS_ERROR.md (the validation scene itself now asks for the P2 reference)
    over = {"contact.radius": CONTACT_RADIUS, "load.peak": SMALL, "references.svk_steps": 8,
            "references.models": [], "references.order": 1, "references.grading": 1.0}
    if quick:  # the 102-node net (10 x 10 rings), for a study under a minute
        over.update({"geometry.n_u": 10, "geometry.n_v": 10})
    return load_scene(SCENE, overrides=over, name="pareto-quick" if quick else "pareto")


def validation_cases(quick: bool = False) -> list[tuple[str, dict]]:
    """(name, scene overrides): compressive and tensile, small and large."""
    cases = [("compressive_small", {"load.direction": "compressive", "load.peak": SMALL}),
             ("compressive_large", {"load.direction": "compressive", "load.peak": LARGE}),
             ("tensile_small", {"load.direction": "tensile", "load.peak": SMALL}),
             ("tensile_large", {"load.direction": "tensile", "load.peak": LARGE})]
    return cases[:2] if quick else cases


@dataclass(frozen=True)
class Configuration:
    """One model setting of the study.

    kind : "surface" or "fem"; closure ("A", "T", "E", "M") and ``calibrated`` for surface
    models; ``level`` the surface mesh level (surface) or the FEM surface refinement level;
    ``heat`` and ``heat_options`` (relaxation sweeps), ``safety`` (time step = safety x the §5
    bound), ``integrator``; for FEM ``fem`` ("linear", "linear_prefactored", "svk") and
    ``n_layers``.
    """

    name: str
    kind: str
    closure: str = ""
    calibrated: bool = True
    level: int = 0
    heat: str = "steady"
    heat_options: dict = field(default_factory=dict)
    safety: float = 0.9
    integrator: str = "forward_euler"
    fem: str = ""
    n_layers: int = 3
    hold: float | None = None

    def describe(self) -> dict:
        return {"config": self.name, "kind": self.kind, "closure": self.closure,
                "calibrated": self.calibrated, "level": self.level, "heat": self.heat,
                "sweeps": self.heat_options.get("sweeps", ""), "safety": self.safety,
                "integrator": self.integrator, "fem": self.fem, "n_layers": self.n_layers}


def configurations(quick: bool = False) -> list[Configuration]:
    """The study's configurations (``quick``: a handful at level 0)."""
    S = Configuration
    if quick:
        return [S("A-paper", "surface", "A", calibrated=False),
                S("A-cal", "surface", "A"), S("T-cal", "surface", "T"),
                S("M-cal", "surface", "M"),
                S("fem-linear-L0", "fem", fem="linear", level=0)]
    out = [S("A-paper", "surface", "A", calibrated=False),
           S("A-cal", "surface", "A"),
           S("A-cal-implicit", "surface", "A", heat="implicit"),
           S("A-cal-explicit", "surface", "A", heat="explicit"),
           S("A-cal-relax1", "surface", "A", heat="relaxation", heat_options={"sweeps": 1}),
           S("A-cal-relax5", "surface", "A", heat="relaxation", heat_options={"sweeps": 5}),
           S("A-cal-relax20", "surface", "A", heat="relaxation", heat_options={"sweeps": 20}),
           S("A-cal-halfdt", "surface", "A", safety=0.45),
           S("A-cal-symplectic", "surface", "A", integrator="symplectic_euler"),
           S("T-cal", "surface", "T"),
           S("T-paper", "surface", "T", calibrated=False),
           S("E-default", "surface", "E", calibrated=False, hold=1.0),
           S("M-cal", "surface", "M"),
           S("A-cal-L1", "surface", "A", level=1),
           S("A-cal-relax5-L1", "surface", "A", level=1, heat="relaxation",
             heat_options={"sweeps": 5}),
           S("M-cal-L1", "surface", "M", level=1),
           S("fem-linear-L0", "fem", fem="linear", level=0),
           S("fem-linear-prefactored-L0", "fem", fem="linear_prefactored", level=0),
           S("fem-linear-L1", "fem", fem="linear", level=1),
           S("fem-linear-prefactored-L1", "fem", fem="linear_prefactored", level=1),
           S("fem-svk-L0-2layers", "fem", fem="svk", level=0, n_layers=2),
           S("fem-svk-L0", "fem", fem="svk", level=0)]
    return out


# ------------------------------------------------------------------------------- Pareto
def pareto_front(times, errors) -> np.ndarray:
    """Boolean mask of the points not dominated in (time, error), both to be minimised
    (a point is dominated when another is no slower and no less accurate, and better in one)."""
    t = np.asarray(times, float)
    e = np.asarray(errors, float)
    ok = np.isfinite(t) & np.isfinite(e)
    mask = np.zeros(len(t), dtype=bool)
    idx = np.flatnonzero(ok)
    order = idx[np.lexsort((e[idx], t[idx]))]
    best = np.inf
    for i in order:  # sorted by time: on the front iff strictly more accurate than all faster
        if e[i] < best:
            mask[i] = True
            best = e[i]
    return mask


def summarise(rows: pd.DataFrame) -> pd.DataFrame:
    """One row per configuration: median times, mean/max errors over the scenes, front flag."""
    ok = rows[rows["status"] == "ok"]
    desc = [c for c in ("config", "kind", "closure", "calibrated", "level", "heat", "sweeps",
                        "safety", "integrator", "fem", "n_layers") if c in rows]
    agg = ok.groupby("config").agg(
        time_update=("time_update", "median"), time_step=("time_step", "median"),
        time_curve=("time_curve", "median"), error=("error", "mean"),
        error_max=("error", "max"), contact_error=("contact_abs", "mean"),
        curve_error=("curve_rms", "mean"), n_scenes=("scene", "count")).reset_index()
    first = rows.drop_duplicates("config")[desc]
    out = first.merge(agg, on="config", how="inner")
    n_all = rows.groupby("config")["scene"].count().rename("n_runs").reset_index()
    out = out.merge(n_all, on="config")
    out["complete"] = out["n_scenes"] == out["n_runs"]
    out["front"] = pareto_front(out["time_update"], np.where(out["complete"], out["error"],
                                                             np.nan))
    return out.sort_values("time_update").reset_index(drop=True)


def budget_table(summary: pd.DataFrame, budgets=BUDGETS, time_column: str = "time_update"
                 ) -> pd.DataFrame:
    """For each budget (s per update): the most accurate complete configuration within it."""
    rows = []
    s = summary[summary["complete"]] if "complete" in summary else summary
    for b in budgets:
        fit = s[s[time_column] <= b]
        if len(fit) == 0:
            rows.append({"budget_s": b, "config": "(none)", "error": np.nan,
                         time_column: np.nan})
            continue
        best = fit.loc[fit["error"].idxmin()]
        rows.append({"budget_s": b, "config": best["config"], "error": float(best["error"]),
                     time_column: float(best[time_column])})
    return pd.DataFrame(rows)


def budget_markdown(summary: pd.DataFrame, budgets=BUDGETS) -> str:
    """The REPORT.md table: budget, model (update = to equilibrium), and per-step reading."""
    t1 = budget_table(summary, budgets, "time_update")
    t2 = budget_table(summary, budgets, "time_step")
    lines = ["| budget per update | most accurate model (update = new equilibrium) | error "
             "| time | most accurate model (update = one time step) | error |",
             "|---|---|---|---|---|---|"]
    for (_, a), (_, b) in zip(t1.iterrows(), t2.iterrows(), strict=True):
        lines.append(f"| {_fmt_time(a['budget_s'])} | {a['config']} | {_pct(a['error'])} | "
                     f"{_fmt_time(a['time_update'])} | {b['config']} | {_pct(b['error'])} |")
    return "\n".join(lines)


def report_section(results_dir="results") -> str:
    """The ``## Speed against error`` section of results/REPORT.md, from
    ``<results_dir>/pareto/summary.csv`` only ('' when the study has not been run)."""
    path = Path(results_dir) / "pareto" / "summary.csv"
    if not path.exists():
        return ""
    s = pd.read_csv(path)
    lines = ["## Speed against error (results/pareto)", "",
             "Error: mean relative RMS surface-displacement error over the validation scenes "
             "against the finest SVK FEM (docs/SPEED_VS_ERROR.md). Update: from rest to the new "
             "equilibrium (surface models) or one FEM solve.", "",
             budget_markdown(s), "",
             "| configuration | time per update | time per step | error (mean) | error (max) "
             "| contact error | front |", "|---|---|---|---|---|---|---|"]
    for _, r in s.iterrows():
        lines.append(f"| {r['config']} | {_fmt_time(r['time_update'])} | "
                     f"{_fmt_time(r['time_step'])} | {_pct(r['error'])} | "
                     f"{_pct(r['error_max'])} | {_pct(r['contact_error'])} | "
                     f"{'yes' if str(r['front']).lower() in ('true', '1') else ''} |")
    return "\n".join(lines) + "\n"


def _pct(x) -> str:
    return "-" if not np.isfinite(x) else f"{100 * x:.1f} %"


def _fmt_time(t) -> str:
    if not np.isfinite(t):
        return "-"
    if t < 1e-3:
        return f"{t * 1e6:.0f} us"
    if t < 1:
        return f"{t * 1e3:.3g} ms"
    return f"{t:.3g} s"


# ------------------------------------------------------------------------------- runs
def _at_eval_points(X_eval, mesh, U):
    """A field on ``mesh`` nodes read at the evaluation points (identity on the same mesh)."""
    from experiments.run.metrics import interpolate_on_surface

    P = np.asarray(mesh.points)
    if P.shape == X_eval.shape and np.allclose(P, X_eval):
        return np.asarray(U)
    return interpolate_on_surface(X_eval, P, np.asarray(mesh.faces), np.asarray(U))


def _surface_run(cfg: Configuration, scene, ref: Reference, X_eval, cal: dict | None,
                 repeats: int, hold: float) -> dict:
    from experiments.scene.scene import load_scene

    sc = load_scene(dict(scene.given, **{"geometry.level": cfg.level}), name=scene.name)
    opt = {"heat": cfg.heat, "safety": cfg.safety, "integrator": cfg.integrator}
    if cfg.heat_options:
        opt["heat_options"] = dict(cfg.heat_options)
    if cfg.closure == "M":
        opt.pop("heat")
    cm = CaseModel(sc, cfg.closure, opt)
    values = dict(cal["parameters"]) if (cfg.calibrated and cal) else None
    if cfg.closure == "M" and values is None:  # the uncalibrated baseline: tether K_c = K_H
        values = {"K_c": cm.default_model().K_H}
    # the load curve: staircase through the reference's levels
    model = cm.model(values)
    t0 = time.perf_counter()
    d, U_curve, traj_c = quasi_static_response(model, ref.forces, ref.direction, hold)
    t_curve = time.perf_counter() - t0
    # updates: from rest to equilibrium at the final load
    walls, steps = [], []
    traj = None
    F = float(ref.forces[-1])
    for _ in range(repeats):
        model = cm.model(values)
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
    e = case_errors(np.r_[d[:-1], float((traj.final_positions[model.contact]
                                         - model.X[model.contact]) @ ref.direction)], U, ref)
    return {"status": status, "message": traj.message[:200],
            "equilibrium": bool(traj.equilibrium), "n_steps": int(traj.n_steps),
            "dt": float(traj.dt), "n_nodes": int(cm.mesh.n_nodes),
            "time_update": float(np.median(walls)), "time_step": float(np.median(steps)),
            "time_curve": t_curve, **e}


def _fem_run(cfg: Configuration, scene, ref: Reference, X_eval, repeats: int) -> dict:
    from experiments.run.build import (
        build_contact,
        build_mesh,
        build_solid,
        build_supports,
        fem_surface,
        load_direction,
    )
    from experiments.scene.scene import load_scene
    from reference_fem.loads import ForceLoad, contact_patch
    from reference_fem.materials import Material

    sc = load_scene(dict(scene.given, **{"references.level": cfg.level,
                                         "references.n_layers": cfg.n_layers}),
                    name=scene.name)
    mesh = build_mesh(sc)
    contact = build_contact(sc, mesh)
    surf = fem_surface(sc, mesh)
    t_mesh = time.perf_counter()
    solid = build_solid(sc, surf)
    t_mesh = time.perf_counter() - t_mesh
    supports = build_supports(sc, surf)
    patch = contact_patch(surf, contact, CONTACT_RADIUS)
    material = Material(sc["material.E"], sc["material.nu"])
    F = float(ref.forces[-1])
    load = ForceLoad(tuple(F * load_direction(sc)))
    n = mesh.n_nodes
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if cfg.fem == "svk":
            from reference_fem.svk import solve_svk

            res = solve_svk(solid, material, supports, patch, load, order=1,
                            n_steps=len(ref.forces) * 2)
            U = np.asarray(res.surface_displacement[-1])[:n]
            d = np.asarray(res.displacement)[2::2]
            t_update = t_curve = float(res.wall_time)
            t_step = float(np.median(res.step_wall_times))
        else:
            from reference_fem.linear import solve_linear

            walls = []
            for _ in range(repeats):
                res = solve_linear(solid, material, supports, patch, load, order=1)
                walls.append(res.wall_time)
            U = np.asarray(res.surface_displacement[-1])[:n]
            d = float(res.displacement[-1]) * ref.forces / F
            t_update = t_curve = t_step = float(np.median(walls))
            if cfg.fem == "linear_prefactored":
                t_update = t_step = _prefactored_solve_time(solid, material, supports, patch,
                                                            load, repeats)
                t_curve = t_update * len(ref.forces)
    e = case_errors(d, U, ref)
    return {"status": "ok", "message": "", "equilibrium": True, "n_steps": 1, "dt": np.nan,
            "n_nodes": int(res.n_dofs // 3), "time_update": t_update, "time_step": t_step,
            "time_curve": t_curve, "time_mesh": t_mesh, **e}


def _prefactored_solve_time(solid, material, supports, patch, load, repeats: int) -> float:
    """Median time of one back-substitution with the condensed linear stiffness factorised in
    advance (the real-time use of linear FEM: only the right-hand side changes)."""
    from scipy.sparse.linalg import splu

    from reference_fem.linear import linear_stiffness
    from reference_fem.loads import boundary_conditions, vector_basis

    basis = vector_basis(solid, 1)
    bc = boundary_conditions(solid, basis, supports, patch, load)
    K = linear_stiffness(basis, material).tocsr()
    free = np.ones(K.shape[0], dtype=bool)
    free[bc.dofs] = False
    lu = splu(K[free][:, free].tocsc())
    rhs = bc.f_ext[free]
    walls = []
    for _ in range(max(repeats, 5)):
        t0 = time.perf_counter()
        lu.solve(rhs)
        walls.append(time.perf_counter() - t0)
    return float(np.median(walls))


# ------------------------------------------------------------------------------- the study
def _calibrations(base, closures, out: Path, quick: bool, progress: bool,
                  reuse: bool = True) -> dict:
    """Calibrate each closure against coarse (level-0) SVK on the standard fit cases; store
    ``results/calibration/pareto-<closure>.json``; return {closure: record}."""
    from experiments.calibration.calibration import load_calibration

    cal_dir = out.parent / "calibration"
    cases = standard_cases(base)
    if quick:
        cases = [c for c in cases if c.name in ("small", "large", "other_direction")]
    scenes = {c.name: case_scene(base, c) for c in cases}
    refs = None
    records = {}
    for cl in closures:
        name = f"pareto-{cl}" + ("-quick" if quick else "")
        if reuse and (cal_dir / f"{name}.json").exists():
            records[cl] = load_calibration(name, cal_dir)
            continue
        if refs is None:
            refs = {k: svk_reference(s, cache_dir=cal_dir / "references",
                                     levels=[2, 4, 6, 8]) for k, s in scenes.items()}
        tol = {"equilibrium_force_tol": CALIBRATION_FORCE_TOL}
        fit = [(CaseModel(scenes[c.name], cl, tol), refs[c.name]) for c in cases
               if c.role == "fit"]
        held = [(CaseModel(scenes[c.name], cl, tol), refs[c.name]) for c in cases
                if c.role == "held_out"]
        rec = calibrate(cl, fit, held, max_evaluations=6 if quick else 20,
                        progress=progress, name=name)
        rec["reference"] = "SVK FEM, surface level 0, 3 radial layers, P1"
        save_calibration(rec, cal_dir)
        records[cl] = rec
    return records


def run_study(out="results/pareto", quick: bool = False, repeats: int | None = None,
              progress: bool = True, reference_level: int | None = None,
              hold: float = 5.0, only=None) -> pd.DataFrame:
    """Run every configuration on every validation scene; write the tables; return summary.

    reference_level : FEM surface level of the "finest SVK" reference (default 1; quick 0).
    only : configuration names to (re)run; the other rows are kept from the stored
    pareto.csv (all configurations when None or when no table is stored).
    """
    from experiments.run.build import build_mesh
    from experiments.sweep.store import atomic_write_csv, atomic_write_json

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    repeats = repeats or (1 if quick else 3)
    ref_level = reference_level if reference_level is not None else (0 if quick else 1)
    base = base_scene(quick)
    cfgs = configurations(quick)
    closures = [c for c in CALIBRATED if any(k.closure == c and k.calibrated for k in cfgs)]
    cals = _calibrations(base, closures, out, quick, progress)
    from experiments.scene.scene import load_scene

    scenes = {name: load_scene(dict(base.given, **ov), name=f"pareto-{name}")
              for name, ov in validation_cases(quick)}
    refs = {}
    for name, sc in scenes.items():
        rsc = load_scene(dict(sc.given, **{"references.level": ref_level}), name=sc.name)
        refs[name] = svk_reference(rsc, cache_dir=out / "references", levels=[2, 4, 6, 8])
    X_eval = np.asarray(build_mesh(base).points)
    kept = None
    if only is not None and (out / "pareto.csv").exists():
        kept = pd.read_csv(out / "pareto.csv")
        names = {c.name for c in cfgs}
        kept = kept[~kept["config"].isin(list(only)) & kept["config"].isin(names)]
        cfgs = [c for c in cfgs if c.name in set(only)]
    jobs = [(c, s) for c in cfgs for s in scenes]
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(jobs), desc="pareto", unit="run")
    rows = []
    for cfg, sname in jobs:
        sc, ref = scenes[sname], refs[sname]
        reps = repeats if cfg.level == 0 else 1
        try:
            if cfg.kind == "surface":
                r = _surface_run(cfg, sc, ref, X_eval, cals.get(cfg.closure), reps,
                                 cfg.hold or hold)
            else:
                r = _fem_run(cfg, sc, ref, X_eval, reps)
        except Exception as exc:  # a failed configuration is a result, not a crash
            r = {"status": "failed", "message": f"{type(exc).__name__}: {exc}"[:300]}
        r.update(cfg.describe())
        r["scene"] = sname
        r["contact_abs"] = abs(r.get("contact", np.nan))
        r["error"] = r.get("field_rms", np.nan)
        rows.append(r)
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    df = pd.DataFrame(rows)
    if kept is not None:
        order = [c.name for c in configurations(quick)]
        df = pd.concat([kept, df], ignore_index=True)
        df = df.sort_values("config", key=lambda c: c.map({n: i for i, n in enumerate(order)}),
                            kind="stable").reset_index(drop=True)
    summary = summarise(df)
    atomic_write_csv(out / "pareto.csv", df)
    atomic_write_csv(out / "summary.csv", summary)
    atomic_write_csv(out / "front.csv", summary[summary["front"]])
    atomic_write_csv(out / "budgets.csv", budget_table(summary))
    meta = _metadata(quick, ref_level, refs, cals, time.perf_counter() - t_start, repeats)
    meta["only"] = list(only) if only is not None else None
    atomic_write_json(out / "metadata.json", meta)
    return summary


def _metadata(quick, ref_level, refs, cals, wall, repeats) -> dict:
    import os
    import platform
    import subprocess

    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True,
                                cwd=REPO_ROOT, check=False).stdout.strip()
    except OSError:
        commit = ""
    return {
        "quick": quick, "reference_level": ref_level, "repeats": repeats,
        "wall_time_s": wall, "git_commit": commit,
        "machine": {"platform": platform.platform(), "cpus": os.cpu_count(),
                    "python": platform.python_version(),
                    "load_average_at_end": list(os.getloadavg())},
        "references": {k: r.meta for k, r in refs.items()},
        "calibrations": {k: {"name": v.get("name"), "parameters": v.get("parameters")}
                         for k, v in cals.items()},
        "date": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }


def main(argv=None) -> int:
    """``python -m experiments.studies.pareto [--quick] [--out DIR]``: run the study, print the
    summary and the budget table."""
    import argparse

    ap = argparse.ArgumentParser(prog="python -m experiments.studies.pareto")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", default="results/pareto")
    ap.add_argument("--no-progress", action="store_true")
    ap.add_argument("--only", default=None, help="comma-separated configurations to rerun")
    args = ap.parse_args(argv)
    only = args.only.split(",") if args.only else None
    summary = run_study(args.out, quick=args.quick, progress=not args.no_progress, only=only)
    cols = ["config", "time_update", "time_step", "time_curve", "error", "error_max",
            "contact_error", "curve_error", "front"]
    with pd.option_context("display.width", 200, "display.max_columns", 20):
        print(summary[cols].to_string(index=False))
    print()
    print(budget_markdown(summary))
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
