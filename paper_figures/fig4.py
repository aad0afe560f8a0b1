"""Fig. 4: anisotropic (inhomogeneous) plane and superquadric, low-conductivity regions red,
in both anisotropy forms side by side (docs/MODEL.md §3 F5 predicts they differ).

Reads ``results/fig4/`` (or ``results/fig4_plane/``, ``results/fig4_superquadric/``, or any
set whose scene name starts with ``fig4``): for each ``model.anisotropy`` in (literal,
conservative) one ok run of ``geometry.shape = plane`` (under ``load.direction = tensile``
when there is one, as in the paper; else the stored direction, labelled) and one of
``geometry.shape = superquadric``; their ``fields/<run_id>.npz`` (rest_points, points,
faces, temperature, conductivity, contact). A face is "low conductivity" when the mean k of
its nodes is below the geometric mean of the smallest and largest k.
"""

from __future__ import annotations

import numpy as np
from matplotlib import colors as mcolors
from matplotlib.patches import Patch

from paper_figures import style
from paper_figures.io import Needs

__all__ = ["FIGURES", "FORMS", "draw", "low_conductivity"]

NAME = "fig4"
FORMS = ("literal", "conservative")
FORM_LABEL = {"literal": "literal  $\\nabla^2(kT)$", "conservative":
              "conservative  $\\nabla\\cdot(k\\nabla T)$"}
#: k contrast (max / min) below which no region is drawn red
MIN_CONTRAST = 1.5
PLANE_VIEWS = ((30, -60), (3, -90))
SUPERQUADRIC_VIEWS = ((25, -60), (3, -90))
#: heat solve drawn in 3-D when both are stored: materials show in the transient (F5)
PREFERRED_HEAT = "implicit"
HEAT_LABEL = {"implicit": "transient heat", "steady": "steady heat", "": ""}
FIGURES = {NAME: (
    "Fig. 4 redrawn: inhomogeneous conductivity, low-conductivity regions in red as in the "
    "paper. Left: the plane (undeformed, then two views under a force at the centre: "
    "tensile in the paper, the stored direction is named in the panel); right: the "
    "superquadric (undeformed, two views deformed). Top row: the literal anisotropic form "
    "(Eq. 10/12, laplacian of kT); second row: the conservative form div(k grad T); both "
    "with the heat solve named at the left. Bottom: |displacement| of each node (log "
    "scale) against its distance from the contact, low-k nodes red, for transient and "
    "steady heat; docs/MODEL.md §3 F5 predicts that at steady state only the conservative form "
    "keeps the low-k region undeformed.")}


def low_conductivity(conductivity: np.ndarray) -> np.ndarray:
    """Nodes of low conductivity: k below sqrt(k_min k_max) when k varies enough, ``(n,)``."""
    k = np.asarray(conductivity, dtype=float)
    kmin, kmax = float(np.min(k)), float(np.max(k))
    if kmin <= 0 or kmax / kmin < MIN_CONTRAST:
        return np.zeros(len(k), dtype=bool)
    return k < np.sqrt(kmin * kmax)


def _low_faces(faces, conductivity) -> np.ndarray:
    k = np.asarray(conductivity, dtype=float)
    kmin, kmax = float(np.min(k)), float(np.max(k))
    if kmin <= 0 or kmax / kmin < MIN_CONTRAST:
        return np.zeros(len(faces), dtype=bool)
    return style.face_values(faces, k) < np.sqrt(kmin * kmax)


def _has(needs: Needs, candidates, **criteria) -> bool:
    """Whether some fig4 result set has a run matching ``criteria`` (nothing recorded)."""
    probe = Needs(needs.figure, needs.results_dir)
    return probe.find_set(candidates, curves=False, prefix="fig4", **criteria) is not None


def _norm(fields: list[dict]) -> mcolors.Normalize:
    """Temperature scale of one object: 2-98 percentile of its faces outside low-k regions
    (the literal form's T ~ 1/k inside them would swamp the scale)."""
    vals = []
    for f in fields:
        fv = style.face_values(f["faces"], f["temperature"])
        keep = ~_low_faces(f["faces"], f["conductivity"])
        vals.append(fv[keep] if keep.any() else fv)
    v = np.concatenate(vals)
    lo, hi = np.percentile(v, [2, 98])
    if hi <= lo:
        hi = lo + 1.0
    return mcolors.Normalize(float(lo), float(hi), clip=True)


def _heat(row) -> str:
    return str(row.get("model.heat", "")) if row is not None else ""


def draw(results_dir="results", out_dir="paper_figures/out") -> list:
    needs = Needs(NAME, results_dir)
    keys = ("rest_points", "points", "faces", "temperature", "conductivity", "contact")
    data = {}  # (obj, form) -> (row, fields) drawn in 3-D (transient heat when stored)
    series = {}  # (obj, heat) -> {form: fields}, for the bottom row
    for obj in ("plane", "superquadric"):
        for form in FORMS:
            crit = {"geometry__shape": obj, "model__anisotropy": form}
            what = f"Fig. 4 {obj}, {form}"
            cands = ["fig4", f"fig4_{obj}"]
            if obj == "plane" and _has(needs, cands, load__direction="tensile", **crit):
                crit["load__direction"] = "tensile"  # the paper loads the plane in tension
            rs = needs.find_set(cands, what, curves=False, prefix="fig4", **crit)
            rows = needs.runs(rs, what, **crit)
            if not len(rows):
                data[(obj, form)] = (None, None)
                continue
            rows = rows.sort_values("run_id")
            heats = [_heat(r) for _, r in rows.iterrows()]
            pick = heats.index(PREFERRED_HEAT) if PREFERRED_HEAT in heats else 0
            by_heat = [c for c in ("model.heat",) if c in rows.columns] or None
            for _, row in rows.drop_duplicates(by_heat).iterrows():
                f = needs.fields(rs, row, keys)
                if f is not None:
                    f = dict(f, faces=style.cap_holes(f["faces"]) if obj != "plane"
                             else f["faces"])
                    series.setdefault((obj, _heat(row)), {})[form] = f
            row = rows.iloc[pick]
            data[(obj, form)] = (row, series.get((obj, _heat(row)), {}).get(form))
    needs.check()

    objects = {"plane": PLANE_VIEWS, "superquadric": SUPERQUADRIC_VIEWS}
    factor = {o: min(style.magnification(data[(o, f)][1]["rest_points"],
                                         data[(o, f)][1]["points"]) for f in FORMS)
              for o in objects}
    norms = {o: _norm([data[(o, f)][1] for f in FORMS]) for o in objects}

    fig = style.figure(style.TWO_COLUMN, 5.6)
    y_top, y_mid = 0.93, 0.43
    top = fig.add_gridspec(2, 6, wspace=0.0, hspace=0.05, left=0.055, right=0.99, top=y_top,
                           bottom=y_mid)
    letters = iter("abcdef")
    sms = {}
    for r, form in enumerate(FORMS):
        for o_i, (obj, views) in enumerate(objects.items()):
            row, f = data[(obj, form)]
            low = _low_faces(f["faces"], f["conductivity"])
            c0 = 3 * o_i
            ax = fig.add_subplot(top[r, c0], projection="3d")
            style.draw_surface(ax, f["rest_points"] / style.CM, f["faces"], None,
                               highlight=low, view=views[0],
                               title=f"({next(letters)}) {obj}" if r == 0 else None)
            direction = -1 if str(row.get("load.direction", "compressive")) == "compressive" \
                else 1
            what = "stretched" if direction > 0 else "compressed"
            size = float(np.max(np.ptp(f["rest_points"], axis=0))) / style.CM
            for j, view in enumerate(views):
                P = style.displayed(f["rest_points"], f["points"], factor[obj])
                ax = fig.add_subplot(top[r, c0 + 1 + j], projection="3d")
                title = None
                if r == 0:
                    title = f"({next(letters)}) " + ("side view" if j else what + (
                        f" (u x{factor[obj]:g})" if factor[obj] != 1 else ""))
                sms[obj] = style.draw_surface(ax, P, f["faces"], f["temperature"],
                                              norm=norms[obj], highlight=low, view=view,
                                              title=title)
                style.mark_contact(ax, P[f["contact"]], direction, 0.2 * size)
    for r, form in enumerate(FORMS):
        y = y_top - (r + 0.5) * (y_top - y_mid) / 2
        heats = sorted({HEAT_LABEL.get(_heat(data[(o, form)][0]), "") for o in objects})
        fig.text(0.02, y, FORM_LABEL[form] + ("\n" + ", ".join(h for h in heats if h)
                                               if any(heats) else ""),
                 rotation=90, va="center", ha="center", fontsize=6.5)
    bars = fig.add_gridspec(1, 6, wspace=0.3, left=0.04, right=0.99, top=y_mid - 0.005,
                            bottom=y_mid - 0.025)
    for o_i, obj in enumerate(objects):
        cax = fig.add_subplot(bars[0, 3 * o_i + 1: 3 * o_i + 3])
        cb = fig.colorbar(sms[obj], cax=cax, orientation="horizontal")
        label = f"{obj}: temperature T (SI, N/m)"
        cb.set_label(label, fontsize=7, labelpad=1)
        cb.ax.tick_params(labelsize=6, pad=1)
    panels = [(o, h) for o in objects for h in sorted(
        {h for (oo, h) in series if oo == o}, key=lambda h: (h != PREFERRED_HEAT, h))
        if set(series[(o, h)]) == set(FORMS)]
    bottom = fig.add_gridspec(1, max(len(panels), 1), wspace=0.3, left=0.08, right=0.99,
                              top=0.31, bottom=0.105)
    # bottom row: |u| against distance from the contact, per form, low-k nodes red
    for p_i, (obj, heat) in enumerate(panels):
        ax = fig.add_subplot(bottom[0, p_i])
        u_max = 0.0
        for form, marker in zip(FORMS, ("o", "x"), strict=True):
            f = series[(obj, heat)][form]
            X, P = f["rest_points"], f["points"]
            d = np.linalg.norm(X - X[f["contact"]], axis=1) / style.CM
            u = np.linalg.norm(P - X, axis=1) / style.CM
            low = low_conductivity(f["conductivity"])
            u_max = max(u_max, float(np.max(u)))
            for sel, colour, region in ((~low, "0.35", "normal k"),
                                        (low, style.LOW_K_COLOUR, "low k")):
                sel = sel & (u > 0)  # log axis: supports (u = 0) left out
                ax.scatter(d[sel], u[sel], s=5 if marker == "o" else 7, marker=marker,
                           facecolors="none" if marker == "o" else colour,
                           edgecolors=colour if marker == "o" else None, linewidths=0.5,
                           label=f"{form}, {region}")
        ax.set_xlabel("distance from contact (cm)", fontsize=7)
        if p_i == 0:
            ax.set_ylabel("|displacement| (cm)", fontsize=7)
        ax.set_title(f"({'ghij'[p_i]}) {obj}, {HEAT_LABEL.get(heat, heat)}", loc="left",
                     fontsize=7)
        ax.set_xlim(left=0)
        ax.set_yscale("log")
        if u_max > 0:  # 7 decades below the largest |u|: a narrow dimple's far field is ~0
            ax.set_ylim(u_max * 1e-7, u_max * 3)
        ax.grid(alpha=0.25, lw=0.5, which="major")
        ax.tick_params(labelsize=6)
        if p_i == 0:
            fig.legend(*ax.get_legend_handles_labels(), loc="lower center", ncol=4,
                       fontsize=6.5, bbox_to_anchor=(0.53, 0.0), handletextpad=0.2,
                       columnspacing=1.2)
    fig.legend(handles=[Patch(facecolor=style.LOW_K_COLOUR, label="low conductivity")],
               loc="upper right", bbox_to_anchor=(0.995, 0.998), fontsize=7)
    prov = needs.provenance(displacement_factor=factor, forms=list(FORMS),
                            heat_drawn_3d={f"{o}/{fm}": _heat(data[(o, fm)][0])
                                           for o in objects for fm in FORMS},
                            bottom_panels=[f"{o}/{h}" for o, h in panels])
    return style.save(fig, out_dir, NAME, prov, FIGURES[NAME])


if __name__ == "__main__":
    from paper_figures import main

    raise SystemExit(main(only=["fig4"]))
