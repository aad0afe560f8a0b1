"""Drive a sweep: skip stored runs, execute the rest, store each as it finishes, consolidate.

Resume is by content: a run whose id has a record under ``runs/`` that verifies (the record
reads, its fields file matches its checksum) is not run again; a record or fields file that
fails is reported, moved into ``corrupt/`` and the run is computed again. Each finished run is
stored at once (atomically), so Ctrl-C, SIGTERM or a kill loses at most the runs in flight.
The tables are consolidated at the end, and also when the sweep is interrupted (Ctrl-C or
SIGTERM: the pool's workers are ended first, experiments.interrupt).

Everything that can be refused is refused before the first write: the time limit, the Dask
scheduler (connected to with a timeout), the folder's lock (one writer per results folder,
experiments.sweep.store) and a folder that holds another scene's or sweep's results.
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Callable

import pandas as pd

from experiments.errors import StorageError
from experiments.interrupt import terminate_as_interrupt
from experiments.provenance import collect_metadata, utc_now
from experiments.run.context import RunContext
from experiments.run.runner import check_time_limit, execute_run, run_scene
from experiments.studies.kinds import study_kind
from experiments.sweep.executors import DaskExecutor, WorkerLost, make_executor
from experiments.sweep.store import ResultStore
from experiments.sweep.sweep import Sweep

__all__ = ["run_sweep", "summary_table", "preflight_sweep", "pending_records"]


def preflight_sweep(sweep: Sweep, pending: dict | None = None) -> None:
    """Check every scene of ``sweep`` before anything runs or is written: the scene's build
    (experiments.run.build.preflight) and its study's own check. ``pending``: {calibration
    record: closure} written by sweeps run before this one."""
    from experiments.run.build import preflight

    for sc in sweep.scenes:
        preflight(sc, pending)
        study = study_kind(sc["study.kind"])
        if study.preflight is not None:
            study.preflight(sc, pending)


def pending_records(sweeps) -> dict:
    """{calibration record name: closure} that the runs of ``sweeps`` write."""
    out = {}
    for sw in sweeps:
        for sc in sw.scenes:
            provides = study_kind(sc["study.kind"]).provides
            if provides is not None:
                out.update(provides(sc))
    return out


def run_sweep(sweep: Sweep, out: str | os.PathLike, workers: int = 1, dask=None,
              run_fn=None, progress: bool = True, retry_failed: bool = False,
              command: list[str] | None = None,
              time_limit: float | None = None,
              context: RunContext | None = None, executor=None,
              on_run: Callable[[str, str], None] | None = None) -> pd.DataFrame:
    """Run every scene of ``sweep`` not yet stored under ``out``; return runs.csv as a frame.

    After the runs, the finishing step of each study in the sweep (experiments.studies.kinds)
    derives its tables from the stored runs; what it reports goes into metadata.json under
    ``study``.

    Parameters
    ----------
    sweep : Sweep
        Validated sweep (see :func:`experiments.sweep.sweep.load_sweep`).
    out : path
        Results directory (created here, after validation).
    workers : int
        1: serial in this process; N > 1: local process pool.
    dask : str or distributed.Client, optional
        Scheduler address; overrides ``workers``.
    run_fn : callable, optional
        ``Scene -> RunResult``; default :func:`experiments.run.runner.run_scene`. Must be
        picklable for the pool and Dask.
    retry_failed : bool
        Rerun runs stored with status ``failed``.
    time_limit : float, optional
        Seconds per run, in (0, 30 days]; a run still going is stored as failed with its
        message (see :func:`experiments.run.runner.execute_run`).
    context : RunContext, optional
        Where runs find calibration records and cache FEM solves (default: results/calibration,
        no cache).
    executor : optional
        An executor owned by the caller (``map_unordered``, experiments.sweep.executors; a
        lane of experiments.sweep.shared.SharedExecutor), used instead of one made here and
        never closed here; overrides ``workers`` and ``dask``.
    on_run : callable, optional
        Called in this thread with ``(run_id, status)`` for every run of the sweep: status
        ``"skipped"`` for each stored run when the sweep starts, then the status of each run
        as it is stored (``"ok"``, ``"failed"``, ``"unstable"``), or ``"lost"``.
    """
    time_limit = check_time_limit(time_limit, "time_limit")
    run_fn = run_fn or run_scene
    store = ResultStore(out)
    _check_owner(store, sweep)  # before the lock too: a refused folder is not touched
    dask_ex = (DaskExecutor(dask) if dask is not None and executor is None
               else None)  # connect before any write
    try:
        with store.locked(), terminate_as_interrupt():
            _check_owner(store, sweep)
            store.create()
            return _run_locked(sweep, store, workers, executor or dask_ex, run_fn, progress,
                               retry_failed, command, time_limit, context, on_run)
    finally:
        if dask_ex is not None:
            dask_ex.close()


def _check_owner(store: ResultStore, sweep: Sweep) -> None:
    """Refuse a folder holding the results of another scene or sweep (metadata.json names
    it): its runs.csv would be rewritten with this sweep's runs only."""
    meta = store.read_metadata()
    if not meta:
        return
    name, kind = meta.get("sweep"), meta.get("kind")
    if (name is not None and name != sweep.name) or (kind is not None and kind != sweep.kind):
        raise StorageError(f"{store.root} holds the results of the {kind or 'sweep'} "
                           f"{name!r} ({meta.get('sweep_file', '?')}), not of the "
                           f"{sweep.kind} {sweep.name!r}; write elsewhere with --out")


def _run_locked(sweep, store, workers, given, run_fn, progress, retry_failed,
                command, time_limit, context, on_run=None) -> pd.DataFrame:
    """:func:`run_sweep` once the folder is locked, owned and created; ``given``: the
    caller's executor or the Dask one (not closed here), else None (one is made here)."""
    meta = collect_metadata(sweep, command, {
        "executor": given.name if given is not None else ("pool" if workers > 1
                                                          else "serial"),
        "workers": getattr(given, "workers", workers), "time_limit": time_limit})
    bad = store.verify(sweep.run_ids)
    for rid, why in bad.items():
        print(f"heatsim: stored run {rid} in {store.root}: {why}; the run is computed again",
              file=sys.stderr)
    if bad:
        meta["corrupt"] = bad
    store.write_metadata(meta)
    stored = store.stored_ids()
    if retry_failed:
        for rid in list(stored):
            if store.load_record(rid)["row"].get("status") == "failed":
                stored.discard(rid)
    todo = [s for s in sweep.scenes if s.run_id not in stored]
    n_done = len(sweep.scenes) - len(todo)
    report = on_run or (lambda rid, status: None)
    for s in sweep.scenes:
        if s.run_id in stored:
            report(s.run_id, "skipped")
    counts = {"ok": 0, "failed": 0, "unstable": 0, "skipped": n_done, "lost": 0,
              "corrupt": len(bad)}
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(sweep.scenes), initial=n_done, desc=sweep.name, unit="run",
                   dynamic_ncols=True, file=sys.stderr)
        bar.set_postfix(failed=0)
    # a pool costs seconds of start-up (spawned workers import the solvers): not for one run
    ex = given or make_executor(min(workers, max(len(todo), 1)))
    t0 = time.perf_counter()
    aborted = False
    try:
        tasks = [(s.run_id, (run_fn, s.to_dict(), time_limit, context)) for s in todo]
        for rid, res in ex.map_unordered(execute_run, tasks):
            if isinstance(res, WorkerLost):
                counts["lost"] += 1
                if counts["lost"] == 1:
                    print(f"heatsim: run {rid} not finished: {res}", file=sys.stderr)
                report(rid, "lost")
                continue
            curves = pd.DataFrame(res["curves"])
            store.write_record(rid, res["row"], curves, res["fields"])
            status = res["row"].get("status", "ok")
            counts[status] = counts.get(status, 0) + 1
            report(rid, status)
            if bar is not None:
                bar.update(1)
                bar.set_postfix(failed=counts["failed"], unstable=counts["unstable"])
    except BaseException:
        aborted = True
        raise
    finally:
        if ex is not given:
            ex.close(abort=aborted)
        if bar is not None:
            bar.close()
        if counts["lost"]:
            print(f"heatsim: {counts['lost']} run(s) not finished (a worker died); rerun to "
                  "resume", file=sys.stderr)
        runs, _ = store.consolidate({s.run_id for s in sweep.scenes})
        meta["finished"] = utc_now()
        meta["counts"] = counts
        meta["elapsed_s"] = time.perf_counter() - t0
        if aborted:
            meta["interrupted"] = True
        store.write_metadata(meta)
    finished = {}
    for kind in sorted({s["study.kind"] for s in sweep.scenes}):
        finish = study_kind(kind).finish
        if finish is not None:
            finished[kind] = finish(sweep, store, context or RunContext())
    if finished:
        meta["study"] = finished
        store.write_metadata(meta)
    return runs


def _scene_units(row, key: str):
    """A runs.csv (SI) value of ``key`` in the units the scene was written in."""
    from experiments.scene.schema import SCHEMA
    from experiments.scene.units import dimension_of, unit_factor

    v = row[key]
    fld = SCHEMA.get(key)
    if fld is None or not isinstance(v, (int, float)) or isinstance(v, bool):
        return v
    dim = dimension_of(fld.dim, row.get("load.control", "force"))
    if dim == "none":
        return v
    return v / unit_factor(dim, row.get("units.length", "m"), row.get("units.force", "N"))


def summary_table(runs: pd.DataFrame, axes: dict | None = None, max_rows: int = 40) -> str:
    """A compact text table: run id, swept parameters, status and the main metrics."""
    if runs is None or not len(runs):
        return "(no runs)"
    axes = [k for k in (axes or {}) if k in runs.columns]
    cols = ["run_id"] + axes + ["status"]
    preferred = ["metric.hca.contact_displacement", "metric.hca.peak_force",
                 "metric.fem_linear.disp_rms", "metric.fem_svk.disp_rms",
                 "metric.fem_linear.stiffness_ratio", "metric.hca.n_steps", "time.total"]
    cols += [c for c in preferred if c in runs.columns]
    tab = runs[cols].head(max_rows).copy()
    for k in axes:  # swept values back in the scene's units (runs.csv is SI)
        tab[k] = [_scene_units(r, k) for _, r in runs.head(max_rows).iterrows()]
    tab.columns = [c.replace("metric.", "").replace("time.", "t_") for c in tab.columns]
    with pd.option_context("display.width", 200, "display.max_columns", 20,
                           "display.float_format", lambda x: f"{x:.4g}"):
        text = tab.to_string(index=False)
    counts = runs["status"].value_counts().to_dict()
    text += "\n" + ", ".join(f"{k}: {v}" for k, v in sorted(counts.items()))
    for c in sorted(c for c in runs.columns if c.startswith("status.")):
        n_bad = int((runs[c] == "failed").sum())
        if n_bad:
            text += f"; {c[7:]} failed: {n_bad}"
    if len(runs) > max_rows:
        text += f" (first {max_rows} of {len(runs)} rows shown)"
    return text

