"""The simulate bench suite's table (``heatsim bench --suite simulate``): its columns and rows.
Timings are not tested (performance is measured by the bench, never by tests)."""

import pandas as pd

from experiments.studies.bench_simulate import run_simulate_bench


def test_simulate_bench_table(tmp_path):
    df = run_simulate_bench(quick=True, out_dir=tmp_path, sizes=(400,), threads=(1,),
                            repeats=1)
    assert list(df.columns[:6]) == ["path", "heat_solve", "closure", "n_nodes", "threads",
                                    "seconds_per_step"]
    assert list(df["path"]) == ["simulate", "fused"]
    assert (df["n_nodes"] == 402).all()
    assert (df["threads"] == 1).all()
    assert (df["seconds_per_step"] > 0).all()
    assert df["n_steps"].nunique() == 1
    sim = df[df["path"] == "simulate"].iloc[0]
    assert sim["status"] == "ok"
    assert sim["kernel_calls"] < sim["n_steps"]  # batched
    written = pd.read_csv(tmp_path / "simulate.csv")
    assert list(written["path"]) == ["simulate", "fused"]
