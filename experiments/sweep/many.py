"""Run several sweeps: one after the other, or all at once on one shared pool.

:func:`run_sweeps` runs sweeps (a :class:`~experiments.sweep.plan.Plan`: calibration
dependencies, priorities) each into its own results folder through the sweep driver
(:func:`~experiments.sweep.driver.run_sweep`), the way ``heatsim reproduce`` does:

- ``workers = 1`` without Dask: one after the other in the plan's order, in this process.
- otherwise: one shared executor (experiments.sweep.shared: a pool of ``workers`` spawned
  processes, or the Dask client), made once and closed once, and one thread per sweep that
  drives the sweep with a lane of that executor at the sweep's priority. A thread waits until
  the sweeps it needs (their calibration records) have finished, finishing step included, so
  every run of every ready sweep competes for the workers by priority and no core idles
  while a sweep's last run ends, and the workers' start-up (imports, compiled kernels) is paid
  once.

Progress: one bar for the runs of all the sweeps (stderr), and each sweep's summary table on
stdout when it ends.

Stopping: Ctrl-C or SIGTERM (experiments.interrupt, installed here, in the main thread), or
an error in any sweep's thread, aborts the shared executor: the workers are ended at once,
every sweep that had started consolidates its folder and writes its metadata (marked
interrupted) as a sweep of its own does on Ctrl-C, the sweeps not started are not touched,
and the interruption (or the first error) is raised here once all threads are done.
"""

from __future__ import annotations

import sys
import threading
import time
from functools import partial
from pathlib import Path

import pandas as pd

from experiments.interrupt import terminate_as_interrupt
from experiments.paths import results_dir_of
from experiments.run.context import RunContext
from experiments.sweep.driver import run_sweep, summary_table
from experiments.sweep.plan import Plan
from experiments.sweep.shared import PoolAborted, SharedExecutor

__all__ = ["run_sweeps"]

#: seconds between the main thread's looks at the sweeps' threads (signals land in between)
POLL = 0.2


def run_sweeps(plan: Plan, out, workers: int = 1, dask=None, run_fn=None,
               progress: bool = True, context: RunContext | None = None) -> dict:
    """Run the sweeps of ``plan`` into their folders under ``out``
    (experiments.paths.results_dir_of); {sweep name: runs.csv frame}. ``workers``, ``dask``,
    ``run_fn``, ``progress``, ``context``: as for :func:`~experiments.sweep.driver.run_sweep`.
    """
    out = Path(out)
    t0 = time.perf_counter()
    if dask is None and workers <= 1:
        board, n_workers = _Board(plan, False), 1
        for sw in plan.sweeps:
            runs = run_sweep(sw, results_dir_of(out, sw.name, sw.kind), workers=1,
                             run_fn=run_fn, progress=progress, context=context,
                             on_run=partial(board.on_run, sw.name))
            board.ended(sw, runs)
    else:
        with terminate_as_interrupt():
            shared = (SharedExecutor.dask(dask) if dask is not None
                      else SharedExecutor.pool(workers))
            with shared:
                board, n_workers = _Board(plan, progress), shared.workers
                _concurrently(plan, board, out, shared, run_fn, context)
    print(board.footer(time.perf_counter() - t0, n_workers), flush=True)
    return {sw.name: board.runs[sw.name] for sw in plan.sweeps if sw.name in board.runs}


class _Board:
    """What the sweeps' threads share: which sweeps ended, the first error, the output."""

    def __init__(self, plan: Plan, progress: bool):
        self.finished = {sw.name: threading.Event() for sw in plan.sweeps}
        self.stop = threading.Event()
        self.errors: list[BaseException] = []
        self.runs: dict[str, pd.DataFrame] = {}
        self._lock = threading.Lock()
        self._bar = None
        self._failed = 0
        self._new: set[tuple[str, str]] = set()  # (sweep, run id) stored by this call
        if progress:
            from tqdm.auto import tqdm

            self._bar = tqdm(total=sum(len(sw.scenes) for sw in plan.sweeps), unit="run",
                             desc="runs", dynamic_ncols=True, file=sys.stderr)

    def on_run(self, sweep: str, rid: str, status: str) -> None:
        """A run of ``sweep`` was found stored, stored or lost (run_sweep's ``on_run``)."""
        with self._lock:
            self._failed += status in ("failed", "lost")
            if status not in ("skipped", "lost"):
                self._new.add((sweep, rid))
            if self._bar is not None:
                self._bar.update(1)
                self._bar.set_postfix(failed=self._failed, refresh=False)

    def say(self, text: str) -> None:
        with self._lock:
            if self._bar is not None:
                self._bar.write(text, file=sys.stdout)
            else:
                print(text, flush=True)

    def ended(self, sw, runs: pd.DataFrame) -> None:
        """``sw`` has run (finishing step included): keep its table, print its summary."""
        self.runs[sw.name] = runs
        self.say(f"== {sw.name}\n{summary_table(runs, sw.axes)}")

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()

    def footer(self, wall: float, workers: int) -> str:
        """One line: the runs computed, their summed ``time.total`` and how busy the workers
        were (that sum over wall time x workers)."""
        busy = 0.0
        for name, runs in self.runs.items():
            if "time.total" in runs and len(runs):
                new = runs["run_id"].astype(str).isin({r for s, r in self._new if s == name})
                busy += float(pd.to_numeric(runs.loc[new, "time.total"],
                                            errors="coerce").fillna(0.0).sum())
        share = busy / (wall * workers) if wall > 0 else 0.0
        return (f"{len(self.runs)} sweeps and scenes, {len(self._new)} runs computed in "
                f"{wall:.1f} s wall on {workers} worker(s): {busy:.1f} s of run time "
                f"(time.total), {100 * share:.0f} % of the worker time")


def _drive(sw, board: _Board, plan: Plan, out: Path, shared: SharedExecutor, run_fn,
           context) -> None:
    """One sweep's thread: wait for the sweeps it needs, then run it on its lane."""
    try:
        for need in sorted(plan.needs[sw.name]):
            while not board.finished[need].wait(POLL):
                if board.stop.is_set():
                    return
        if board.stop.is_set():
            return
        board.ended(sw, run_sweep(sw, results_dir_of(out, sw.name, sw.kind),
                                  executor=shared.lane(plan.priority[sw.name]),
                                  run_fn=run_fn, progress=False, context=context,
                                  on_run=partial(board.on_run, sw.name)))
    except PoolAborted:
        pass
    except BaseException as exc:  # noqa: BLE001 - raised in the main thread
        board.errors.append(exc)
        board.stop.set()
    finally:
        board.finished[sw.name].set()


def _concurrently(plan: Plan, board: _Board, out: Path, shared: SharedExecutor, run_fn,
                  context) -> None:
    """Every sweep of ``plan`` in a thread of its own on ``shared``."""
    threads = [threading.Thread(target=_drive, name=f"heatsim-sweep-{sw.name}", daemon=True,
                                args=(sw, board, plan, out, shared, run_fn, context))
               for sw in plan.sweeps]
    try:
        for t in threads:
            t.start()
        for sw in plan.sweeps:
            while not board.finished[sw.name].wait(POLL):
                if board.stop.is_set():  # a sweep failed: stop the others
                    shared.close(abort=True)
    except BaseException:  # Ctrl-C, SIGTERM: the threads consolidate and end, then re-raise
        board.stop.set()
        shared.close(abort=True)
        _wait(board)
        raise
    finally:
        board.close()
    if board.errors:
        raise board.errors[0]


def _wait(board: _Board, grace: float = 60.0) -> None:
    """Wait up to ``grace`` seconds in all for every sweep's thread to end (they consolidate
    their folders). The threads' own ``finished`` events, not Thread.join: a join that a
    signal interrupts can leave the thread marked as stopped while it runs (Python 3.11)."""
    deadline = time.monotonic() + grace
    for done in board.finished.values():
        done.wait(max(0.0, deadline - time.monotonic()))
