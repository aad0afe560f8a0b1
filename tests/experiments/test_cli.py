"""The heatsim command: --help, exit statuses 0 / 1 / 2, nothing written on bad input."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from experiments.cli import SHIPPED_SCENES, main
from tests.conftest import golden_copy

SCENE = str(SHIPPED_SCENES / "validation_superquadric.toml")


@pytest.mark.parametrize("cmd", [[], ["run"], ["sweep"], ["check"], ["figures"], ["bench"],
                                 ["calibrate"], ["reproduce"]])
def test_help_exits_zero(cmd, capsys):
    assert main([*cmd, "--help"]) == 0
    assert "usage: heatsim" in capsys.readouterr().out


def test_usage_error_exits_two(capsys):
    assert main(["frobnicate"]) == 2
    assert main(["run"]) == 2


def _one_line_error(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith("heatsim: error: ")
    return err[0]


def test_run_validation_superquadric_quick(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["run", SCENE, "--quick", "--out", str(out), "--no-progress"]) == 0
    runs = pd.read_csv(out / "runs.csv")
    assert len(runs) == 1
    assert runs["status"].iloc[0] == "ok"
    rid = runs["run_id"].iloc[0]
    for key in ("model.damping", "geometry.mesh", "references.models", "material.E"):
        assert key in runs.columns
    for m in ("metric.fem_linear.disp_rms", "metric.fem_svk.disp_rms",
              "metric.fem_linear.curve_l2", "metric.fem_svk.stiffness_ratio",
              "metric.hca.nonlinearity", "time.setup", "time.solve", "time.per_step"):
        assert np.isfinite(runs[m].iloc[0]), m
    curves = pd.read_csv(out / "curves.csv")
    assert set(curves["model"]) == {"hca", "mass_spring", "fem_linear", "fem_svk"}
    assert (curves["run_id"] == rid).all()
    meta = json.loads((out / "metadata.json").read_text())
    assert set(meta) >= {"git", "versions", "command", "date", "sweep_hash"}
    f = np.load(out / "fields" / f"{rid}.npz")
    n = f["rest_points"].shape[0]
    assert f["points"].shape == (n, 3)
    assert f["temperature"].shape == (n,)
    assert f["conductivity"].shape == (n,)
    assert f["faces"].shape[1] == 3
    assert f["fem_linear_displacement"].shape == (n, 3)
    assert f["fem_svk_displacement"].shape == (n, 3)
    assert f["mass_spring_displacement"].shape == (n, 3)
    assert int(f["contact"]) not in set(f["supports"].tolist())
    assert "results in" in capsys.readouterr().out


def test_bad_scene_exits_two_with_one_line_and_writes_nothing(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text(Path(SCENE).read_text().replace("damping = 1.0", "dampng = 1.0"))
    out = tmp_path / "out"
    assert main(["run", str(bad), "--out", str(out)]) == 2
    line = _one_line_error(capsys)
    assert "model.dampng" in line
    assert "did you mean 'model.damping'" in line
    assert str(bad) in line
    assert not out.exists()


def test_toml_syntax_error_exits_two_naming_the_line(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[model\nclosure = 'A'\n")
    assert main(["run", str(bad), "--out", str(tmp_path / "o")]) == 2
    assert "line 1" in _one_line_error(capsys)
    assert not (tmp_path / "o").exists()


def test_missing_file_exits_two(tmp_path, capsys):
    assert main(["sweep", str(tmp_path / "nope.toml"), "--out", str(tmp_path / "o")]) == 2
    assert "not found" in _one_line_error(capsys)


def test_bad_sweep_point_exits_two_and_writes_nothing(tmp_path, capsys):
    sw = tmp_path / "sw.toml"
    sw.write_text(f'scene = "{SCENE}"\n[grid]\n"model.mass" = [0.001, -1.0]\n')
    out = tmp_path / "out"
    assert main(["sweep", str(sw), "--out", str(out)]) == 2
    line = _one_line_error(capsys)
    assert "model.mass" in line
    assert "-1.0" in line
    assert "(0, inf)" in line
    assert not out.exists()


def test_contact_on_a_support_is_bad_input(tmp_path, capsys):
    out = tmp_path / "out"
    code = main(["run", SCENE, "--quick", "--out", str(out), "--set", "supports.kind='nodes'",
                 "--set", "supports.nodes=[3, 5]", "--set", "contact.kind='node'",
                 "--set", "contact.node=5"])
    assert code == 2
    assert "contact node 5" in _one_line_error(capsys)
    assert not out.exists()


def test_bad_workers_exits_two(tmp_path, capsys):
    sw = str(Path(SHIPPED_SCENES).parent / "sweeps" / "fig5.toml")
    assert main(["sweep", sw, "--workers", "0", "--out", str(tmp_path / "o")]) == 2
    _one_line_error(capsys)


def test_check_exit_status_zero_then_one_on_a_changed_reference(tmp_path, capsys):
    d = golden_copy(tmp_path, "A_fig5_ramp_grid")
    assert main(["check", "--golden", str(d)]) == 0
    assert "PASSED" in capsys.readouterr().out
    path = d / "A_fig5_ramp_grid.csv"
    ref = pd.read_csv(path, dtype=str, keep_default_na=False)
    i = ref.index[ref["quantity"] == "metric.hca.peak_force"][0]
    ref.loc[i, "value"] = repr(float(ref.loc[i, "value"]) * (1 + 1e-4))
    ref.to_csv(path, index=False)
    assert main(["check", "--golden", str(d)]) == 1
    out = capsys.readouterr().out
    assert "FAILED" in out
    assert "metric.hca.peak_force" in out


def test_check_unknown_case_is_bad_input(capsys):
    assert main(["check", "--case", "no_such_case"]) == 2
    assert "no_such_case" in _one_line_error(capsys)


def test_figures_without_results_exits_one_and_names_what_is_missing(tmp_path, capsys):
    pytest.importorskip("paper_figures")
    code = main(["figures", "--results", str(tmp_path / "none"), "--out", str(tmp_path / "f")])
    assert code == 1
    assert "missing" in capsys.readouterr().err
