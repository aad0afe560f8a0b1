"""Fault-tolerant sweeps: kills at random moments, per-run time limit, exit status, determinism.

Already covered elsewhere (not repeated here, see docs/HARD_CASES.md):
tests/experiments/test_sweep.py::test_killed_sweep_keeps_finished_runs_intact (one kill),
::test_interrupted_sweep_resumes_and_loses_no_finished_run (Ctrl-C),
::test_failed_and_unstable_runs_are_stored_and_the_sweep_goes_on (a raising run is a row),
::test_serial_pool_and_dask_give_identical_tables (fake run, frames compared with tolerance),
tests/experiments/test_runner.py::test_real_sweep_serial_pool_and_dask_are_identical (slow).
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

from experiments.cli import main
from experiments.run.runner import RunResult
from experiments.sweep.driver import run_sweep
from experiments.sweep.sweep import load_sweep
from tests.conftest import TINY_SCENE

BASE = 'name = "base"\n[model]\ndamping = 5.0\nconductivity = 0.4\n'


def slow_fake_run(scene) -> RunResult:
    """Deterministic stand-in; sleeps FAKE_RUN_DELAY s; raises at damping 13; hangs at 99."""
    g = scene["model.damping"]
    if g == 13.0:
        raise ValueError(f"fake failure at damping {g}")
    if g == 99.0:
        time.sleep(60.0)  # a run that never finishes in time
    time.sleep(float(os.environ.get("FAKE_RUN_DELAY", "0")))
    t = np.linspace(0.0, 1.0, 5)
    curves = pd.DataFrame({"model": "hca", "time": t, "force": g * t,
                           "displacement": t / g})
    return RunResult({"metric.x": g / 3.0}, curves, {"points": np.full((3, 3), g)})


def _sweep_file(tmp_path: Path, grid: str) -> Path:
    (tmp_path / "base.toml").write_text(BASE)
    p = tmp_path / "sw.toml"
    p.write_text(f'name = "sw"\nscene = "base.toml"\n[grid]\n{grid}\n')
    return p


_SCRIPT = """
import sys
sys.path.insert(0, {tests!r})
from experiments.sweep.sweep import load_sweep
from experiments.sweep.driver import run_sweep
from tests.hard_cases.test_fault_tolerance import slow_fake_run
run_sweep(load_sweep({sweep!r}), {out!r}, run_fn=slow_fake_run, progress=False)
"""


def _check_store_is_sound(out: Path, all_ids: set[str]) -> set[str]:
    """Every record is complete JSON of a sweep run, fields load, tables parse; the ids."""
    ids = set()
    for rec in (out / "runs").glob("*.json"):
        data = json.loads(rec.read_text())  # a truncated record would not parse
        assert data["row"]["run_id"] == rec.stem
        assert rec.stem in all_ids
        assert data["row"]["status"] == "ok"
        assert len(data["curves"]["time"]) == 5
        f = np.load(out / "fields" / f"{rec.stem}.npz")  # written before the record
        np.testing.assert_array_equal(f["points"], data["row"]["model.damping"])
        ids.add(rec.stem)
    for table in ("runs.csv", "curves.csv"):
        if (out / table).exists() and (out / table).stat().st_size > 1:
            df = pd.read_csv(out / table)
            assert set(df["run_id"]) <= ids
    if (out / "runs.csv").exists() and (out / "runs.csv").stat().st_size > 1:
        runs = pd.read_csv(out / "runs.csv")
        assert runs["run_id"].is_unique
    return ids


@pytest.mark.slow
def test_sweep_killed_at_random_moments_completes_on_rerun(tmp_path):
    """Several SIGKILLs at seeded random moments; each rerun resumes; nothing lost or doubled."""
    p = _sweep_file(tmp_path, '"model.damping" = {start = 1.0, stop = 12.0, num = 12}')
    sweep = load_sweep(p)
    all_ids = set(sweep.run_ids)
    out = tmp_path / "out"
    script = _SCRIPT.format(tests=str(Path(__file__).parents[2]), sweep=str(p), out=str(out))
    env = dict(os.environ, FAKE_RUN_DELAY="0.12")
    rng = np.random.default_rng(20050418)
    seen: list[int] = []
    for _ in range(4):
        before = set(_check_store_is_sound(out, all_ids)) if out.exists() else set()
        proc = subprocess.Popen([sys.executable, "-c", script], env=env)
        # a random moment after the child has started storing (startup time varies with load)
        deadline = time.time() + 120
        while time.time() < deadline and proc.poll() is None:
            if out.exists() and len(list((out / "runs").glob("*.json"))) > len(before):
                break
            time.sleep(0.02)
        time.sleep(float(rng.uniform(0.0, 0.5)))
        proc.kill()
        proc.wait()
        after = _check_store_is_sound(out, all_ids)
        assert before <= after  # a kill never removes a finished run
        seen.append(len(after))
        if len(after) == len(all_ids):
            break
    assert seen[0] < len(all_ids), "the first kill came after the sweep had finished"
    runs = run_sweep(sweep, out, run_fn=slow_fake_run, progress=False)
    assert sorted(runs["run_id"]) == sorted(all_ids)
    assert runs["run_id"].is_unique
    assert (runs["status"] == "ok").all()
    assert _check_store_is_sound(out, all_ids) == all_ids
    curves = pd.read_csv(out / "curves.csv")
    assert curves.groupby("run_id").size().eq(5).all()
    assert curves["run_id"].nunique() == 12
    # the resumed tables equal a fresh uninterrupted sweep, bit for bit (timings aside)
    fresh = tmp_path / "fresh"
    run_sweep(sweep, fresh, run_fn=slow_fake_run, progress=False)
    assert (fresh / "curves.csv").read_bytes() == (out / "curves.csv").read_bytes()
    a = pd.read_csv(out / "runs.csv", dtype=str, keep_default_na=False)
    b = pd.read_csv(fresh / "runs.csv", dtype=str, keep_default_na=False)
    pd.testing.assert_frame_equal(a.drop(columns=["time.total"]),
                                  b.drop(columns=["time.total"]), check_exact=True)


def test_rerun_removes_temporary_files_left_by_a_killed_write(tmp_path):
    """A SIGKILL between mkstemp and os.replace leaves '.<name>.*.tmp'; the rerun must clean it."""
    p = _sweep_file(tmp_path, '"model.damping" = [1.0, 2.0]')
    out = tmp_path / "out"
    run_sweep(load_sweep(p), out, run_fn=slow_fake_run, progress=False)
    # what a kill inside atomic_write_bytes leaves behind (half a record, half a table)
    (out / "runs" / ".abc.json.k1l2.tmp").write_text('{"row": {"run_id": "ab')
    (out / ".runs.csv.x9y8.tmp").write_text("run_id,na")
    run_sweep(load_sweep(p), out, run_fn=slow_fake_run, progress=False)
    left = sorted(q.name for q in out.rglob(".*.tmp"))
    assert left == [], f"partial files left behind: {left}"


def test_run_over_the_time_limit_is_recorded_as_failed(tmp_path):
    p = _sweep_file(tmp_path, '"model.damping" = [1.0, 99.0, 2.0]')
    t0 = time.perf_counter()
    runs = run_sweep(load_sweep(p), tmp_path / "out", run_fn=slow_fake_run, progress=False,
                     time_limit=1.0)
    assert time.perf_counter() - t0 < 20.0  # the hanging run is stopped, not waited for
    st = runs.set_index("model.damping")
    assert st.loc[1.0, "status"] == "ok"
    assert st.loc[2.0, "status"] == "ok"
    assert st.loc[99.0, "status"] == "failed"
    assert "time limit" in st.loc[99.0, "message"]
    assert "1" in st.loc[99.0, "message"]


def _failing_sweep(tmp_path: Path) -> Path:
    """A real two-run sweep whose second run fails at run time (dt above the §5 bound)."""
    (tmp_path / "tiny.toml").write_text(TINY_SCENE)
    p = tmp_path / "sw.toml"
    p.write_text('name = "sw"\nscene = "tiny.toml"\n[grid]\n"model.dt" = ["auto", 10.0]\n')
    return p


def test_sweep_with_a_failed_run_exits_one_with_a_summary(tmp_path, capsys):
    out = tmp_path / "out"
    code = main(["sweep", str(_failing_sweep(tmp_path)), "--out", str(out), "--no-progress"])
    captured = capsys.readouterr()
    runs = pd.read_csv(out / "runs.csv")
    assert sorted(runs["status"]) == ["failed", "ok"]  # the other run was finished
    assert "TimeStepError" in runs.loc[runs["status"] == "failed", "message"].iloc[0]
    assert "failed: 1" in captured.out
    assert "ok: 1" in captured.out
    assert code == 1


def _str_tables(out: Path):
    runs = pd.read_csv(out / "runs.csv", dtype=str, keep_default_na=False)
    runs = runs[[c for c in runs.columns if not c.startswith("time.")]]
    return runs, (out / "curves.csv").read_bytes()


@pytest.mark.slow
def test_real_runs_are_bit_identical_with_one_two_workers_and_dask(tmp_path):
    """The real run function: runs.csv (timings aside) and curves.csv equal byte for byte."""
    distributed = pytest.importorskip("distributed")
    (tmp_path / "tiny.toml").write_text(TINY_SCENE)
    p = tmp_path / "sw.toml"
    p.write_text('name = "sw"\nscene = "tiny.toml"\n[grid]\n"model.damping" = [0.5, 2.0]\n'
                 '"model.closure" = ["A", "T"]\n')
    sw = load_sweep(p)
    run_sweep(sw, tmp_path / "serial", progress=False)
    run_sweep(sw, tmp_path / "pool", workers=2, progress=False)
    # one thread per worker: with two threads the message column is not deterministic, see
    # test_concurrent_runs_do_not_share_warnings below
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  protocol="tcp", host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        run_sweep(sw, tmp_path / "dask", dask=cluster.scheduler_address, progress=False)
    ref_runs, ref_curves = _str_tables(tmp_path / "serial")
    assert len(ref_runs) == 4
    assert (ref_runs["status"] == "ok").all()
    assert len(ref_curves) > 1000
    for name in ("pool", "dask"):
        runs, curves = _str_tables(tmp_path / name)
        pd.testing.assert_frame_equal(runs, ref_runs, check_exact=True)
        assert curves == ref_curves, f"{name}: curves.csv differs from the serial run"


def test_concurrent_runs_do_not_share_warnings(tmp_path, monkeypatch):
    """Two real runs in two threads (as in a Dask worker with threads_per_worker=2), sequenced
    with events so that the drifting run A warns while the quiet run B is inside its capture."""
    import threading

    import experiments.run.simulate as sim
    from experiments.run.runner import execute_run, run_scene
    from experiments.scene.scene import load_scene

    (tmp_path / "tiny.toml").write_text(TINY_SCENE)
    drifting = load_scene(tmp_path / "tiny.toml", overrides={"model.closure": "L"})
    quiet = load_scene(tmp_path / "tiny.toml")
    b_inside, a_done = threading.Event(), threading.Event()
    orig_protocol, orig_cmp, orig_pos = sim.build_protocol, sim.compare_time, sim._positions_at

    def build_protocol(scene):
        if threading.current_thread().name == "B":
            b_inside.set()
            a_done.wait(5)
        return orig_protocol(scene)

    def compare_time(protocol):
        if threading.current_thread().name == "A":
            b_inside.wait(5)
        return orig_cmp(protocol)

    def positions_at(*a, **k):
        if threading.current_thread().name == "A":
            a_done.set()
        return orig_pos(*a, **k)

    monkeypatch.setattr(sim, "build_protocol", build_protocol)
    monkeypatch.setattr(sim, "compare_time", compare_time)
    monkeypatch.setattr(sim, "_positions_at", positions_at)
    out = {}
    threads = [threading.Thread(target=lambda n=n, sc=sc: out.__setitem__(
        n, execute_run((run_scene, sc.to_dict()))), name=n)
        for n, sc in (("A", drifting), ("B", quiet))]
    for t in threads:
        t.start()
    for t in threads:
        t.join(120)
    assert "drifting" in out["A"]["row"]["message"]  # the run that warns reports it
    serial = execute_run((run_scene, quiet.to_dict()))["row"]["message"]
    assert "DriftWarning" not in serial
    assert out["B"]["row"]["message"] == serial  # the quiet run's message is its own


@pytest.mark.slow
def test_time_limit_holds_in_dask_worker_threads(tmp_path):
    """A Dask worker thread cannot take SIGALRM: the limited run goes to a killable child."""
    distributed = pytest.importorskip("distributed")
    p = _sweep_file(tmp_path, '"model.damping" = [1.0, 99.0]')
    t0 = time.perf_counter()
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  protocol="tcp", host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        runs = run_sweep(load_sweep(p), tmp_path / "dask", run_fn=slow_fake_run,
                         dask=cluster.scheduler_address, progress=False, time_limit=3.0)
    assert time.perf_counter() - t0 < 50.0  # the 60 s run was stopped
    st = runs.set_index("model.damping")
    assert st.loc[1.0, "status"] == "ok"
    assert st.loc[99.0, "status"] == "failed"
    assert "time limit of 3 s" in st.loc[99.0, "message"]
