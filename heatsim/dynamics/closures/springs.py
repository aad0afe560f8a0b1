"""Closure E: edge springs plus the thermal load (docs/MODEL.md §4 E)."""

from __future__ import annotations

from heatsim.dynamics.closures.base import Closure, register
from heatsim.dynamics.forces import SpringNet, spring_stiffness_of


@register("E")
class EdgeSprings(Closure):
    """E: g = g^th - sum_j k_s (L_ij - L0_ij) e_ij (§4 E), the mass-spring comparison."""

    def __init__(self, ctx):
        super().__init__(ctx)
        self.springs = SpringNet(ctx.edges, ctx.incidence, ctx.X, spring_stiffness_of(ctx.params))
        self.k_s, self.D, self.L0, self.K_s = (self.springs.k_s, self.springs.D,
                                               self.springs.L0, self.springs.K_s)

    def internal_force(self, P, V, T):
        g = self.thermal(P, T)
        g += self.springs.forces(P)
        return g

    def stiffness(self, P, T):
        return self.thermal_stiffness(P, T) + self.K_s
