"""Speed-against-error study (experiments.studies.pareto) and its figure (paper_figures.pareto).
Every path is absolute (no dependence on the cwd)."""

import warnings

import numpy as np
import pandas as pd
import pytest
from numpy.testing import assert_allclose

from experiments.calibration.case_model import CaseModel
from experiments.calibration.staircase import quasi_static_response
from experiments.calibration.target import Reference
from experiments.catalogue import SHIPPED_SCENES, SHIPPED_SWEEPS
from experiments.scene.scene import load_scene
from experiments.studies.pareto import fem as FM
from experiments.studies.pareto import measure as PM
from experiments.studies.pareto import study as PS
from experiments.studies.pareto import surface as SU
from experiments.studies.pareto import tables as PA
from experiments.sweep.sweep import load_sweep

CONTACT_RADIUS = 0.0095


def test_pareto_front_marks_the_non_dominated_points():
    t = [1.0, 2.0, 3.0, 0.5, 2.0, np.nan]
    e = [0.5, 0.2, 0.3, 0.9, 0.1, 0.0]
    # (0.5, .9) fastest; (1, .5) better; (2, .1) dominates (2, .2); (3, .3) dominated; nan out
    assert PA.pareto_front(t, e).tolist() == [True, False, False, True, True, False]
    # the same answer to round-off (condensed vs prefactored linear FEM): the slower is out
    assert PA.pareto_front([1e-6, 0.1], [0.0126, 0.0126 * (1 - 1e-14)]).tolist() == [
        True, False]


def _rows():
    rows = []
    for cfg, tu, ts, err in (("fast", 5e-4, 1e-5, 0.5), ("mid", 5e-3, 1e-4, 0.2),
                             ("slow", 0.5, 0.05, 0.05), ("bad", 0.05, 1e-3, 0.9)):
        for sc in ("a", "b"):
            rows.append({"config": cfg, "kind": "surface", "closure": "A", "calibrated": True,
                         "level": 0, "heat": "steady", "scene": sc, "status": "ok",
                         "time_update": tu, "time_step": ts, "time_curve": 4 * tu,
                         "error": err + (0.01 if sc == "b" else 0.0), "contact_abs": 0.0,
                         "curve_rms": 0.0})
    rows[-1]["status"] = "failed"  # "bad" is incomplete: never chosen
    return pd.DataFrame(rows)


def test_summary_and_budget_table():
    s = PA.summarise(_rows())
    by = s.set_index("config")
    assert_allclose(by.loc["mid", "error"], 0.205)
    assert_allclose(by.loc["mid", "error.b"], 0.21)
    assert not by.loc["bad", "complete"]
    assert by["front"].to_dict() == {"fast": True, "mid": True, "bad": False, "slow": True}
    b = PA.budget_table(s, (1e-4, 1e-3, 1e-2, 1.0))
    assert b["config"].tolist() == ["(none)", "fast", "mid", "slow"]
    md = PA.budget_markdown(s, (1e-4, 1e-3, 1e-2, 1.0))
    assert md.count("\n") == 5
    assert "| 1 ms | fast | 50.5 %" in md
    assert PA.BUDGETS == (1e-5, 1e-4, 1e-3, 1e-2, 1e-1, 1.0)


def test_case_budgets_and_the_small_strain_mean():
    """Each case has its own budget winner; the summary's mean error is over the force
    (small-strain) cases only, the indentation case is its own column."""
    rows = _rows()
    ind = rows[rows["scene"] == "a"].assign(scene="indent", control="displacement")
    ind.loc[ind["config"] == "slow", "error"] = 0.9  # slow is bad at the indentation
    rows = pd.concat([rows.assign(control="force"), ind], ignore_index=True)
    s = PA.summarise(rows).set_index("config")
    assert_allclose(s.loc["slow", "error"], 0.055)  # (0.05 + 0.06) / 2: not the indentation
    assert_allclose(s.loc["slow", "error.indent"], 0.9)
    b = PA.case_budgets(rows, (1e-3, 1.0)).set_index(["scene", "budget_s"])
    assert b.loc[("a", 1.0), "config"] == "slow"
    assert b.loc[("indent", 1.0), "config"] == "mid"
    assert b.loc[("indent", 1e-3), "config"] == "fast"
    assert b.loc[("indent", 1e-3), "config_step"] == "mid"  # mid's step (1e-4 s) fits


def test_the_study_is_data():
    """pareto.toml holds the configurations x cases of docs/SPEED_VS_ERROR.md, measured
    against the P2 reference of the convergence study (SVK; neo-Hookean for the
    indentation)."""
    sw = load_sweep(SHIPPED_SWEEPS / "pareto.toml")
    configs = list(dict.fromkeys(s["study.config"] for s in sw.scenes))
    assert len(configs) == 21
    assert configs[:2] == ["A-paper", "A-cal"]
    assert {"condensed-P1", "condensed-P2", "corotational-P1", "corotational-P2",
            "fem-linear-prefactored-P2"} <= set(configs)
    assert len(sw.scenes) == 21 * 3
    assert {s["study.kind"] for s in sw.scenes} == {"pareto"}
    by = {(s["study.config"], s["study.case"]): s for s in sw.scenes}
    s = by[("A-cal-relax5", "compressive_large")]
    assert (s["model.heat"], s["model.relaxation_sweeps"], s["geometry.level"]) == (
        "relaxation", 5, 0)
    assert (s["load.direction"], s["load.peak"], s["model.calibration"]) == (
        "compressive", 0.2, "pareto-A")
    assert by[("A-cal-L1", "compressive_small")]["geometry.level"] == 1
    assert {sc["references.svk_steps"] for sc in sw.scenes} == {4}
    c = by[("condensed-P2", "indentation_6mm")]
    assert (c["study.model"], c["references.order"], c["load.control"], c["load.peak"]) == (
        "condensed_linear", 2, "displacement", 0.006)
    assert c["study.reference.model"] == "neo_hookean"
    ref = PM.reference_scene(by[("fem-svk-P1", "compressive_small")])
    from reference_fem import REFERENCE

    assert (ref["references.level"], ref["references.n_layers"], ref["references.order"],
            ref["references.grading"], ref["geometry.level"]) == (
        0, REFERENCE["n_layers"], REFERENCE["order"], REFERENCE["grading"], 0)
    assert by[("fem-svk-P1", "compressive_small")]["study.reference.model"] == "svk"
    assert ref["study.kind"] == "scene"
    quick = load_sweep(SHIPPED_SWEEPS / "pareto.toml", quick=True)
    assert len(quick.scenes) == 6 * 2
    cal = load_sweep(SHIPPED_SWEEPS / "pareto_calibration.toml")
    assert sorted(s["study.record"] for s in cal.scenes) == ["pareto-A", "pareto-M", "pareto-T"]
    assert {c["name"] for c in cal.scenes[0]["study.held_out"]} == {
        "other_direction", "other_magnitude", "other_contact", "other_shape"}


@pytest.fixture(scope="module")
def small_scene():
    return load_scene(SHIPPED_SCENES / "validation_superquadric.toml",
                      overrides={"geometry.n_u": 10, "geometry.n_v": 10,
                                 "contact.radius": CONTACT_RADIUS, "study.kind": "pareto",
                                 "study.repeats": 1})


def _ident(mesh, U):
    return np.asarray(U)


@pytest.mark.parametrize("scale", [1.0, 1.1])
def test_surface_run_against_a_model_made_reference(small_scene, scale):
    cm = CaseModel(small_scene, "A")
    down = np.array([0.0, 0.0, -1.0])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        d, U, _ = quasi_static_response(cm.model(), (0.01, 0.02), down)
        ref = Reference("self", np.array([0.01, 0.02]), scale * d, scale * U, down)
        r = SU.surface_run(small_scene, ref.forces, down, "force", _ident)
    e = PM.run_errors("force", r["response"], r["U"], ref)
    assert r["status"] == "ok"
    assert r["equilibrium"]
    rel = np.sqrt(np.mean(np.sum(U**2, axis=1))) / abs(d[-1])  # rms |u| / |u_contact|
    assert_allclose(e["field_rms"], (1.0 - 1.0 / scale) * rel, atol=1e-5)
    assert_allclose(e["contact"], 1.0 / scale - 1.0, atol=1e-5)
    assert r["time_update"] > 0
    assert r["time_step"] > 0
    assert r["time_precompute"] > 0
    assert r["memory_bytes"] > 0
    assert r["n_nodes"] == 102


@pytest.mark.parametrize("scale", [1.0, 1.25])
def test_displacement_controlled_surface_run(small_scene, scale):
    """Under displacement control the staircase prescribes the contact and reads the force;
    against a reference made of the model's own answer, with its forces scaled, the contact
    error is the relative force error 1/scale - 1 and the field error is 0."""
    sc = load_scene({**small_scene.given, "load.control": "displacement"})
    down = np.array([0.0, 0.0, -1.0])
    levels = np.array([5e-4, 1e-3])
    r = SU.surface_run(sc, levels, down, "displacement", _ident)
    assert r["status"] == "ok", r["message"]
    f = r["response"]
    assert 0 < f[0] < f[1]  # the reaction grows with the indentation
    ref = Reference("self", scale * f, levels, r["U"], down)
    e = PM.run_errors("displacement", f, r["U"], ref)
    assert_allclose(e["contact"], 1.0 / scale - 1.0, atol=1e-12)
    assert_allclose(e["curve_rms"], abs(1.0 / scale - 1.0) * np.sqrt(np.mean(f**2)) / f[-1],
                    atol=1e-12)
    assert e["field_rms"] == 0.0
    c = CaseModel(sc).model().contact
    assert_allclose(r["U"][c] @ down, levels[-1], rtol=1e-9)  # the contact is prescribed


def test_fem_configurations_agree_on_the_linear_answer(small_scene):
    """condensed_linear and fem_linear_prefactored give the linear FEM answer (the same
    field to round-off) and record their precompute and memory; co-rotational FEM is
    close to it at this load, with its implicit step timed."""
    sc = load_scene({**small_scene.given, "references.order": 1, "references.n_layers": 2,
                     "load.peak": 0.05})
    levels = np.array([0.025, 0.05])
    out = {}
    for kind in ("fem_linear", "fem_linear_prefactored", "condensed_linear",
                 "fem_corotational"):
        s = load_scene({**sc.given, "study.model": kind})
        out[kind] = FM.fem_run(s, levels, _ident)
    U = out["fem_linear"]["U"]
    for kind in ("fem_linear_prefactored", "condensed_linear"):
        assert np.abs(out[kind]["U"] - U).max() <= 1e-10 * np.abs(U).max()
        assert_allclose(out[kind]["response"], out["fem_linear"]["response"], rtol=1e-10)
        assert out[kind]["time_precompute"] > 0
        assert out[kind]["memory_bytes"] > 0
        assert out[kind]["time_update"] < out[kind]["time_precompute"]
    cr = out["fem_corotational"]
    assert 0 < np.abs(cr["U"] - U).max() < 0.05 * np.abs(U).max()
    assert cr["time_step"] > 0
    assert cr["factorisations"] >= 1
    assert np.all(np.isfinite(cr["response"]))  # the staircase curve (study.fem_curve)


@pytest.mark.parametrize(("control", "components"), [("force", "full"),
                                                     ("displacement", "full"),
                                                     ("displacement", "direction")])
def test_fused_condensed_update_equals_the_general_update(small_scene, control, components):
    """The fused operator U = H v, force R v (Condensed.fuse) gives the general update's
    field and contact force to round-off, for a load of another magnitude and direction
    with the same distribution (force: a uniform traction; punch: full or axial)."""
    import dataclasses

    from experiments.run.build import build_contact, build_mesh
    from experiments.run.references import fem_problem
    from experiments.studies.pareto.fem_models import Condensed
    from reference_fem import DisplacementLoad, ForceLoad

    sc = load_scene({**small_scene.given, "references.order": 1, "references.n_layers": 2,
                     "load.control": control,
                     "load.peak": 0.05 if control == "force" else 0.002})
    mesh = build_mesh(sc)
    problem = fem_problem(sc, mesh, build_contact(sc, mesh))
    if components == "direction":
        problem = dataclasses.replace(
            problem, load=DisplacementLoad(problem.load.displacement, components="direction"))
    m = Condensed()
    m.setup(problem)
    m.fuse(problem)
    v = 1.7 * np.asarray(problem.load.force if control == "force"
                         else problem.load.displacement)
    if components == "direction":
        other = dataclasses.replace(problem, load=DisplacementLoad(tuple(v), "direction"))
    else:
        other = dataclasses.replace(problem, load=(ForceLoad(tuple(v)) if control == "force"
                                                   else DisplacementLoad(tuple(v))))
    U = m.update(other)
    f = m.force
    U_fused = m.fused_update(v)
    assert np.abs(U_fused - U).max() <= 1e-12 * np.abs(U).max()
    assert np.abs(m.force - f).max() <= 1e-12 * np.abs(f).max()
    assert m.memory_bytes == m.H.nbytes + m.R.nbytes


def test_finishing_step_builds_the_tables_from_stored_runs(tmp_path):
    """Stored rows of two configurations x two cases -> pareto.csv in sweep order, the
    summary, front and budgets; a missing run leaves its configuration incomplete."""
    from experiments.run.context import RunContext
    from experiments.sweep.store import ResultStore
    from experiments.sweep.sweep import Sweep

    scenes = []
    for cfg, model in (("A-paper", "surface"), ("fem-linear-L0", "fem_linear")):
        for case, peak in (("small", 0.05), ("large", 0.2)):
            scenes.append(load_scene(SHIPPED_SCENES / "validation_superquadric.toml",
                                     overrides={"study.kind": "pareto", "study.config": cfg,
                                                "study.model": model, "study.case": case,
                                                "load.peak": peak}))
    sweep = Sweep("pareto", tuple(scenes))
    store = ResultStore(tmp_path)
    store.create()
    for i, sc in enumerate(scenes[:-1]):  # the last run is not stored
        row = {"status": "ok", "message": "", "metric.pareto.field_rms": 0.1 * (i + 1),
               "metric.pareto.contact": -0.01, "metric.pareto.curve_rms": 0.0,
               "metric.pareto.field_max": 0.2, "metric.pareto.n_steps": 10,
               "time.update": 1e-3 * (i + 1), "time.step": 1e-4, "time.curve": 1e-2}
        store.write_record(sc.run_id, row, None)
    out = PS.finish(sweep, store, RunContext())
    assert out["tables"] == ["budgets.csv", "front.csv", "pareto.csv", "summary.csv"]
    rows = pd.read_csv(tmp_path / "pareto.csv")
    assert rows["config"].tolist() == ["A-paper", "A-paper", "fem-linear-L0", "fem-linear-L0"]
    assert rows["scene"].tolist() == ["small", "large", "small", "large"]
    assert rows["status"].tolist() == ["ok", "ok", "ok", "missing"]
    assert_allclose(rows["error"], [0.1, 0.2, 0.3, np.nan])
    assert_allclose(rows["contact_abs"][:3], 0.01)
    assert rows["kind"].tolist() == ["surface", "surface", "fem", "fem"]
    assert rows["fem"].fillna("").tolist() == ["", "", "linear", "linear"]
    assert rows["control"].tolist() == ["force"] * 4
    summary = pd.read_csv(tmp_path / "summary.csv").set_index("config")
    assert_allclose(summary.loc["A-paper", "error"], 0.15)
    assert bool(summary.loc["A-paper", "complete"])
    assert not bool(summary.loc["fem-linear-L0", "complete"])


def test_figure_reads_results_only(tmp_path):
    s = PA.summarise(_rows()).assign(fem="", n_layers=3)
    (tmp_path / "pareto").mkdir()
    s.to_csv(tmp_path / "pareto" / "summary.csv", index=False)
    from paper_figures import pareto as fig

    files = fig.draw(tmp_path, tmp_path / "out")
    assert {p.suffix for p in files} >= {".png", ".pdf"}
    assert all(p.stat().st_size > 0 for p in files)


def test_figure_reports_missing_results(tmp_path):
    from paper_figures import pareto as fig
    from paper_figures.io import MissingResults

    with pytest.raises(MissingResults, match="summary.csv"):
        fig.draw(tmp_path, tmp_path / "out")


def test_report_section_from_summary_file(tmp_path):
    assert PA.report_section(tmp_path / "pareto") == ""
    (tmp_path / "pareto").mkdir()
    PA.summarise(_rows()).to_csv(tmp_path / "pareto" / "summary.csv", index=False)
    text = PA.report_section(tmp_path / "pareto")
    assert text.startswith("## Speed against error")
    assert "| 10 ms | mid | 20.5 %" in text
    assert "| slow | - | - | 500 ms |" in text


def test_surface_wins_names_the_budgets_a_surface_model_takes():
    rows = _rows()
    rows.loc[rows["config"] == "slow", "kind"] = "fem"
    s = PA.summarise(rows)
    text = PA.surface_wins(s)
    assert "mid within 10 ms per update (mean)" in text
    assert "fast within 1 ms per update (mean)" in text
    assert "slow" not in text
    assert "within 1 s per update" not in text  # the FEM configuration "slow" wins it
    b = PA.case_budgets(rows, (1e-3,))
    assert "fast within 1 ms per update (a)" in PA.surface_wins(s, b)
    none = PA.surface_wins(s.assign(kind="fem"))
    assert none.startswith("A surface model (heat analogy or mass-spring) is the most "
                           "accurate within none")
