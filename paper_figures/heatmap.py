"""Validation: heat map of the HCA error against FEM over the damping x conductivity grid.

Reads the grid sweep (``results/damping_conductivity/`` or ``results/grid/`` by default; any
result set whose ok runs take more than one value of both ``model.damping`` and
``model.conductivity`` and carry ``metric.fem_linear.*`` / ``metric.fem_svk.*`` columns).
The error is ``metric.fem_<kind>.disp_rms`` (RMS nodal displacement error relative to the
FEM contact displacement) when present, else the first ``metric.fem_<kind>.*rms*`` column.
Damping and conductivity are shown in the scene's own units. When other parameters vary
too, each cell is the mean over them (said in the panel).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from paper_figures import style
from paper_figures.io import (
    Needs,
    ResultSet,
    UnreadableResult,
    find_column,
    result_dirs,
    scene_value,
    select_runs,
)

__all__ = ["FIGURES", "CANDIDATES", "METRIC_PREFERENCE", "error_column", "grid_runs", "draw"]

NAME = "heatmap"
CANDIDATES = ("damping_conductivity", "grid", "heatmap", "sensitivity")
#: metric names tried in order for each FEM reference
METRIC_PREFERENCE = ("disp_rms", "disp_rel_rms", "curve_l2")
FIGURES = {NAME: (
    "Error of the HCA model against the linear (left) and SVK (right) FEM references over "
    "the damping x conductivity grid: RMS nodal displacement error relative to the FEM "
    "contact displacement. docs/MODEL.md §3 F1 predicts no dependence on the isotropic "
    "conductivity at steady state.")}


def error_column(runs: pd.DataFrame, model: str) -> str | None:
    """The error metric column of ``model`` (``fem_linear`` / ``fem_svk``), or None."""
    for m in METRIC_PREFERENCE:
        if f"metric.{model}.{m}" in runs.columns:
            return f"metric.{model}.{m}"
    rms = [c for c in runs.columns if str(c).startswith(f"metric.{model}.") and "rms" in c]
    return rms[0] if rms else None


def _is_grid(runs: pd.DataFrame) -> bool:
    try:
        g, k = find_column(runs, "damping"), find_column(runs, "conductivity")
    except KeyError:
        return False
    return runs[g].nunique() > 1 and runs[k].nunique() > 1 and any(
        error_column(runs, m) for m in ("fem_linear", "fem_svk"))


def grid_runs(needs: Needs) -> tuple[ResultSet | None, pd.DataFrame]:
    """The result set of the damping x conductivity grid and its ok runs; records misses."""
    root = needs.results_dir
    dirs = list(dict.fromkeys([needs.locate(c) for c in CANDIDATES] + result_dirs(root)))
    for d in dirs:
        rs = ResultSet(d)
        if not rs.exists:
            continue
        try:
            runs = select_runs(rs.runs)
        except UnreadableResult:
            continue
        if len(runs) and _is_grid(runs):
            needs.result_set(d, curves=False)
            for _, row in runs.iterrows():
                needs._use_run(rs, row)
            return rs, runs
    needs.missing.append(
        f"{root / CANDIDATES[0] / 'runs.csv'} (no such file; nor any {root}/*/runs.csv whose ok "
        "runs vary both model.damping and model.conductivity with a metric.fem_linear.* or "
        "metric.fem_svk.* column)")
    return None, pd.DataFrame()


def draw(results_dir="results", out_dir="paper_figures/out") -> list[Path]:
    needs = Needs(NAME, results_dir)
    rs, runs = grid_runs(needs)
    needs.check()

    runs = runs.copy()
    runs["_g"] = [scene_value(r, "damping", "damping") for _, r in runs.iterrows()]
    runs["_k"] = [scene_value(r, "conductivity", "conductivity") for _, r in runs.iterrows()]
    row0 = runs.iloc[0]
    g_unit = f"{row0.get('units.force', 'N')} s/{row0.get('units.length', 'm')}"
    k_unit = f"{row0.get('units.length', 'm')}$^2$"
    models = [m for m in ("fem_linear", "fem_svk") if error_column(runs, m)]
    gcol, kcol = find_column(runs, "damping"), find_column(runs, "conductivity")
    params = [c for c in runs.columns if "." in str(c) and not str(c).startswith(
        ("metric.", "time.")) and c not in (gcol, kcol)]
    others = [c for c in params if runs[c].astype(str).nunique() > 1]

    # status of every stored run per cell, for the cells without an ok value
    every = rs.runs.copy()
    every["_g"] = [scene_value(r, "damping", "damping") for _, r in every.iterrows()]
    every["_k"] = [scene_value(r, "conductivity", "conductivity") for _, r in every.iterrows()]
    status = {(g, k): "/".join(sorted(set(map(str, grp["status"]))))
              for (g, k), grp in every.groupby(["_g", "_k"])}
    tables = {}
    for m in models:
        col = error_column(runs, m)
        vals = pd.to_numeric(runs[col], errors="coerce") * (
            100.0 if col.endswith(("disp_rms", "disp_rel_rms", "curve_l2")) else 1.0)
        table = every.assign(_v=np.nan)
        table.loc[runs.index, "_v"] = vals
        tables[m] = (col, table.pivot_table(index="_g", columns="_k", values="_v",
                                            aggfunc="mean", dropna=False))
    vmax = max(float(np.nanmax(t.to_numpy())) for _, t in tables.values())
    vmin = min(float(np.nanmin(t.to_numpy())) for _, t in tables.values())
    vmin = min(vmin, 0.0)  # errors start at 0: a narrow range must not look like a wide one
    fig = style.figure(style.TWO_COLUMN if len(models) > 1 else style.ONE_COLUMN, 2.7,
                       layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, len(models)))
    im = None
    for ax, m in zip(axes, models, strict=True):
        col, t = tables[m]
        a = t.to_numpy()
        im = ax.imshow(a, origin="lower", aspect="auto", cmap=style.HEATMAP_CMAP,
                       vmin=vmin, vmax=vmax)
        ax.set_xticks(range(a.shape[1]), [f"{k:.3g}" for k in t.columns])
        ax.set_yticks(range(a.shape[0]), [f"{g:.3g}" for g in t.index])
        ax.set_xlabel(f"conductivity k ({k_unit})")
        ax.set_ylabel(f"damping ({g_unit})")
        ax.set_title(f"{style.MODEL_STYLE[m]['label']}: {col.split('.')[-1]}", loc="left")
        mid = 0.5 * (vmin + vmax)
        if a.size <= 120:
            for (i, j), v in np.ndenumerate(a):
                if np.isfinite(v):
                    ax.text(j, i, f"{v:.3g}", ha="center", va="center", fontsize=6,
                            color="black" if v > mid else "white")
                else:  # no ok run (or no metric) in this cell: say why
                    ax.text(j, i, status.get((t.index[i], t.columns[j]), "no run"),
                            ha="center", va="center", fontsize=6, color="0.3")
    cb = fig.colorbar(im, ax=list(axes), fraction=0.04, pad=0.01)
    cb.set_label("displacement error against FEM (%)")
    if others:
        fig.suptitle("each cell: mean over " + ", ".join(others), fontsize=6)
    prov = needs.provenance(metric_columns={m: c for m, (c, _) in tables.items()},
                            averaged_over=others)
    return style.save(fig, out_dir, NAME, prov, FIGURES[NAME])


if __name__ == "__main__":
    from paper_figures import main

    raise SystemExit(main(only=["heatmap"]))
