"""Golden regression check: passes unchanged, fails on a perturbed model, a missing
reference file, column or quantity."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

from experiments.studies.golden import GOLDEN_DIR, check_golden, load_cases, update_golden
from tests.conftest import golden_copy

CASE = "A_fig5_ramp_grid"  # a fast case (grid net, no FEM)


@pytest.fixture
def gdir(tmp_path) -> Path:
    """A copy of results/golden with one case, its scene path made absolute."""
    return golden_copy(tmp_path, CASE)


def test_every_case_has_a_reference_file_with_tolerances():
    cases = load_cases(GOLDEN_DIR)
    assert len(cases) >= 8
    for c in cases:
        ref = pd.read_csv(GOLDEN_DIR / f"{c.name}.csv")
        assert list(ref.columns) == ["quantity", "value", "atol", "rtol"]
        assert (ref["atol"] >= 0).all()
        assert (ref["rtol"] >= 0).all()
        assert (ref.loc[ref["quantity"] == "status", "value"] == "ok").all()


def covered(cases) -> dict[str, set]:
    """What the cases exercise, from their resolved scenes: closures (and "S" for saturation),
    the heat solve each model really uses, surface nets, anisotropy forms, FEM references."""
    from experiments.run.build import build_options
    from experiments.scene.scene import load_scene

    out = {"closure": set(), "heat": set(), "mesh": set(), "anisotropy": set(), "fem": set()}
    for c in cases:
        sc = load_scene(c.scene, quick=True, overrides=c.overrides, name=c.name)
        out["closure"].add(sc["model.closure"])
        if sc["model.saturation"]:
            out["closure"].add("S")
        out["heat"].add(build_options(sc).heat_kind)
        out["mesh"].add(sc["geometry.mesh"])
        out["anisotropy"].add(sc["model.anisotropy"])
        out["fem"].update(sc["references.models"])
    return out


#: what results/golden/cases.toml says its cases cover
CLAIMED = {"closure": {"L", "A", "T", "E", "W", "S"},
           "heat": {"steady", "implicit", "explicit", "relaxation"},
           "mesh": {"grid", "triangle"}, "anisotropy": {"conservative", "literal"},
           "fem": {"linear", "svk"}}


def test_golden_cases_cover_closures_heat_solves_nets_and_fem():
    cases = load_cases(GOLDEN_DIR)
    cov = covered(cases)
    for kind, claimed in CLAIMED.items():
        assert claimed <= cov[kind], (kind, claimed - cov[kind])
    # and each FEM reference is really compared in a golden file
    fem = [pd.read_csv(GOLDEN_DIR / f"{c.name}.csv")["quantity"] for c in cases]
    assert any(q.str.startswith("metric.fem_svk").any() for q in fem)
    assert any(q.str.startswith("metric.fem_linear").any() for q in fem)


def test_coverage_check_sees_a_case_go_missing():
    cases = load_cases(GOLDEN_DIR)
    without = [c for c in cases if c.name != "W_relaxation_triangle"]
    cov = covered(without)
    assert "W" not in cov["closure"]
    assert "relaxation" not in cov["heat"]


def test_check_passes_on_the_unchanged_model(gdir):
    rep = check_golden(gdir)
    assert rep.passed, rep.text()
    assert len(rep.deviations) >= 20


def test_check_fails_on_a_perturbed_model(gdir, monkeypatch):
    import heatsim.model.model

    orig = heatsim.model.model.punch_stiffness
    monkeypatch.setattr(heatsim.model.model, "punch_stiffness", lambda *a: 1.001 * orig(*a))
    rep = check_golden(gdir)
    assert not rep.passed
    worst = max(rep.deviations, key=lambda d: d.ratio)
    assert worst.ratio > 10
    assert "worst deviations" in rep.text()
    assert "FAILED" in rep.text()


def test_check_fails_on_a_missing_reference_file(gdir):
    (gdir / f"{CASE}.csv").unlink()
    rep = check_golden(gdir)
    assert not rep.passed
    assert "missing" in rep.text()


def test_check_fails_on_a_missing_column_or_quantity(gdir):
    path = gdir / f"{CASE}.csv"
    ref = pd.read_csv(path, dtype=str, keep_default_na=False)
    ref.drop(columns=["rtol"]).to_csv(path, index=False)
    rep = check_golden(gdir)
    assert not rep.passed
    assert "rtol" in rep.text()
    ref[ref["quantity"] != "metric.hca.n_steps"].to_csv(path, index=False)
    rep = check_golden(gdir)
    assert not rep.passed
    assert "metric.hca.n_steps" in rep.text()


def test_update_rewrites_values_and_keeps_tolerances(gdir):
    path = gdir / f"{CASE}.csv"
    ref = pd.read_csv(path, dtype=str, keep_default_na=False)
    i = ref.index[ref["quantity"] == "metric.hca.contact_displacement"][0]
    ref.loc[i, "value"] = "1.0"
    ref.loc[i, "rtol"] = "0.5"
    ref.to_csv(path, index=False)
    assert not check_golden(gdir).passed
    update_golden(gdir)
    new = pd.read_csv(path)
    row = new[new["quantity"] == "metric.hca.contact_displacement"].iloc[0]
    assert row["rtol"] == 0.5
    assert abs(float(row["value"]) - 1.0) > 0.1
    assert check_golden(gdir).passed
