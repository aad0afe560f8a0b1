"""Closure A (default): the thermal force plus a tether to rest (docs/MODEL.md §4 A)."""

from __future__ import annotations

import warnings

import numpy as np

from heatsim.dynamics.closures.base import Closure, register
from heatsim.errors import SnapThroughWarning


@register("A")
class Tethered(Closure):
    """A (default): g = g^th + kappa_i (P_i - X_i), kappa_i = K_c A_i / A_c (§4 A)."""

    saturation = True
    fused_form = "tethered"

    def internal_force(self, P, V, T):
        return self.ctx.thermal(P, T, kappa=self.ctx.kappa)

    def stiffness(self, P, T):
        return self.thermal_stiffness(P, T) + self.ctx.kappa

    def check_load(self, F_mag: float, d_hat, stacklevel: int = 2) -> None:
        """docs/MODEL.md §6: warn when the contact's negative stiffness 1.73 Q / Lbar^2 (F4,
        Q = q_c A_c) exceeds 0.5 kappa_c (A snaps through near 1.73 Q / L^2 = kappa_c)."""
        if F_mag <= 0:
            return
        ctx = self.ctx
        Q = abs(self.source_bound(F_mag * np.asarray(d_hat, float), F_mag)) * ctx.A_c
        neg = 1.73 * Q / ctx.L_bar**2
        kc = float(ctx.kappa[ctx.contact])
        if neg > 0.5 * kc:
            warnings.warn(
                f"load |F| = {F_mag:.4g} N: the contact's thermal negative stiffness "
                f"1.73 Q/L^2 = {neg:.4g} N/m exceeds 0.5 kappa_c = {0.5 * kc:.4g} N/m; closure "
                f"A may snap through near |F| = {F_mag * np.sqrt(kc / neg):.4g} N "
                f"(docs/MODEL.md §4 A, §6)", SnapThroughWarning, stacklevel=stacklevel + 1)

    def bookkeeping(self, P, T, g, free) -> dict:
        """``sum_free_g_th`` and the tether sum ``sum_free kappa (P - X)``."""
        out = super().bookkeeping(P, T, g, free)
        ctx = self.ctx
        out["sum_free_tether"] = (ctx.kappa[free, None] * (P[free] - ctx.X[free])).sum(axis=0)
        return out
