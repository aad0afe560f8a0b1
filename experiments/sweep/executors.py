"""Executors: run a function over many items and yield results as they finish.

Three back ends with one interface, ``executor.map_unordered(func, items)`` -> iterator of
``(item_key, result)`` in completion order:

- :class:`SerialExecutor`: in this process (``--workers 1``), the reference behaviour.
- :class:`PoolExecutor`: a local process pool (``--workers N``, spawn start method, so the
  workers do not inherit threads or open files of the parent).
- :class:`DaskExecutor`: a Dask distributed scheduler (``--dask tcp://host:port``).

The function must be picklable (a module-level function) and must not raise: the runner
wraps the user's run function so that every failure comes back as a result row.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing as mp
from collections.abc import Callable, Iterable, Iterator

__all__ = ["SerialExecutor", "PoolExecutor", "DaskExecutor", "make_executor", "WorkerLost"]


class WorkerLost(RuntimeError):
    """A worker process died (killed, out of memory) before it returned a result."""


class SerialExecutor:
    """Run items one after the other in this process."""

    name = "serial"

    def map_unordered(self, func: Callable, items: Iterable[tuple[str, object]]) -> Iterator:
        for key, arg in items:
            yield key, func(arg)

    def close(self) -> None:
        pass


class PoolExecutor:
    """A local process pool of ``workers`` processes."""

    name = "pool"

    def __init__(self, workers: int):
        self.workers = int(workers)
        self._pool: cf.ProcessPoolExecutor | None = None

    def map_unordered(self, func: Callable, items: Iterable[tuple[str, object]]) -> Iterator:
        self._pool = cf.ProcessPoolExecutor(self.workers, mp_context=mp.get_context("spawn"))
        futures = {self._pool.submit(func, arg): key for key, arg in items}
        try:
            for fut in cf.as_completed(futures):
                key = futures[fut]
                try:
                    yield key, fut.result()
                except cf.process.BrokenProcessPool as exc:
                    yield key, WorkerLost(f"worker process died: {exc}")
        finally:
            for fut in futures:
                fut.cancel()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


class DaskExecutor:
    """Submit items to a Dask distributed scheduler at ``address`` (or a Client)."""

    name = "dask"

    def __init__(self, address):
        from distributed import Client

        self._own = not hasattr(address, "submit")
        self.client = Client(address) if self._own else address

    def map_unordered(self, func: Callable, items: Iterable[tuple[str, object]]) -> Iterator:
        from distributed import as_completed

        futures = {}
        for key, arg in items:
            fut = self.client.submit(func, arg, key=f"heatsim-run-{key}", pure=False)
            futures[fut.key] = (key, fut)
        try:
            for fut in as_completed([f for _, f in futures.values()]):
                key = futures[fut.key][0]
                try:
                    yield key, fut.result()
                except Exception as exc:  # a worker died or the scheduler lost the task
                    yield key, WorkerLost(f"dask task lost: {type(exc).__name__}: {exc}")
        finally:
            for _, f in futures.values():
                f.cancel()

    def close(self) -> None:
        if self._own:
            self.client.close()


def make_executor(workers: int = 1, dask=None):
    """``dask`` (an address or Client) wins; otherwise serial for 1 worker, else a pool."""
    if dask is not None:
        return DaskExecutor(dask)
    if workers is None or workers <= 1:
        return SerialExecutor()
    return PoolExecutor(workers)
