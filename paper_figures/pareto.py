"""Speed against error: wall time per update (log) against the error relative to the P2
reference (SVK for the small-strain cases, neo-Hookean for the indentation), one point per
configuration, the Pareto front and the budgets marked.

Reads ``results/pareto/summary.csv`` (written by ``experiments.studies.pareto``) only; never
imports a solver. Left: time per update (a new equilibrium from rest, or one linear solve)
against the mean error over the small-strain cases; middle: the same error against the time
per step (surface models: one time step; co-rotational FEM: one implicit dynamic step); right:
time per update against the error on the 6 mm indentation.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from paper_figures import style
from paper_figures.io import MissingResults

__all__ = ["FIGURES", "draw", "family", "FAMILY_STYLE", "BUDGETS"]

NAME = "pareto"
FIGURES = {NAME: (
    "Speed against error on the validation cushion. Left: wall time per update (from rest "
    "to the new equilibrium, or one linear solve; precompute excluded) against the mean "
    "relative RMS surface-displacement error over the small-strain cases (0.05 N and 0.2 N "
    "compressive) against SVK P2; middle: the same error against the time per "
    "step; right: time per update against the error on the 6 mm indentation against "
    "neo-Hookean P2. Open symbols: P2 FEM or the level-1 surface net. The red line joins the "
    "Pareto front; grey lines mark the budgets 10 us to 1 s.")}

#: time budgets per update (s), the grey lines
BUDGETS = (1e-5, 1e-4, 1e-3, 1e-2, 1e-1, 1.0)

#: colour and marker of each model family
FAMILY_STYLE = {
    "A": {"color": "black", "marker": "o", "label": "HCA A (tethered), calibrated"},
    "A-paper": {"color": "#7f7f7f", "marker": "o", "label": "HCA A, paper defaults"},
    "T": {"color": "#2ca02c", "marker": "s", "label": "HCA T (target), calibrated"},
    "T-paper": {"color": "#98df8a", "marker": "s", "label": "HCA T, paper defaults"},
    "E": {"color": "#9467bd", "marker": "^", "label": "HCA E (edge springs)"},
    "M": {"color": "#8c564b", "marker": "v", "label": "mass-spring, calibrated"},
    "linear": {"color": "#17becf", "marker": "D", "label": "FEM linear, solved per update"},
    "linear_prefactored": {"color": "#1f77b4", "marker": "D", "label": "FEM linear, prefactored"},
    "condensed_linear": {"color": "#d62728", "marker": "*", "label": "condensed linear FEM"},
    "corotational": {"color": "#e377c2", "marker": "X", "label": "co-rotational FEM"},
    "svk": {"color": "#ff7f0e", "marker": "P", "label": "FEM SVK P1"},
    "neo_hookean": {"color": "#bcbd22", "marker": "h", "label": "FEM neo-Hookean P1"},
}


def family(row) -> str:
    """The FAMILY_STYLE key of a summary row."""
    if row["kind"] == "fem":
        return str(row["fem"])
    if row["closure"] in ("A", "T") and str(row["calibrated"]).lower() in ("false", "0"):
        return f"{row['closure']}-paper"
    return str(row["closure"])


def _open(row) -> bool:
    if row["kind"] == "fem":
        return str(row.get("order", "1")).strip() in ("2", "2.0")
    return int(row.get("level", 0)) > 0


DEFAULT_OUT = Path("paper_figures") / "out"  # relative to the current directory


def _panel(ax, s, xcol, ycol, fams, seen, legend):
    for (_, r), fam in zip(s.iterrows(), fams, strict=True):
        x, y = r[xcol], r[ycol]
        if not (np.isfinite(x) and np.isfinite(y) and y > 0):
            continue
        st = FAMILY_STYLE.get(fam, {"color": "k", "marker": "x", "label": fam})
        big = fam in ("condensed_linear",)
        ax.scatter(x, y, marker=st["marker"], s=40 if big else 20,
                   facecolors="none" if _open(r) else st["color"], edgecolors=st["color"],
                   linewidths=0.9, zorder=3,
                   label=st["label"] if legend and fam not in seen else None)
        seen.add(fam)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.grid(True, which="major", linewidth=0.3, alpha=0.5)
    for b in BUDGETS:
        ax.axvline(b, color="#cccccc", linewidth=0.5, zorder=1)


def _front(ax, s, xcol, ycol):
    t, e = s[xcol].to_numpy(float), s[ycol].to_numpy(float)
    ok = np.isfinite(t) & np.isfinite(e)
    order = np.flatnonzero(ok)[np.lexsort((e[ok], t[ok]))]
    best, idx = np.inf, []
    for i in order:  # errors equal to 1e-9 relative are one answer: the faster is the front
        if e[i] < best * (1 - 1e-9):
            idx.append(i)
            best = e[i]
    f = s.iloc[idx]
    ax.step(f[xcol], f[ycol], where="post", color="#d62728", linewidth=0.9, zorder=2)
    for _, r in f.iterrows():
        ax.annotate(str(r["config"]), (r[xcol], r[ycol]), fontsize=5, xytext=(3, 3),
                    textcoords="offset points")


def draw(results_dir="results", out_dir=DEFAULT_OUT) -> list[Path]:
    """Draw ``pareto.png/.pdf/.json`` from ``<results_dir>/pareto/summary.csv``."""
    path = Path(results_dir) / "pareto" / "summary.csv"
    if not path.exists():
        raise MissingResults({NAME: [f"{path} (run experiments.studies.pareto.run_study)"]})
    s = pd.read_csv(path)
    complete = s[s["complete"].astype(str).str.lower().isin(("true", "1"))] \
        if "complete" in s else s
    fig = style.figure(style.TWO_COLUMN, 3.0)
    axes = fig.subplots(1, 3)
    fams = [family(r) for _, r in complete.iterrows()]
    seen: set = set()
    _panel(axes[0], complete, "time_update", "error", fams, seen, True)
    _front(axes[0], complete, "time_update", "error")
    _panel(axes[1], complete, "time_step", "error", fams, seen, True)
    axes[0].set_xlabel("wall time per update (s)")
    axes[1].set_xlabel("wall time per step (s)")
    axes[0].set_ylabel("mean relative RMS error, small strain\n(vs SVK P2)")
    axes[1].sharey(axes[0])
    ind = [c for c in s.columns if c.startswith("error.indentation")]
    if ind:
        col = ind[0]
        fi = [family(r) for _, r in s.iterrows()]
        _panel(axes[2], s, "time_update", col, fi, seen, True)
        _front(axes[2], s[np.isfinite(s[col].astype(float))], "time_update", col)
        axes[2].set_ylabel(f"relative RMS error, {col[len('error.'):].replace('_', ' ')}\n"
                           "(vs neo-Hookean P2)")
    axes[2].set_xlabel("wall time per update (s)")
    handles, labels = [], []
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    fig.legend(handles, labels, loc="lower center", ncol=4, fontsize=6, frameon=False)
    fig.tight_layout(rect=(0, 0.16, 1, 1))
    prov = {"scenes": ["validation_superquadric (pareto cases)"], "run_ids": [],
            "files": [str(path)]}
    return style.save(fig, out_dir, NAME, prov, FIGURES[NAME])


if __name__ == "__main__":  # pragma: no cover
    import sys

    print("\n".join(map(str, draw(*sys.argv[1:3]))))
