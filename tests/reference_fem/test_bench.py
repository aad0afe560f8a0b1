"""The FEM benchmark runs and returns its documented columns (timings are not checked)."""

from __future__ import annotations

import numpy as np
import pytest

from reference_fem.bench import run_fem_bench


@pytest.mark.slow
def test_quick_bench_table():
    df = run_fem_bench(quick=True)
    for col in ("model", "order", "n_tets", "n_dofs", "seconds_linear_solve",
                "seconds_newton_iteration"):
        assert col in df.columns
    assert sorted(df["order"]) == [1, 2]
    assert (df["n_tets"] == 3200).all()
    assert np.all(df["seconds_newton_iteration"] > 0)
    assert df["seconds_svk_20_steps"].isna().all()
