"""Synthetic result files for the paper_figures tests, in exactly the format of
docs/CONTRACT.md "Result files" (runs.csv, curves.csv, metadata.json, fields/<run_id>.npz).

They are test data, not results. The run ids carry their meaning, so that a test can tell
what a figure should show without reading the tables through paper_figures:

- ``fig3``: ``f3c`` (compressive), ``f3t`` (tensile), superquadric;
- ``fig4``: ``f4<obj><form><heat>`` with obj ``p`` (plane, tensile) or ``s`` (superquadric),
  form ``l`` (literal) or ``c`` (conservative), heat ``i`` (implicit) or ``s`` (steady);
- ``fig5``: ``f5gNN`` (a force ramp with damping NN kgf s/cm), ``f5qs`` (quasi-static, with
  the ``fem_linear`` and ``fem_svk`` curves);
- ``closures``: ``cl<closure>`` for closures A, T, E, L, each with both FEM displacements;
- ``grid``: ``g<damping>_<conductivity>`` (kgf s/cm, cm^2) with both FEM error metrics;
- ``large_deformation``: ``ld<closure><c|p><control><direction>`` (c: calibrated, p: paper
  defaults; control ``d``/``f``; direction ``c``/``t``) with the FEM paths of
  :data:`LD_FEM_STIFFNESS`, the HCA curves of :data:`LD_MODELS` and levels.csv.
"""

from __future__ import annotations

import contextlib
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

KGF = 9.80665
DAMPINGS = (1.0, 2.0, 4.0, 5.0, 6.0, 7.0, 9.0, 10.0)
#: the closures of the synthetic closure comparison, and their displacement gains
CLOSURE_GAINS = {"A": 1.0, "T": 0.9, "E": 1.1, "L": 1.4}
#: the damping (kgf s/cm) and conductivity (cm^2) values of the synthetic grid
GRID = ((1.0, 5.0, 10.0), (0.1, 0.4, 1.0))
#: the compression levels (fractions of the 8 cm height) of the synthetic large-deformation
#: path, its height (m) and the FEM curves F = k d (1 + s d / H) with (k N/m, s)
LD_LEVELS = (0.01, 0.05, 0.1, 0.2, 0.3)
LD_HEIGHT = 0.08
LD_FEM_STIFFNESS = {"fem_linear": (130.0, 0.0), "fem_svk": (125.0, -1.5),
                    "fem_neo_hookean": (128.0, -0.8)}
#: SVK stops after this many states (its path reaches 10 %)
LD_SVK_STATES = 3
#: (closure, calibrated) -> (k N/m, s, states reached) of the synthetic HCA curves; M
#: stiffens off the force axis (> 1.6 x the largest FEM force)
LD_MODELS = {("A", False): (40.0, -0.5, 4), ("A", True): (120.0, -0.3, 5),
             ("T", True): (110.0, 0.0, 5), ("M", False): (130.0, 8.0, 5)}


def superquadric_net(n_u=20, n_v=20, a=(0.05, 0.05, 0.04), eps=0.7):
    """Ring nodes plus two poles (bottom n-2, top n-1), checkerboard split."""
    def s(x, p):
        return np.sign(x) * np.abs(x) ** p

    om = -np.pi + 2 * np.pi * np.arange(n_u) / n_u
    et = -np.pi / 2 + (np.arange(n_v) + 0.5) * np.pi / n_v
    E, O = np.meshgrid(et, om, indexing="ij")
    pts = np.stack([a[0] * s(np.cos(E), eps) * s(np.cos(O), eps),
                    a[1] * s(np.cos(E), eps) * s(np.sin(O), eps),
                    a[2] * s(np.sin(E), eps)], axis=-1).reshape(-1, 3)
    pts = np.vstack([pts, [0, 0, -a[2]], [0, 0, a[2]]])
    idx = np.arange(n_u * n_v).reshape(n_v, n_u)
    faces = []
    for j in range(n_v - 1):
        for i in range(n_u):
            p, q = idx[j, i], idx[j, (i + 1) % n_u]
            r, t = idx[j + 1, i], idx[j + 1, (i + 1) % n_u]
            if (i + j) % 2:
                faces += [[p, q, t], [p, t, r]]
            else:
                faces += [[p, q, r], [q, t, r]]
    bot, top = n_u * n_v, n_u * n_v + 1
    for i in range(n_u):
        faces.append([bot, idx[0, (i + 1) % n_u], idx[0, i]])
        faces.append([top, idx[-1, i], idx[-1, (i + 1) % n_u]])
    return pts, np.asarray(faces, dtype=np.int64)


def plane_net(n=20, size=0.1):
    x = np.linspace(-size / 2, size / 2, n)
    X, Y = np.meshgrid(x, x, indexing="xy")
    pts = np.stack([X.ravel(), Y.ravel(), np.zeros(n * n)], axis=1)
    faces = []
    for j in range(n - 1):
        for i in range(n - 1):
            p, q, r, t = j * n + i, j * n + i + 1, (j + 1) * n + i, (j + 1) * n + i + 1
            faces += [[p, q, t], [p, t, r]] if (i + j) % 2 else [[p, q, r], [q, t, r]]
    return pts, np.asarray(faces, dtype=np.int64)


def _fields(pts, faces, contact, supports, direction, depth, width, k, closure_gain=1.0,
            fem=True):
    d = np.linalg.norm(pts - pts[contact], axis=1)
    w = np.exp(-(d / width) ** 2)
    u = np.zeros_like(pts)
    u[:, 2] = direction * depth * w * closure_gain
    u[supports] = 0.0
    out = {"rest_points": pts, "points": pts + u, "faces": faces,
           "temperature": w / (k / k.max()) ** 0.3, "conductivity": k,
           "supports": np.asarray(supports, dtype=np.int64),
           "contact": np.asarray(contact, dtype=np.int64),
           "snapshots_times": np.array([0.5, 1.0]),
           "snapshots_points": np.stack([pts + 0.5 * u, pts + u]),
           "snapshots_temperature": np.stack([0.5 * w, w])}
    if fem:
        wl = np.exp(-d / (1.5 * width))
        ul = np.zeros_like(pts)
        ul[:, 2] = direction * depth * wl
        ul[:, 0] = 0.1 * depth * wl * np.sign(pts[:, 0])
        ul[supports] = 0.0
        out["fem_linear_displacement"] = ul
        out["fem_svk_displacement"] = 0.95 * ul
    return out


def _row(run_id, name, **params):
    base = {"run_id": run_id, "name": name, "units.length": "cm", "units.force": "kgf",
            "units.length_in_m": 0.01, "units.force_in_N": 9.80665,
            "geometry.shape": "superquadric", "load.direction": "compressive",
            "load.rate": 0.1 * KGF, "model.closure": "A", "model.anisotropy": "isotropic",
            "model.conductivity": 0.4e-4, "model.damping": 10 * KGF / 0.01, "status": "ok",
            "message": ""}
    base.update(params)
    return base


def _write(root: Path, name: str, rows, curves, fields):
    d = root / name
    (d / "fields").mkdir(parents=True, exist_ok=True)
    pd.DataFrame(rows).to_csv(d / "runs.csv", index=False)
    cols = ["run_id", "model", "time", "force", "displacement"]
    cdf = pd.DataFrame(curves, columns=cols) if len(curves) else pd.DataFrame(columns=cols)
    cdf.to_csv(d / "curves.csv", index=False)
    (d / "metadata.json").write_text(json.dumps({"sweep": name, "synthetic": True}))
    for rid, f in fields.items():
        np.savez_compressed(d / "fields" / f"{rid}.npz", **f)


def _ramp_curve(rid, model, gamma, K=0.8 * KGF / 0.01, beta=0.1 * KGF, peak=1.2 * KGF, n=60):
    F = np.linspace(0, peak, n)
    t = F / beta
    tau = gamma / K
    u = (F - beta * tau * (1 - np.exp(-F / (beta * tau)))) / K if tau > 0 else F / K
    return [(rid, model, ti, fi, ui) for ti, fi, ui in zip(t, F, u, strict=False)]


def make_synthetic_results(root: Path, n: int = 20) -> Path:
    """Write fig3, fig4, fig5, closures and grid result sets under ``root`` (n x n nets)."""
    root = Path(root)
    sq, sqf = superquadric_net(n, n)
    top, sup_sq = len(sq) - 1, np.flatnonzero(sq[:, 2] <= -0.04 + 0.3 * 0.08)
    pl, plf = plane_net(n)
    centre = int(np.argmin(np.linalg.norm(pl, axis=1)))
    border = np.flatnonzero((np.abs(pl[:, 0]) >= 0.05 - 1e-9) | (np.abs(pl[:, 1]) >= 0.05 - 1e-9))
    k_sq = np.full(len(sq), 0.4e-4)
    k_pl = np.full(len(pl), 0.4e-4)
    low_pl = (pl[:, 0] > 0.01) & (pl[:, 1] > -0.02)
    low_sq = sq[:, 0] > 0.02
    k_pl_low, k_sq_low = k_pl.copy(), k_sq.copy()
    k_pl_low[low_pl] *= 0.01
    k_sq_low[low_sq] *= 0.01

    # fig3: compressive and tensile
    rows, curves, fields = [], [], {}
    for rid, direction in (("f3c", "compressive"), ("f3t", "tensile")):
        rows.append(_row(rid, "fig3", **{"load.direction": direction}))
        sgn = -1 if direction == "compressive" else 1
        fields[rid] = _fields(sq, sqf, top, sup_sq, sgn, 0.008, 0.02, k_sq)
        fields[rid]["fem_neo_hookean_displacement"] = 0.3 * fields[rid]["fem_linear_displacement"]
        curves += _ramp_curve(rid, "hca", 10 * KGF / 0.01)
    _write(root, "fig3", rows, curves, fields)

    # fig4: plane (tensile) and superquadric, literal and conservative
    rows, curves, fields = [], [], {}
    for form, gain in (("literal", 1.0), ("conservative", 0.7)):
        for heat, hgain in (("implicit", 1.0), ("steady", 0.5)):
            rid = f"f4p{form[0]}{heat[0]}"
            rows.append(_row(rid, "fig4", **{"geometry.shape": "plane", "model.heat": heat,
                                             "load.direction": "tensile",
                                             "model.anisotropy": form}))
            f = _fields(pl, plf, centre, border, 1, 0.01, 0.025, k_pl_low, gain)
            f["points"][low_pl] = pl[low_pl] + (f["points"][low_pl] - pl[low_pl]) * (
                1 - gain * hgain)
            fields[rid] = f
            rid = f"f4s{form[0]}{heat[0]}"
            rows.append(_row(rid, "fig4", **{"model.anisotropy": form, "model.heat": heat}))
            fields[rid] = _fields(sq, sqf, top, sup_sq, -1, 0.008, 0.025, k_sq_low, gain)
    _write(root, "fig4", rows, curves, fields)

    # fig5: damping ramp, plus a quasi-static (slow) run with FEM curves
    rows, curves = [], []
    for g in DAMPINGS:
        rid = f"f5g{int(g):02d}"
        rows.append(_row(rid, "fig5", **{"model.damping": g * KGF / 0.01}))
        curves += _ramp_curve(rid, "hca", g * KGF / 0.01)
    rows.append(_row("f5qs", "fig5", **{"load.rate": 1e-4 * KGF, "status.fem_svk": "failed",
                                        "status.fem_linear": "ok",
                                        "status.fem_neo_hookean": "ok"}))
    curves += _ramp_curve("f5qs", "hca", 0.0)
    curves += _ramp_curve("f5qs", "fem_linear", 0.0, K=0.9 * KGF / 0.01)
    curves += _ramp_curve("f5qs", "fem_neo_hookean", 0.0, K=0.85 * KGF / 0.01)
    F = np.linspace(0, 0.8 * KGF, 20)  # SVK stopped at its limit point
    curves += [("f5qs", "fem_svk", fi / 0.1, fi, fi / (0.9 * KGF / 0.01) * (1 + 0.1 * fi / KGF))
               for fi in F]
    _write(root, "fig5", rows, curves, {})

    # closures: each closure with both FEM references in its fields
    rows, curves, fields = [], [], {}
    for (c, gain), width in zip(CLOSURE_GAINS.items(), (0.012, 0.03, 0.02, 0.01),
                                strict=True):
        rid = f"cl{c}"
        rows.append(_row(rid, "closures", **{"model.closure": c,
                                             "metric.fem_linear.disp_rms": 0.1 * gain}))
        fields[rid] = _fields(sq, sqf, top, sup_sq, -1, 0.006 * gain, width, k_sq)
    _write(root, "closures", rows, curves, fields)

    # grid: damping x conductivity with an error metric against both FEM references
    rows = []
    for g in GRID[0]:
        for k in GRID[1]:
            rows.append(_row(f"g{int(g)}_{k}", "grid", **{
                "model.damping": g * KGF / 0.01, "model.conductivity": k * 1e-4,
                "metric.fem_linear.disp_rel_rms": 0.2 + 0.02 * g - 0.05 * k,
                "metric.fem_svk.disp_rel_rms": 0.25 + 0.02 * g - 0.05 * k}))
    _write(root, "grid", rows, [], {})
    _large_deformation(root)
    return root


def ld_curve(k: float, s: float, n: int, levels=LD_LEVELS) -> tuple[np.ndarray, np.ndarray]:
    """(d m, F N) of a synthetic path F = k d (1 + s d / H) at the first ``n`` levels."""
    d = np.asarray(levels[:n]) * LD_HEIGHT
    return d, k * d * (1 + s * d / LD_HEIGHT)


def ld_run_id(closure: str, cal: bool, control: str, direction: str) -> str:
    return f"ld{closure}{'c' if cal else 'p'}{control[0]}{direction[0]}"


def _large_deformation(root: Path) -> None:
    """The large-deformation set: runs.csv, curves.csv and levels.csv (module docstring)."""
    rows, curves, levels = [], [], []
    nh = ld_curve(*LD_FEM_STIFFNESS["fem_neo_hookean"], len(LD_LEVELS))
    for direction in ("compressive", "tensile"):
        for control in ("displacement", "force"):
            for (closure, cal), (k, s, n) in LD_MODELS.items():
                rid = ld_run_id(closure, cal, control, direction)
                rows.append(_row(rid, "large_deformation", **{
                    "model.closure": closure, "model.calibration": f"ld-{closure}" if cal
                    else "", "study.control": control, "study.kind": "large_deformation",
                    "load.direction": direction, "geometry.a": "[0.05, 0.05, 0.04]",
                    "status": "ok" if n == len(LD_LEVELS) else "unstable",
                    "status.fem_svk": "failed", "status.fem_linear": "ok",
                    "status.fem_neo_hookean": "ok"}))
                if control == "displacement":
                    d, f = ld_curve(k, s, n)
                else:  # at the neo-Hookean forces: d solves k d (1 + s d / H) = F,
                    f = nh[1][:n]  # up to the model's force peak (beyond: not reached)
                    d = np.array([_solve_d(k, s, fi) for fi in f])
                    f, d = f[np.isfinite(d)], d[np.isfinite(d)]
                    n = len(d)
                curves += [(rid, "hca", t, fi, di) for t, fi, di in
                           zip(np.r_[0.0, LD_LEVELS[:n]], np.r_[0.0, f], np.r_[0.0, d],
                               strict=True)]
                for model, (kf, sf) in LD_FEM_STIFFNESS.items():
                    nf = LD_SVK_STATES if model == "fem_svk" else len(LD_LEVELS)
                    df, ff = ld_curve(kf, sf, nf)
                    curves += [(rid, model, t, fi, di) for t, fi, di in
                               zip(np.r_[0.0, LD_LEVELS[:nf]], np.r_[0.0, ff], np.r_[0.0, df],
                                   strict=True)]
                for j, c in enumerate(LD_LEVELS):  # errors against neo-Hookean: known values
                    ok = j < n
                    levels.append({
                        "model": closure, "label": "", "calibrated": cal, "control": control,
                        "direction": direction, "reference": "fem_neo_hookean",
                        "state": j + 1, "compression": c,
                        "field_rms": (0.1 + 0.01 * j + (0.05 if cal else 0.0)) if ok
                        else np.nan,
                        "force_error": (k / 128.0 - 1 + 0.01 * j) if ok else np.nan,
                        "displacement_error": (128.0 / k - 1 - 0.01 * j) if ok else np.nan})
        for model in ("fem_linear", "fem_svk"):
            for j, c in enumerate(LD_LEVELS):
                ok = model == "fem_linear" or j < LD_SVK_STATES
                levels.append({"model": model, "label": "", "calibrated": False,
                               "control": "displacement", "direction": direction,
                               "reference": "fem_neo_hookean", "state": j + 1,
                               "compression": c,
                               "field_rms": 0.005 * (j + 1) if ok else np.nan,
                               "force_error": 0.02 * (j + 1) if ok else np.nan,
                               "displacement_error": -0.02 * (j + 1) if ok else np.nan})
    _write(root, "large_deformation", rows, curves, {})
    pd.DataFrame(levels).to_csv(root / "large_deformation" / "levels.csv", index=False)


def _solve_d(k: float, s: float, f: float) -> float:
    """The root d > 0 of k d (1 + s d / H) = f."""
    if s == 0:
        return f / k
    a, b = k * s / LD_HEIGHT, k
    disc = b * b + 4 * a * f
    return float((-b + np.sqrt(disc)) / (2 * a)) if disc >= 0 else float("nan")


@contextlib.contextmanager
def draft_quality():
    """Low PNG resolution and Type 3 PDF fonts: the same drawing code, written faster."""
    from paper_figures import style

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(style, "PNG_DPI", 50)
        mp.setitem(style.RC, "pdf.fonttype", 3)
        yield
