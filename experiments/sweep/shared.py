"""One set of workers for many sweeps at once: the shared executor of ``heatsim reproduce``.

:class:`SharedExecutor` runs the runs of several sweeps, each driven by its own thread
(experiments.reproduce), on one set of workers made once and closed once: a local pool of N
spawned processes (:meth:`SharedExecutor.pool`) or one Dask client
(:meth:`SharedExecutor.dask`). Each sweep takes a :meth:`~SharedExecutor.lane` with a
priority: an executor with the interface of experiments.sweep.executors (``map_unordered``)
whose ``close`` does nothing, as the sweep driver does not own it.

Scheduling: at most ``slots`` runs are in the workers at a time (N for the pool; for Dask the
worker threads the scheduler has when the executor is made). When one finishes, a dispatcher
thread sends the waiting run of the highest priority (ties: the first submitted), so that the
runs of a sweep on the critical path that becomes ready late (its calibration records written)
still go before the short runs queued earlier. The order changes nothing in a run's result.

A worker process that dies breaks a process pool: the runs then in the workers come back as
:class:`~experiments.sweep.executors.WorkerLost` (stored by nobody: rerun to resume, as in a
sweep of its own) and a new pool is spawned for the runs still waiting.

Stopping: ``close(abort=True)`` (Ctrl-C or SIGTERM of the command, or a sweep that failed)
drops the waiting runs, ends the worker processes at once (terminate, then kill; Dask: the
tasks are cancelled) and makes every lane's ``map_unordered`` raise :class:`PoolAborted` in
its thread, so that each sweep driver consolidates its folder as it does on Ctrl-C.
``close()`` waits for the workers to exit.
"""

from __future__ import annotations

import concurrent.futures as cf
import heapq
import itertools
import multiprocessing as mp
import queue
import threading
import uuid
from collections.abc import Callable, Iterable, Iterator
from functools import partial

from experiments.sweep.executors import DaskExecutor, WorkerLost, shutdown_pool, spawn_pool
from heatsim.errors import ParameterError

__all__ = ["SharedExecutor", "Lane", "PoolAborted"]


class PoolAborted(KeyboardInterrupt):
    """The shared executor was stopped (``close(abort=True)``) while a lane waited for runs:
    the sweep is interrupted, as by Ctrl-C."""


class _Call:
    """One ``map_unordered`` call: the queue its results arrive on, and how many it waits for."""

    def __init__(self):
        self.results: queue.SimpleQueue = queue.SimpleQueue()
        self.owed = 0


class _PoolBackend:
    """A local pool of ``workers`` spawned processes, spawned again when a worker died."""

    name = "pool"

    def __init__(self, workers: int):
        self.slots = int(workers)
        self._before = {p.pid for p in mp.active_children()}
        self._pool: cf.ProcessPoolExecutor | None = None
        self.respawns = 0

    def submit(self, func: Callable, arg, key: str):
        if self._pool is None:
            self._pool = spawn_pool(self.slots)
        try:
            return self._pool.submit(func, arg)
        except cf.process.BrokenProcessPool:  # a worker died: a new pool for the rest
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = spawn_pool(self.slots)
            self.respawns += 1
            return self._pool.submit(func, arg)

    @staticmethod
    def result(fut):
        try:
            return fut.result()
        except cf.process.BrokenProcessPool as exc:
            return WorkerLost(f"worker process died: {exc}")

    def close(self, abort: bool, futures=()) -> None:
        pool, self._pool = self._pool, None
        shutdown_pool(pool, abort, self._before)


class _DaskBackend:
    """A Dask client (an address is connected to, and closed with the executor)."""

    name = "dask"

    def __init__(self, dask):
        self._executor = DaskExecutor(dask)
        self.client = self._executor.client
        self.slots = max(1, sum(self.client.nthreads().values()))

    def submit(self, func: Callable, arg, key: str):
        return self.client.submit(func, arg, key=f"heatsim-run-{key}-{uuid.uuid4().hex[:8]}",
                                  pure=False)

    @staticmethod
    def result(fut):
        try:
            return fut.result()
        except Exception as exc:  # noqa: BLE001 - a worker died or the scheduler lost it
            return WorkerLost(f"dask task lost: {type(exc).__name__}: {exc}")

    def close(self, abort: bool, futures=()) -> None:
        if abort and futures:
            self.client.cancel(list(futures))
        self._executor.close()


class SharedExecutor:
    """Workers shared by the sweeps of one command; see the module docstring. Make it with
    :meth:`pool` or :meth:`dask`; use it as a context manager (an exception leaving the block
    aborts it, a normal end closes it) or call :meth:`close`."""

    def __init__(self, backend):
        self._backend = backend
        self.name = f"shared {backend.name}"
        self.workers = backend.slots
        self._cond = threading.Condition()
        self._heap: list = []
        self._seq = itertools.count()
        self._calls: set[_Call] = set()
        self._inflight: dict[int, object] = {}  # slot token -> future (None until submitted)
        self._tokens = itertools.count()
        self._state = "open"
        self._dispatcher = threading.Thread(target=self._dispatch, daemon=True,
                                            name="heatsim-shared-dispatch")
        self._dispatcher.start()

    @classmethod
    def pool(cls, workers: int) -> SharedExecutor:
        """A shared local pool of ``workers`` (>= 1) spawned processes."""
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise ParameterError(f"workers must be an integer >= 1, got {workers!r}")
        return cls(_PoolBackend(workers))

    @classmethod
    def dask(cls, dask) -> SharedExecutor:
        """A shared Dask executor (``dask``: a scheduler address or a distributed.Client)."""
        return cls(_DaskBackend(dask))

    def lane(self, priority: float = 0.0) -> Lane:
        """An executor for one sweep whose runs go at ``priority`` (higher first)."""
        return Lane(self, priority)

    def map_unordered(self, func: Callable, items: Iterable[tuple[str, object]],
                      priority: float = 0.0) -> Iterator:
        """``(key, func(arg))`` for each ``(key, arg)`` of ``items``, in completion order;
        the runs wait for a free slot behind the runs of higher priority. Raises
        :class:`PoolAborted` when the executor is aborted."""
        call = _Call()
        with self._cond:
            if self._state != "open":
                raise PoolAborted(f"the {self.name} executor is closed")
            for key, arg in items:
                heapq.heappush(self._heap, (-float(priority), next(self._seq), call, key,
                                            func, arg))
                call.owed += 1
            self._calls.add(call)
            self._cond.notify_all()
        try:
            while call.owed:
                kind, key, value = call.results.get()
                if kind == "abort":
                    raise PoolAborted(f"the {self.name} executor was stopped")
                call.owed -= 1
                if kind == "error":
                    raise value
                yield key, value
        finally:
            with self._cond:
                self._calls.discard(call)
                if any(e[2] is call for e in self._heap):  # the caller stopped early
                    self._heap = [e for e in self._heap if e[2] is not call]
                    heapq.heapify(self._heap)

    def _dispatch(self) -> None:
        """Dispatcher thread: send the waiting run of highest priority when a slot is free."""
        while True:
            with self._cond:
                while self._state == "open" and not (
                        self._heap and len(self._inflight) < self._backend.slots):
                    self._cond.wait()
                if self._state != "open":
                    return
                _, _, call, key, func, arg = heapq.heappop(self._heap)
                token = next(self._tokens)
                self._inflight[token] = None
            try:
                fut = self._backend.submit(func, arg, key)
            except Exception as exc:  # noqa: BLE001 - handed to the sweep that asked
                self._release(token)
                call.results.put(("error", key, exc))
                continue
            with self._cond:
                if token in self._inflight:  # not finished already
                    self._inflight[token] = fut
            fut.add_done_callback(partial(self._done, token, call, key))

    def _release(self, token: int) -> bool:
        """Free the slot of ``token``; whether results are still wanted (not aborted)."""
        with self._cond:
            self._inflight.pop(token, None)
            self._cond.notify_all()
            return self._state != "aborted"

    def _done(self, token: int, call: _Call, key: str, fut) -> None:
        """A run finished (in a thread of the back end): free its slot, hand its result on."""
        if not self._release(token):
            return
        try:
            item = ("result", key, self._backend.result(fut))
        except cf.CancelledError:
            return
        except BaseException as exc:  # noqa: BLE001 - re-raised in the sweep's thread
            item = ("error", key, exc)
        call.results.put(item)

    def close(self, abort: bool = False) -> None:
        """End the executor (once; later calls do nothing). ``abort``: drop the waiting runs,
        end the workers at once and make every waiting lane raise :class:`PoolAborted`;
        otherwise wait for the runs in the workers and for the workers to exit."""
        with self._cond:
            if self._state != "open":
                return
            self._state = "aborted" if abort else "closed"
            self._heap.clear()
            calls, self._calls = list(self._calls), set()
            futures = [f for f in self._inflight.values() if f is not None]
            self._cond.notify_all()
        self._dispatcher.join()
        if abort:
            for call in calls:
                call.results.put(("abort", None, None))
        self._backend.close(abort, futures)
        if not abort:  # a lane still waiting would wait for ever
            for call in calls:
                call.results.put(("abort", None, None))

    def __enter__(self) -> SharedExecutor:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close(abort=exc_type is not None)


class Lane:
    """One sweep's view of a :class:`SharedExecutor`: ``map_unordered`` at the lane's priority;
    ``close`` does nothing (the executor's owner closes it)."""

    def __init__(self, shared: SharedExecutor, priority: float):
        self._shared = shared
        self.priority = float(priority)
        self.name = shared.name
        self.workers = shared.workers

    def map_unordered(self, func: Callable, items: Iterable[tuple[str, object]]) -> Iterator:
        return self._shared.map_unordered(func, items, self.priority)

    def close(self, abort: bool = False) -> None:
        pass
