"""Fig. 3: the isotropic superquadric (400 mass points, conductivity 0.4, damping 10),
undeformed, in several views under a compressive force, and under a tensile force.

Reads ``results/fig3/`` (or ``results/fig3_compressive/`` and ``results/fig3_tensile/``,
or any set whose scene name starts with ``fig3``): one ok run of ``geometry.shape =
superquadric`` per ``load.direction`` (compressive, tensile), and its
``fields/<run_id>.npz`` (rest_points, points, faces, temperature, contact, and the FEM
reference's surface displacement at the same load, ``fem_<kind>_displacement``, of the
first kind in :data:`FEM_FIELDS` present). Panels (a)-(g) are the paper's: the surface
coloured by the final temperature (mean of each face's nodes), on one colour scale shared by
all deformed panels. Panels (h)-(k) put the FEM surface beside the HCA surface at the same
load, each coloured by |u| on one colour scale and drawn with one displacement factor.
"""

from __future__ import annotations

import numpy as np
from matplotlib import colors as mcolors

from paper_figures import style
from paper_figures.io import Needs, scene_value

__all__ = ["FIGURES", "draw", "COMPRESSIVE_VIEWS", "TENSILE_VIEWS", "FEM_FIELDS",
           "COMPARE_VIEW", "fem_field"]

NAME = "fig3"
VERB = {"compressive": "compressed", "tensile": "stretched"}
#: (elev, azim) of the views of the compressed body, Fig. 3(b)-(e)
COMPRESSIVE_VIEWS = ((25, -60), (25, 30), (2, -90), (75, -60))
#: views of the stretched body, Fig. 3(f), (g)
TENSILE_VIEWS = ((25, -60), (2, -90))
FIGURES = {NAME: (
    "Fig. 3 redrawn: deformation of the isotropic superquadric (HCA model). (a) Undeformed; "
    "(b)-(e) four views under a compressive force at the top node; (f), (g) two views under "
    "a tensile force. Surfaces coloured by the temperature (heat-analogy potential); the "
    "arrow is the applied force. (h)-(k): the HCA surface beside the FEM reference's "
    "surface at the same load (neo-Hookean, P2), compressed and stretched, coloured by the "
    "displacement magnitude |u| on one scale.")}
#: the FEM fields drawn beside the HCA surface, in order of preference
FEM_FIELDS = ("fem_neo_hookean_displacement", "fem_svk_displacement",
              "fem_linear_displacement")
#: (elev, azim) of the HCA-FEM comparison panels
COMPARE_VIEW = (20, -60)
#: the |u| colours of panels (h)-(k) span max |u| / COMPARE_DECADES_RANGE to max |u|
COMPARE_DECADES_RANGE = 300.0


def fem_field(fields: dict) -> tuple[str, object]:
    """(key, array) of the first FEM displacement of :data:`FEM_FIELDS` in a fields file;
    ("", None) when it has none."""
    for key in FEM_FIELDS:
        if key in fields:
            return key, fields[key]
    return "", None


def draw(results_dir="results", out_dir="paper_figures/out") -> list:
    needs = Needs(NAME, results_dir)
    keys = ("rest_points", "points", "faces", "temperature", "contact")
    data = {}
    for direction in ("compressive", "tensile"):
        crit = {"geometry__shape": "superquadric", "load__direction": direction}
        rs = needs.find_set(["fig3", f"fig3_{direction}"], f"Fig. 3 {direction}",
                            curves=False, prefix="fig3", **crit)
        row = needs.run(rs, f"Fig. 3 {direction}", **crit)
        f = needs.fields(rs, row, keys)
        if f is not None:  # grid nets have no pole nodes: close the pole rings for drawing
            data[direction] = (row, dict(f, faces=style.cap_holes(f["faces"])))
            if fem_field(f)[1] is None:
                needs.missing.append(f"{rs.field_path(str(row['run_id']))}: no FEM "
                                     f"displacement ({' or '.join(FEM_FIELDS)}; the fig3 "
                                     "sweep asks for references.models)")
    needs.check()

    rest = data["compressive"][1]["rest_points"]
    faces = data["compressive"][1]["faces"]
    factor = min(style.magnification(f["rest_points"], f["points"]) for _, f in data.values())
    fv = np.concatenate([style.face_values(f["faces"], f["temperature"])
                         for _, f in data.values()])
    norm = mcolors.Normalize(float(np.min(fv)), float(np.max(fv)))
    size_cm = float(np.max(np.ptp(rest, axis=0))) / style.CM
    arrow = 0.18 * size_cm

    fig = style.figure(style.TWO_COLUMN, 5.7)
    grid = fig.add_gridspec(3, 5, width_ratios=[1, 1, 1, 1, 0.07], wspace=0.02, hspace=0.16,
                            left=0.01, right=0.93, top=0.95, bottom=0.02)
    ax = fig.add_subplot(grid[0, 0], projection="3d")
    style.draw_surface(ax, rest / style.CM, faces, None, view=COMPRESSIVE_VIEWS[0],
                       title="(a) undeformed\n")
    panels = [("compressive", v) for v in COMPRESSIVE_VIEWS] + [("tensile", v)
                                                                 for v in TENSILE_VIEWS]
    slots = [(0, 1), (0, 2), (0, 3), (1, 0), (1, 1), (1, 2)]
    sm = None
    for letter, (direction, view), (r, c) in zip("bcdefg", panels, slots, strict=True):
        _, f = data[direction]
        P = style.displayed(f["rest_points"], f["points"], factor)
        ax = fig.add_subplot(grid[r, c], projection="3d")
        sm = style.draw_surface(ax, P, f["faces"], f["temperature"], norm=norm, view=view,
                                title=f"({letter}) {VERB[direction]}"
                                f"\nelev {view[0]}°, azim {view[1]}°")
        style.mark_contact(ax, P[f["contact"]], -1 if direction == "compressive" else 1,
                           arrow)
    ax = fig.add_subplot(grid[1, 3])
    ax.set_axis_off()
    row_c = data["compressive"][0]
    L, F = str(row_c.get("units.length", "m")), str(row_c.get("units.force", "N"))
    note = ["isotropic superquadric", f"{len(rest)} nodes, {size_cm:.3g} cm across"]
    try:
        k = scene_value(row_c, "conductivity", "conductivity")
        g = scene_value(row_c, "damping", "damping")
        note += [f"conductivity {k:.3g} {L}$^2$", f"damping {g:.3g} {F} s/{L}"]
    except (KeyError, ValueError):
        pass
    for direction, (row, _) in data.items():
        note.append(f"{direction}: run {str(row['run_id'])[:8]}")
    if factor != 1:
        note.append(f"displacements drawn x {factor:g}")
    ax.text(0.0, 0.5, "\n".join(note), fontsize=7, va="center", transform=ax.transAxes)
    cax = fig.add_subplot(grid[:2, 4])
    cb = fig.colorbar(sm, cax=cax)
    cb.set_label("temperature T (SI units, N/m)")
    fem_key, compare, compare_factor = _compare_row(fig, grid, data, arrow)
    prov = needs.provenance(displacement_factor=factor,
                            views={"compressive": COMPRESSIVE_VIEWS, "tensile": TENSILE_VIEWS},
                            fem_field=fem_key, compare=compare,
                            compare_displacement_factor=compare_factor)
    return style.save(fig, out_dir, NAME, prov, FIGURES[NAME])


def _compare_row(fig, grid, data, arrow) -> tuple[str, dict, float]:
    """Panels (h)-(k): HCA and FEM surfaces at the same load, |u| on one scale and one
    displacement factor; (FEM field key, per-panel summary, factor)."""
    surfaces = []
    for direction in ("compressive", "tensile"):
        _, f = data[direction]
        key, u_fem = fem_field(f)
        u_hca = f["points"] - f["rest_points"]
        surfaces += [(direction, "HCA", u_hca), (direction, _fem_label(key), u_fem)]
    mags = [np.linalg.norm(u, axis=1) for _, _, u in surfaces]
    top = max(float(np.max(m)) for m in mags) / style.CM
    # log colours: |u| falls by two decades from the contact, a linear scale shows one spot
    norm = mcolors.LogNorm(top / COMPARE_DECADES_RANGE, top, clip=True)
    rest = data["compressive"][1]["rest_points"]
    factor = min(style.magnification(rest, rest + u) for _, _, u in surfaces)
    sm, compare = None, {}
    for c, letter, (direction, who, u), mag in zip(range(4), "hijk", surfaces, mags,
                                                   strict=True):
        _, f = data[direction]
        P = style.displayed(f["rest_points"], f["rest_points"] + u, factor)
        ax = fig.add_subplot(grid[2, c], projection="3d")
        umax = float(np.max(mag)) / style.CM
        sm = style.draw_surface(ax, P, f["faces"], mag / style.CM,
                                cmap=style.DISPLACEMENT_CMAP, norm=norm, view=COMPARE_VIEW,
                                title=f"({letter}) {who}, {VERB[direction]}\n"
                                f"max |u| {umax:.3g} cm")
        style.mark_contact(ax, P[f["contact"]], -1 if direction == "compressive" else 1,
                           arrow)
        compare[f"{letter}"] = {"direction": direction, "model": who, "max_u_cm": umax}
    cb = fig.colorbar(sm, cax=fig.add_subplot(grid[2, 4]))
    cb.set_label("|u| (cm), log scale" + (f", drawn x {factor:g}" if factor != 1 else ""))
    key = fem_field(data["compressive"][1])[0]
    return key, compare, factor


def _fem_label(key: str) -> str:
    return {"fem_neo_hookean_displacement": "FEM neo-Hookean",
            "fem_svk_displacement": "FEM SVK",
            "fem_linear_displacement": "FEM linear"}.get(key, "FEM")


if __name__ == "__main__":
    from paper_figures import main

    raise SystemExit(main(only=["fig3"]))
