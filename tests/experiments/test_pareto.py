"""Speed-against-error study (experiments.studies.pareto) and its figure (paper_figures.pareto)."""

import warnings

import numpy as np
import pandas as pd
import pytest
from numpy.testing import assert_allclose

from experiments.calibration.calibration import CaseModel, Reference, quasi_static_response
from experiments.scene.scene import load_scene
from experiments.studies import pareto as PA


def test_pareto_front_marks_the_non_dominated_points():
    t = [1.0, 2.0, 3.0, 0.5, 2.0, np.nan]
    e = [0.5, 0.2, 0.3, 0.9, 0.1, 0.0]
    # (0.5, .9) fastest; (1, .5) better; (2, .1) dominates (2, .2); (3, .3) dominated; nan out
    assert PA.pareto_front(t, e).tolist() == [True, False, False, True, True, False]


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
    assert not by.loc["bad", "complete"]
    assert by["front"].to_dict() == {"fast": True, "mid": True, "bad": False, "slow": True}
    b = PA.budget_table(s, (1e-4, 1e-3, 1e-2, 1.0))
    assert b["config"].tolist() == ["(none)", "fast", "mid", "slow"]
    md = PA.budget_markdown(s, (1e-4, 1e-3, 1e-2, 1.0))
    assert md.count("\n") == 5
    assert "| 1 ms | fast | 50.5 %" in md


@pytest.fixture(scope="module")
def small_scene():
    return load_scene("experiments/scenes/validation_superquadric.toml",
                      overrides={"geometry.n_u": 10, "geometry.n_v": 10,
                                 "contact.radius": PA.CONTACT_RADIUS})


@pytest.mark.parametrize("scale", [1.0, 1.1])
def test_surface_run_against_a_model_made_reference(small_scene, scale):
    cfg = PA.Configuration("A-paper", "surface", "A", calibrated=False)
    cm = CaseModel(small_scene, "A", {"heat": "steady"})
    down = np.array([0.0, 0.0, -1.0])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        d, U, _ = quasi_static_response(cm.model(), (0.01, 0.02), down)
        ref = Reference("self", np.array([0.01, 0.02]), scale * d, scale * U, down)
        r = PA._surface_run(cfg, small_scene, ref, np.asarray(cm.mesh.points), None, 1, 5.0)
    assert r["status"] == "ok"
    assert r["equilibrium"]
    rel = np.sqrt(np.mean(np.sum(U**2, axis=1))) / abs(d[-1])  # rms |u| / |u_contact|
    assert_allclose(r["field_rms"], (1.0 - 1.0 / scale) * rel, atol=1e-5)
    assert_allclose(r["contact"], 1.0 / scale - 1.0, atol=1e-5)
    assert r["time_update"] > 0
    assert r["time_step"] > 0
    assert r["n_nodes"] == 102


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
    assert PA.report_section(tmp_path) == ""
    (tmp_path / "pareto").mkdir()
    PA.summarise(_rows()).to_csv(tmp_path / "pareto" / "summary.csv", index=False)
    text = PA.report_section(tmp_path)
    assert text.startswith("## Speed against error")
    assert "| 10 ms | mid | 20.5 %" in text
    assert "| slow | 500 ms |" in text
