"""Validation: maps of the HCA displacement error against FEM on the deformed surface, one
column per closure, one row per FEM reference (linear, SVK).

Reads the closure-comparison result set found by :func:`paper_figures.profiles.closure_runs`
and its ``fields/<run_id>.npz`` (rest_points, points, faces, contact,
fem_linear_displacement and/or fem_svk_displacement). The error at a node is
|u_HCA - u_FEM| / |u_FEM(contact)|, in percent (the scale of the runner's
``metric.fem_*.disp_rms``); a face gets the mean of its nodes.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib import colors as mcolors

from paper_figures import style
from paper_figures.io import Needs
from paper_figures.profiles import FEM_KEYS, _closure_of, closure_fields, load_direction

__all__ = ["FIGURES", "relative_error", "colour_scale", "draw"]

NAME = "error_maps"
VIEW = (25, -60)
FIGURES = {NAME: (
    "Error of each HCA closure against the FEM references, drawn on the deformed HCA "
    "surface: |u_HCA - u_FEM| at each node as a percentage of the FEM contact "
    "displacement (top row: linear FEM, bottom row: SVK FEM). One colour scale for all "
    "panels; the arrow is the applied force.")}


def relative_error(u_model: np.ndarray, u_ref: np.ndarray, contact: int) -> np.ndarray:
    """|u_model - u_ref| / |u_ref(contact)| per node, in percent, ``(n,)``.

    The scale is the reference's contact displacement, as in the runner's
    ``metric.fem_*.disp_rms`` (falls back to max |u_ref| when that is zero).
    """
    norms = np.linalg.norm(u_ref, axis=1)
    scale = float(norms[contact]) if norms[contact] > 0 else float(np.max(norms))
    err = np.linalg.norm(u_model - u_ref, axis=1)
    return 100.0 * err / scale if scale > 0 else np.full(len(err), np.nan)


#: a 99th-percentile error above this many times the median gets a logarithmic scale
LOG_SCALE_RATIO = 20.0


def colour_scale(values) -> tuple[mcolors.Normalize, bool]:
    """(the one colour scale of every panel, whether it is logarithmic). Linear from 0 to the
    99th percentile; logarithmic (from the 1st percentile, at least 1/1000 of the top) when
    the top is more than :data:`LOG_SCALE_RATIO` x the median, so that one closure's large
    error (L's drift, docs/MODEL.md §4 L) does not wash out the others."""
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    top = float(np.percentile(v, 99)) if v.size else 1.0
    top = top if top > 0 else 1.0
    med = float(np.median(v)) if v.size else 0.0
    if med > 0 and top > LOG_SCALE_RATIO * med:
        lo = max(float(np.percentile(v, 1)), top / 1000.0)
        return mcolors.LogNorm(lo, top, clip=True), True
    return mcolors.Normalize(0.0, top, clip=True), False


def draw(results_dir="results", out_dir="paper_figures/out") -> list[Path]:
    needs = Needs(NAME, results_dir)
    rs, data = closure_fields(needs)

    models = [m for m, k in FEM_KEYS.items() if any(k in f for _, f in data)]
    fem = {m: next(f[FEM_KEYS[m]] for _, f in data if FEM_KEYS[m] in f) for m in models}
    errs = {}
    for j, (_, f) in enumerate(data):
        u = f["points"] - f["rest_points"]
        for m in models:
            errs[(j, m)] = relative_error(u, fem[m], f["contact"])
    allv = np.concatenate([style.face_values(data[j][1]["faces"], e)
                           for (j, _), e in errs.items()])
    norm, log = colour_scale(allv)
    factor = min(style.magnification(f["rest_points"], f["points"]) for _, f in data)

    n = len(data)
    fig = style.figure(max(style.ONE_COLUMN, min(style.TWO_COLUMN, 1.6 * n + 1.4)),
                       1.45 * len(models) + 0.65)
    grid = fig.add_gridspec(len(models), n + 1, width_ratios=[1] * n + [0.06],
                            wspace=0.02, hspace=0.08, left=0.3 / fig.get_figwidth(),
                            right=1 - 0.6 / fig.get_figwidth(), top=0.84,
                            bottom=0.03)
    sm = None
    for j, (row, f) in enumerate(data):
        P = style.displayed(f["rest_points"], f["points"], factor)
        size = float(np.max(np.ptp(f["rest_points"], axis=0))) / style.CM
        for i, m in enumerate(models):
            ax = fig.add_subplot(grid[i, j], projection="3d")
            cl = _closure_of(row)
            title = None
            if i == 0:
                title = style.CLOSURE_STYLE.get(cl, {"label": cl})["label"]
            sm = style.draw_surface(ax, P, f["faces"], errs[(j, m)], cmap=style.ERROR_CMAP,
                                    norm=norm, view=VIEW, title=title)
            rms = float(np.sqrt(np.nanmean(errs[(j, m)] ** 2)))
            ax.text2D(0.5, 0.02, f"rms {rms:.3g} %", transform=ax.transAxes, ha="center",
                      fontsize=6)
            style.mark_contact(ax, P[f["contact"]], int(load_direction(row)[2]), 0.2 * size)
    for i, m in enumerate(models):
        y = 0.84 - (i + 0.5) * (0.84 - 0.03) / len(models)
        fig.text(0.12 / fig.get_figwidth(), y, style.MODEL_STYLE[m]["label"], rotation=90,
                 va="center", ha="center", fontsize=8)
    cb = fig.colorbar(sm, cax=fig.add_subplot(grid[:, n]))
    cb.set_label("|u_HCA - u_FEM| / FEM contact displacement (%)"
                 + (", log scale" if log else ""), fontsize=7)
    note = "HCA surface drawn deformed" + (f", displacements x {factor:g}" if factor != 1
                                           else "")
    fig.suptitle(f"Displacement error against FEM\n({note})", fontsize=7.5, y=0.99)
    prov = needs.provenance(displacement_factor=factor, fem_models=models,
                            colour_scale="log" if log else "linear",
                            colour_range=[float(norm.vmin), float(norm.vmax)],
                            closures=[_closure_of(r) for r, _ in data])
    return style.save(fig, out_dir, NAME, prov, FIGURES[NAME])


if __name__ == "__main__":
    from paper_figures import main

    raise SystemExit(main(only=["error_maps"]))
