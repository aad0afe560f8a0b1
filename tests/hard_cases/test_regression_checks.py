"""Regression checks that cannot be fooled (issue 15): a golden tolerance of NaN, inf or a
negative number is refused (it let a change from 3.92 to 99 pass), a case list without cases
fails (it said "0 case(s) PASSED"), a reference file of no listed case fails (a case removed
from cases.toml left its CSV unchecked).
"""

from __future__ import annotations

import shutil
from pathlib import Path

import pandas as pd
import pytest

from experiments.cli import main
from experiments.studies.golden import GOLDEN_DIR
from tests.conftest import golden_copy
from tests.hard_cases.helpers import one_line_error

CASE = "A_fig5_ramp_grid"  # a fast case (grid net, no FEM)


def _golden_copy(tmp_path: Path) -> Path:
    return golden_copy(tmp_path, CASE)


@pytest.mark.parametrize("tol", ["nan", "inf", "-1e-06"])
@pytest.mark.parametrize("column", ["atol", "rtol"])
def test_golden_tolerance_that_is_nan_inf_or_negative_exits_two(tol, column, tmp_path,
                                                                capsys):
    d = _golden_copy(tmp_path)
    path = d / f"{CASE}.csv"
    ref = pd.read_csv(path, dtype=str, keep_default_na=False)
    i = ref.index[ref["quantity"] == "metric.hca.peak_force"][0]
    ref.loc[i, "value"] = "99"  # a change that must not pass
    ref.loc[i, column] = tol
    ref.to_csv(path, index=False)
    assert main(["check", "--golden", str(d)]) == 2
    line = one_line_error(capsys)
    assert str(path) in line, line
    assert "metric.hca.peak_force" in line, line
    assert column in line, line
    assert "finite number >= 0" in line


def test_golden_case_list_without_cases_fails(tmp_path, capsys):
    d = tmp_path / "golden"
    d.mkdir()
    for text in ("", "# no case yet\n", "case = []\n"):
        (d / "cases.toml").write_text(text)
        assert main(["check", "--golden", str(d)]) == 1
        out = capsys.readouterr().out
        assert "lists no case" in out
        assert "FAILED" in out
        assert "PASSED" not in out


def test_orphan_golden_file_fails(tmp_path, capsys):
    d = _golden_copy(tmp_path)
    shutil.copy(GOLDEN_DIR / "L_explicit_grid.csv", d / "L_explicit_grid.csv")  # case removed
    assert main(["check", "--golden", str(d)]) == 1
    out = capsys.readouterr().out
    assert "L_explicit_grid.csv belongs to no case" in out
    assert "FAILED" in out
    (d / "L_explicit_grid.csv").unlink()
    assert main(["check", "--golden", str(d)]) == 0
