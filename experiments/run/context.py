"""Where a run finds and keeps what lives beside its results: the run context.

A run function takes only its Scene; what depends on where the results go is the
:class:`RunContext` of the command that runs it: the folder in which ``model.calibration``
names are looked up (and the calibration study writes its records), and the folder of the FEM
solve cache (:mod:`experiments.run.fem_cache`; None: no cache). The sweep driver sends the
context with every task; :func:`experiments.run.runner.execute_run` makes it current for the
run (one run at a time per process), and :func:`current` reads it.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from experiments.calibration.records import CALIBRATION_DIR

__all__ = ["RunContext", "current", "active"]


@dataclass(frozen=True)
class RunContext:
    """calibration_dir : folder of the calibration records (default results/calibration);
    fem_cache : folder of cached FEM solves, or None (every solve is computed)."""

    calibration_dir: Path = CALIBRATION_DIR
    fem_cache: Path | None = None

    def __post_init__(self):
        object.__setattr__(self, "calibration_dir", Path(self.calibration_dir))
        if self.fem_cache is not None:
            object.__setattr__(self, "fem_cache", Path(self.fem_cache))

    @classmethod
    def for_results(cls, root) -> RunContext:
        """The context of a results root: ``<root>/calibration`` and ``<root>/fem_cache``."""
        root = Path(root)
        return cls(root / "calibration", root / "fem_cache")


_STACK: list[RunContext] = [RunContext()]


def current() -> RunContext:
    """The context of the run in progress (the default one outside a run)."""
    return _STACK[-1]


@contextmanager
def active(context: RunContext | None) -> Iterator[RunContext]:
    """Make ``context`` current inside the ``with`` block (None: keep the current one)."""
    if context is None:
        yield current()
        return
    _STACK.append(context)
    try:
        yield context
    finally:
        _STACK.pop()
