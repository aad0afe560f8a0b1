"""What each paper figure shows: its panels, the data on its axes, its provenance, a PNG that
is not blank.

Every figure is drawn once from the synthetic result files (:mod:`tests.paper_figures.synthetic`)
with spies on the shared style (``style.draw_surface``, ``style.mark_contact``,
``style.save``), so the checks see the Figure, the surfaces drawn in each 3-D panel and the
provenance handed to ``save``; 2-D data is read back from the axes (lines, scatter offsets,
images). Expected values come from the synthetic files by run id (the ids carry their
meaning), never through paper_figures' own readers, so a figure that draws the wrong run, the
wrong field or the wrong cell fails. ``test_*_fails_on_a_perturbed_table`` keep that check:
they swap parameters between two runs of an input table and assert the checks then fail.
"""

from __future__ import annotations

import contextlib
import importlib
import json
import shutil
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from tests.paper_figures.synthetic import (
    CLOSURE_GAINS,
    DAMPINGS,
    GRID,
    KGF,
    LD_FEM_STIFFNESS,
    LD_HEIGHT,
    LD_MODELS,
    draft_quality,
    ld_run_id,
    make_synthetic_results,
)

CM = 0.01
FIGURE_MODULES = ("fig3", "fig4", "fig5", "profiles", "error_maps", "heatmap",
                  "large_deformation")
#: the runs and result files each figure draws from (relative to the results directory)
EXPECTED_SOURCES = {
    "fig3": (["f3c", "f3t"], ["fig3/runs.csv", "fig3/metadata.json", "fig3/fields/f3c.npz",
                              "fig3/fields/f3t.npz"]),
    "fig4": ([f"f4{o}{f}{h}" for o in "ps" for f in "lc" for h in "is"],
             ["fig4/runs.csv", "fig4/metadata.json"]
             + [f"fig4/fields/f4{o}{f}{h}.npz" for o in "ps" for f in "lc" for h in "is"]),
    "fig5": ([f"f5g{int(g):02d}" for g in DAMPINGS] + ["f5qs"],
             ["fig5/runs.csv", "fig5/curves.csv", "fig5/metadata.json"]),
    "profiles": (sorted(f"cl{c}" for c in CLOSURE_GAINS),
                 ["closures/runs.csv", "closures/metadata.json"]
                 + [f"closures/fields/cl{c}.npz" for c in CLOSURE_GAINS]),
    "heatmap": ([f"g{int(g)}_{k}" for g in GRID[0] for k in GRID[1]],
                ["grid/runs.csv", "grid/metadata.json"]),
}
EXPECTED_SOURCES["error_maps"] = EXPECTED_SOURCES["profiles"]
EXPECTED_SOURCES["large_deformation"] = (
    sorted(ld_run_id(cl, cal, ctl, dr) for (cl, cal) in LD_MODELS
           for ctl in ("displacement", "force") for dr in ("compressive", "tensile")),
    [f"large_deformation/{f}" for f in ("runs.csv", "curves.csv", "metadata.json",
                                        "levels.csv")])
#: closures in the figures' order (paper_figures.style.CLOSURE_STYLE) with their labels
CLOSURE_ORDER = {"L": "HCA L (literal)", "A": "HCA A (tethered)", "T": "HCA T (target)",
                 "E": "HCA E (edge springs)"}


# -- drawing with spies ----------------------------------------------------------------------
@dataclass
class Surface:
    """One ``style.draw_surface`` call: the panel and what was drawn on it."""

    ax: object
    points: np.ndarray
    faces: np.ndarray
    values: np.ndarray | None
    highlight: np.ndarray | None
    view: tuple
    title: str | None


@dataclass
class Drawn:
    """One saved figure: the Figure, its surfaces and arrows, its provenance and files."""

    fig: object = None
    provenance: dict = field(default_factory=dict)
    surfaces: list = field(default_factory=list)
    arrows: list = field(default_factory=list)  # (ax, point, direction)
    files: list = field(default_factory=list)


@contextlib.contextmanager
def spying():
    """Patch the shared style so every figure drawn records a :class:`Drawn` by name."""
    from paper_figures import style

    drawn: dict[str, Drawn] = {}
    current = Drawn()
    draw_surface, mark_contact, save = style.draw_surface, style.mark_contact, style.save

    def spy_surface(ax, points, faces, values=None, **kw):
        current.surfaces.append(Surface(
            ax, np.array(points, float), np.array(faces), None if values is None
            else np.array(values, float), None if kw.get("highlight") is None
            else np.array(kw["highlight"], bool), tuple(kw.get("view", (25, -60))),
            kw.get("title")))
        return draw_surface(ax, points, faces, values, **kw)

    def spy_arrow(ax, point_cm, direction, length_cm):
        current.arrows.append((ax, np.array(point_cm, float), direction))
        return mark_contact(ax, point_cm, direction, length_cm)

    def spy_save(fig, out_dir, name, provenance, caption=""):
        nonlocal current
        files = save(fig, out_dir, name, provenance, caption)
        current.fig, current.provenance, current.files = fig, dict(provenance), files
        drawn[name], current = current, Drawn()
        return files

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(style, "draw_surface", spy_surface)
        mp.setattr(style, "mark_contact", spy_arrow)
        mp.setattr(style, "save", spy_save)
        yield drawn


@pytest.fixture(scope="module", autouse=True)
def _draft_quality():
    with draft_quality():
        yield


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    # coarse nets keep the 3-D drawing fast; the real figures use the 400-node nets
    return make_synthetic_results(tmp_path_factory.mktemp("results"), n=8)


@pytest.fixture(scope="module")
def drawing(results, tmp_path_factory):
    from paper_figures import draw_all

    out = tmp_path_factory.mktemp("out")
    with spying() as spied:
        figures = draw_all(results, out, only=FIGURE_MODULES)
    return out, figures, spied


@pytest.fixture(scope="module")
def drawn(drawing):
    return drawing[0], drawing[1]


def _draw_one(module: str, results: Path, out: Path) -> Drawn:
    with spying() as spied:
        importlib.import_module(f"paper_figures.{module}").draw(results, out)
    (d,) = spied.values()
    return d


# -- the synthetic truth, by run id ------------------------------------------------------------
def _fields(results: Path, name: str, rid: str) -> dict:
    with np.load(results / name / "fields" / f"{rid}.npz") as z:
        return {k: z[k] for k in z.files}


def _curve(results: Path, name: str, rid: str, model: str) -> pd.DataFrame:
    c = pd.read_csv(results / name / "curves.csv", dtype={"run_id": str})
    return c[(c["run_id"] == rid) & (c["model"] == model)].sort_values("time", kind="stable")


def _displayed(f: dict, factor: float) -> np.ndarray:
    return (f["rest_points"] + factor * (f["points"] - f["rest_points"])) / CM


def _titles(fig) -> list[str]:
    return [ax.get_title(loc="left") or ax.get_title() for ax in fig.axes]


def _swap(results: Path, tmp_path: Path, name: str, column: str, a: str, b: str) -> Path:
    """A copy of ``results`` with ``column`` swapped between runs ``a`` and ``b`` of ``name``."""
    broken = tmp_path / "perturbed"
    shutil.copytree(results, broken)
    runs = pd.read_csv(broken / name / "runs.csv", dtype={"run_id": str})
    ia, ib = (runs.index[runs["run_id"] == r][0] for r in (a, b))
    runs.loc[[ia, ib], column] = runs.loc[[ib, ia], column].to_numpy()
    runs.to_csv(broken / name / "runs.csv", index=False)
    return broken


# -- every figure ---------------------------------------------------------------------------
@pytest.mark.parametrize("module", FIGURE_MODULES)
def test_each_figure_writes_png_pdf_and_its_provenance(drawing, results, module):
    from PIL import Image

    out, figures, spied = drawing
    mod = importlib.import_module(f"paper_figures.{module}")
    (name,) = mod.FIGURES
    png, pdf, side = out / f"{name}.png", out / f"{name}.pdf", out / f"{name}.json"
    assert figures[module] == [png, pdf, side]
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert pdf.read_bytes()[:5] == b"%PDF-"
    assert b"/Type /Page" in pdf.read_bytes()
    # the PNG is not blank: the drawn figures have a grey-level std of 40-95 and 17-67 % of
    # non-background pixels; empty labelled axes have 23 and 6 %, Fig. 3 without its
    # surfaces 28 and 5 %
    img = np.asarray(Image.open(png).convert("L"), dtype=float)
    background = np.bincount(img.astype(np.int64).ravel()).argmax()
    ink = (np.abs(img - background) > 10).mean()
    assert img.std() > 30, f"{png.name}: grey-level std {img.std():.3g}, nearly blank"
    assert ink > 0.12, f"{png.name}: {100 * ink:.3g} % of the pixels drawn, nearly blank"
    # the sidecar names exactly the runs and files drawn, and the figure's caption
    rec = json.loads(side.read_text())
    run_ids, files = EXPECTED_SOURCES[module]
    assert sorted(rec["run_ids"]) == sorted(run_ids)
    assert sorted(rec["files"]) == sorted(str(results / f) for f in files)
    assert rec["caption"] == mod.FIGURES[name]
    assert rec["outputs"] == [png.name, pdf.name]
    assert rec == json.loads(json.dumps({"figure": name, "caption": mod.FIGURES[name],
                                         **spied[name].provenance,
                                         "outputs": [png.name, pdf.name]}, default=str))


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
    from paper_figures import CORE_MODULES, MODULES, figure_index

    tmp_path, figures = drawn
    assert set(figures) == set(CORE_MODULES) | {"large_deformation"} == set(FIGURE_MODULES)
    assert set(FIGURE_MODULES) == set(MODULES) - {"pareto", "invalidation"}
    assert figures.missing is None
    index = figure_index(tmp_path)
    assert [name for name, _, _ in index] == ["fig3", "fig4", "fig5", "profiles",
                                              "error_maps", "heatmap", "large_deformation"]
    assert all(p.is_file() and cap for _, p, cap in index)


# -- Fig. 3 -----------------------------------------------------------------------------------
def check_fig3(d: Drawn, results: Path) -> None:
    from paper_figures.fig3 import COMPRESSIVE_VIEWS, TENSILE_VIEWS

    f = {rid: _fields(results, "fig3", rid) for rid in ("f3c", "f3t")}
    assert [type(ax).__name__ for ax in d.fig.axes].count("Axes3D") == 11
    s, compare = d.surfaces[:7], d.surfaces[7:]
    assert [x.title.split(")")[0] + ")" for x in d.surfaces] == [f"({c})" for c in "abcdefghijk"]
    assert "undeformed" in s[0].title
    assert all("compressed" in x.title for x in s[1:5])
    assert all("stretched" in x.title for x in s[5:])
    assert [x.view for x in s[1:]] == [*COMPRESSIVE_VIEWS, *TENSILE_VIEWS]
    assert s[0].values is None
    assert_allclose(s[0].points, f["f3c"]["rest_points"] / CM, rtol=1e-12)
    factor = d.provenance["displacement_factor"]
    c = int(f["f3c"]["contact"])
    for x, rid in zip(s[1:], ["f3c"] * 4 + ["f3t"] * 2, strict=True):
        assert_allclose(x.points, _displayed(f[rid], factor), rtol=1e-12)
        assert_allclose(x.values, f[rid]["temperature"], rtol=1e-12)
        assert_array_equal(x.faces, f[rid]["faces"])
    # the compressed body's contact is pushed down, the stretched one's pulled up
    assert s[1].points[c, 2] < s[0].points[c, 2] < s[5].points[c, 2]
    assert [a[2] for a in d.arrows[:6]] == [-1] * 4 + [1] * 2
    for (ax, point, _), x in zip(d.arrows[:6], s[1:], strict=True):
        assert ax is x.ax
        assert_allclose(point, x.points[c], rtol=1e-12)
    labels = [ax.get_ylabel() for ax in d.fig.axes]
    assert any("temperature" in lab for lab in labels)
    # (h)-(k): HCA beside the neo-Hookean FEM field of the same run, |u| in cm, one factor
    assert d.provenance["fem_field"] == "fem_neo_hookean_displacement"
    g = d.provenance["compare_displacement_factor"]
    want = [("f3c", None), ("f3c", "fem_neo_hookean_displacement"), ("f3t", None),
            ("f3t", "fem_neo_hookean_displacement")]
    for x, (rid, key) in zip(compare, want, strict=True):
        u = f[rid]["points"] - f[rid]["rest_points"] if key is None else f[rid][key]
        assert ("FEM neo-Hookean" in x.title) == (key is not None)
        assert_allclose(x.values, np.linalg.norm(u, axis=1) / CM, rtol=1e-12)
        assert_allclose(x.points, (f[rid]["rest_points"] + g * u) / CM, rtol=1e-12)
    assert [a[2] for a in d.arrows[6:]] == [-1, -1, 1, 1]
    assert any(lab.startswith("|u| (cm)") for lab in labels)


def test_fig3_shows_the_compressed_and_the_stretched_body(drawing, results):
    check_fig3(drawing[2]["fig3"], results)


def test_fig3_check_fails_on_a_perturbed_table(results, tmp_path):
    broken = _swap(results, tmp_path, "fig3", "load.direction", "f3c", "f3t")
    with pytest.raises(AssertionError):
        check_fig3(_draw_one("fig3", broken, tmp_path / "out"), broken)


# -- Fig. 4 -----------------------------------------------------------------------------------
def _low_faces(faces, k):
    """Faces whose nodes are all of low conductivity (the synthetic k takes two values)."""
    low = np.asarray(k) < np.sqrt(np.min(k) * np.max(k))
    return low[np.asarray(faces)].all(axis=1)


def check_fig4(d: Drawn, results: Path) -> None:
    from paper_figures.fig4 import PLANE_VIEWS, SUPERQUADRIC_VIEWS

    s = d.surfaces
    assert len(s) == 12  # (literal, conservative) x (plane, superquadric) x (rest + 2 views)
    factor = d.provenance["displacement_factor"]
    assert d.provenance["heat_drawn_3d"] == {f"{o}/{f}": "implicit" for o in (
        "plane", "superquadric") for f in ("literal", "conservative")}
    panels = iter(s)
    for form in "lc":
        for obj, views in (("plane", PLANE_VIEWS), ("superquadric", SUPERQUADRIC_VIEWS)):
            f = _fields(results, "fig4", f"f4{obj[0]}{form}i")
            low = _low_faces(f["faces"], f["conductivity"])
            assert low.any()  # a red region,
            assert not low.all()  # not everything
            rest = next(panels)
            assert rest.values is None
            assert_allclose(rest.points, f["rest_points"] / CM, rtol=1e-12)
            assert_array_equal(rest.highlight, low)
            for view in views:
                x = next(panels)
                assert x.view == view
                assert_allclose(x.points, _displayed(f, factor[obj]), rtol=1e-12)
                assert_allclose(x.values, f["temperature"], rtol=1e-12)
                assert_array_equal(x.highlight, low)
    # bottom row: |u| against distance from the contact, per form, low-k nodes apart
    titles = ["(g) plane, transient heat", "(h) plane, steady heat",
              "(i) superquadric, transient heat", "(j) superquadric, steady heat"]
    bottom = {ax.get_title(loc="left"): ax for ax in d.fig.axes if ax.get_title(loc="left")}
    assert list(bottom) == titles
    for title, (o, h) in zip(titles, [(o, h) for o in "ps" for h in "is"], strict=True):
        colls = {c.get_label(): c for c in bottom[title].collections}
        assert list(colls) == [f"{f}, {r}" for f in ("literal", "conservative")
                               for r in ("normal k", "low k")]
        for form in ("literal", "conservative"):
            f = _fields(results, "fig4", f"f4{o}{form[0]}{h}")
            X = f["rest_points"]
            dist = np.linalg.norm(X - X[int(f["contact"])], axis=1) / CM
            u = np.linalg.norm(f["points"] - X, axis=1) / CM
            low = f["conductivity"] < np.sqrt(f["conductivity"].min() * f["conductivity"].max())
            for region, sel in (("normal k", ~low), ("low k", low)):
                sel = sel & (u > 0)
                assert_allclose(colls[f"{form}, {region}"].get_offsets(),
                                np.column_stack([dist[sel], u[sel]]), rtol=1e-12)


def test_fig4_shows_both_forms_with_their_low_conductivity_regions(drawing, results):
    check_fig4(drawing[2]["fig4"], results)


# -- Fig. 5 -----------------------------------------------------------------------------------
def check_fig5(d: Drawn, results: Path) -> None:
    ax1, ax2 = d.fig.axes
    assert ax1.get_title(loc="left").startswith("(a) force ramp")
    assert ax2.get_title(loc="left").startswith("(b) quasi-static")
    for ax in (ax1, ax2):
        assert ax.get_xlabel() == "contact displacement (cm)"
        assert ax.get_ylabel() == "force (kgf)"

    def paper(rid, model="hca"):
        c = _curve(results, "fig5", rid, model)
        return c["displacement"].to_numpy() / CM, c["force"].to_numpy() / KGF

    lines = ax1.get_lines()
    assert [ln.get_label() for ln in lines] == [f"{g:g}" for g in DAMPINGS]
    at = []
    for ln, g in zip(lines, DAMPINGS, strict=True):
        u, F = paper(f"f5g{int(g):02d}")
        assert_allclose(ln.get_xdata(), u, rtol=1e-12)
        assert_allclose(ln.get_ydata(), F, rtol=1e-12)
        at.append(np.interp(0.5, F, u))
    assert np.all(np.diff(at) < 0)  # right to left: more damping, less displacement
    grey, *rest = ax2.get_lines()
    assert [ln.get_label() for ln in rest] == ["_child2", "HCA quasi-static", "FEM linear",
                                               "FEM neo-Hookean",
                                               "FEM SVK (to its limit point)"]
    for ln, rid in ((grey, "f5g01"), (rest[0], "f5g10")):
        assert_allclose(ln.get_xdata(), paper(rid)[0], rtol=1e-12)
    for ln, model in zip(rest[1:], ("hca", "fem_linear", "fem_neo_hookean", "fem_svk"),
                         strict=True):
        u, F = paper("f5qs", model)
        assert_allclose(ln.get_xdata(), u, rtol=1e-12)
        assert_allclose(ln.get_ydata(), F, rtol=1e-12)
    # the stopped SVK path ends with a cross at its last state
    (cross,) = [c for c in ax2.collections if c.get_offsets().shape == (1, 2)]
    u, F = paper("f5qs", "fem_svk")
    assert_allclose(cross.get_offsets()[0], [u[-1], F[-1]], rtol=1e-12)
    assert d.provenance["dampings"] == list(DAMPINGS)
    assert d.provenance["fem_stopped"] == ["fem_svk"]


def test_fig5_shows_one_ramp_curve_per_damping_and_the_references(drawing, results):
    check_fig5(drawing[2]["fig5"], results)


def test_fig5_check_fails_on_a_perturbed_table(results, tmp_path):
    broken = _swap(results, tmp_path, "fig5", "model.damping", "f5g01", "f5g10")
    with pytest.raises(AssertionError):
        check_fig5(_draw_one("fig5", broken, tmp_path / "out"), broken)


# -- closure profiles and error maps ------------------------------------------------------------
def check_profiles(d: Drawn, results: Path) -> None:
    axes = d.fig.axes
    assert [ax.get_title(loc="left") for ax in axes] == [
        "(a) along the load", "(b) tangential", "(c) decay (log-log)"]
    labels = [*CLOSURE_ORDER.values(), "FEM linear", "FEM SVK"]
    assert all([ln.get_label() for ln in ax.get_lines()] == labels for ax in axes)
    f = {c: _fields(results, "closures", f"cl{c}") for c in CLOSURE_ORDER}
    first = f[next(iter(CLOSURE_ORDER))]  # the FEM fields drawn are the first run's
    c = int(first["contact"])
    u = [f[cl]["points"] - f[cl]["rest_points"] for cl in CLOSURE_ORDER] + [
        first["fem_linear_displacement"], first["fem_svk_displacement"]]
    for ln_a, ln_t, ui in zip(axes[0].get_lines(), axes[1].get_lines(), u, strict=True):
        along = -ui[c, 2] / CM  # compressive: the load points along -z
        assert ln_a.get_xdata()[0] == 0.0
        assert_allclose(ln_a.get_ydata()[0], along, rtol=1e-12)
        assert_allclose(ln_t.get_ydata()[0], np.hypot(*ui[c, :2]) / CM, rtol=1e-12,
                        atol=1e-15)
    # the closures' contact displacements follow their synthetic gains
    tops = np.array([ln.get_ydata()[0] for ln in axes[0].get_lines()[:4]])
    assert_allclose(tops / tops[1], [CLOSURE_GAINS[cl] for cl in CLOSURE_ORDER], rtol=1e-12)
    assert d.provenance["closures"] == list(CLOSURE_ORDER)


def test_profiles_show_each_closure_and_both_references(drawing, results):
    check_profiles(drawing[2]["profiles"], results)


def check_error_maps(d: Drawn, results: Path) -> None:
    s = d.surfaces
    assert len(s) == 2 * len(CLOSURE_ORDER)  # one column per closure, rows linear and SVK
    assert [x.title for x in s[::2]] == list(CLOSURE_ORDER.values())
    first = _fields(results, "closures", f"cl{next(iter(CLOSURE_ORDER))}")
    factor = d.provenance["displacement_factor"]
    panels = iter(s)
    for cl in CLOSURE_ORDER:
        f = _fields(results, "closures", f"cl{cl}")
        u = f["points"] - f["rest_points"]
        for key in ("fem_linear_displacement", "fem_svk_displacement"):
            x = next(panels)
            ref = first[key]
            err = 100 * np.linalg.norm(u - ref, axis=1) / np.linalg.norm(ref[int(f["contact"])])
            assert_allclose(x.values, err, rtol=1e-12)
            assert_allclose(x.points, _displayed(f, factor), rtol=1e-12)
    assert d.provenance["fem_models"] == ["fem_linear", "fem_svk"]


def test_error_maps_show_each_closure_against_each_reference(drawing, results):
    check_error_maps(drawing[2]["error_maps"], results)


# -- heat map ---------------------------------------------------------------------------------
def check_heatmap(d: Drawn, results: Path) -> None:
    runs = pd.read_csv(results / "grid" / "runs.csv", dtype={"run_id": str}).set_index("run_id")
    images = [ax for ax in d.fig.axes if ax.images]
    assert [ax.get_title(loc="left") for ax in images] == ["FEM linear: disp_rel_rms",
                                                          "FEM SVK: disp_rel_rms"]
    for ax, model in zip(images, ("fem_linear", "fem_svk"), strict=True):
        want = np.array([[100 * runs.loc[f"g{int(g)}_{k}", f"metric.{model}.disp_rel_rms"]
                          for k in GRID[1]] for g in GRID[0]])
        assert_allclose(np.asarray(ax.images[0].get_array()), want, rtol=1e-12)
        assert [t.get_text() for t in ax.get_yticklabels()] == [f"{g:.3g}" for g in GRID[0]]
        assert [t.get_text() for t in ax.get_xticklabels()] == [f"{k:.3g}" for k in GRID[1]]
        assert ax.get_ylabel() == "damping (kgf s/cm)"
        assert ax.get_xlabel() == "conductivity k (cm$^2$)"
    assert d.provenance["metric_columns"] == {m: f"metric.{m}.disp_rel_rms"
                                              for m in ("fem_linear", "fem_svk")}


def test_heatmap_shows_the_error_of_each_grid_cell(drawing, results):
    check_heatmap(drawing[2]["heatmap"], results)


def test_heatmap_check_fails_on_a_perturbed_table(results, tmp_path):
    broken = _swap(results, tmp_path, "grid", "model.conductivity", "g1_0.1", "g1_1.0")
    with pytest.raises(AssertionError):
        check_heatmap(_draw_one("heatmap", broken, tmp_path / "out"), broken)


# -- large deformation ------------------------------------------------------------------------
def check_large_deformation(d: Drawn, results: Path) -> None:
    from paper_figures.large_deformation import CLIP, model_style

    runs = pd.read_csv(results / "large_deformation" / "runs.csv", dtype={"run_id": str})
    levels = pd.read_csv(results / "large_deformation" / "levels.csv")
    axes = d.fig.axes
    assert [ax.get_title(loc="left")[:3] for ax in axes] == [f"({c})" for c in "abcdef"]
    panels = (("compressive", "displacement"), ("tensile", "displacement"),
              ("compressive", "force"))
    for ax, (direction, control) in zip(axes[:3], panels, strict=True):
        lines = {ln.get_label(): ln for ln in ax.get_lines()}
        first = runs[runs["load.direction"] == direction].sort_values("run_id").iloc[0]
        fem_max = 0.0
        for model in LD_FEM_STIFFNESS:
            c = _curve(results, "large_deformation", first["run_id"], model)
            ln = lines[{"fem_linear": "FEM linear", "fem_svk": "FEM SVK",
                        "fem_neo_hookean": "FEM neo-Hookean"}[model]]
            assert_allclose(ln.get_xdata(), 100 * c["displacement"] / LD_HEIGHT, rtol=1e-12)
            assert_allclose(ln.get_ydata(), c["force"], rtol=1e-12)
            fem_max = max(fem_max, c["force"].max())
        # the runs of the panel from their ids (synthetic.ld_run_id), not from runs.csv
        sel = [rid for rid in runs["run_id"] if rid[4:6] == control[0] + direction[0]]
        for rid in sel:
            ln = lines[model_style(rid[2], rid[3] == "c")["label"]]
            c = _curve(results, "large_deformation", rid, "hca")
            assert_allclose(ln.get_xdata(), 100 * c["displacement"] / LD_HEIGHT, rtol=1e-12)
            assert_allclose(ln.get_ydata(), c["force"], rtol=1e-12)
        assert len(lines) == 3 + len(sel)
        assert ax.get_ylim()[1] == pytest.approx(CLIP * fem_max, rel=1e-12)
        texts = " ".join(t.get_text() for t in ax.texts)
        if control == "displacement":  # M stiffens off the axis, and says so
            assert "off scale" in texts
            assert "mass-spring M" in texts
        else:  # at the neo-Hookean forces nothing leaves the axis
            assert not texts
    cols = ("force_error", "field_rms", "displacement_error")
    for ax, col, control in zip(axes[3:], cols, ("displacement", "displacement", "force"),
                                strict=True):
        assert ax.get_yscale() == "log"
        lines = {ln.get_label(): ln for ln in ax.get_lines()}
        lv = levels[(levels["direction"] == "compressive")]
        fem = ["fem_linear"] + (["fem_svk"] if control == "displacement" else [])
        for model in fem:
            g = lv[lv["model"] == model].dropna(subset=[col])
            label = {"fem_linear": "FEM linear", "fem_svk": "FEM SVK"}[model]
            ln = lines[f"{label} (vs neo-Hookean)"]
            assert_allclose(ln.get_ydata(), np.abs(g[col]), rtol=1e-12)
            assert_allclose(ln.get_xdata(), 100 * g["compression"], rtol=1e-12)
        hca = lv[~lv["model"].str.startswith("fem_") & (lv["control"] == control)]
        for (closure, cal), g in hca.groupby(["model", "calibrated"]):
            g = g.dropna(subset=[col])
            ln = lines[model_style(closure, bool(cal))["label"]]
            assert_allclose(ln.get_ydata(), np.abs(g[col]), rtol=1e-12)
        assert len(lines) == len(fem) + hca.groupby(["model", "calibrated"]).ngroups


def test_large_deformation_draws_every_model_and_its_errors(drawing, results):
    check_large_deformation(drawing[2]["large_deformation"], results)


def test_large_deformation_check_fails_on_a_perturbed_table(results, tmp_path):
    a, b = ld_run_id("A", False, "displacement", "compressive"), ld_run_id(
        "A", False, "force", "compressive")
    broken = _swap(results, tmp_path, "large_deformation", "study.control", a, b)
    with pytest.raises(AssertionError):
        check_large_deformation(_draw_one("large_deformation", broken, tmp_path / "out"),
                                broken)
