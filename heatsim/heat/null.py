"""The no-op heat solve, for closures that use no heat (``uses_heat = False``, e.g. closure M)."""

from __future__ import annotations

import numpy as np

__all__ = ["NullHeatSolve"]


class NullHeatSolve:
    """A heat solve that does nothing: T = T0 everywhere (the HeatSolve protocol of
    docs/CONTRACT.md), for closures that declare ``uses_heat = False``."""

    def __init__(self, n: int, T0: float = 0.0):
        self.n = int(n)
        self.T0 = float(T0)
        self.T = np.full(self.n, self.T0)
        self.stats = {"steps": 0}

    def reset(self, T=None):
        self.T = np.full(self.n, self.T0) if T is None else np.array(T, dtype=float)
        self.stats = {"steps": 0}

    def advance(self, P, q, dt):
        self.stats["steps"] += 1
        return self.T

    def explicit_bound(self, P) -> float:
        return float("inf")
