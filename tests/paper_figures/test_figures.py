"""paper_figures: every figure draws from result files in the contract format, names what is
missing, records its provenance, and never imports a solver.

The result files here are synthetic (built in tmp_path by :func:`make_synthetic_results`) in
exactly the format of docs/CONTRACT.md "Result files"; they are test data, not results.
"""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

REPO = Path(__file__).resolve().parents[2]
KGF = 9.80665
DAMPINGS = (1.0, 2.0, 4.0, 5.0, 6.0, 7.0, 9.0, 10.0)


# -- synthetic result files ---------------------------------------------------------------
def _superquadric(n_u=20, n_v=20, a=(0.05, 0.05, 0.04), eps=0.7):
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


def _plane(n=20, size=0.1):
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
    sq, sqf = _superquadric(n, n)
    top, sup_sq = len(sq) - 1, np.flatnonzero(sq[:, 2] <= -0.04 + 0.3 * 0.08)
    pl, plf = _plane(n)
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
    rows.append(_row("f5qs", "fig5", **{"load.rate": 1e-4 * KGF}))
    curves += _ramp_curve("f5qs", "hca", 0.0)
    curves += _ramp_curve("f5qs", "fem_linear", 0.0, K=0.9 * KGF / 0.01)
    F = np.linspace(0, 1.2 * KGF, 30)
    curves += [("f5qs", "fem_svk", fi / 0.1, fi, fi / (0.9 * KGF / 0.01) * (1 + 0.1 * fi / KGF))
               for fi in F]
    _write(root, "fig5", rows, curves, {})

    # closures: each closure with both FEM references in its fields
    rows, curves, fields = [], [], {}
    for c, gain, width in (("A", 1.0, 0.012), ("T", 0.9, 0.03), ("E", 1.1, 0.02),
                           ("L", 1.4, 0.01)):
        rid = f"cl{c}"
        rows.append(_row(rid, "closures", **{"model.closure": c,
                                             "metric.fem_linear.disp_rms": 0.1 * gain}))
        fields[rid] = _fields(sq, sqf, top, sup_sq, -1, 0.006 * gain, width, k_sq)
    _write(root, "closures", rows, curves, fields)

    # grid: damping x conductivity with an error metric against both FEM references
    rows = []
    for g in (1.0, 5.0, 10.0):
        for k in (0.1, 0.4, 1.0):
            rows.append(_row(f"g{int(g)}_{k}", "grid", **{
                "model.damping": g * KGF / 0.01, "model.conductivity": k * 1e-4,
                "metric.fem_linear.disp_rel_rms": 0.2 + 0.02 * g - 0.05 * k,
                "metric.fem_svk.disp_rel_rms": 0.25 + 0.02 * g - 0.05 * k}))
    _write(root, "grid", rows, [], {})
    return root


# -- tests ---------------------------------------------------------------------------------
FIGURE_MODULES = ("fig3", "fig4", "fig5", "profiles", "error_maps", "heatmap")


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    # coarse nets keep the 3-D drawing fast; the real figures use the 400-node nets
    return make_synthetic_results(tmp_path_factory.mktemp("results"), n=8)


@pytest.fixture(scope="module", autouse=True)
def draft_quality():
    """Low PNG resolution and Type 3 PDF fonts: the same drawing code, written faster."""
    from paper_figures import style

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(style, "PNG_DPI", 50)
        mp.setitem(style.RC, "pdf.fonttype", 3)
        yield


@pytest.fixture(scope="module")
def drawn(results, tmp_path_factory):
    from paper_figures import draw_all

    out = tmp_path_factory.mktemp("out")
    return out, draw_all(results, out, only=FIGURE_MODULES)


def _is_png(path: Path) -> bool:
    return path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def _is_pdf(path: Path) -> bool:
    return path.read_bytes()[:5] == b"%PDF-"


@pytest.mark.parametrize("module", FIGURE_MODULES)
def test_each_figure_draws_png_pdf_and_sidecar(drawn, module):
    import importlib

    tmp_path, figures = drawn
    mod = importlib.import_module(f"paper_figures.{module}")
    names = {p.name for p in figures[module]}
    for fig in mod.FIGURES:
        png, pdf, side = tmp_path / f"{fig}.png", tmp_path / f"{fig}.pdf", tmp_path / f"{fig}.json"
        assert {png.name, pdf.name, side.name} <= names
        assert png.stat().st_size > 2_000
        assert _is_png(png)
        assert pdf.stat().st_size > 5_000
        assert _is_pdf(pdf)
        rec = json.loads(side.read_text())
        assert rec["run_ids"], "the sidecar names the runs drawn"
        assert all(Path(f).is_file() for f in rec["files"])
        assert any(f.endswith("runs.csv") for f in rec["files"])
        assert rec["caption"]


def test_png_and_pdf_carry_provenance(drawn):
    from PIL import Image

    tmp_path, _ = drawn
    info = Image.open(tmp_path / "fig5.png").text
    assert "fig5" in info["Source"]
    assert "runs.csv" in info["Source"]
    assert "f5g01" in info["Comment"]
    pdf = (tmp_path / "fig5.pdf").read_bytes()
    assert b"/Subject" in pdf
    assert b"/Keywords" in pdf
    assert b"f5g10" in pdf


def test_draw_all_returns_every_figure_and_index_has_captions(drawn):
    from paper_figures import CORE_MODULES, figure_index

    tmp_path, figures = drawn
    assert set(figures) == set(CORE_MODULES) == set(FIGURE_MODULES)
    assert figures.missing is None
    index = figure_index(tmp_path)
    assert [name for name, _, _ in index] == ["fig3", "fig4", "fig5", "profiles",
                                              "error_maps", "heatmap"]
    assert all(p.is_file() and cap for _, p, cap in index)


def test_missing_results_names_each_missing_file_and_draws_the_rest(results, tmp_path):
    import shutil

    from paper_figures import MissingResults, draw_all

    broken = tmp_path / "results"
    shutil.copytree(results, broken)
    (broken / "fig5" / "curves.csv").unlink()
    rid = "f3t"
    (broken / "fig3" / "fields" / f"{rid}.npz").unlink()
    with pytest.raises(MissingResults) as info:
        draw_all(broken, tmp_path / "out", only=("fig3", "fig5", "heatmap"))
    exc = info.value
    assert set(exc.missing) == {"fig3", "fig5"}
    assert any(str(broken / "fig3" / "fields" / f"{rid}.npz") in m for m in exc.missing["fig3"])
    assert any("fig5" in m and "curves.csv" in m for m in exc.missing["fig5"])
    assert str(broken / "fig3" / "fields" / f"{rid}.npz") in str(exc)
    # the figures that have their results were drawn all the same
    assert set(exc.written) == {"heatmap"}
    assert (tmp_path / "out" / "heatmap.png").is_file()
    assert not (tmp_path / "out" / "fig5.png").exists()


def test_missing_run_is_named_with_its_parameter(results, tmp_path):
    import shutil

    from paper_figures import MissingResults, fig5

    broken = tmp_path / "results"
    shutil.copytree(results, broken)
    runs = pd.read_csv(broken / "fig5" / "runs.csv")
    runs = runs[runs["run_id"] != "f5g04"]
    runs.to_csv(broken / "fig5" / "runs.csv", index=False)
    with pytest.raises(MissingResults) as info:
        fig5.draw(broken, tmp_path)
    (msg,) = info.value.missing["fig5"]
    assert "runs.csv" in msg
    assert "damping = 4" in msg
    assert "kgf s/cm" in msg


def test_empty_results_dir_lists_every_figure(tmp_path):
    from paper_figures import CORE_MODULES, MissingResults, draw_all

    with pytest.raises(MissingResults) as info:
        draw_all(tmp_path, tmp_path / "out")
    assert set(CORE_MODULES) <= set(info.value.missing)
    assert all("no such file" in m for fig in CORE_MODULES for m in info.value.missing[fig])


def test_fig5_selects_paper_dampings_in_scene_units(results):
    from paper_figures.fig5 import PAPER_DAMPINGS, split_quasi_static
    from paper_figures.io import ResultSet, scene_value

    runs = ResultSet(results / "fig5").runs
    ramp, qs = split_quasi_static(runs)
    assert list(qs["run_id"]) == ["f5qs"]
    g = sorted(scene_value(r, "damping", "damping") for _, r in ramp.iterrows())
    np.testing.assert_allclose(g, PAPER_DAMPINGS, rtol=1e-12)


def test_geodesic_distance_on_a_flat_grid_is_the_edge_path_length():
    from paper_figures.profiles import geodesic_distance

    pts, faces = _plane(n=5, size=4.0)  # spacing 1
    d = geodesic_distance(pts, faces, 0)
    assert d[0] == 0.0
    np.testing.assert_allclose(d[4], 4.0, rtol=1e-12)  # along the bottom row
    # the diagonal of one cell is an edge only in half the cells (checkerboard)
    assert np.sqrt(2) - 1e-12 <= d[6] <= 2.0 + 1e-12


def test_select_runs_by_suffix_and_tolerance():
    from paper_figures.io import find_column, select_runs

    runs = pd.DataFrame({"run_id": ["a", "b", "c"], "model.damping": [1.0, 2.0 + 1e-13, 4.0],
                         "load.direction": ["compressive", "tensile", "tensile"],
                         "status": ["ok", "ok", "unstable"]})
    assert find_column(runs, "damping") == "model.damping"
    assert list(select_runs(runs, damping=2.0)["run_id"]) == ["b"]
    assert list(select_runs(runs, load__direction="tensile")["run_id"]) == ["b"]
    assert list(select_runs(runs, status=None, direction="tensile")["run_id"]) == ["b", "c"]
    assert select_runs(runs, no_such_key=1).empty
    with pytest.raises(KeyError, match="no column"):
        find_column(runs, "conductivity")


def test_cli_entry_point_writes_files(results, tmp_path, capsys):
    from paper_figures import main

    assert main(["--results", str(results), "--out", str(tmp_path)], only=["heatmap"]) == 0
    assert (tmp_path / "heatmap.pdf").is_file()
    assert "heatmap.png" in capsys.readouterr().out
    assert main(["--results", str(tmp_path / "none"), "--out", str(tmp_path)],
                only=["fig5"]) == 2
    assert "missing results" in capsys.readouterr().err


def test_module_runs_as_a_script(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "paper_figures.fig5", "--results",
                           str(tmp_path / "none"), "--out", str(tmp_path)],
                          capture_output=True, text=True, cwd=REPO, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert "missing results" in proc.stderr
    assert "fig5" in proc.stderr


SOLVERS = ("heatsim", "reference_fem", "experiments")


def test_paper_figures_imports_no_solver_module():
    code = ("import sys, paper_figures\n"
            "from paper_figures import " + ", ".join(FIGURE_MODULES) + "\n"
            "bad = sorted(m for m in sys.modules if m.split('.')[0] in "
            + repr(SOLVERS) + ")\n"
            "print(','.join(bad))\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=REPO, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "", f"paper_figures imported {proc.stdout.strip()}"


def test_no_solver_import_statement_in_paper_figures():
    for path in sorted((REPO / "paper_figures").glob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                names = [node.module or ""]
            else:
                continue
            for name in names:
                assert name.split(".")[0] not in SOLVERS, f"{path.name} imports {name}"


def test_cap_holes_closes_pole_rings_of_a_grid_net_consistently():
    from paper_figures.style import cap_holes

    pts, faces = _superquadric(12, 10)
    n_ring = 12 * 10
    grid_faces = faces[~np.isin(faces, [n_ring, n_ring + 1]).any(axis=1)]  # no pole nodes
    capped = cap_holes(grid_faces)
    assert len(capped) == len(grid_faces) + 2 * (12 - 2)
    he = np.concatenate([capped[:, [0, 1]], capped[:, [1, 2]], capped[:, [2, 0]]])
    directed = set(map(tuple, he.tolist()))
    assert len(directed) == len(he)  # no half-edge twice: consistent orientation
    assert all((b, a) in directed for a, b in directed)  # closed
    assert capped.max() < n_ring  # no node added
    plane_pts, plane_faces = _plane(5)
    assert len(cap_holes(plane_faces)) == len(plane_faces) + 16 - 2  # border loop of 16 nodes
