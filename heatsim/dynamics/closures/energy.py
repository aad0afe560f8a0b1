"""Closure W: the energy-limited (power) source, no restoring term (MODEL_SPEC §4 W)."""

from __future__ import annotations

import numpy as np

from heatsim.dynamics.closures.base import Closure, register


@register("W")
class EnergyLimited(Closure):
    """W: power source q_c = max(0, F . V_c)/A_c, transient heat draining into B (§4 W).

    No restoring term: creeps under constant load, keeps a permanent set (drift detected).
    """

    restoring = False

    def source(self, F_vec, F_mag, P, V):
        m = self.model
        return max(0.0, float(np.dot(F_vec, V[m.contact]))) / m.A_c
