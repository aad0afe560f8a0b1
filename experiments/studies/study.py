"""A study: what a run of ``study.kind`` computes, and what is derived from its runs.

A :class:`Study` names a run function (``Scene -> RunResult``, module level so that it
pickles to pool and Dask workers) and, optionally, the study's finishing step, its section of
REPORT.md, a check before anything runs, and the calibration records it writes. Every study
runs through the same sweep driver, executors and store (experiments.sweep.driver): resume,
metadata and the executors are the same for all. The finishing step runs after the sweep, on
the stored runs only, and writes the derived tables with the atomic writer.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

__all__ = ["Study"]


@dataclass(frozen=True)
class Study:
    """One value of ``study.kind``.

    kind : the value of ``study.kind``; run : ``Scene -> RunResult``;
    finish : ``(sweep, store, context) -> dict`` or None: derive the study's tables from the
    stored runs of ``sweep`` in ``store`` (experiments.sweep.store.ResultStore); the dict goes
    into metadata.json under ``study``;
    report : ``results_dir -> str`` or None: the study's Markdown section of REPORT.md, from
    its tables only ('' when they are missing);
    preflight : ``(Scene, pending) -> None`` or None: extra checks of a scene before anything
    runs (raise SceneError); ``pending`` is {calibration record: closure} of the records that
    studies run earlier will write (pass it on to experiments.run.build.preflight);
    provides : ``Scene -> {record name: closure}`` or None: the calibration records a run
    writes (a sweep run after it may name them in model.calibration).
    """

    kind: str
    run: Callable
    finish: Callable | None = None
    report: Callable | None = None
    preflight: Callable | None = None
    provides: Callable | None = None
    doc: str = ""
