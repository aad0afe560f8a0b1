"""Executors: run a function over many items and yield results as they finish.

Three back ends with one interface, ``executor.map_unordered(func, items)`` -> iterator of
``(item_key, result)`` in completion order:

- :class:`SerialExecutor`: in this process (``--workers 1``), the reference behaviour.
- :class:`PoolExecutor`: a local process pool (``--workers N``, spawn start method, so the
  workers do not inherit threads or open files of the parent).
- :class:`DaskExecutor`: a Dask distributed scheduler (``--dask tcp://host:port``).

(One pool shared by several sweeps at once, with priorities: experiments.sweep.shared.)

The function must be picklable (a module-level function) and must not raise: the runner
wraps the user's run function so that every failure comes back as a result row.

Stopping: ``executor.close(abort=True)`` (the sweep was interrupted: Ctrl-C or SIGTERM)
cancels what has not started and ends the pool's worker processes at once (terminate, then
kill); each pool worker also watches its parent and exits when the parent is gone (a SIGKILL
of the sweep leaves no worker behind, and with the workers gone multiprocessing's resource
tracker exits too). A Dask scheduler address is parsed and connected to, with a timeout of
:data:`DASK_CONNECT_TIMEOUT` seconds, when the executor is made: before anything is written.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing as mp
import os
import re
import threading
import time
from collections.abc import Callable, Iterable, Iterator

from heatsim.errors import ParameterError

__all__ = ["SerialExecutor", "PoolExecutor", "DaskExecutor", "make_executor", "WorkerLost",
           "DASK_CONNECT_TIMEOUT", "parse_dask_address", "connect_dask", "spawn_pool",
           "shutdown_pool", "end_processes"]

#: seconds to wait for a Dask scheduler to answer
DASK_CONNECT_TIMEOUT = 10.0
#: seconds between a pool worker's checks that its parent is alive
PARENT_POLL = 0.5

_ADDRESS = re.compile(r"^(?:(?P<scheme>tcp|tls|ws|wss|ucx)://)?"
                      r"(?P<host>\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+):(?P<port>\d{1,5})$")


class WorkerLost(RuntimeError):
    """A worker process died (killed, out of memory) before it returned a result."""


class SerialExecutor:
    """Run items one after the other in this process."""

    name = "serial"

    def map_unordered(self, func: Callable, items: Iterable[tuple[str, object]]) -> Iterator:
        for key, arg in items:
            yield key, func(arg)

    def close(self, abort: bool = False) -> None:
        pass


def _watch_parent(parent: int) -> None:
    """Pool worker initializer: exit when the parent process is gone (reparented)."""

    def watch():
        while os.getppid() == parent:
            time.sleep(PARENT_POLL)
        os._exit(1)

    threading.Thread(target=watch, name="heatsim-parent-watch", daemon=True).start()


class PoolExecutor:
    """A local process pool of ``workers`` processes."""

    name = "pool"

    def __init__(self, workers: int):
        self.workers = int(workers)
        self._pool: cf.ProcessPoolExecutor | None = None
        self._before: set[int] = set()

    def map_unordered(self, func: Callable, items: Iterable[tuple[str, object]]) -> Iterator:
        self._before = {p.pid for p in mp.active_children()}
        self._pool = spawn_pool(self.workers)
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

    def close(self, abort: bool = False) -> None:
        """Shut the pool down: wait for the workers (normal end), or, with ``abort``, end
        them at once (the worker processes this pool started: terminate, then kill)."""
        pool, self._pool = self._pool, None
        shutdown_pool(pool, abort, self._before)


def spawn_pool(workers: int) -> cf.ProcessPoolExecutor:
    """A process pool of ``workers`` spawned processes, each watching this process
    (:func:`_watch_parent`)."""
    return cf.ProcessPoolExecutor(int(workers), mp_context=mp.get_context("spawn"),
                                  initializer=_watch_parent, initargs=(os.getpid(),))


def shutdown_pool(pool: cf.ProcessPoolExecutor | None, abort: bool, before: set[int]) -> None:
    """Shut ``pool`` down (None: nothing to do): wait for its workers (normal end), or, with
    ``abort``, end at once the worker processes started since ``before`` (the pids of this
    process's children before the pool was made)."""
    if pool is None:
        return
    if not abort:
        pool.shutdown(wait=True, cancel_futures=True)
        return
    workers = [p for p in mp.active_children() if p.pid not in before]
    pool.shutdown(wait=False, cancel_futures=True)
    end_processes(workers)
    pool.shutdown(wait=True)


def end_processes(procs, grace: float = 5.0) -> None:
    """End the processes ``procs`` (multiprocessing children) at once: terminate, wait up to
    ``grace`` seconds in all, then kill those still alive."""
    for p in procs:
        p.terminate()
    deadline = time.monotonic() + grace
    for p in procs:
        p.join(max(0.0, deadline - time.monotonic()))
        if p.is_alive():
            p.kill()
            p.join(1.0)


def parse_dask_address(address: str) -> str:
    """``address`` if it reads as a scheduler address (``tcp://host:port``, ``host:port``,
    ``tls://...``), else a ParameterError naming it."""
    m = _ADDRESS.match(address.strip()) if isinstance(address, str) else None
    if m is None or not 0 < int(m["port"]) < 65536:
        raise ParameterError(f"--dask must be a scheduler address such as "
                             f"tcp://host:8786, got {address!r}")
    return address.strip()


def connect_dask(address: str, timeout: float | None = None):
    """A ``distributed.Client`` connected to ``address`` within ``timeout`` seconds (default
    :data:`DASK_CONNECT_TIMEOUT`); ParameterError naming the address when none answers."""
    from distributed import Client

    address = parse_dask_address(address)
    timeout = DASK_CONNECT_TIMEOUT if timeout is None else timeout
    try:
        return Client(address, timeout=timeout)
    except (OSError, TimeoutError, ValueError) as exc:
        raise ParameterError(f"--dask {address}: no Dask scheduler answered within "
                             f"{timeout:g} s ({type(exc).__name__}: {exc})") from None


class DaskExecutor:
    """Submit items to a Dask distributed scheduler at ``address`` (or a Client)."""

    name = "dask"

    def __init__(self, address):
        self._own = not hasattr(address, "submit")
        self.client = connect_dask(address) if self._own else address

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

    def close(self, abort: bool = False) -> None:
        if self._own:
            self.client.close()


def make_executor(workers: int = 1, dask=None):
    """``dask`` (an address or Client) wins; otherwise serial for 1 worker, else a pool."""
    if dask is not None:
        return DaskExecutor(dask)
    if workers is None or workers <= 1:
        return SerialExecutor()
    return PoolExecutor(workers)
