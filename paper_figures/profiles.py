"""Validation: surface displacement against geodesic distance from the contact, for each
closure and both FEM references (docs/MODEL.md §9: Boussinesq-like 1/r near the load versus
closure A's r^-2 and T's log decay).

Reads the result set of the closure comparison (``results/closures/`` by default; any set
whose runs differ in ``model.closure`` and whose ``fields/<run_id>.npz`` hold
``fem_linear_displacement`` / ``fem_svk_displacement``). The geodesic distance is Dijkstra
over the rest-mesh edges from the contact node (arithmetic on result data, not a solver).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.ticker import LogLocator, NullFormatter, ScalarFormatter
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from paper_figures import style
from paper_figures.io import Needs, ResultSet, UnreadableResult, result_dirs, select_runs

__all__ = ["FIGURES", "CANDIDATES", "FEM_KEYS", "geodesic_distance", "load_direction",
           "split_displacement", "closure_runs", "closure_fields", "draw"]

NAME = "profiles"
#: result-set names tried first for the closure comparison
CANDIDATES = ("closures", "validation_superquadric", "validation_plate", "validation")
FEM_KEYS = {"fem_linear": "fem_linear_displacement", "fem_svk": "fem_svk_displacement"}
#: optional field of the mass-spring baseline, drawn when a run stores it
BASELINE_KEY = "mass_spring_displacement"
N_BINS = 14
FIGURES = {NAME: (
    "Surface displacement against geodesic distance from the contact node, for each HCA "
    "closure and the linear and SVK FEM references of the same scene: (a) the component "
    "along the load, (b) the tangential component, (c) the load component normalised by "
    "its value at the contact, on log-log axes (decay law). Lines: the contact node, then "
    "the median in distance bins; dots: nodes (HCA).")}


def geodesic_distance(points: np.ndarray, faces: np.ndarray, source: int) -> np.ndarray:
    """Shortest-path distance along mesh edges from node ``source``, ``(n,)``.

    Dijkstra (scipy.sparse.csgraph) over the unique edges of ``faces`` weighted by their
    length in ``points``; unreachable nodes get inf.
    """
    faces = np.asarray(faces, dtype=np.int64)
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    e = np.unique(np.sort(e, axis=1), axis=0)
    w = np.linalg.norm(points[e[:, 1]] - points[e[:, 0]], axis=1)
    n = len(points)
    G = coo_matrix((w, (e[:, 0], e[:, 1])), shape=(n, n)).tocsr()
    return dijkstra(G, directed=False, indices=int(source))


def load_direction(row) -> np.ndarray:
    """Unit load direction of a run: -z for compressive, +z for tensile (docs/MODEL.md §7)."""
    tensile = str(row.get("load.direction", "compressive")) == "tensile"
    return np.array([0.0, 0.0, 1.0 if tensile else -1.0])


def split_displacement(u: np.ndarray, direction: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(component along ``direction``, magnitude of the rest) of displacements ``(n, 3)``."""
    a = u @ direction
    t = np.linalg.norm(u - a[:, None] * direction[None, :], axis=1)
    return a, t


def _fields_keys(rs: ResultSet, run_id: str) -> set:
    return rs.field_keys(run_id)


#: when a set holds several scenes, prefer these values (node-by-node FEM match, Fig. 3 load)
PREFER = (("geometry.mesh", "triangle"), ("load.direction", "compressive"))


def _one_scene(runs: pd.DataFrame) -> pd.DataFrame:
    """The runs of one scene (apart from the closure): the preferred mesh and direction,
    then the largest load peak, then the most common value of any other varying column."""
    for col, value in PREFER:
        if col in runs.columns and (runs[col].astype(str) == value).any():
            runs = runs[runs[col].astype(str) == value]
    if "load.peak" in runs.columns:
        peak = pd.to_numeric(runs["load.peak"], errors="coerce")
        if peak.notna().any():
            runs = runs[np.isclose(peak, peak.max())]
    params = [c for c in runs.columns if "." in str(c) and not str(c).startswith(
        ("metric.", "time.")) and not str(c).endswith("closure")]
    for c in params:
        vals = runs[c].astype(str)
        if vals.nunique() > 1:
            runs = runs[vals == vals.mode().iloc[0]]
    return runs


def closure_runs(needs: Needs, what: str) -> tuple[ResultSet | None, pd.DataFrame]:
    """The result set and runs (one per closure, same scene otherwise) of the comparison.

    Looks at :data:`CANDIDATES`, then every results set; keeps the set with the most
    closures whose fields carry an FEM displacement, then the most FEM references, then the
    earliest candidate. Records what is missing.
    """
    root = needs.results_dir
    dirs = list(dict.fromkeys([needs.locate(c) for c in CANDIDATES] + result_dirs(root)))
    best, best_runs, best_score = None, pd.DataFrame(), None
    for rank, d in enumerate(dirs):
        rs = ResultSet(d)
        if not rs.exists:
            continue
        try:
            runs = select_runs(rs.runs, closure=lambda c: c.notna())
        except UnreadableResult:
            continue
        if not len(runs):
            continue
        fem_keys = set(FEM_KEYS.values())
        n_fem = np.array([len(_fields_keys(rs, str(r)) & fem_keys) for r in runs["run_id"]])
        runs = runs[n_fem > 0]
        if not len(runs):
            continue
        runs = _one_scene(runs)
        ccol = [c for c in runs.columns if str(c).endswith("closure")][0]
        runs = runs.sort_values("run_id").drop_duplicates(ccol)
        score = (runs[ccol].nunique(), int(n_fem.max()), -rank)
        if best_score is None or score > best_score:
            best, best_runs, best_score = rs, runs, score
    if best is None:
        first = needs.result_set(CANDIDATES[0], curves=False)
        if first is not None:
            needs.missing.append(f"{first.root / 'fields'}/<run_id>.npz: no run with "
                                 f"{' or '.join(FEM_KEYS.values())} ({what})")
        return None, best_runs
    needs.result_set(best.root, curves=False)
    for _, row in best_runs.iterrows():
        needs._use_run(best, row)
    return best, best_runs


def _closure_of(row) -> str:
    return str(next(row[c] for c in row.index if str(c).endswith("closure")))


def closure_fields(needs: Needs) -> tuple[ResultSet | None, list]:
    """The result set and ``[(row, fields)]`` of the closure comparison, in the style's
    closure order, with the pole holes of grid nets closed for drawing.

    Raises the collected `MissingResults`.
    """
    rs, runs = closure_runs(needs, "closure comparison with FEM fields")
    keys = ("rest_points", "points", "faces", "contact")
    order = {c: i for i, c in enumerate(style.CLOSURE_STYLE)}
    if len(runs):
        runs = runs.iloc[np.argsort([order.get(_closure_of(r), 99) for _, r in runs.iterrows()],
                                    kind="stable")]
    data = []
    for _, row in runs.iterrows():
        f = needs.fields(rs, row, keys)
        if f is not None:
            if str(row.get("geometry.shape", "")) != "plane":  # grid nets: close the poles
                f = dict(f, faces=style.cap_holes(f["faces"]))
            data.append((row, f))
    needs.check()
    return rs, data


#: a panel whose largest |value| exceeds this many times the FEM's gets a symlog axis
FLATTEN_RATIO = 10.0


def _symlog_if_flattened(ax, fem, series, direction, contact, which) -> float | None:
    """Give ``ax`` a symlog y axis, linear within a tenth of the FEM contact displacement,
    when some series exceeds :data:`FLATTEN_RATIO` x the FEM's largest value (closure L's
    drift, docs/MODEL.md §4 L); returns the linear threshold (cm), or None."""
    if not fem:
        return None
    part = [split_displacement(u, direction)[which] for u in fem]
    fem_max = max(float(np.max(np.abs(v))) for v in part) / style.CM
    big = max(float(np.max(np.abs(split_displacement(u, direction)[which])))
              for _, u, _ in series) / style.CM
    if not (fem_max > 0 and big > FLATTEN_RATIO * fem_max):
        return None
    along = [abs(float(split_displacement(u, direction)[0][contact])) for u in fem]
    lin = 0.1 * max(along) / style.CM if max(along) > 0 else 0.1 * fem_max
    lin = float(10.0 ** np.ceil(np.log10(lin)))  # a power of ten: no tick crowds zero
    ax.set_yscale("symlog", linthresh=lin, linscale=1.0)
    return lin


def _binned(d, v, edges):
    idx = np.digitize(d, edges) - 1
    mid, med = [], []
    for b in range(len(edges) - 1):
        sel = idx == b
        if sel.sum():
            mid.append(0.5 * (edges[b] + edges[b + 1]))
            med.append(np.median(v[sel]))
    return np.array(mid), np.array(med)


def draw(results_dir="results", out_dir="paper_figures/out") -> list[Path]:
    needs = Needs(NAME, results_dir)
    rs, data = closure_fields(needs)

    row0, f0 = data[0]
    X, faces, c = f0["rest_points"], f0["faces"], f0["contact"]
    dist = geodesic_distance(X, faces, c) / style.CM
    free = np.setdiff1d(np.arange(len(X)), np.append(f0.get("supports", []), c))
    ok = np.isfinite(dist)
    edges = np.linspace(0, np.max(dist[ok]), N_BINS + 1)
    direction = load_direction(row0)
    fig = style.figure(style.TWO_COLUMN, 2.6)
    axes = fig.subplots(1, 3)
    series = []
    for row, f in data:
        cl = _closure_of(row)
        st = style.CLOSURE_STYLE.get(cl, {"color": "0.3", "marker": ".", "label": cl})
        series.append((st["label"], f["points"] - f["rest_points"],
                       dict(color=st["color"], ls="-", marker=st["marker"], ms=2.5)))
    for model, key in {**FEM_KEYS, "mass_spring": BASELINE_KEY}.items():
        u = next((f[key] for _, f in data if key in f), None)
        if u is None:
            continue
        st = style.MODEL_STYLE[model]
        series.append((st["label"], u, dict(color=st["color"], ls=st["linestyle"], lw=1.6)))
    for label, u, kw in series:
        a, t = split_displacement(u, direction)
        a_cm, t_cm = a / style.CM, t / style.CM
        for ax, v in ((axes[0], a_cm), (axes[1], t_cm)):
            if "marker" in kw:
                ax.scatter(dist[free], v[free], s=1.5, color=kw["color"], alpha=0.25,
                           linewidths=0)
            m, med = _binned(dist[free], v[free], edges)
            # the contact node itself starts each line, at distance 0
            ax.plot(np.r_[0.0, m], np.r_[v[c], med], label=label, **kw)
        ref = abs(a[c]) if abs(a[c]) > 0 else np.max(np.abs(a))
        m, med = _binned(dist[free], np.abs(a[free]) / ref, edges)
        pos = (m > 0) & (med > 0)
        axes[2].loglog(m[pos], med[pos], label=label, **kw)
    scales = {}
    for ax, i in ((axes[0], 0), (axes[1], 1)):  # one drifting closure must not flatten the rest
        scales[i] = _symlog_if_flattened(ax, [u for lab, u, _ in series
                                              if lab.startswith("FEM")], series, direction,
                                         c, i)
    axes[0].set_ylabel("displacement along the load (cm)"
                       + (" [symlog]" if scales[0] else ""))
    axes[1].set_ylabel("tangential displacement (cm)" + (" [symlog]" if scales[1] else ""))
    axes[2].set_ylabel("|along-load u| / contact value")
    lo, hi = axes[2].get_ylim()
    axes[2].set_ylim(max(lo, 1e-4), min(hi, 2.0))
    axes[2].xaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
    axes[2].xaxis.set_minor_formatter(NullFormatter())
    axes[2].xaxis.set_major_formatter(ScalarFormatter())
    titles = ("(a) along the load", "(b) tangential", "(c) decay (log-log)")
    for ax, t in zip(axes, titles, strict=True):
        ax.set_xlabel("geodesic distance (cm)")
        ax.set_title(t, loc="left")
        ax.grid(alpha=0.25, lw=0.5, which="both")
    axes[0].legend(fontsize=6, loc="upper right", frameon=True, framealpha=0.85,
                   edgecolor="none")
    fig.tight_layout(w_pad=1.0)
    scene = str(row0.get("name", rs.name))
    prov = needs.provenance(scene_description=f"{scene}: {row0.get('geometry.shape', '')}, "
                            f"{row0.get('load.direction', '')} load; one run per closure",
                            closures=[_closure_of(r) for r, _ in data],
                            symlog_linthresh_cm={str(k): v for k, v in scales.items()})
    return style.save(fig, out_dir, NAME, prov, FIGURES[NAME])


if __name__ == "__main__":
    from paper_figures import main

    raise SystemExit(main(only=["profiles"]))
