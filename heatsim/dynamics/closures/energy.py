"""Closure W: the energy-limited (power) source, no restoring term (docs/MODEL.md §4 W)."""

from __future__ import annotations

import numpy as np

from heatsim.dynamics.closures.base import Closure, register
from heatsim.dynamics.source import source_magnitude


@register("W")
class EnergyLimited(Closure):
    """W: power source q_c = max(0, F . V_c)/A_c, transient heat draining into B (§4 W).

    No restoring term: creeps under constant load, keeps a permanent set (drift detected).
    Needs a transient heat solve (default implicit).
    """

    restoring = False
    default_heat = "implicit"
    transient_heat_only = True

    def source(self, F_vec, F_mag, P, V):
        ctx = self.ctx
        return max(0.0, float(np.dot(F_vec, V[ctx.contact]))) / ctx.A_c

    def source_bound(self, F_vec, F_mag) -> float:
        """The power F . V_c with the terminal speed |F| / gamma_c, or the Hooke value."""
        ctx = self.ctx
        return max(F_mag**2 / (ctx.contact_damping * ctx.A_c),
                   source_magnitude("hooke", F_mag, ctx.A_c, ctx.K_H))
