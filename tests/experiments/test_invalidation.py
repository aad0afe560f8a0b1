"""The invalidation study (experiments.studies.pareto.invalidation, .changes): the changes, the
"accurate" rule, and that every model reaches the right post-change answer; on the quick
sweep (the 102-node net, P1 references, uncalibrated models)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from numpy.testing import assert_allclose

from experiments.calibration.case_model import CaseModel
from experiments.calibration.staircase import quasi_static_response
from experiments.catalogue import SHIPPED_SWEEPS
from experiments.run.build import build_contact, build_mesh, build_supports
from experiments.run.references import fem_problem, solve
from experiments.scene.scene import load_scene
from experiments.studies.pareto import changes as CH
from experiments.studies.pareto import invalidation as IV
from experiments.sweep.sweep import load_sweep


def test_settle_index():
    assert IV.settle_index([0.5, 0.05, 0.2, 0.01, 0.0], 0.1) == 3
    assert IV.settle_index([0.05, 0.01], 0.1) == 0
    assert IV.settle_index([0.05, 0.5], 0.1) == 2  # never settles: past the end
    assert IV.settle_index([0.05, np.nan], 0.1) == 2


def _scene(change, model="surface", **over):
    """The quick sweep's scene of ``change`` with an uncalibrated A model (or ``model``)."""
    sw = load_sweep(SHIPPED_SWEEPS / "pareto_invalidation.toml", quick=True)
    base = next(s for s in sw.scenes if s["study.change"] == change)
    given = {**base.given, "study.model": model, "model.calibration": "",
             "model.closure": "A", **over}
    return load_scene(given)


def test_the_study_is_data():
    sw = load_sweep(SHIPPED_SWEEPS / "pareto_invalidation.toml")
    configs = list(dict.fromkeys(s["study.config"] for s in sw.scenes))
    assert len(configs) == 11
    assert len(sw.scenes) == 33
    assert {s["study.change"] for s in sw.scenes} == set(CH.CHANGES)
    s = sw.scenes[0]
    assert (s["study.reference.order"], s["study.reference.grading"], s["load.peak"]) == (
        2, 2.0, 0.05)


def test_post_scene_and_rescaled_calibration():
    sc = _scene("stiffness")
    after = CH.post_scene(sc)
    assert (after["material.E"], after["material.nu"]) == (7500.0, 0.4)
    p = CaseModel(sc).params.with_values(K_c=1000.0, young=800.0, spring_stiffness=2.0)
    q = CH.rescaled_calibration(p, sc, after)
    k = (7500.0 / (1 - 0.4 ** 2)) / (5000.0 / (1 - 0.45 ** 2))  # punch stiffness ratio
    assert_allclose([q.young, q.K_c, q.spring_stiffness], [1200.0, 1000.0 * k, 2.0 * k],
                    rtol=1e-14)
    moved = CH.post_scene(_scene("contact"))
    mesh = build_mesh(moved)
    assert build_contact(moved, mesh) == mesh.nearest_node(np.array([0.025, 0.0, 0.04]))


def test_the_cut_removes_prisms_and_keeps_the_nodes():
    """The cut net and the cut solid keep every node they do not remove at its place (ids
    mapped), remove 3 tets per face per prism layer, keep the patch, and soften the body."""
    sc = _scene("cut", "fem_linear_prefactored")
    mesh = build_mesh(sc)
    c = build_contact(sc, mesh)
    p0 = fem_problem(sc, mesh, c)
    removed = CH.cut_faces(sc, mesh, np.asarray(mesh.faces)[p0.patch.faces])
    net, sup, c2, kept = CH.cut_net(mesh, build_supports(sc, mesh), c, removed)
    assert_allclose(np.asarray(net.points), np.asarray(mesh.points)[kept], rtol=0, atol=0)
    assert net.n_faces == mesh.n_faces - removed.sum()
    assert_allclose(net.points[c2], mesh.points[c], rtol=0, atol=0)
    p1, ids = CH.cut_problem(p0, mesh, removed, 1)
    layers = sc["references.n_layers"] - 1  # prism layers (the quick caps: 1)
    assert p1.solid.n_tets == p0.solid.n_tets - 3 * removed.sum() * min(1, layers)
    on = ids >= 0
    assert_allclose(np.asarray(p1.surface.points)[ids[on]], np.asarray(mesh.points)[on],
                    rtol=0, atol=0)
    assert_allclose(p1.patch.area, p0.patch.area, rtol=1e-14)
    assert p1.patch.node == ids[p0.patch.node]
    r0, r1 = solve(p0, "linear", cache=False), solve(p1, "linear", cache=False)
    assert abs(r1.displacement[-1]) > abs(r0.displacement[-1])  # less material: softer


@pytest.mark.parametrize("change", CH.CHANGES)
def test_fem_models_adapt_to_the_post_change_linear_answer(change):
    """After the change, condensed and prefactored linear FEM give the linear solve of the
    post-change problem to round-off (so nothing stale is left), after rebuilding."""
    for model in ("condensed_linear", "fem_linear_prefactored"):
        sc = _scene(change, model)
        st = IV.Setting(sc)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            r = IV.adapt_fem(st)
        if change == "cut":
            p0 = fem_problem(sc, st.mesh, st.contact)
            p1, _ = CH.cut_problem(p0, st.mesh, st.removed, sc["study.change_cut_layers"])
        else:
            after = st.after
            m1 = build_mesh(after)
            p1 = fem_problem(after, m1, build_contact(after, m1))
        lin = solve(p1, "linear", cache=False).surface_displacement[-1][st.fem_ids[st.nodes]]
        assert np.abs(r["U_post"] - lin).max() <= 1e-10 * np.abs(lin).max()
        assert r["t_rebuild"] > 0
        assert r["e_stale"] > r["e_post"]


@pytest.mark.parametrize("change", ["stiffness", "cut"])
def test_a_surface_model_stepped_after_the_change_reaches_the_fresh_equilibrium(change):
    """The surface model carried across the change (state kept, heat solve reused) settles
    on the equilibrium a fresh model of the post-change problem reaches from rest."""
    sc = _scene(change)
    st = IV.Setting(sc)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = IV.adapt_surface(st)
        assert r["status"] == "ok"
        cm = CaseModel(st.after if change == "stiffness" else sc)
        if change == "cut":
            net, sup, c, _ = CH.cut_net(cm.mesh, cm.supports, cm.contact, st.removed)
            cm.mesh, cm.supports, cm.contact = net, sup, c
        m = cm.model()
        _, U, tr = quasi_static_response(m, (sc["load.peak"],), np.array([0.0, 0.0, -1.0]),
                                         sc["study.hold"])
    assert tr.equilibrium
    U = U[st.net_index[st.nodes]]
    scale = np.abs(U).max()
    assert np.abs(r["U_post"] - U).max() <= 1e-4 * scale
    assert r["n_steps"] > 1
    assert r["dist"][0] > 0


def _summary_rows():
    import pandas as pd

    rows = []
    for cfg, model, times in (("A-cal", "surface", (0.02, 0.0, 0.01)),
                              ("condensed-P2", "condensed_linear", (5.0, 6.0, 1.5))):
        for ch, t in zip(CH.CHANGES, times, strict=True):
            rows.append({"config": cfg, "model": model, "change": ch, "status": "ok",
                         "e_post": 0.2 if model == "surface" else 0.004,
                         "e_stale": 0.21 if model == "surface" else 0.06,
                         "time_first_accurate": t,
                         "time_within": np.nan if model == "surface" else t})
    rows.append({"config": "T-cal", "model": "surface", "change": "cut", "status": "unstable",
                 "e_post": np.nan, "time_first_accurate": np.nan, "time_within": np.nan})
    return pd.DataFrame(rows)


def test_invalidation_summary_report_and_figure(tmp_path):
    """The summary pivots per model and change (a run that is not ok leaves a gap), the
    report states it, the figure reads the summary file only."""
    from experiments.studies.pareto import invalidation_study as IS
    from paper_figures import invalidation as fig
    from paper_figures.io import MissingResults

    s = IS.summary(_summary_rows()).set_index("config")
    assert s.loc["condensed-P2", "time.cut"] == 6.0
    assert s.loc["A-cal", "time.cut"] == 0.0
    assert np.isnan(s.loc["T-cal", "time.cut"])
    d = tmp_path / "pareto_invalidation"
    d.mkdir()
    assert IS.report_section(d) == ""
    s.reset_index().to_csv(d / "invalidation_summary.csv", index=False)
    text = IS.report_section(d)
    assert ("| condensed-P2 | 5 s (0.4 %) | 6 s (0.4 %) | 1.5 s (0.4 %) | 6.0 % | 6.0 % | "
            "6.0 % | 5 s |") in text
    assert "| A-cal | 20 ms (20.0 %) | 0 (20.0 %) | 10 ms (20.0 %) | 21.0 % |" in text
    assert s.loc["A-cal", "stale.stiffness"] == 0.21
    files = fig.draw(tmp_path, tmp_path / "out")
    assert {p.suffix for p in files} >= {".png", ".pdf"}
    with pytest.raises(MissingResults, match="invalidation_summary.csv"):
        fig.draw(tmp_path / "nothing", tmp_path / "out")


def test_best_at_shows_stale_answers_until_the_first_accurate_update(tmp_path):
    """Before its first accurate update a model counts with its stale error: at 10 ms the
    surface model's fresh 20 % loses to condensed-P2's stale 6 %; at 10 s (after 5-6 s)
    condensed-P2's updated 0.4 % wins; the report states both."""
    from experiments.studies.pareto import invalidation_study as IS

    b = IS.best_at(_summary_rows(), (1e-2, 10.0)).set_index(["change", "window_s"])
    r = b.loc[("stiffness", 1e-2)]
    assert (r["config"], r["error"], r["updated"]) == ("condensed-P2", 0.06, False)
    assert (r["surface_config"], r["surface_error"]) == ("A-cal", 0.21)  # 20 ms: not yet
    assert b.loc[("cut", 1e-2), "surface_error"] == 0.2  # its cut update was at 0 s
    r = b.loc[("stiffness", 10.0)]
    assert (r["config"], r["error"], bool(r["updated"])) == ("condensed-P2", 0.004, True)
    d = tmp_path / "pareto_invalidation"
    d.mkdir()
    IS.summary(_summary_rows()).to_csv(d / "invalidation_summary.csv", index=False)
    b.reset_index().to_csv(d / "invalidation_best.csv", index=False)
    text = IS.report_section(d)
    assert "| stiffness | condensed-P2* 6.0 %; surface: A-cal 21.0 % | condensed-P2 0.4 %" \
        in text
