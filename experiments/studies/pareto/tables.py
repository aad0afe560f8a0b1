"""The derived tables of the speed-against-error study: summary, Pareto front, budgets, and the
study's section of results/REPORT.md.

:func:`summarise` turns the per-run table ``pareto.csv`` (one row per configuration and
validation case) into ``summary.csv`` (one row per configuration: median times, precompute
and memory; mean and max errors over the small-strain cases (force control); the error on
each case as ``error.<case>``; the front flag); :func:`pareto_front` marks the configurations
that no other is both faster and more accurate than; :func:`budget_table` gives the most
accurate configuration for each time budget per update (over the small-strain mean), and
:func:`case_budgets` the same for each case on its own (``budgets.csv``);
:func:`report_section` writes the study's section of REPORT.md from ``summary.csv`` and
``budgets.csv`` only.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

__all__ = ["BUDGETS", "pareto_front", "summarise", "budget_table", "case_budgets",
           "budget_markdown", "surface_wins", "report_section", "fmt_time", "fmt_bytes"]

#: time budgets per update (s)
BUDGETS = (1e-5, 1e-4, 1e-3, 1e-2, 1e-1, 1.0)

_DESC = ("config", "kind", "closure", "calibrated", "level", "order", "heat", "sweeps",
         "safety", "integrator", "fem", "n_layers")


def pareto_front(times, errors) -> np.ndarray:
    """Boolean mask of the points not dominated in (time, error), both to be minimised
    (a point is dominated when another is no slower and no less accurate, and better in one;
    errors equal to 1e-9 relative are the same answer, e.g. condensed and prefactored linear
    FEM, and the slower of them is dominated)."""
    t = np.asarray(times, float)
    e = np.asarray(errors, float)
    ok = np.isfinite(t) & np.isfinite(e)
    mask = np.zeros(len(t), dtype=bool)
    idx = np.flatnonzero(ok)
    order = idx[np.lexsort((e[idx], t[idx]))]
    best = np.inf
    for i in order:  # sorted by time: on the front iff strictly more accurate than all faster
        if e[i] < best * (1 - 1e-9):
            mask[i] = True
            best = e[i]
    return mask


def _small_strain(rows: pd.DataFrame) -> pd.Series:
    """The rows of the small-strain (force-controlled) cases."""
    if "control" not in rows:
        return pd.Series(True, index=rows.index)
    return rows["control"].fillna("force") == "force"


def summarise(rows: pd.DataFrame) -> pd.DataFrame:
    """One row per configuration: median times, precompute and memory over its cases; mean /
    max error over the small-strain cases; ``error.<case>`` per case; complete and front
    flags (complete: every small-strain case ok)."""
    ok = rows[rows["status"] == "ok"]
    small = ok[_small_strain(ok)]
    desc = [c for c in _DESC if c in rows]
    cols = {"time_update": ("time_update", "median"), "time_step": ("time_step", "median"),
            "time_curve": ("time_curve", "median")}
    for c in ("time_precompute", "memory_bytes", "memory_precompute_bytes"):
        if c in ok:
            cols[c] = (c, "median")
    times = ok.groupby("config").agg(**cols)
    errs = small.groupby("config").agg(
        error=("error", "mean"), error_max=("error", "max"),
        contact_error=("contact_abs", "mean"), curve_error=("curve_rms", "mean"),
        n_scenes=("scene", "count"))
    out = rows.drop_duplicates("config")[desc].set_index("config")
    out = out.join(times, how="inner").join(errs, how="left")
    out["n_scenes"] = out["n_scenes"].fillna(0).astype(int)
    n_all = rows[_small_strain(rows)].groupby("config")["scene"].count().rename("n_runs")
    out = out.join(n_all, how="left")
    out["n_runs"] = out["n_runs"].fillna(0).astype(int)
    for case in dict.fromkeys(rows["scene"]):
        e = ok[ok["scene"] == case].set_index("config")["error"]
        out[f"error.{case}"] = e.reindex(out.index)
    out = out.reset_index()
    out["complete"] = (out["n_scenes"] == out["n_runs"]) & (out["n_runs"] > 0)
    out["front"] = pareto_front(out["time_update"], np.where(out["complete"], out["error"],
                                                             np.nan))
    return out.sort_values("time_update").reset_index(drop=True)


def budget_table(summary: pd.DataFrame, budgets=BUDGETS, time_column: str = "time_update",
                 error_column: str = "error") -> pd.DataFrame:
    """For each budget (s per update): the most accurate configuration within it (complete
    ones only when ``error_column`` is the small-strain mean)."""
    rows = []
    s = summary
    if error_column == "error" and "complete" in s:
        s = s[s["complete"].astype(str).str.lower().isin(("true", "1"))]
    s = s[np.isfinite(s[error_column].astype(float))]
    for b in budgets:
        fit = s[s[time_column] <= b]
        if len(fit) == 0:
            rows.append({"budget_s": b, "config": "(none)", "error": np.nan,
                         time_column: np.nan})
            continue
        best = fit.loc[_most_accurate(fit[error_column], fit[time_column])]
        rows.append({"budget_s": b, "config": best["config"],
                     "error": float(best[error_column]), time_column: float(best[time_column])})
    return pd.DataFrame(rows)


def case_budgets(rows: pd.DataFrame, budgets=BUDGETS) -> pd.DataFrame:
    """budgets.csv: for each case and budget, the most accurate configuration whose update
    (``config``) or whose single step (``config_step``) fits the budget, with its error."""
    out = []
    ok = rows[rows["status"] == "ok"]
    for case in dict.fromkeys(rows["scene"]):
        sc = ok[ok["scene"] == case]
        for b in budgets:
            r = {"scene": case, "budget_s": b}
            for col, tag in (("time_update", ""), ("time_step", "_step")):
                fit = sc[sc[col] <= b]
                if len(fit):
                    best = fit.loc[_most_accurate(fit["error"], fit[col])]
                    r.update({f"config{tag}": best["config"], f"error{tag}": best["error"],
                              f"time{tag}": best[col]})
                else:
                    r.update({f"config{tag}": "(none)", f"error{tag}": np.nan,
                              f"time{tag}": np.nan})
            out.append(r)
    return pd.DataFrame(out)


def _most_accurate(errors, times):
    """Index of the smallest error; among errors equal to 1e-9 relative (the same answer,
    e.g. condensed and prefactored linear FEM) the fastest."""
    e = errors.astype(float)
    tie = e <= e.min() * (1 + 1e-9)
    return times[tie].astype(float).idxmin()


def budget_markdown(summary: pd.DataFrame, budgets=BUDGETS) -> str:
    """The small-strain budget table: budget, model (update = new equilibrium), and the
    per-step reading."""
    t1 = budget_table(summary, budgets, "time_update")
    t2 = budget_table(summary, budgets, "time_step")
    lines = ["| budget per update | most accurate model (update = new equilibrium) | error "
             "| time | most accurate model (update = one time step) | error |",
             "|---|---|---|---|---|---|"]
    for (_, a), (_, b) in zip(t1.iterrows(), t2.iterrows(), strict=True):
        lines.append(f"| {fmt_time(a['budget_s'])} | {a['config']} | {_pct(a['error'])} | "
                     f"{fmt_time(a['time_update'])} | {b['config']} | {_pct(b['error'])} |")
    return "\n".join(lines)


def _case_markdown(budgets: pd.DataFrame) -> str:
    cases = list(dict.fromkeys(budgets["scene"]))
    lines = ["| budget per update | " + " | ".join(cases) + " |",
             "|---|" + "---|" * len(cases)]
    for b in dict.fromkeys(budgets["budget_s"]):
        cells = []
        for c in cases:
            r = budgets[(budgets["scene"] == c) & (budgets["budget_s"] == b)].iloc[0]
            cells.append("-" if r["config"] == "(none)" else
                         f"{r['config']} ({_pct(r['error'])})")
        lines.append(f"| {fmt_time(b)} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def report_section(study_dir="results/pareto") -> str:
    """The ``## Speed against error`` section of results/REPORT.md, from
    ``<study_dir>/summary.csv`` (and ``budgets.csv``) only ('' when the study has not been
    run)."""
    path = Path(study_dir) / "summary.csv"
    if not path.exists():
        return ""
    s = pd.read_csv(path)
    cases = [c[len("error."):] for c in s.columns if c.startswith("error.")]
    lines = [f"## Speed against error (results/{Path(study_dir).name})", "",
             "Error: relative RMS surface-displacement error against the reference "
             "(docs/SPEED_VS_ERROR.md: SVK P2 for the force cases, neo-Hookean P2 for the "
             "indentation); `error` is the mean over the small-strain (force) cases. Update: "
             "from rest to the new equilibrium (surface models, co-rotational FEM) or one "
             "linear solve; precompute is paid once, before the first update.", "",
             budget_markdown(s), ""]
    bpath = Path(study_dir) / "budgets.csv"
    b = pd.read_csv(bpath) if bpath.exists() else pd.DataFrame()
    if len(b) and "scene" in b:
        lines += ["Most accurate model within each budget per update, case by case "
                  "(error):", "", _case_markdown(b), ""]
    lines += [surface_wins(s, b), ""]
    head = ("| configuration | precompute | memory | time per update | time per step "
            "| error (mean) | error (max) | " + " | ".join(cases) + " | front |")
    lines += [head, "|---|---|---|---|---|---|---|" + "---|" * len(cases) + "---|"]
    for _, r in s.iterrows():
        per_case = " | ".join(_pct(r.get(f"error.{c}", np.nan)) for c in cases)
        lines.append(f"| {r['config']} | {fmt_time(r.get('time_precompute', np.nan))} | "
                     f"{fmt_bytes(r.get('memory_bytes', np.nan))} | "
                     f"{fmt_time(r['time_update'])} | {fmt_time(r['time_step'])} | "
                     f"{_pct(r['error'])} | {_pct(r['error_max'])} | {per_case} | "
                     f"{'yes' if str(r['front']).lower() in ('true', '1') else ''} |")
    return "\n".join(lines) + "\n"


def surface_wins(summary: pd.DataFrame, budgets: pd.DataFrame | None = None) -> str:
    """One sentence: the budgets (and cases) within which a surface model (the heat analogy
    or the mass-spring baseline) is the most accurate, per update or per step; or that it is
    within none."""
    surface = set(summary.loc[summary["kind"] == "surface", "config"])
    wins = []
    for col, reading in (("time_update", "update"), ("time_step", "step")):
        t = budget_table(summary, time_column=col)
        wins += [f"{r['config']} within {fmt_time(r['budget_s'])} per {reading} (mean)"
                 for _, r in t.iterrows() if r["config"] in surface]
    if budgets is not None and len(budgets) and "scene" in budgets:
        for tag, reading in (("", "update"), ("_step", "step")):
            wins += [f"{r[f'config{tag}']} within {fmt_time(r['budget_s'])} per {reading} "
                     f"({r['scene']})" for _, r in budgets.iterrows()
                     if r[f"config{tag}"] in surface]
    if not wins:
        return ("A surface model (heat analogy or mass-spring) is the most accurate within "
                "none of the budgets, per update or per step, on any case.")
    return "A surface model is the most accurate: " + "; ".join(wins) + "."


def _pct(x) -> str:
    try:
        x = float(x)
    except (TypeError, ValueError):
        return "-"
    return "-" if not np.isfinite(x) else f"{100 * x:.1f} %"


def fmt_time(t) -> str:
    """A wall time (s) as text: us, ms or s."""
    try:
        t = float(t)
    except (TypeError, ValueError):
        return "-"
    if not np.isfinite(t):
        return "-"
    if t == 0:
        return "0"
    if t < 1e-3:
        return f"{t * 1e6:.3g} us"
    if t < 1:
        return f"{t * 1e3:.3g} ms"
    return f"{t:.3g} s"


def fmt_bytes(b) -> str:
    """A size (bytes) as text: kB or MB."""
    try:
        b = float(b)
    except (TypeError, ValueError):
        return "-"
    if not np.isfinite(b):
        return "-"
    return f"{b / 1e3:.0f} kB" if b < 1e6 else f"{b / 1e6:.3g} MB"
