"""Speed against error: wall time per update (log) against the error relative to the finest
St Venant-Kirchhoff reference, one point per configuration, the Pareto front marked.

Reads ``results/pareto/summary.csv`` (written by ``experiments.studies.pareto``) only; never
imports a solver. Left panel: time per update (from rest to a new equilibrium, or one FEM
solve); right panel: time per time step (surface models) or per load step (FEM).
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from paper_figures import style
from paper_figures.io import MissingResults

__all__ = ["FIGURES", "draw", "family", "FAMILY_STYLE"]

NAME = "pareto"
FIGURES = {NAME: (
    "Speed against error. Wall time per update (left: from rest to the new equilibrium; "
    "right: per time step / FEM load step) against the mean relative RMS surface-displacement "
    "error over the validation scenes (compressive and tensile, small and large load), "
    "relative to the finest St Venant-Kirchhoff FEM solve. Open symbols: mesh level 1. "
    "The line joins the Pareto front of the left panel.")}

#: colour and marker of each model family
FAMILY_STYLE = {
    "A": {"color": "black", "marker": "o", "label": "HCA A (tethered)"},
    "A-paper": {"color": "#7f7f7f", "marker": "o", "label": "HCA A, paper defaults"},
    "T": {"color": "#2ca02c", "marker": "s", "label": "HCA T (target)"},
    "T-paper": {"color": "#98df8a", "marker": "s", "label": "HCA T, paper defaults"},
    "E": {"color": "#9467bd", "marker": "^", "label": "HCA E (edge springs)"},
    "M": {"color": "#8c564b", "marker": "v", "label": "mass-spring"},
    "fem_linear": {"color": "#1f77b4", "marker": "D", "label": "FEM linear"},
    "fem_svk": {"color": "#ff7f0e", "marker": "P", "label": "FEM SVK (coarser)"},
}


def family(row) -> str:
    """The FAMILY_STYLE key of a summary row."""
    if row["kind"] == "fem":
        return "fem_svk" if row["fem"] == "svk" else "fem_linear"
    if row["closure"] in ("A", "T") and str(row["calibrated"]).lower() in ("false", "0"):
        return f"{row['closure']}-paper"
    return str(row["closure"])


DEFAULT_OUT = Path(__file__).resolve().parent / "out"


def draw(results_dir="results", out_dir=DEFAULT_OUT) -> list[Path]:
    """Draw ``pareto.png/.pdf/.json`` from ``<results_dir>/pareto/summary.csv``."""
    path = Path(results_dir) / "pareto" / "summary.csv"
    if not path.exists():
        raise MissingResults({NAME: [f"{path} (run experiments.studies.pareto.run_study)"]})
    s = pd.read_csv(path)
    s = s[s["complete"].astype(str).str.lower().isin(("true", "1"))] if "complete" in s else s
    fig = style.figure(style.TWO_COLUMN, 2.8)
    axes = fig.subplots(1, 2, sharey=True)
    fams = [family(r) for _, r in s.iterrows()]
    for ax, col, xlabel in ((axes[0], "time_update", "wall time per update (s)"),
                            (axes[1], "time_step", "wall time per step (s)")):
        seen = set()
        for (_, r), fam in zip(s.iterrows(), fams, strict=True):
            st = FAMILY_STYLE.get(fam, {"color": "k", "marker": "x", "label": fam})
            open_ = int(r.get("level", 0)) > 0
            ax.scatter(r[col], r["error"], marker=st["marker"], s=18,
                       facecolors="none" if open_ else st["color"], edgecolors=st["color"],
                       linewidths=0.8, label=None if fam in seen else st["label"], zorder=3)
            seen.add(fam)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(xlabel)
        ax.grid(True, which="major", linewidth=0.3, alpha=0.5)
    front = s[s["front"].astype(str).str.lower().isin(("true", "1"))].sort_values("time_update")
    if len(front):
        axes[0].step(front["time_update"], front["error"], where="post", color="#d62728",
                     linewidth=0.9, zorder=2, label="Pareto front")
        for _, r in front.iterrows():
            axes[0].annotate(str(r["config"]), (r["time_update"], r["error"]), fontsize=5,
                             xytext=(3, 3), textcoords="offset points")
    for b in (1e-3, 1e-2, 1e-1, 1.0):
        axes[0].axvline(b, color="#cccccc", linewidth=0.5, zorder=1)
    axes[0].set_ylabel("mean relative RMS error vs finest SVK")
    axes[0].legend(loc="center left", fontsize=6)
    fig.tight_layout()
    prov = {"scenes": ["validation_superquadric (pareto cases)"], "run_ids": [],
            "files": [str(path)]}
    return style.save(fig, out_dir, NAME, prov, FIGURES[NAME])


if __name__ == "__main__":  # pragma: no cover
    import sys

    print("\n".join(map(str, draw(*sys.argv[1:3]))))
