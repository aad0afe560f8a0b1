"""Closure T: temperature-driven target displacement, kinematic contact (docs/MODEL.md §4 T)."""

from __future__ import annotations

import numpy as np

from heatsim.dynamics.closures.base import Closure, register
from heatsim.dynamics.forces import saturate_temperature


@register("T")
class TargetDisplacement(Closure):
    """T: kinematic contact P_c = X_c + S_H F_hat; g_i = kappa_i (P_i - P_i*) (§4 T).

    Heat on the rest geometry; theta_i = (T_i - T0)/(T_c - T0) (saturated T when S is on),
    target P_i* = X_i + S_H theta_i d_i with d_i = F_hat ("force") or the rest normal
    oriented with the load ("normal": -n_i under compression); option theta^(1/2) ("energy map").
    Eq. 17-19 are not used.
    """

    rest_geometry = True
    kinematic_contact = True
    fused_form = "target"  # heatsim.realtime.fused: the tether to the targets, contact placed
    saturation = True

    def __init__(self, ctx):
        super().__init__(ctx)
        self._S = 0.0
        self._dir = np.zeros(3)

    def contact_target(self, F_vec, F_mag):
        ctx = self.ctx
        if F_mag == 0.0:
            self._S, self._dir = 0.0, np.zeros(3)
            return ctx.X[ctx.contact].copy()
        self._dir = F_vec / F_mag
        self._S = ctx.source.displacement(F_mag)
        return ctx.X[ctx.contact] + self._S * self._dir

    def targets(self, T):
        ctx = self.ctx
        T0 = ctx.params.T0
        if ctx.params.T_sat is not None:
            T = saturate_temperature(T, T0, ctx.params.T_sat)
        dTc = T[ctx.contact] - T0
        if self._S == 0.0 or dTc == 0.0:
            return ctx.X
        theta = np.clip((T - T0) / dTc, 0.0, None)
        if ctx.energy_map:
            theta = np.sqrt(theta)
        if ctx.target_direction == "force":
            d = self._dir[None, :]
        else:
            n = ctx.rest_normals
            s = 1.0 if float(np.dot(self._dir, n[ctx.contact])) >= 0.0 else -1.0
            d = s * n
        return ctx.X + (self._S * theta)[:, None] * d

    def internal_force(self, P, V, T):
        return self.ctx.kappa[:, None] * (P - self.targets(T))

    def stiffness(self, P, T):
        return self.ctx.kappa.copy()

    def bookkeeping(self, P, T, g, free) -> dict:
        """The tether to the targets is the whole force: ``sum_free_tether = sum_free g``."""
        return {"sum_free_tether": g[free].sum(axis=0)}
