"""Sweeps: grid expansion, resume after interruption, failed runs, serial == pool == dask.

The run function here is a test double (``fake_run``); the real one is tested in
experiments/test_runner.py.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from experiments.errors import SceneError
from experiments.run.runner import RunResult
from experiments.sweep.driver import run_sweep, summary_table
from experiments.sweep.sweep import expand_axis, expand_grid, load_sweep

BASE = """
name = "base"
[model]
damping = 5.0
conductivity = 0.4
"""


def fake_run(scene) -> RunResult:
    """Deterministic stand-in: fails for damping > 8, 'unstable' for conductivity > 1."""
    g, k = scene["model.damping"], scene["model.conductivity"]
    if g > 8:
        raise ValueError(f"fake failure at damping {g}")
    delay = float(os.environ.get("FAKE_RUN_DELAY", "0"))
    if delay:
        time.sleep(delay)
    t = np.linspace(0.0, 1.0, 6)
    curves = pd.DataFrame({"model": "hca", "time": t, "force": g * t,
                           "displacement": t / (g * k)})
    row = {"metric.hca.peak_force": g, "metric.x": g * k, "time.solve": time.perf_counter()}
    if k > 1:
        row.update(status="unstable", message="fake blow-up")
    return RunResult(row, curves, {"points": np.full((4, 3), g)})


def interrupting_run(scene) -> RunResult:
    if scene["model.damping"] == 4.0:
        raise KeyboardInterrupt
    return fake_run(scene)


def _write(tmp_path, grid: str, extra: str = "") -> Path:
    (tmp_path / "base.toml").write_text(BASE)
    p = tmp_path / "sw.toml"
    p.write_text(f'name = "sw"\nscene = "base.toml"\n{extra}\n[grid]\n{grid}\n')
    return p


def test_expand_axis_lists_and_ranges():
    assert expand_axis("k", [1, 2]) == [1, 2]
    assert expand_axis("k", {"start": 0.1, "stop": 0.3, "num": 3}) == pytest.approx(
        [0.1, 0.2, 0.3], abs=1e-15)
    assert expand_axis("k", {"start": 0, "stop": 2, "step": 1}) == [0, 1, 2]
    assert expand_axis("k", {"start": 1.0, "stop": 100.0, "num": 3, "log": True}) == \
        pytest.approx([1.0, 10.0, 100.0], rel=1e-12)
    with pytest.raises(SceneError, match="exactly one of num or step"):
        expand_axis("k", {"start": 0, "stop": 1})


def test_expand_grid_product_and_zip():
    pts = expand_grid({"a": [1, 2], "b": [3, 4, 5]})
    assert len(pts) == 6
    assert pts[0] == {"a": 1, "b": 3}
    assert pts[-1] == {"a": 2, "b": 5}
    assert expand_grid({"a": [1, 2], "b": [3, 4]}, "zip") == [{"a": 1, "b": 3},
                                                              {"a": 2, "b": 4}]
    with pytest.raises(SceneError, match="equal length"):
        expand_grid({"a": [1, 2], "b": [3]}, "zip")


def test_fig5_like_sweep_expands_to_unique_hashed_runs(tmp_path):
    p = _write(tmp_path, '"model.damping" = [1, 2, 4, 5, 6, 7, 9, 10]')
    sw = load_sweep(p)
    assert [s["model.damping"] for s in sw.scenes] == [1, 2, 4, 5, 6, 7, 9, 10]
    assert len(set(sw.run_ids)) == 8
    assert load_sweep(p).run_ids == sw.run_ids  # stable


def test_duplicate_grid_points_are_run_once(tmp_path):
    p = _write(tmp_path, '"model.damping" = [2, 2.0, 3]')
    assert len(load_sweep(p).scenes) == 2


def test_bad_grid_point_names_the_point_and_key(tmp_path):
    p = _write(tmp_path, '"material.nu" = [0.3, 0.7]')
    with pytest.raises(SceneError) as ei:
        load_sweep(p)
    assert "material.nu=0.7" in str(ei.value)
    assert "(-1, 0.5)" in str(ei.value)
    p = _write(tmp_path, '"model.dampin" = [1]')
    with pytest.raises(SceneError, match="did you mean 'model.damping'"):
        load_sweep(p)


def _tables(out: Path):
    runs = pd.read_csv(out / "runs.csv")
    curves = pd.read_csv(out / "curves.csv")
    keep = [c for c in runs.columns if not c.startswith("time.")]
    return runs[keep], curves


def test_failed_and_unstable_runs_are_stored_and_the_sweep_goes_on(tmp_path):
    p = _write(tmp_path, '"model.damping" = [2, 9]\n"model.conductivity" = [0.5, 2.0]')
    runs = run_sweep(load_sweep(p), tmp_path / "out", run_fn=fake_run, progress=False)
    assert len(runs) == 4
    st = runs.set_index(["model.damping", "model.conductivity"])["status"]
    assert st[(2.0, 0.5)] == "ok"
    assert st[(2.0, 2.0)] == "unstable"
    assert st[(9.0, 0.5)] == "failed"
    assert st[(9.0, 2.0)] == "failed"
    msg = runs.loc[runs["status"] == "failed", "message"].iloc[0]
    assert "ValueError" in msg
    assert "fake failure at damping 9" in msg
    assert list(runs["run_id"]) == sorted(runs["run_id"])
    curves = pd.read_csv(tmp_path / "out" / "curves.csv")
    assert set(curves["run_id"]) == set(runs.loc[runs["status"] != "failed", "run_id"])
    assert list(curves.columns) == ["run_id", "model", "time", "force", "displacement"]
    assert len(list((tmp_path / "out" / "fields").glob("*.npz"))) == 2
    meta = json.loads((tmp_path / "out" / "metadata.json").read_text())
    assert meta["sweep_hash"]
    assert "commit" in meta["git"]
    assert meta["versions"]["numpy"]
    assert meta["counts"]["failed"] == 2
    assert "failed: 2" in summary_table(runs)


def test_rerun_skips_stored_runs(tmp_path):
    p = _write(tmp_path, '"model.damping" = [1, 2, 3]')
    out = tmp_path / "out"
    run_sweep(load_sweep(p), out, run_fn=fake_run, progress=False)
    before = {f.name: f.stat().st_mtime_ns for f in (out / "runs").iterdir()}
    run_sweep(load_sweep(p), out, run_fn=fake_run, progress=False)
    after = {f.name: f.stat().st_mtime_ns for f in (out / "runs").iterdir()}
    assert before == after
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["counts"]["skipped"] == 3


def test_interrupted_sweep_resumes_and_loses_no_finished_run(tmp_path):
    p = _write(tmp_path, '"model.damping" = [1, 2, 4, 5, 6]')
    out = tmp_path / "out"
    with pytest.raises(KeyboardInterrupt):
        run_sweep(load_sweep(p), out, run_fn=interrupting_run, progress=False)
    partial = pd.read_csv(out / "runs.csv")
    assert sorted(partial["model.damping"]) == [1.0, 2.0]  # finished before the interrupt
    runs = run_sweep(load_sweep(p), out, run_fn=fake_run, progress=False)
    assert sorted(runs["model.damping"]) == [1.0, 2.0, 4.0, 5.0, 6.0]
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["counts"]["skipped"] == 2
    assert meta["counts"]["ok"] == 3
    fresh = run_sweep(load_sweep(p), tmp_path / "fresh", run_fn=fake_run, progress=False)
    a, _ = _tables(out)
    b, _ = _tables(tmp_path / "fresh")
    pd.testing.assert_frame_equal(a, b)
    assert len(fresh) == 5


_KILL_SCRIPT = """
import sys
sys.path.insert(0, {tests!r})
from experiments.sweep.sweep import load_sweep
from experiments.sweep.driver import run_sweep
from tests.experiments.test_sweep import fake_run
run_sweep(load_sweep({sweep!r}), {out!r}, run_fn=fake_run, progress=False)
"""


@pytest.mark.slow
def test_killed_sweep_keeps_finished_runs_intact(tmp_path):
    p = _write(tmp_path, '"model.damping" = {start = 1.0, stop = 7.0, num = 13}')
    out = tmp_path / "out"
    script = _KILL_SCRIPT.format(tests=str(Path(__file__).parents[2]), sweep=str(p), out=str(out))
    env = dict(os.environ, FAKE_RUN_DELAY="0.15")
    proc = subprocess.Popen([sys.executable, "-c", script], env=env)
    deadline = time.time() + 60
    while time.time() < deadline:
        if (out / "runs").exists() and len(list((out / "runs").glob("*.json"))) >= 3:
            break
        time.sleep(0.05)
    proc.kill()
    proc.wait()
    records = list((out / "runs").glob("*.json"))
    assert 3 <= len(records) < 13
    for r in records:  # every stored record is complete JSON
        assert json.loads(r.read_text())["row"]["status"] == "ok"
    runs = run_sweep(load_sweep(p), out, run_fn=fake_run, progress=False)
    assert len(runs) == 13
    assert (runs["status"] == "ok").all()
    assert not list((out / "runs").glob(".*.tmp"))


@pytest.mark.slow
def test_serial_pool_and_dask_give_identical_tables(tmp_path):
    distributed = pytest.importorskip("distributed")
    p = _write(tmp_path, '"model.damping" = [1, 2, 9]\n"model.conductivity" = [0.5, 2.0]')
    run_sweep(load_sweep(p), tmp_path / "serial", run_fn=fake_run, progress=False)
    run_sweep(load_sweep(p), tmp_path / "pool", workers=2, run_fn=fake_run, progress=False)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  protocol="tcp", host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        run_sweep(load_sweep(p), tmp_path / "dask", dask=cluster.scheduler_address,
                  run_fn=fake_run, progress=False)
    ref_runs, ref_curves = _tables(tmp_path / "serial")
    assert len(ref_runs) == 6
    assert len(ref_curves) == 4 * 6
    for name in ("pool", "dask"):
        runs, curves = _tables(tmp_path / name)
        pd.testing.assert_frame_equal(runs, ref_runs)
        pd.testing.assert_frame_equal(curves, ref_curves)
    # the comparison can fail: a perturbed table differs
    runs, _ = _tables(tmp_path / "pool")
    i = runs.index[runs["status"] == "ok"][0]
    runs.loc[i, "metric.x"] += 1e-9
    with pytest.raises(AssertionError):
        pd.testing.assert_frame_equal(runs, ref_runs, check_exact=True)


def test_variants_cross_the_grid_and_extra_runs_are_added(tmp_path):
    extra = ('[[variant]]\n\n[[variant]]\n"model.conductivity" = 0.8\n'
             '[[extra]]\n"model.damping" = 7.0\n"model.conductivity" = 0.1\n')
    (tmp_path / "base.toml").write_text(BASE)
    p = tmp_path / "sw.toml"
    p.write_text(f'scene = "base.toml"\n[grid]\n"model.damping" = [1, 2]\n{extra}')
    sw = load_sweep(p)
    got = [(s["model.damping"], s["model.conductivity"]) for s in sw.scenes]
    assert got == [(1.0, 0.4), (2.0, 0.4), (1.0, 0.8), (2.0, 0.8), (7.0, 0.1)]


def test_report_lists_every_results_directory(tmp_path):
    from experiments.report import write_report

    p = _write(tmp_path, '"model.damping" = [2, 9]')
    run_sweep(load_sweep(p), tmp_path / "res" / "sw", run_fn=fake_run, progress=False)
    path = write_report(tmp_path / "res", figures_note="(no figures)")
    text = path.read_text()
    assert "## sw" in text
    assert "failed: 1, ok: 1" in text
    assert "fake failure" in text
    assert "(no figures)" in text
