"""The surface mass-spring baseline as closure "M" (the classic real-time model the paper argues
against; docs/MODEL.md §4 E without the thermal load).

Net internal force of Eq. 20 (m a + gamma v + g = F):

.. math::

    g_i = -\\sum_{j \\in N(i)} k_s (L_{ij} - L^0_{ij})\\, \\hat e_{ij}
          \\;[+\\; \\kappa_i (P_i - X_i)],\\qquad \\kappa_i = K_c A_i / A_c

with edge springs of stiffness ``k_s`` (N/m; ``ModelParameters.spring_stiffness``, None means
``young * thickness`` as for closure E) on the same edges as the heat net, and the optional
tether of closure A, switched on only when ``ModelParameters.K_c`` is given explicitly (None: no
tether, a pure mass-spring model). No heat source: ``source`` returns 0 and the closure declares
``uses_heat = False``.

Because it is a closure in ``heatsim.dynamics.closures.CLOSURES``, the baseline runs through
the same ``HeatAnalogyModel`` with the same supports (pinned), load protocols (force control at the
contact), integrators and automatic time step (§5, K_i = kappa_i + 2 sum_j k_s). The heat solve
is irrelevant to it: `heatsim.model.mass_spring.mass_spring_model` passes a
`heatsim.heat.null.NullHeatSolve` (constant T0, no work), so a step costs only the spring forces
and the update.
"""

from __future__ import annotations

import numpy as np

from heatsim.dynamics.closures.base import Closure, register
from heatsim.dynamics.forces import SpringNet, spring_stiffness_of

__all__ = ["MassSpring"]


@register("M")
class MassSpring(Closure):
    """M: edge springs (and an optional tether) only, no heat; the mass-spring baseline."""

    uses_heat = False
    restoring = True
    #: the fused kernel's spring phase (heatsim.realtime.fused); "springs_tethered" on an
    #: instance whose tether is on
    fused_form = "springs"

    def __init__(self, ctx):
        super().__init__(ctx)
        self.springs = SpringNet(ctx.edges, ctx.incidence, ctx.X, spring_stiffness_of(ctx.params))
        self.k_s, self.D, self.L0, self.K_s = (self.springs.k_s, self.springs.D,
                                               self.springs.L0, self.springs.K_s)
        self.tether = ctx.params.K_c is not None
        if self.tether:
            self.fused_form = "springs_tethered"
        self._zero = np.zeros_like(ctx.X)

    def source(self, F_vec, F_mag, P, V) -> float:
        return 0.0

    def thermal(self, P, T):
        return self._zero.copy()

    def thermal_stiffness(self, P, T):
        return np.zeros(len(self.ctx.X))

    def internal_force(self, P, V, T):
        g = self.springs.forces(P)
        if self.tether:
            ctx = self.ctx
            g += ctx.kappa[:, None] * (P - ctx.X)
        return g

    def stiffness(self, P, T):
        K = self.K_s.copy()
        if self.tether:
            K += self.ctx.kappa
        return K
