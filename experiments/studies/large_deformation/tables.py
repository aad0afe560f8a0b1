"""The derived tables of the large-deformation study and its section of results/REPORT.md.

:func:`finish` (the study's finishing step) reads the stored runs of the sweep (rows and
fields files, experiments.studies.large_deformation.run) and writes, next to runs.csv:

- ``levels.csv``: one row per model configuration, direction, control, reference and state
  of the path: the state's compression (fraction of the height), the reference's and the
  model's contact displacement and force, and the model's errors against the reference
  (field RMS and contact force at matched displacement, contact displacement at matched
  force). The FEM references are also rows as models against each other (the linear FEM row
  against neo-Hookean is the bar the question sets);
- ``nonlinearity.csv``: one row per curve: the initial secant stiffness (first state), the
  secant stiffness at the last state reached and their ratio (< 1 softening, > 1
  stiffening), the compression reached, and the neo-Hookean ratio at the same compression;
- ``answer.csv``: per direction, control, calibration and state, against each nonlinear
  reference: the HCA closure nearest to it (field RMS; |contact error|: the force at matched
  displacement under displacement control, the displacement at matched force under force
  control, named by ``contact_measure``; the ``*_force_*`` columns hold it) and linear FEM's
  error, and whether the HCA closure is nearer;
- ``calibration.csv``: the calibration records the runs name (model.calibration): fitted
  parameters, the fitted case's errors and the held-out cases' errors.

:func:`report_section` writes the study's section of REPORT.md from these tables only.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from experiments.atomic import atomic_write_csv
from experiments.run import metrics as M
from experiments.studies.large_deformation.run import ERROR_KINDS

__all__ = ["describe", "level_rows", "nonlinearity_rows", "answer_rows", "calibration_rows",
           "finish", "report_section", "HCA_CLOSURES"]

#: the heat-analogy closures of the study (M is the mass-spring baseline, not a reading of
#: the paper)
HCA_CLOSURES = ("A", "T", "E", "L", "W")
#: a secant ratio within this of 1 counts as linear
LINEAR_BAND = 0.02


def describe(scene) -> dict:
    """The configuration columns of a run: model (closure), label, calibrated, control,
    direction."""
    cl = scene["model.closure"]
    cal = bool(scene["model.calibration"])
    base = "mass-spring M" if cl == "M" else f"HCA {cl}"
    return {"model": cl, "label": base + (" calibrated" if cal else ""), "calibrated": cal,
            "calibration": scene["model.calibration"], "control": scene["study.control"],
            "direction": scene["load.direction"]}


def _ref_states(fields, kind: str) -> dict | None:
    key = f"ref_{kind}_displacement"
    if key not in fields:
        return None
    return {"displacement": np.asarray(fields[key], float),
            "force": np.asarray(fields[f"ref_{kind}_force"], float),
            "field": np.asarray(fields[f"ref_{kind}_fields"], float)}


def _stored(sweep, store):
    """(scene, row, fields) of every stored run of the study, in sweep order."""
    ids = store.stored_ids()
    for scene in sweep.scenes:
        if scene["study.kind"] != "large_deformation" or scene.run_id not in ids:
            continue
        yield scene, store.load_record(scene.run_id)["row"], store.load_fields(scene.run_id)


def _rows(desc, status, fields, model, kinds, refs) -> list[dict]:
    out = []
    comp = np.asarray(fields["compression"], float)
    for kind in kinds:
        ref = refs[kind]
        errs = M.level_errors(model, ref)
        for k in range(len(comp)):
            r = dict(desc, status=status, reference=f"fem_{kind}", state=k + 1,
                     compression=float(comp[k]), d_ref=ref["displacement"][k],
                     F_ref=ref["force"][k], d_model=model["displacement"][k],
                     F_model=model["force"][k])
            r.update({e: float(errs[e][k]) for e in ERROR_KINDS})
            out.append(r)
    return out


def level_rows(sweep, store) -> pd.DataFrame:
    """levels.csv (module docstring)."""
    rows, fem_done = [], set()
    for scene, row, f in _stored(sweep, store):
        kinds = [k for k in scene["references.models"] if _ref_states(f, k) is not None]
        refs = {k: _ref_states(f, k) for k in kinds}
        hca = {"displacement": np.asarray(f["hca_displacement"], float),
               "force": np.asarray(f["hca_force"], float),
               "field": np.asarray(f["hca_fields"], float)}
        rows += _rows(describe(scene), row.get("status", "ok"), f, hca, kinds, refs)
        if scene["load.direction"] not in fem_done:  # the references against each other
            fem_done.add(scene["load.direction"])
            for m in kinds:
                desc = {"model": f"fem_{m}", "label": f"FEM {m}", "calibrated": False,
                        "calibration": "", "control": "displacement",
                        "direction": scene["load.direction"]}
                st = row.get(f"status.fem_{m}", "ok")
                rows += _rows(desc, st, f, refs[m], [k for k in kinds if k != m], refs)
    return pd.DataFrame(rows)


def _curve_rows(desc, status, comp, d, F, nh) -> dict:
    ok = np.flatnonzero(np.isfinite(d) & np.isfinite(F) & (np.abs(d) > 0))
    r = dict(desc, status=status)
    if ok.size < 2:
        return dict(r, k_initial=np.nan, k_last=np.nan, secant_ratio=np.nan,
                    compression_reached=np.nan, nh_ratio_same_compression=np.nan)
    d, F = np.abs(d), np.abs(F)
    k0, k1 = F[ok[0]] / d[ok[0]], F[ok[-1]] / d[ok[-1]]
    if not k0 > 0:  # no reaction (closure T under displacement control, docs/MODEL.md §4 T)
        k0 = np.nan
    height = d[ok[-1]] / comp[ok[-1]] if np.isfinite(comp[ok[-1]]) and comp[ok[-1]] > 0 \
        else np.nan
    r.update(k_initial=k0, k_last=k1, secant_ratio=k1 / k0,
             compression_reached=d[ok[-1]] / height if np.isfinite(height) else np.nan,
             compression_first=d[ok[0]] / height if np.isfinite(height) else np.nan)
    if nh is not None:  # the neo-Hookean secant ratio between the same two displacements
        dn, fn = M._with_zero(nh["displacement"], nh["force"])
        f0 = np.interp(d[ok[0]], dn, fn) if d[ok[0]] <= dn[-1] else np.nan
        f1 = np.interp(d[ok[-1]], dn, fn) if d[ok[-1]] <= dn[-1] * (1 + 1e-12) else np.nan
        r["nh_ratio_same_compression"] = (f1 / d[ok[-1]]) / (f0 / d[ok[0]])
    r["behaviour"] = _behaviour(r["secant_ratio"])
    return r


def _behaviour(ratio) -> str:
    if not np.isfinite(ratio):
        return ""
    if ratio < 1 - LINEAR_BAND:
        return "softens"
    return "stiffens" if ratio > 1 + LINEAR_BAND else "linear"


def nonlinearity_rows(sweep, store) -> pd.DataFrame:
    """nonlinearity.csv (module docstring)."""
    rows, fem_done = [], set()
    for scene, row, f in _stored(sweep, store):
        comp = np.asarray(f["compression"], float)
        nh = _ref_states(f, "neo_hookean")
        rows.append(_curve_rows(describe(scene), row.get("status", "ok"), comp,
                                np.asarray(f["hca_displacement"], float),
                                np.asarray(f["hca_force"], float), nh))
        if scene["load.direction"] in fem_done:
            continue
        fem_done.add(scene["load.direction"])
        for kind in scene["references.models"]:
            ref = _ref_states(f, kind)
            if ref is None:
                continue
            desc = {"model": f"fem_{kind}", "label": f"FEM {kind}", "calibrated": False,
                    "calibration": "", "control": "displacement",
                    "direction": scene["load.direction"]}
            rows.append(_curve_rows(desc, row.get(f"status.fem_{kind}", "ok"), comp,
                                    ref["displacement"], ref["force"], nh))
    df = pd.DataFrame(rows)
    if len(df) and "nh_ratio_same_compression" in df:
        nh_soft = df["nh_ratio_same_compression"] < 1
        model_soft = df["secant_ratio"] < 1
        df["same_trend_as_nh"] = np.where(df["secant_ratio"].notna()
                                          & df["nh_ratio_same_compression"].notna(),
                                          nh_soft == model_soft, pd.NA)
    return df


def answer_rows(levels: pd.DataFrame) -> pd.DataFrame:
    """answer.csv: per direction, control, calibrated and state, against each nonlinear
    reference, the nearest HCA closure and linear FEM (module docstring)."""
    if not len(levels):
        return pd.DataFrame()
    lin = levels[levels["model"] == "fem_linear"]
    hca = levels[levels["model"].isin(HCA_CLOSURES)]
    out = []
    keys = ["direction", "control", "calibrated", "reference", "state"]
    for (direction, control, cal, ref, state), g in hca.groupby(keys, sort=True):
        if ref == "fem_linear":
            continue
        base = lin[(lin["direction"] == direction) & (lin["reference"] == ref)
                   & (lin["state"] == state)]
        # the contact error of the control: force at matched displacement, or displacement
        # at matched force (force control, where the force is the reference's)
        contact = "displacement_error" if control == "force" else "force_error"
        lin_field = float(base["field_rms"].iloc[0]) if len(base) else np.nan
        lin_force = float(base[contact].abs().iloc[0]) if len(base) else np.nan
        r = {"direction": direction, "control": control, "calibrated": bool(cal),
             "reference": ref, "state": int(state),
             "compression": float(g["compression"].iloc[0]), "contact_measure": contact,
             "linear_fem_field_rms": lin_field, "linear_fem_force_error": lin_force}
        for err, col in (("field_rms", "field"), (contact, "force")):
            vals = g[err].abs() if err == contact else g[err]
            if vals.notna().any():
                i = vals.idxmin()
                r[f"best_{col}_model"] = g.loc[i, "model"]
                r[f"best_{col}_error"] = float(vals.loc[i])
                base_v = lin_field if col == "field" else lin_force
                r[f"hca_nearer_{col}"] = bool(vals.loc[i] < base_v) if np.isfinite(base_v) \
                    else pd.NA
            else:
                r[f"best_{col}_model"], r[f"best_{col}_error"] = "", np.nan
                r[f"hca_nearer_{col}"] = pd.NA
        out.append(r)
    return pd.DataFrame(out)


def calibration_rows(sweep, context) -> pd.DataFrame:
    """calibration.csv: the records the runs name (from the run context's calibration
    folder): parameters, fitted-case and held-out errors."""
    names = sorted({sc["model.calibration"] for sc in sweep.scenes
                    if sc["study.kind"] == "large_deformation" and sc["model.calibration"]})
    rows = []
    for name in names:
        path = Path(context.calibration_dir) / f"{name}.json"
        if not path.is_file():
            rows.append({"record": name, "status": "missing"})
            continue
        rec = json.loads(path.read_text(encoding="utf-8"))
        base = {"record": name, "closure": rec.get("closure", ""),
                "status": rec.get("status", ""), "evaluations": rec.get("evaluations"),
                "parameters": "; ".join(f"{k} = {v:.4g}" for k, v in
                                        sorted(rec.get("parameters", {}).items())),
                "reference": rec.get("reference", "")}
        for group, role in (("residuals", "fit"), ("held_out_errors", "held_out")):
            for case, e in rec.get(group, {}).items():
                init = rec.get("initial_errors", {}).get(case, {})
                rows.append(dict(base, case=case, role=role,
                                 **{k: e.get(k) for k in ("curve_rms", "field_rms",
                                                          "field_max", "contact")},
                                 **{f"initial_{k}": init.get(k) for k in ("field_rms",
                                                                          "contact")},
                                 case_status=e.get("status", "")))
    return pd.DataFrame(rows)


def finish(sweep, store, context) -> dict:
    """Write levels.csv, nonlinearity.csv, answer.csv and calibration.csv."""
    levels = level_rows(sweep, store)
    if not len(levels):
        return {"tables": []}
    tables = {"levels.csv": levels, "nonlinearity.csv": nonlinearity_rows(sweep, store),
              "answer.csv": answer_rows(levels),
              "calibration.csv": calibration_rows(sweep, context)}
    for name, table in tables.items():
        atomic_write_csv(store.root / name, table)
    return {"tables": sorted(tables), "n_rows": int(len(levels))}


# -- REPORT.md ---------------------------------------------------------------------------------
def _pct(x, signed: bool = False) -> str:
    try:
        x = float(x)
    except (TypeError, ValueError):
        return "-"
    if not np.isfinite(x):
        return "-"
    return f"{100 * x:+.1f} %" if signed else f"{100 * x:.1f} %"


def _num(x, fmt=".3g") -> str:
    try:
        x = float(x)
    except (TypeError, ValueError):
        return "-"
    return "-" if not np.isfinite(x) else format(x, fmt)


def _level_table(lv: pd.DataFrame, direction: str, control: str, error: str, ref: str,
                 signed: bool) -> list[str]:
    sel = lv[(lv["direction"] == direction) & (lv["reference"] == ref)
             & ((lv["control"] == control) | lv["model"].str.startswith("fem_"))]
    if not len(sel):
        return []
    cols = list(dict.fromkeys(sel["label"]))
    states = sorted(sel["state"].unique())
    lines = ["| compression | " + " | ".join(cols) + " |", "|---|" + "---|" * len(cols)]
    for s in states:
        g = sel[sel["state"] == s].set_index("label")
        comp = float(g["compression"].iloc[0])
        cells = [_pct(g.loc[c, error], signed) if c in g.index else "-" for c in cols]
        lines.append(f"| {100 * comp:.3g} % | " + " | ".join(cells) + " |")
    return lines


def report_section(study_dir="results/large_deformation") -> str:
    """The ``## Large deformation`` section of REPORT.md, from the study's tables only
    ('' when they are missing)."""
    root = Path(study_dir)
    if not (root / "levels.csv").is_file():
        return ""
    lv = pd.read_csv(root / "levels.csv")
    nl = pd.read_csv(root / "nonlinearity.csv") if (root / "nonlinearity.csv").is_file() \
        else pd.DataFrame()
    ans = pd.read_csv(root / "answer.csv") if (root / "answer.csv").is_file() \
        else pd.DataFrame()
    cal = pd.read_csv(root / "calibration.csv") if (root / "calibration.csv").is_file() \
        else pd.DataFrame()
    out = [f"## Large deformation (results/{root.name})", "",
           "The cushion indented by a rigid frictionless punch from 1 % to 30 % of its height "
           "(docs/LARGE_DEFORMATION.md). Errors against each FEM reference at each state of "
           "its path: contact-force error at matched displacement (signed, model over "
           "reference minus 1) and field RMS error (|u_model - u_ref| over the reference's "
           "contact displacement). The FEM rows are the references against each other.", ""]
    for direction in ("compressive", "tensile"):
        for control in ("displacement", "force"):
            for error, signed, what in (("force_error", True, "contact-force error"),
                                        ("field_rms", False, "field RMS error")):
                t = _level_table(lv, direction, control, error, "fem_neo_hookean", signed)
                if t:
                    out += [f"### {direction}, {control} control: {what} against neo-Hookean",
                            ""] + t + [""]
    svk = _level_table(lv, "compressive", "displacement", "force_error", "fem_svk", True)
    if svk:
        out += ["### compressive, displacement control: contact-force error against SVK "
                "(to where SVK stops)", ""] + svk + [""]
    if len(nl):
        out += ["### Non-linearity: secant stiffness at the last state over the first", "",
                "| curve | direction | control | k first (N/m) | k last (N/m) | ratio | "
                "compression reached | neo-Hookean ratio, same span | behaviour | same trend "
                "as neo-Hookean |", "|---|---|---|---|---|---|---|---|---|---|"]
        for _, r in nl.iterrows():
            out.append(f"| {r['label']} | {r['direction']} | {r['control']} | "
                       f"{_num(r.get('k_initial'))} | {_num(r.get('k_last'))} | "
                       f"{_num(r.get('secant_ratio'))} | {_pct(r.get('compression_reached'))}"
                       f" | {_num(r.get('nh_ratio_same_compression'))} | "
                       f"{r.get('behaviour', '') if isinstance(r.get('behaviour'), str) else ''}"
                       f" | {_yes(r.get('same_trend_as_nh'))} |")
        out.append("")
    if len(ans):
        out += _answer_lines(ans)
    if len(cal):
        out += _calibration_lines(cal)
    return "\n".join(out) + "\n"


def _yes(v) -> str:
    s = str(v).lower()
    return {"true": "yes", "1": "yes", "1.0": "yes", "false": "no", "0": "no",
            "0.0": "no"}.get(s, "-")


def _answer_lines(ans: pd.DataFrame) -> list[str]:
    lines = ["### Is the heat analogy nearer to the nonlinear references than linear FEM is?",
             "", "Per state: the HCA closure (A, T, E; paper defaults or calibrated) nearest "
             "to the reference, against linear FEM's error to the same reference. The contact "
             "error is the force at matched displacement (displacement control) or the "
             "displacement at matched force (force control).", "",
             "| direction | control | calibrated | reference | compression | nearest HCA "
             "(field) | its field RMS | linear FEM field RMS | nearer | nearest HCA (contact) "
             "| its abs contact error | linear FEM abs contact error | nearer |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for _, r in ans.iterrows():
        lines.append(f"| {r['direction']} | {r['control']} | {_yes(r['calibrated'])} | "
                     f"{r['reference']} | {100 * float(r['compression']):.3g} % | "
                     f"{r.get('best_field_model', '')} | {_pct(r.get('best_field_error'))} | "
                     f"{_pct(r.get('linear_fem_field_rms'))} | {_yes(r.get('hca_nearer_field'))}"
                     f" | {r.get('best_force_model', '')} | {_pct(r.get('best_force_error'))} "
                     f"| {_pct(r.get('linear_fem_force_error'))} | "
                     f"{_yes(r.get('hca_nearer_force'))} |")
    n_field = int(ans["hca_nearer_field"].astype(str).str.lower().isin(("true", "1")).sum())
    n_force = int(ans["hca_nearer_force"].astype(str).str.lower().isin(("true", "1")).sum())
    lines += ["", f"HCA nearer than linear FEM: {n_field} of {len(ans)} (state, case) "
              f"pairs in the field, {n_force} of {len(ans)} in the contact.", ""]
    return lines


def _calibration_lines(cal: pd.DataFrame) -> list[str]:
    lines = ["### Calibration across compression (fitted to 10 %, held out to 20 % and 30 %)",
             "", "| record | parameters | case | role | curve RMS | field RMS | contact | "
             "before calibration: field RMS / contact |", "|---|---|---|---|---|---|---|---|"]
    for _, r in cal.iterrows():
        lines.append(f"| {r['record']} | {r.get('parameters', '')} | {r.get('case', '')} | "
                     f"{r.get('role', '')} | {_pct(r.get('curve_rms'))} | "
                     f"{_pct(r.get('field_rms'))} | {_pct(r.get('contact'), True)} | "
                     f"{_pct(r.get('initial_field_rms'))} / "
                     f"{_pct(r.get('initial_contact'), True)} |")
    lines.append("")
    return lines
