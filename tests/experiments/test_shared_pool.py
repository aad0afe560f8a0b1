"""One shared pool for many sweeps (experiments.sweep.shared, plan, many): the dispatch order
by priority, abort, a worker that dies, the calibration dependencies and order of reproduce,
and results that do not depend on the scheduling."""

from __future__ import annotations

import concurrent.futures as cf
import os
import threading
import time
from types import SimpleNamespace

import pandas as pd
import pytest

from experiments.errors import SceneError
from experiments.sweep.executors import WorkerLost
from experiments.sweep.shared import PoolAborted, SharedExecutor
from tests.hard_cases.helpers import fake_run, sweep_file


class ThreadBackend:
    """A back end of one slot on a thread, which records the order runs start in."""

    name = "threads"

    def __init__(self, slots=1):
        self.slots = slots
        self.started: list[str] = []
        self.gate = threading.Event()
        self._pool = cf.ThreadPoolExecutor(slots)

    def submit(self, func, arg, key):
        def run():
            self.started.append(key)
            self.gate.wait(10)
            return func(arg)

        return self._pool.submit(run)

    @staticmethod
    def result(fut):
        return fut.result()

    def close(self, abort, futures=()):
        self.gate.set()
        self._pool.shutdown(wait=True)


def _double(x):
    return 2 * x


def _collect(lane, items, out):
    out.extend(lane.map_unordered(_double, items))


def test_a_later_lane_of_higher_priority_goes_before_the_queued_runs():
    """One slot, busy with the first run of the low lane; a high lane submitting later goes
    next, before the two low runs already waiting, then the low ones in their order."""
    backend = ThreadBackend(1)
    shared = SharedExecutor(backend)
    low, high = [], []
    t_low = threading.Thread(target=_collect, args=(shared.lane(1.0),
                                                    [("l0", 0), ("l1", 1), ("l2", 2)], low))
    t_low.start()
    while not backend.started:  # l0 holds the slot
        time.sleep(0.01)
    t_high = threading.Thread(target=_collect, args=(shared.lane(5.0), [("h0", 10), ("h1", 11)],
                                                     high))
    t_high.start()
    time.sleep(0.2)  # the high runs are queued behind l0
    backend.gate.set()
    t_low.join(10)
    t_high.join(10)
    shared.close()
    assert backend.started == ["l0", "h0", "h1", "l1", "l2"]
    assert sorted(low) == [("l0", 0), ("l1", 2), ("l2", 4)]
    assert sorted(high) == [("h0", 20), ("h1", 22)]


def test_abort_makes_every_waiting_lane_raise_and_drops_the_queued_runs():
    backend = ThreadBackend(1)
    shared = SharedExecutor(backend)
    raised = []

    def lane_thread(items):
        try:
            list(shared.lane(0.0).map_unordered(_double, items))
        except PoolAborted as exc:
            raised.append(exc)

    threads = [threading.Thread(target=lane_thread, args=([(f"{i}{j}", j) for j in range(3)],))
               for i in "ab"]
    for t in threads:
        t.start()
    while not backend.started:
        time.sleep(0.01)
    shared.close(abort=True)
    for t in threads:
        t.join(10)
    assert len(raised) == 2
    assert len(backend.started) == 1  # nothing queued was sent after the abort
    with pytest.raises(PoolAborted):
        list(shared.lane(0.0).map_unordered(_double, [("x", 1)]))


def _die_on_three(x):
    if x == 3:
        os._exit(1)
    return x


@pytest.mark.slow
def test_a_worker_that_dies_loses_its_run_and_the_pool_is_spawned_again():
    """A worker killed by its run (os._exit) breaks a process pool: that run (and any other
    then in the workers) comes back as WorkerLost, and the runs still waiting go to a new
    pool, so the other sweeps sharing it are not lost."""
    with SharedExecutor.pool(1) as shared:
        got = dict(shared.lane(0.0).map_unordered(_die_on_three, [(str(i), i) for i in range(6)]))
    assert isinstance(got.pop("3"), WorkerLost)
    assert got == {"0": 0, "1": 1, "2": 2, "4": 4, "5": 5}


def _fake_sweep(name, cost=0.0, provides=(), names=()):
    scenes = [{"model.calibration": n, "study.kind": "scene"} for n in names] or [
        {"model.calibration": "", "study.kind": "scene"}]
    return SimpleNamespace(name=name, cost=cost, scenes=scenes, provides=set(provides))


@pytest.fixture
def fake_provides(monkeypatch):
    import experiments.sweep.plan as plan

    monkeypatch.setattr(plan, "pending_records",
                        lambda sweeps: {r: "A" for sw in sweeps for r in sw.provides})


def test_plan_puts_calibration_chains_first_then_the_longest(fake_provides):
    from experiments.sweep.plan import plan_sweeps

    sweeps = [_fake_sweep("short", 5.0), _fake_sweep("long", 500.0),
              _fake_sweep("study", 100.0, names=["rec"]),
              _fake_sweep("cal", 50.0, provides=["rec"]), _fake_sweep("other", 0.0)]
    p = plan_sweeps(sweeps)
    assert [s.name for s in p.sweeps] == ["cal", "study", "long", "short", "other"]
    assert p.needs["study"] == {"cal"}
    assert not p.needs["cal"]
    assert not p.needs["long"]
    assert p.critical_path["cal"] == 150.0
    assert [p.priority[s.name] for s in p.sweeps] == [5.0, 4.0, 3.0, 2.0, 1.0]


def test_plan_refuses_sweeps_that_need_each_other(fake_provides):
    from experiments.sweep.plan import plan_sweeps

    with pytest.raises(SceneError, match="need each other's calibration records: "):
        plan_sweeps([_fake_sweep("a", provides=["ra"], names=["rb"]),
                     _fake_sweep("b", provides=["rb"], names=["ra"])])


def test_reproduce_runs_each_calibration_before_the_sweeps_naming_its_records():
    from experiments.reproduce import shipped_studies
    from experiments.sweep.plan import plan_sweeps

    studies = shipped_studies(quick=True)
    p = plan_sweeps(studies)
    order = [s.name for s in studies]
    assert order == [s.name for s in p.sweeps]
    assert p.needs["large_deformation"] == {"large_deformation_calibration"}
    assert p.needs["pareto"] == {"pareto_calibration"}
    for name, needs in p.needs.items():
        for need in needs:
            assert order.index(need) < order.index(name)
    # the chains first, the longest chain first; then the others by their estimate
    assert order[:2] == ["large_deformation_calibration", "large_deformation"]
    chain = {n for n, needs in p.needs.items() if needs} | set().union(*p.needs.values())
    rest = [n for n in order if n not in chain]
    assert set(order[:len(chain)]) == chain
    paths = [p.critical_path[n] for n in rest]
    assert paths == sorted(paths, reverse=True)


def test_a_sweep_cost_must_be_a_finite_number(tmp_path):
    from experiments.sweep.sweep import load_sweep

    sw = sweep_file(tmp_path)
    text = sw.read_text()
    assert load_sweep(sw).cost == 0.0
    sw.write_text(text.replace('scene = "base.toml"', 'scene = "base.toml"\ncost = 12.5'))
    assert load_sweep(sw).cost == 12.5
    for bad in ("-1", '"long"', "inf", "true"):
        sw.write_text(text.replace('scene = "base.toml"', f'scene = "base.toml"\ncost = {bad}'))
        with pytest.raises(SceneError, match="cost must be a finite number of seconds"):
            load_sweep(sw)


def _two_fake_sweeps(tmp_path):
    from experiments.sweep.plan import plan_sweeps
    from experiments.sweep.sweep import load_sweep

    a = load_sweep(sweep_file(tmp_path / "a", '"model.damping" = [1.0, 2.0, 3.0]', "sa"))
    b = load_sweep(sweep_file(tmp_path / "b", '"model.damping" = [4.0, 5.0]', "sb"))
    return plan_sweeps([a, b])


@pytest.mark.slow
def test_shared_pool_gives_the_tables_of_one_sweep_after_the_other(tmp_path, capsys):
    """run_sweeps on one pool of 2 against one after the other: the same runs.csv (timings
    aside) in each folder, every sweep's summary printed, a footer with the worker time."""
    from experiments.sweep.many import run_sweeps

    plan = _two_fake_sweeps(tmp_path)
    seq = run_sweeps(plan, tmp_path / "seq", workers=1, run_fn=fake_run, progress=False)
    par = run_sweeps(plan, tmp_path / "par", workers=2, run_fn=fake_run, progress=False)
    out = capsys.readouterr().out
    assert out.count("== sa") == 2
    assert out.count("== sb") == 2
    assert "5 runs computed" in out
    for name in ("sa", "sb"):
        a, b = (pd.read_csv(tmp_path / d / name / "runs.csv").sort_values("run_id")
                for d in ("seq", "par"))
        cols = [c for c in a.columns if not c.startswith("time.")]
        pd.testing.assert_frame_equal(a[cols].reset_index(drop=True),
                                      b[cols].reset_index(drop=True))
        assert set(seq[name]["run_id"]) == set(par[name]["run_id"])


@pytest.mark.slow
def test_real_quick_sweeps_give_the_same_runs_shared_or_one_after_the_other(tmp_path):
    """The quick calibration of the speed-against-error study, the invalidation study that
    needs its records and fig3, through run_sweeps one after the other in this process and on
    one shared pool of 2 (the calibration first, then the other two concurrently): the same
    runs.csv values, bit for bit (timings aside), and the same calibration records."""
    from experiments.reproduce import shipped_studies
    from experiments.run.context import RunContext
    from experiments.sweep.many import run_sweeps
    from experiments.sweep.plan import plan_sweeps

    keep = {"pareto_calibration", "pareto_invalidation", "fig3"}
    plan = plan_sweeps([s for s in shipped_studies(quick=True) if s.name in keep])
    assert plan.needs["pareto_invalidation"] == {"pareto_calibration"}
    for d, workers in (("seq", 1), ("par", 2)):
        run_sweeps(plan, tmp_path / d, workers=workers, progress=False,
                   context=RunContext.for_results(tmp_path / d))
    for name in sorted(keep):
        a, b = (pd.read_csv(tmp_path / d / name / "runs.csv").sort_values("run_id")
                .reset_index(drop=True) for d in ("seq", "par"))
        cols = [c for c in a.columns if not c.startswith("time.")]
        assert len(a), name
        assert (a["status"] != "failed").all(), name
        pd.testing.assert_frame_equal(a[cols], b[cols], check_exact=True, obj=name)
    recs = sorted(p.name for p in (tmp_path / "seq" / "calibration").glob("*.json"))
    assert recs
    assert recs == sorted(p.name for p in
                          (tmp_path / "par" / "calibration").glob("*.json"))


@pytest.mark.slow
def test_sweeps_share_one_dask_client(tmp_path):
    """With Dask, run_sweeps shares one client the same way (its slots: the cluster's worker
    threads); the tables equal one after the other, and the client it was given stays open."""
    distributed = pytest.importorskip("distributed")
    from experiments.sweep.many import run_sweeps

    plan = _two_fake_sweeps(tmp_path)
    run_sweeps(plan, tmp_path / "seq", workers=1, run_fn=fake_run, progress=False)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  protocol="tcp", host="127.0.0.1",
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster.scheduler_address) as client:
        run_sweeps(plan, tmp_path / "dask", dask=client, run_fn=fake_run, progress=False)
        assert client.status == "running"
    for name in ("sa", "sb"):
        a, b = (pd.read_csv(tmp_path / d / name / "runs.csv").sort_values("run_id")
                .reset_index(drop=True) for d in ("seq", "dask"))
        cols = [c for c in a.columns if not c.startswith("time.")]
        pd.testing.assert_frame_equal(a[cols], b[cols])
        meta = (tmp_path / "dask" / name / "metadata.json").read_text()
        assert '"executor": "shared dask"' in meta


def test_run_sweep_uses_the_callers_executor_and_never_closes_it(tmp_path):
    """An executor given to run_sweep is used (not a pool of ``workers``), named in the
    metadata and left open; on_run hears every run (stored, then skipped on a rerun)."""
    import json

    from experiments.sweep.driver import run_sweep
    from experiments.sweep.executors import SerialExecutor
    from experiments.sweep.sweep import load_sweep

    class Mine(SerialExecutor):
        name = "mine"
        closed = 0

        def close(self, abort=False):
            self.closed += 1

    ex = Mine()
    sw = load_sweep(sweep_file(tmp_path))
    seen = []
    runs = run_sweep(sw, tmp_path / "out", workers=4, executor=ex, run_fn=fake_run,
                     progress=False, on_run=lambda rid, status: seen.append(status))
    assert len(runs) == 3
    assert ex.closed == 0
    assert seen == ["ok"] * 3
    meta = json.loads((tmp_path / "out" / "metadata.json").read_text())
    assert meta["executor"] == "mine"
    seen.clear()
    run_sweep(sw, tmp_path / "out", executor=ex, run_fn=fake_run, progress=False,
              on_run=lambda rid, status: seen.append(status))
    assert seen == ["skipped"] * 3
    assert ex.closed == 0
