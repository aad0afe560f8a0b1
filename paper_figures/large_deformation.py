"""Large deformation: contact force against indentation to 30 % of the height for every model,
and the error against compression (docs/LARGE_DEFORMATION.md).

Reads ``results/large_deformation/`` only: ``runs.csv`` (the configuration of each run:
``model.closure``, ``model.calibration``, ``study.control``, ``load.direction``,
``status.fem_*``), ``curves.csv`` (the states of each run: the model's ``hca`` curve and the
FEM paths ``fem_linear``, ``fem_svk``, ``fem_neo_hookean``, SI) and ``levels.csv`` (the
errors per state written by the study's finishing step). Top row: force (N) against
indentation (% of the 8 cm height), (a) compressive and (b) tensile under displacement
control, (c) compressive under force control (each model at the neo-Hookean forces of the
states). Bottom row, against the neo-Hookean reference, on log axes: (d) |contact-force
error| at matched displacement, (e) field RMS error at matched displacement (compressive,
displacement control), (f) |contact-displacement error| at matched force (compressive, force
control). Linear FEM's error against neo-Hookean is the bar the claim must beat.

A curve that leaves the force axis (more than :data:`CLIP` times the largest FEM force) is
drawn to the edge and its largest force is written beside the panel, so that no curve
flattens the others.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from paper_figures import style
from paper_figures.io import Needs

__all__ = ["FIGURES", "NAME", "CLIP", "FEM_MODELS", "draw", "model_key", "model_style"]

NAME = "large_deformation"
FIGURES = {NAME: (
    "Large deformation: the cushion indented by a rigid punch to 30 % of its height. Top: "
    "contact force against indentation, (a) compressive and (b) tensile under displacement "
    "control, (c) compressive under force control (each model loaded with the neo-Hookean "
    "forces). HCA closures A, T, E and the mass-spring baseline M, paper defaults (solid) "
    "and calibrated at 10 % compression or less (dashed), against linear, St Venant-Kirchhoff "
    "(to its limit point, x) and neo-Hookean FEM on the P2 reference. Bottom, against "
    "neo-Hookean (log axes): (d) contact-force error at matched displacement, (e) field RMS "
    "error, (f) contact-displacement error at matched force (force control); the blue "
    "dashed line is linear FEM's error.")}
#: the FEM curves drawn (neo-Hookean is the reference of the error panels)
FEM_MODELS = ("fem_linear", "fem_svk", "fem_neo_hookean")
#: a model's force axis ends at CLIP x the largest FEM force of the panel
CLIP = 1.6
#: the panels of the top row: (title, direction, control)
FORCE_PANELS = (("(a) compressive, displ. control", "compressive", "displacement"),
                ("(b) tensile, displ. control", "tensile", "displacement"),
                ("(c) compressive, force control", "compressive", "force"))
#: the panels of the bottom row: (title, error column, control, y label)
ERROR_PANELS = (("(d) force error (displ. control)", "force_error", "displacement",
                 "|F / F$_{NH}$ - 1| at matched u"),
                ("(e) field error (displ. control)", "field_rms", "displacement",
                 "field RMS error / u$_{NH}$"),
                ("(f) displ. error (force control)", "displacement_error", "force",
                 "|u / u$_{NH}$ - 1| at matched F"))


def model_key(row) -> tuple[str, bool]:
    """(closure, calibrated) of a runs.csv row."""
    cal = row.get("model.calibration", "")
    return str(row["model.closure"]), isinstance(cal, str) and bool(cal) and cal != "nan"


def model_style(closure: str, calibrated: bool) -> dict:
    """Line style of a model: its closure's colour and marker; dashed, hollow when
    calibrated."""
    st = style.CLOSURE_STYLE.get(closure, {"color": "0.3", "marker": ".", "label": closure})
    return {"color": st["color"], "marker": st["marker"], "ls": "--" if calibrated else "-",
            "mfc": "none" if calibrated else st["color"],
            "label": st["label"] + (", calibrated" if calibrated else "")}


def _fem_curve(rs, runs, model, direction):
    """The FEM path of ``model`` for ``direction`` (from the first run of that direction)."""
    sel = runs[runs["load.direction"].astype(str) == direction]
    for _, r in sel.sort_values("run_id").iterrows():
        c = rs.curve(str(r["run_id"]), model)
        if len(c):
            stopped = str(r.get(f"status.{model}", "ok")) == "failed"
            return c, stopped
    return None, False


def draw(results_dir="results", out_dir="paper_figures/out") -> list[Path]:
    needs = Needs(NAME, results_dir)
    rs = needs.find_set([NAME], "large-deformation runs", prefix=NAME,
                        study__kind="large_deformation", status=None)
    levels_path = Path(results_dir) / NAME / "levels.csv"
    levels = None
    if rs is not None:
        levels_path = rs.root / "levels.csv"
        if levels_path.is_file():
            levels = pd.read_csv(levels_path)
            needs._use(levels_path)
        else:
            needs.missing.append(f"{levels_path} (no such file: the study's finishing step "
                                 "writes it)")
    runs = needs.runs(rs, "large-deformation runs", status=None,
                      study__kind="large_deformation") if rs is not None else pd.DataFrame()
    for direction in ("compressive", "tensile"):
        if rs is not None and len(runs) and not (runs["load.direction"] == direction).any():
            needs.missing.append(f"{rs.runs_path}: no run with load.direction = {direction!r}")
    needs.check()
    height = _height(runs)
    fig = style.figure(style.TWO_COLUMN, 5.3)
    axes = fig.subplots(2, 3)
    drawn = {}
    for ax, (title, direction, control) in zip(axes[0], FORCE_PANELS, strict=True):
        drawn[title] = _force_panel(ax, rs, runs, direction, control, height)
        ax.set_title(title, loc="left")
        ax.set_xlabel("indentation (% of the height)")
        ax.set_ylabel("contact force (N)")
        ax.grid(alpha=0.25, lw=0.5)
    for ax, (title, col, control, ylabel) in zip(axes[1], ERROR_PANELS, strict=True):
        drawn[title] = _error_panel(ax, levels, col, control)
        ax.set_title(title, loc="left")
        ax.set_xlabel("compression (% of the height)")
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.25, lw=0.5, which="both")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    for ax in axes.ravel()[1:]:
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    fig.legend(handles, labels, loc="lower center", ncol=4, fontsize=6.5, frameon=False)
    fig.tight_layout(rect=(0, 0.1, 1, 1), h_pad=0.8, w_pad=0.6)
    prov = needs.provenance(scene_description="large_deformation: the cushion indented by a "
                            "rigid punch to 30 % of its height; every model through the "
                            "states of the FEM path", height_m=height, panels=drawn,
                            clip_factor=CLIP)
    return style.save(fig, out_dir, NAME, prov, FIGURES[NAME])


def _height(runs) -> float:
    """The body height (m) from the scene's semi-axes (superquadric: 2 a3)."""
    try:
        a = runs["geometry.a"].iloc[0]
        vals = [float(x) for x in str(a).strip("[]").split(",")]
        return 2.0 * vals[2]
    except (KeyError, IndexError, ValueError):
        return 0.08


def _force_panel(ax, rs, runs, direction, control, height) -> dict:
    """One force-indentation panel; returns what was drawn (label -> (x %, F N))."""
    out, fem_max = {}, 0.0
    for model in FEM_MODELS:
        c, stopped = _fem_curve(rs, runs, model, direction)
        if c is None:
            continue
        st = style.MODEL_STYLE[model]
        x = 100 * np.abs(c["displacement"].to_numpy()) / height
        f = np.abs(c["force"].to_numpy())
        lw = 1.8 if model == "fem_neo_hookean" else 1.2
        ax.plot(x, f, color=st["color"], ls=st["linestyle"], lw=lw, label=st["label"],
                zorder=4)
        if stopped:
            ax.scatter([x[-1]], [f[-1]], marker="x", s=30, linewidths=1.5, color=st["color"],
                       zorder=5)
        fem_max = max(fem_max, float(np.nanmax(f)))
        out[st["label"]] = (x.tolist(), f.tolist())
    top = CLIP * fem_max if fem_max > 0 else None
    sel = runs[(runs["load.direction"].astype(str) == direction)
               & (runs["study.control"].astype(str) == control)]
    off = []
    for _, r in sel.sort_values(["model.closure", "run_id"]).iterrows():
        c = rs.curve(str(r["run_id"]), "hca")
        if len(c) < 2:
            continue
        closure, cal = model_key(r)
        st = model_style(closure, cal)
        x = 100 * np.abs(c["displacement"].to_numpy()) / height
        f = np.abs(c["force"].to_numpy())
        ax.plot(x, f, color=st["color"], ls=st["ls"], marker=st["marker"], ms=2.5,
                mfc=st["mfc"], lw=0.9, label=st["label"], zorder=3)
        out[st["label"]] = (x.tolist(), f.tolist())
        if top is not None and np.nanmax(f) > top:
            off.append(f"{st['label']}: {np.nanmax(f):.3g} N at {x[np.nanargmax(f)]:.3g} %")
    if top is not None:
        ax.set_ylim(0, top)
    ax.set_xlim(0, 31 if control == "displacement" else None)
    if off:
        ax.text(0.02, 0.98, "off scale:\n" + "\n".join(off), transform=ax.transAxes,
                fontsize=5.5, va="top", ha="left", color="0.3")
    return out


def _error_panel(ax, levels, col, control) -> dict:
    """One error-against-compression panel (compressive, against neo-Hookean)."""
    out = {}
    lv = levels[(levels["direction"] == "compressive") & (levels["reference"]
                                                           == "fem_neo_hookean")]
    fem = lv[lv["model"].str.startswith("fem_")]
    for model, g in fem.groupby("model", sort=False):
        if control == "force" and model != "fem_linear":
            continue
        st = style.MODEL_STYLE.get(model, {"color": "0.3", "linestyle": "-", "label": model})
        y = np.abs(g[col].to_numpy(float))
        x = 100 * g["compression"].to_numpy(float)
        ok = np.isfinite(y) & (y > 0)
        ax.plot(x[ok], y[ok], color=st["color"], ls=st["linestyle"], lw=1.8, marker=".",
                label=st["label"] + " (vs neo-Hookean)", zorder=4)
        out[st["label"]] = (x[ok].tolist(), y[ok].tolist())
    hca = lv[~lv["model"].str.startswith("fem_") & (lv["control"] == control)]
    for (closure, cal), g in hca.groupby(["model", "calibrated"], sort=True):
        cal = str(cal).lower() in ("true", "1")
        st = model_style(str(closure), cal)
        y = np.abs(g[col].to_numpy(float))
        x = 100 * g["compression"].to_numpy(float)
        ok = np.isfinite(y) & (y > 0)
        if not ok.any():
            continue
        ax.plot(x[ok], y[ok], color=st["color"], ls=st["ls"], marker=st["marker"], ms=2.5,
                mfc=st["mfc"], lw=0.9, label=st["label"], zorder=3)
        out[st["label"]] = (x[ok].tolist(), y[ok].tolist())
    ax.set_yscale("log")
    ax.set_xlim(0, 31)
    return out


if __name__ == "__main__":
    from paper_figures import main

    raise SystemExit(main(only=[NAME]))
