"""Closure E: edge springs plus the thermal load (MODEL_SPEC §4 E)."""

from __future__ import annotations

import numpy as np

from heatsim.dynamics.closures.base import Closure, register
from heatsim.dynamics.forces import signed_incidence, spring_forces, spring_stiffness_of


@register("E")
class EdgeSprings(Closure):
    """E: g = g^th - sum_j k_s (L_ij - L0_ij) e_ij (§4 E), the mass-spring comparison."""

    def __init__(self, model):
        super().__init__(model)
        p = model.params
        self.k_s = spring_stiffness_of(p)
        edges = model.kernel.edges
        self.D = signed_incidence(edges, len(model.X))
        d0 = model.X[edges[:, 1]] - model.X[edges[:, 0]]
        self.L0 = np.sqrt(np.einsum("ij,ij->i", d0, d0))
        self.K_s = 2.0 * self.k_s * np.asarray(model.kernel.incidence.sum(axis=1)).ravel()

    def internal_force(self, P, V, T):
        g = self.thermal(P, T)
        edges = self.model.kernel.edges
        d = P[edges[:, 1]] - P[edges[:, 0]]
        L = np.sqrt(np.einsum("ij,ij->i", d, d))
        g += spring_forces(d, L, self.L0, self.k_s, self.D)
        return g

    def stiffness(self, P, T):
        return self.thermal_stiffness(P, T) + self.K_s
