"""Closure A (default): the thermal force plus a tether to the rest position (MODEL_SPEC §4 A)."""

from __future__ import annotations

from heatsim.dynamics.closures.base import Closure, register


@register("A")
class Tethered(Closure):
    """A (default): g = g^th + kappa_i (P_i - X_i), kappa_i = K_c A_i / A_c (§4 A)."""

    def internal_force(self, P, V, T):
        m = self.model
        Pg = m.X if m.force_geometry_rest else P
        return m.kernel(T, Pg, m.edge_weights_at(Pg), kappa=m.kappa, X=m.X, P_tether=P)

    def stiffness(self, P, T):
        return self.thermal_stiffness(P, T) + self.model.kappa
