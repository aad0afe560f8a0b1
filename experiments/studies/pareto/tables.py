"""The derived tables of the speed-against-error study: Pareto front, summary, budgets, and the
study's section of results/REPORT.md.

:func:`summarise` turns the per-run table ``pareto.csv`` (one row per configuration and
validation case) into ``summary.csv`` (one row per configuration: median times, mean and max
errors over the cases, the front flag); :func:`pareto_front` marks the configurations that no
other is both faster and more accurate than; :func:`budget_table` gives the most accurate
configuration for each time budget per update, :func:`budget_markdown` as Markdown for
REPORT.md, whose section :func:`report_section` writes from ``summary.csv`` only.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

__all__ = [
    "BUDGETS",
    "pareto_front",
    "summarise",
    "budget_table",
    "budget_markdown",
    "report_section",
]

#: time budgets per update (s) of the REPORT.md table
BUDGETS = (1e-3, 1e-2, 1e-1, 1.0)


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


def report_section(study_dir="results/pareto") -> str:
    """The ``## Speed against error`` section of results/REPORT.md, from
    ``<study_dir>/summary.csv`` only ('' when the study has not been run)."""
    path = Path(study_dir) / "summary.csv"
    if not path.exists():
        return ""
    s = pd.read_csv(path)
    lines = [f"## Speed against error (results/{Path(study_dir).name})", "",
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


