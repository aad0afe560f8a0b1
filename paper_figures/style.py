"""The one shared figure style: Agg backend, two-column sizes, fonts, colours, saving.

Every figure module draws through this module so that all figures share sizes (an IEEE
two-column page: 3.5 in one column, 7.16 in two columns), fonts, colour maps and the way
files are written: PNG and PDF side by side, each carrying its provenance (scene names, run
ids, result files) in its own metadata, plus a sidecar ``<name>.json``. A figure is written
whole or not at all (:func:`save`): the three files go to temporary files first, the old
sidecar is removed, then PNG, PDF and the sidecar are moved into place; the sidecar comes last
and is what marks a figure as drawn (paper_figures.figure_index). Interrupted (Ctrl-C,
SIGTERM) at any moment, the old figure stays whole, or no file of the figure stays, never a
PNG without its PDF and sidecar; a SIGKILL between two of the moves (microseconds) can leave
the new PNG without a sidecar, which does not count as drawn. Files get the
permissions ``open`` gives (the umask), and each path must lie inside the figure folder.

Also here: the 3-D surface primitive used by Fig. 3, Fig. 4 and the error maps
(:func:`draw_surface`), so the surfaces look the same in every figure.
"""

from __future__ import annotations

import json
import os
import secrets
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib import colors as mcolors  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # noqa: E402

__all__ = [
    "KGF",
    "CM",
    "PNG_DPI",
    "ONE_COLUMN",
    "TWO_COLUMN",
    "RC",
    "TEMPERATURE_CMAP",
    "ERROR_CMAP",
    "DISPLACEMENT_CMAP",
    "HEATMAP_CMAP",
    "LOW_K_COLOUR",
    "UNDEFORMED_COLOUR",
    "MODEL_STYLE",
    "CLOSURE_STYLE",
    "apply",
    "figure",
    "damping_colours",
    "draw_surface",
    "cap_holes",
    "face_values",
    "set_equal_aspect",
    "magnification",
    "displayed",
    "mark_contact",
    "save",
]

#: one kilogram-force in newtons (standard gravity); the paper's "Kg" axis
KGF = 9.80665
#: metres per centimetre; the paper's length axis
CM = 0.01

#: resolution of the PNG files (the PDF is vector)
PNG_DPI = 200

#: figure widths in inches (IEEE conference two-column layout)
ONE_COLUMN = 3.5
TWO_COLUMN = 7.16

RC = {
    "font.family": "DejaVu Sans",
    "font.size": 8,
    "axes.titlesize": 8,
    "axes.labelsize": 8,
    "legend.fontsize": 7,
    "xtick.labelsize": 7,
    "ytick.labelsize": 7,
    "axes.linewidth": 0.6,
    "lines.linewidth": 1.2,
    "lines.markersize": 3,
    "legend.frameon": False,
    "savefig.dpi": 300,
    "figure.dpi": 150,
    "pdf.fonttype": 42,
    "image.cmap": "viridis",
}

#: surface temperature (no red in it, so the red low-k regions of Fig. 4 stand out)
TEMPERATURE_CMAP = "viridis"
#: error magnitude on surfaces
ERROR_CMAP = "magma_r"
#: displacement magnitude on surfaces (Fig. 3 (h)-(k): HCA beside FEM)
DISPLACEMENT_CMAP = "cividis"
#: damping x conductivity error grid
HEATMAP_CMAP = "cividis"
#: the paper draws low-conductivity regions red (Fig. 4)
LOW_K_COLOUR = "#d62728"
#: undeformed surfaces (Fig. 3(a), Fig. 4(a), (d))
UNDEFORMED_COLOUR = "#bfc5cc"

#: line style of each curve model of curves.csv
MODEL_STYLE = {
    "hca": {"color": "black", "linestyle": "-", "label": "HCA quasi-static"},
    "mass_spring": {"color": "#8c564b", "linestyle": ":", "label": "mass-spring"},
    "fem_linear": {"color": "#1f77b4", "linestyle": "--", "label": "FEM linear"},
    "fem_svk": {"color": "#ff7f0e", "linestyle": "-.", "label": "FEM SVK"},
    "fem_neo_hookean": {"color": "#d62728", "linestyle": "-", "label": "FEM neo-Hookean"},
}

#: colour and marker of each closure (docs/MODEL.md §4)
CLOSURE_STYLE = {
    "L": {"color": "#7f7f7f", "marker": "x", "label": "HCA L (literal)"},
    "A": {"color": "black", "marker": "o", "label": "HCA A (tethered)"},
    "T": {"color": "#2ca02c", "marker": "s", "label": "HCA T (target)"},
    "E": {"color": "#9467bd", "marker": "^", "label": "HCA E (edge springs)"},
    "W": {"color": "#8c564b", "marker": "v", "label": "HCA W (energy-limited)"},
    "M": {"color": "#17becf", "marker": "D", "label": "mass-spring M"},
}


def apply() -> None:
    """Set the shared rcParams (called by :func:`figure`)."""
    matplotlib.rcParams.update(RC)


def figure(width: float = TWO_COLUMN, height: float = 2.6, **kw):
    """A new figure of the shared style; ``width`` in inches."""
    apply()
    return plt.figure(figsize=(width, height), **kw)


def damping_colours(values) -> dict:
    """One colour per damping value, light (small) to dark (large)."""
    values = sorted(values)
    cmap = plt.get_cmap("plasma")
    n = max(len(values) - 1, 1)
    return {v: cmap(0.85 * i / n) for i, v in enumerate(values)}


def face_values(faces: np.ndarray, nodal: np.ndarray) -> np.ndarray:
    """Per-face value: the mean of the face's three nodal values, ``(m,)``."""
    return np.asarray(nodal, dtype=float)[np.asarray(faces)].mean(axis=1)


def cap_holes(faces: np.ndarray) -> np.ndarray:
    """``faces`` plus a fan over every boundary loop, for drawing closed bodies.

    Rectangular (grid) nets of a superquadric have no pole nodes, so their triangulated
    quads leave a hole inside each pole ring (and the contact sits on the top ring). Each
    loop of boundary edges gets a fan from its first node, oriented like its neighbours;
    no node is added. Do not call it for open bodies (the plane), whose border is real.
    """
    faces = np.asarray(faces, dtype=np.int64)
    he = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    key = np.sort(he, axis=1)
    _, inv, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    border = he[counts[inv.ravel()] == 1]
    if not len(border):
        return faces
    nxt = dict(zip(border[:, 0].tolist(), border[:, 1].tolist(), strict=True))
    caps, seen = [], set()
    for start in border[:, 0].tolist():
        if start in seen:
            continue
        loop, a = [], start
        while a not in seen and a in nxt:
            seen.add(a)
            loop.append(a)
            a = nxt[a]
        if len(loop) >= 3 and a == start:
            loop = np.asarray(loop)
            k = np.arange(1, len(loop) - 1)
            caps.append(np.stack([np.full(k.size, loop[0]), loop[k + 1], loop[k]], axis=1))
    return np.concatenate([faces, *caps]) if caps else faces


def set_equal_aspect(ax, points: np.ndarray, pad: float = 0.02, zoom: float = 1.25) -> None:
    """Equal scale on x, y, z (``set_box_aspect`` with the data extents)."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    span = np.maximum(hi - lo, 1e-12)
    mid = 0.5 * (lo + hi)
    big = span.max()
    span = np.maximum(span, 0.05 * big)  # a flat plane still gets a visible z box
    for setter, m, s in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), mid, span, strict=True):
        setter(m - 0.5 * s * (1 + pad), m + 0.5 * s * (1 + pad))
    ax.set_box_aspect(tuple(span), zoom=zoom)


def draw_surface(ax, points, faces, values=None, cmap=TEMPERATURE_CMAP, norm=None,
                 highlight=None, highlight_colour=LOW_K_COLOUR, view=(25, -60),
                 title=None, edge=True, zoom=1.25):
    """Draw a triangle surface on a 3-D axes with per-face colours.

    Parameters
    ----------
    points : (n, 3) float
        Node positions (drawn in cm: multiply before calling if needed).
    faces : (m, 3) int
    values : (n,) float, optional
        Nodal values (e.g. temperature); a face gets the mean of its nodes. None: plain grey.
    norm : matplotlib Normalize, optional
        Shared colour scale across panels.
    highlight : (m,) bool, optional
        Faces drawn in ``highlight_colour`` whatever their value (Fig. 4 low-k regions).
    view : (elev, azim) in degrees, for ``view_init``.
    zoom : float
        ``set_box_aspect`` zoom (3-D axes leave a wide margin by default).

    Returns the ScalarMappable for a colour bar (None when ``values`` is None).
    """
    points = np.asarray(points, dtype=float)
    faces = np.asarray(faces, dtype=np.int64)
    tris = points[faces]
    sm = None
    if values is None:
        fc = np.tile(mcolors.to_rgba(UNDEFORMED_COLOUR), (len(faces), 1))
    else:
        fv = face_values(faces, values)
        if norm is None:
            norm = mcolors.Normalize(np.nanmin(fv), np.nanmax(fv))
        cm = plt.get_cmap(cmap)
        fc = cm(norm(fv))
        sm = matplotlib.cm.ScalarMappable(norm=norm, cmap=cm)
    if highlight is not None:
        fc[np.asarray(highlight, dtype=bool)] = mcolors.to_rgba(highlight_colour)
    # simple Lambert shading from the face normals so the 3-D shape reads
    nrm = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-300)
    light = np.array([0.3, -0.5, 0.8])
    light /= np.linalg.norm(light)
    shade = 0.65 + 0.35 * np.abs(nrm @ light)
    fc = fc.copy()
    fc[:, :3] *= shade[:, None]
    coll = Poly3DCollection(tris, facecolors=fc, edgecolors=(0, 0, 0, 0.25) if edge else fc,
                            linewidths=0.15)
    ax.add_collection3d(coll)
    set_equal_aspect(ax, points, zoom=zoom)
    ax.view_init(*view)
    ax.set_axis_off()
    if title:
        ax.set_title(title, pad=0)
    return sm


def magnification(rest, points, target: float = 0.08) -> float:
    """Display factor for displacements: 1 when the largest one is at least ``target`` of the
    body size, else a round factor (1, 2, 5 x 10^k) that brings it to about ``target``.

    Figures that use a factor > 1 say so in the panel ("displacements x N").
    """
    rest, points = np.asarray(rest, float), np.asarray(points, float)
    umax = float(np.max(np.linalg.norm(points - rest, axis=1), initial=0.0))
    size = float(np.max(np.ptp(rest, axis=0)))
    if umax <= 0 or umax >= target * size:
        return 1.0
    want = target * size / umax
    k = np.floor(np.log10(want))
    for m in (5, 2, 1):
        if m * 10**k <= want:
            return float(m * 10**k)
    return float(10**k)


def displayed(rest, points, factor: float) -> np.ndarray:
    """``rest + factor * (points - rest)`` in cm, for drawing."""
    rest, points = np.asarray(rest, float), np.asarray(points, float)
    return (rest + factor * (points - rest)) / CM


def mark_contact(ax, point_cm, direction: int, length_cm: float) -> None:
    """An arrow for the external force at the contact node: ``direction`` -1 pushes down
    onto the node (compressive), +1 pulls up from it (tensile)."""
    x, y, z = point_cm
    z0 = z + length_cm if direction < 0 else z
    ax.computed_zorder = False  # keep the arrow in front of the surface
    ax.quiver(x, y, z0, 0, 0, direction * length_cm, color="black", linewidth=1.0,
              arrow_length_ratio=0.3, zorder=10)


def _meta_text(provenance: dict) -> dict:
    """Short strings for PNG/PDF metadata from a provenance dict."""
    scenes = ", ".join(map(str, provenance.get("scenes", [])))
    runs = ", ".join(map(str, provenance.get("run_ids", [])))
    files = ", ".join(map(str, provenance.get("files", [])))
    return {"scenes": scenes, "runs": runs, "files": files}


def _inside(root: Path, name: str) -> Path:
    """``root / name`` if it resolves inside ``root`` (paper_figures' twin of
    experiments.paths.inside: this package imports nothing of experiments)."""
    path = root / name
    real_root = root.resolve()
    if real_root not in path.resolve().parents:
        raise ValueError(f"figure file {path} resolves outside its folder {real_root}")
    return path


def save(fig, out_dir, name: str, provenance: dict, caption: str = "") -> list[Path]:
    """Write ``<name>.png``, ``<name>.pdf`` and ``<name>.json`` under ``out_dir``, whole or
    not at all (module docstring).

    ``provenance`` holds ``scenes`` (scene names), ``run_ids`` and ``files`` (the result
    files the figure was drawn from); it goes into the PNG text chunks, the PDF
    Subject/Keywords and the JSON sidecar (with ``caption``). Returns the written paths.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    m = _meta_text(provenance)
    png, pdf, side = (_inside(out, f"{name}.{ext}") for ext in ("png", "pdf", "json"))
    token = secrets.token_hex(6)
    tmp = {p: out / f".{p.name}.{token}.tmp" for p in (png, pdf, side)}
    record = {"figure": name, "caption": caption, **provenance,
              "outputs": [png.name, pdf.name]}
    try:
        fig.savefig(tmp[png], format="png", dpi=PNG_DPI, metadata={
            "Title": name, "Description": caption, "Software": "paper_figures (heatsim)",
            "Source": m["files"], "Comment": f"scenes: {m['scenes']}; runs: {m['runs']}"})
        fig.savefig(tmp[pdf], format="pdf", metadata={
            "Title": name, "Subject": f"scenes: {m['scenes']}; results: {m['files']}",
            "Keywords": f"runs: {m['runs']}", "Creator": "paper_figures (heatsim)"})
        with open(tmp[side], "x", encoding="utf-8") as fh:
            fh.write(json.dumps(record, indent=1, sort_keys=True, default=str) + "\n")
            fh.flush()
            os.fsync(fh.fileno())
        moved = []
        try:
            side.unlink(missing_ok=True)  # from here on the old figure is not drawn
            for p in (png, pdf, side):  # the sidecar last: then the figure is drawn
                os.replace(tmp[p], p)
                moved.append(p)
        except BaseException:  # interrupted between the moves: no part of a figure stays
            if len(moved) < 3:
                for p in moved:
                    p.unlink(missing_ok=True)
            raise
    finally:
        plt.close(fig)
        for t in tmp.values():
            t.unlink(missing_ok=True)
    return [png, pdf, side]
