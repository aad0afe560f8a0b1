"""Where the heat analogy can win: the time to the first accurate update after a change that
invalidates a precomputation, per model and change, with the error the model converges to.

Reads ``results/pareto_invalidation/invalidation_summary.csv`` (written by
``experiments.studies.pareto.invalidation_study``) only; never imports a solver. Left: the
time (log) from the change to the first accurate update (within 10 % of the model's own
converged post-change error, docs/SPEED_VS_ERROR.md), one bar per change; a time of 0 (the
stale answer was already accurate) is drawn at the axis floor, hatched. Right: the error
each model converges to after the change, against the post-change SVK P2 reference.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from paper_figures import style
from paper_figures.io import MissingResults, locate

__all__ = ["FIGURES", "draw", "CHANGE_STYLE"]

NAME = "invalidation"
FIGURES = {NAME: (
    "Time to the first accurate update after a change that invalidates a precomputation "
    "(left; an update is accurate when it and every later one are within 10 % of the model's "
    "converged post-change error of its converged answer), and that converged error against "
    "SVK P2 after the change (right). Changes on the cushion at 0.05 N: the material (E 5 -> "
    "7.5 kPa, nu 0.45 -> 0.40), a cut (a notch 2 cm from the contact), a new contact point. "
    "Hatched bars at the floor: the answer before the update was already accurate. Crosses: "
    "the error of the stale answer (from before the change) against the post-change "
    "reference.")}

#: colour of each change
CHANGE_STYLE = {"stiffness": "#1f77b4", "cut": "#ff7f0e", "contact": "#2ca02c"}

DEFAULT_OUT = Path("paper_figures") / "out"  # relative to the current directory
_FLOOR = 1e-3  # s: the axis floor (a time of 0 is drawn there, hatched)


def draw(results_dir="results", out_dir=DEFAULT_OUT) -> list[Path]:
    """Draw ``invalidation.png/.pdf/.json`` from the invalidation summary."""
    path = locate(results_dir, "pareto_invalidation") / "invalidation_summary.csv"
    if not path.exists():
        raise MissingResults({NAME: [f"{path} (run experiments/sweeps/"
                                     "pareto_invalidation.toml)"]})
    s = pd.read_csv(path)
    changes = [c[len("time."):] for c in s.columns if c.startswith("time.")]
    n, k = len(s), max(len(changes), 1)
    fig = style.figure(style.TWO_COLUMN, 0.9 + 0.22 * n)
    ax, ax2 = fig.subplots(1, 2, sharey=True, gridspec_kw={"width_ratios": [2.2, 1]})
    h = 0.8 / k
    y = np.arange(n)
    for j, ch in enumerate(changes):
        col = CHANGE_STYLE.get(ch, "k")
        t = s[f"time.{ch}"].to_numpy(float)
        e = s[f"error.{ch}"].to_numpy(float)
        yy = y - 0.4 + h * (j + 0.5)
        ok = np.isfinite(t)
        zero = ok & (t <= 0)
        pos = ok & (t > 0)
        ax.barh(yy[pos], t[pos] - _FLOOR, left=_FLOOR, height=h, color=col, label=ch)
        ax.barh(yy[zero], np.full(zero.sum(), 2 * _FLOOR), left=_FLOOR, height=h,
                color="white", edgecolor=col, hatch="////", linewidth=0.5)
        ax2.barh(yy[np.isfinite(e)], e[np.isfinite(e)], height=h, color=col)
        if f"stale.{ch}" in s:
            st = s[f"stale.{ch}"].to_numpy(float)
            ax2.plot(st, yy, linestyle="none", marker="x", markersize=3, color="black",
                     markeredgewidth=0.6, label="stale answer" if j == 0 else None)
    ax.set_xscale("log")
    ax.set_xlim(_FLOOR, None)
    ax.set_yticks(y, s["config"])
    ax.invert_yaxis()
    ax.set_xlabel("time to the first accurate update after the change (s)")
    ax.grid(True, axis="x", which="major", linewidth=0.3, alpha=0.5)
    for b in (1e-3, 1e-2, 1e-1, 1.0):
        ax.axvline(b, color="#cccccc", linewidth=0.5, zorder=0)
    ax2.set_xscale("log")
    ax2.set_xlabel("error after the change vs SVK P2\n(bar: converged, x: stale)")
    ax2.grid(True, axis="x", which="major", linewidth=0.3, alpha=0.5)
    handles, labels = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    fig.legend(handles + h2, labels + l2, loc="upper center", ncol=k + len(h2), fontsize=6,
               frameon=False, title="change", title_fontsize=6)
    fig.tight_layout(rect=(0, 0, 1, 0.9))
    prov = {"scenes": ["validation_superquadric (pareto_invalidation)"], "run_ids": [],
            "files": [str(path)]}
    return style.save(fig, out_dir, NAME, prov, FIGURES[NAME])


if __name__ == "__main__":  # pragma: no cover
    import sys

    print("\n".join(map(str, draw(*sys.argv[1:3]))))
