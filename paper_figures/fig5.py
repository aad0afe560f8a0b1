"""Fig. 5: load-displacement curves for damping 1..10 under a force ramp (paper axes), and
the quasi-static and FEM curves of the same scene (docs/MODEL.md §3 F6).

Reads ``results/fig5/`` (runs.csv, curves.csv): the ``hca`` curve of each ramp run, one per
damping value of the paper (1, 2, 4, 5, 6, 7, 9, 10 in the scene's units); the quasi-static
``hca`` curve (a run flagged ``quasi_static``, or with a load rate far below the ramp runs',
or in ``results/fig5_quasistatic/``); and the FEM curves of the same run on the P2 reference
(docs/FEM.md §4): ``fem_linear`` and ``fem_neo_hookean`` (required) and ``fem_svk`` (drawn
when present: a path that stopped at SVK's limit point, ``status.fem_svk = failed``, ends
with a cross there).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from paper_figures import style
from paper_figures.io import Needs, find_column, scene_value

__all__ = ["FIGURES", "PAPER_DAMPINGS", "draw", "split_quasi_static"]

NAME = "fig5"
PAPER_DAMPINGS = (1.0, 2.0, 4.0, 5.0, 6.0, 7.0, 9.0, 10.0)
#: a run whose load rate is below this fraction of the ramp runs' median counts as quasi-static
QUASI_STATIC_RATE_FRACTION = 0.1
FIGURES = {NAME: (
    "Fig. 5 redrawn. (a) Contact force (kgf) against contact displacement (cm) of the HCA "
    "model under a constant-rate force ramp for damping 1, 2, 4, 5, 6, 7, 9, 10 (right to "
    "left, as in the paper). (b) The same scene loaded quasi-statically, beside the linear "
    "and St Venant-Kirchhoff FEM references; the ramp curves of the smallest and largest "
    "damping are repeated in grey, and the linear, St Venant-Kirchhoff and neo-Hookean FEM "
    "references on the P2 reference discretisation (SVK ends at its limit point, x). "
    "docs/MODEL.md §3 F6: the damping spread is a transient lag.")}
#: the FEM curves of panel (b): required, and drawn when present
FEM_REQUIRED = ("fem_linear", "fem_neo_hookean")
FEM_OPTIONAL = ("fem_svk",)


def _damping_units(row) -> str:
    length, force = str(row.get("units.length", "m")), str(row.get("units.force", "N"))
    return f"{force} s/{length}"


def split_quasi_static(runs: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(ramp runs, quasi-static runs) of a fig5 runs table.

    Quasi-static: a truthy column ending with ``quasi_static``, or a ``load.rate`` below
    :data:`QUASI_STATIC_RATE_FRACTION` x the largest rate of the table.
    """
    qs = np.zeros(len(runs), dtype=bool)
    flag = [c for c in runs.columns if str(c).endswith("quasi_static")]
    for c in flag:
        qs |= runs[c].astype(str).str.lower().isin(("true", "1", "1.0", "yes")).to_numpy()
    try:
        rate = pd.to_numeric(runs[find_column(runs, "rate")], errors="coerce").to_numpy()
        if np.isfinite(rate).any():
            qs |= rate < QUASI_STATIC_RATE_FRACTION * np.nanmax(rate)
    except KeyError:
        pass
    return runs[~qs], runs[qs]


def _to_paper(c: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
    """(displacement in cm, force in kgf) of a curves.csv slice."""
    return c["displacement"].to_numpy() / style.CM, c["force"].to_numpy() / style.KGF


def draw(results_dir="results", out_dir="paper_figures/out") -> list:
    needs = Needs(NAME, results_dir)
    rs = needs.find_set(["fig5"], "damping ramp runs", prefix="fig5",
                        model__damping=lambda c: c.notna())
    ramp = qs = pd.DataFrame()
    if rs is not None:
        ramp, qs = split_quasi_static(needs.runs(rs, "any ok run"))
    # -- damping ramp curves, one per paper damping value
    ramp_curves = {}
    quick = bool(rs.metadata.get("quick")) if rs is not None else False
    if rs is not None and len(ramp):
        g = np.array([scene_value(r, "damping", "damping") for _, r in ramp.iterrows()])
        for gamma in PAPER_DAMPINGS:
            hit = np.flatnonzero(np.isclose(g, gamma, rtol=1e-6))
            if not len(hit):
                if not quick:  # a --quick sweep runs a subset of the dampings by design
                    needs.missing.append(f"{rs.runs_path}: no ramp run with damping = "
                                         f"{gamma:g} ({_damping_units(ramp.iloc[0])})")
                continue
            row = ramp.iloc[hit[0]]
            c = needs.curve(rs, row, "hca")
            if c is not None:
                ramp_curves[gamma] = c
        if quick and not ramp_curves:
            needs.missing.append(f"{rs.runs_path}: no ramp run with a damping of the paper "
                                 f"({', '.join(f'{x:g}' for x in PAPER_DAMPINGS)})")
    elif rs is not None:
        needs.missing.append(f"{rs.runs_path}: no ok ramp run")
    # -- quasi-static HCA curve: in fig5 itself, else a separate set
    qs_rs, qs_row = rs, None
    if len(qs):
        qs_row = qs.sort_values("run_id").iloc[0]
    else:
        for name in ("fig5_quasistatic", "fig5_static", "quasistatic"):
            if (needs.locate(name) / "runs.csv").is_file():
                qs_rs = needs.result_set(name)
                qs_row = needs.run(qs_rs, "quasi-static run")
                break
        else:
            if rs is not None:
                needs.missing.append(
                    f"{rs.runs_path}: no quasi-static run (a column '*quasi_static' true, or "
                    f"load.rate < {QUASI_STATIC_RATE_FRACTION:g} x the ramp rate), nor "
                    f"{needs.results_dir / 'fig5_quasistatic' / 'runs.csv'}")
    qs_curve = needs.curve(qs_rs, qs_row, "hca") if qs_row is not None else None
    # -- FEM curves of the same scene (any run of the sets read)
    fem, stopped = {}, {}
    for model in FEM_REQUIRED + FEM_OPTIONAL:
        for s in {id(x): x for x in (qs_rs, rs) if x is not None}.values():
            c = s.curves[s.curves["model"] == model]
            if len(c):
                rid = c["run_id"].iloc[0]
                fem[model] = c[c["run_id"] == rid].sort_values("time", kind="stable")
                runs = s.runs[s.runs["run_id"].astype(str) == str(rid)]
                col = f"status.{model}"
                stopped[model] = bool(len(runs) and col in runs
                                      and str(runs[col].iloc[0]) == "failed")
                break
        else:
            if rs is not None and model in FEM_REQUIRED:
                needs.missing.append(f"{(qs_rs or rs).curves_path}: no rows with model = {model}")
    needs.check()

    fig = style.figure(style.TWO_COLUMN, 2.7)
    ax1, ax2 = fig.subplots(1, 2)
    colours = style.damping_colours(PAPER_DAMPINGS)
    unit = _damping_units(ramp.iloc[0])
    dampings = [g for g in PAPER_DAMPINGS if g in ramp_curves]
    g_lo, g_hi = dampings[0], dampings[-1]
    for gamma in dampings:
        u, f = _to_paper(ramp_curves[gamma])
        ax1.plot(u, f, color=colours[gamma], label=f"{gamma:g}")
    ax1.legend(title=f"damping ({unit}),\nright to left", ncol=2, loc="lower right",
               title_fontsize=7, handlelength=1.5, columnspacing=0.8)
    ax1.set_title("(a) force ramp, HCA" + (" (quick sweep)" if quick else ""), loc="left")
    # companion panel
    for gamma in (g_lo, g_hi):
        u, f = _to_paper(ramp_curves[gamma])
        ax2.plot(u, f, color="0.7", lw=0.9,
                 label=f"HCA ramp, damping {g_lo:g} and {g_hi:g}" if gamma == g_lo else None)
        ax2.annotate(f"{gamma:g}", (u[-1], f[-1]), xytext=(2, -2), textcoords="offset points",
                     fontsize=6, color="0.45", va="top")
    u, f = _to_paper(qs_curve)
    st = style.MODEL_STYLE["hca"]
    ax2.plot(u, f, color=st["color"], ls=st["linestyle"], label=st["label"],
             marker="o" if len(u) < 15 else None)
    for model, c in fem.items():
        st = style.MODEL_STYLE[model]
        u, f = _to_paper(c)
        label = st["label"] + (" (to its limit point)" if stopped.get(model) else "")
        ax2.plot(u, f, color=st["color"], ls=st["linestyle"], label=label,
                 marker="." if len(u) < 15 else None)
        if stopped.get(model):
            ax2.scatter([u[-1]], [f[-1]], marker="x", s=30, linewidths=1.5,
                        color=st["color"], zorder=5)
    ax2.set_title("(b) quasi-static HCA and FEM (P2), same scene", loc="left")
    # F6 spread: displacement of each curve at the largest force all of them reach
    fmax = min(np.nanmax(_to_paper(c)[1]) for c in [*ramp_curves.values(), qs_curve])
    at = {}
    for key, c in [*ramp_curves.items(), ("qs", qs_curve)]:
        u, f = _to_paper(c)
        order = np.argsort(f, kind="stable")
        at[key] = float(np.interp(fmax, f[order], u[order]))
    ax2.legend(loc="lower right", title_fontsize=6.5, alignment="left", frameon=True,
               framealpha=0.9, edgecolor="none",
               title=f"at {fmax:.3g} kgf: ramp u = {at[g_hi]:.3g} to {at[g_lo]:.3g} cm,\n"
               f"quasi-static u = {at['qs']:.3g} cm")
    for ax in (ax1, ax2):
        ax.set_xlabel("contact displacement (cm)")
        ax.set_ylabel("force (kgf)")
        ax.set_xlim(left=0)
        ax.set_ylim(bottom=0)
        ax.grid(alpha=0.25, lw=0.5)
    fig.tight_layout()
    scene = str(ramp.iloc[0].get("name", "fig5"))
    prov = needs.provenance(quick=quick, dampings=dampings, fem_models=list(fem),
                            fem_stopped=[m for m, v in stopped.items() if v],
                            scene_description=f"{scene}: HCA force ramp per damping value, "
                            "quasi-static run, FEM references",
                            displacement_at_common_force_cm={str(k): v for k, v in at.items()},
                            common_force_kgf=fmax)
    return style.save(fig, out_dir, NAME, prov, FIGURES[NAME])


if __name__ == "__main__":
    from paper_figures import main

    raise SystemExit(main(only=["fig5"]))
