"""The no-op heat solve, for closures that use no heat (``uses_heat = False``, e.g. closure M)."""

from __future__ import annotations

import numpy as np

from heatsim.heat.base import HeatSolve

__all__ = ["NullHeatSolve"]


class NullHeatSolve(HeatSolve):
    """A heat solve that does nothing: T = T0 everywhere (the `HeatSolve` protocol of
    docs/CONTRACT.md), for closures that declare ``uses_heat = False``. Fused as heat mode
    "none" of the whole-step kernel (``fused_form = "none"``: no heat phase, T = T0), so such
    a closure runs in the fused kernel when its force form is covered (closure M,
    ``heatsim.realtime.fused``).

    Parameters
    ----------
    n : number of nodes; T0 : the constant temperature (K)
    """

    kind = "none"
    fused_form = "none"

    def __init__(self, n: int, T0: float = 0.0):
        self.n = int(n)
        self.T0 = float(T0)
        self._T = np.full(self.n, self.T0)
        self.stats = {"steps": 0}

    @property
    def T(self) -> np.ndarray:
        """The field ``(n,)`` (K): T0 unless `reset` set another."""
        return self._T

    def reset(self, T=None):
        """T0 everywhere (or the given T ``(n,)``); the step count restarts."""
        self._T = np.full(self.n, self.T0) if T is None else np.array(T, dtype=float)
        self.stats = {"steps": 0}

    def advance(self, P, q, dt):
        """Count a step; the field does not change. Returns T ``(n,)``."""
        self.stats["steps"] += 1
        return self._T

    def record_steps(self, steps: int, substeps: int = 1) -> None:
        """Count `steps` steps taken by another stepper (the fused kernel), as `advance` would."""
        self.stats["steps"] += int(steps)

    def explicit_bound(self, P=None) -> float:
        """inf: nothing to keep stable."""
        return float("inf")
