"""The surface mass-spring baseline as closure "M" (the classic real-time model the paper argues
against; MODEL_SPEC §4 E without the thermal load).

Net internal force of Eq. 20 (m a + gamma v + g = F):

.. math::

    g_i = -\\sum_{j \\in N(i)} k_s (L_{ij} - L^0_{ij})\\, \\hat e_{ij}
          \\;[+\\; \\kappa_i (P_i - X_i)],\\qquad \\kappa_i = K_c A_i / A_c

with edge springs of stiffness ``k_s`` (N/m; ``ModelParameters.spring_stiffness``, None means
``young * thickness`` as for closure E) on the same edges as the heat net, and the optional
tether of closure A, switched on only when ``ModelParameters.K_c`` is given explicitly (None: no
tether, a pure mass-spring model). No heat source: ``source`` returns 0 and the closure declares
``uses_heat = False``.

Because it is a closure in ``heatsim.closures.CLOSURES``, the baseline runs through the same
``HeatAnalogyModel`` with the same supports (pinned), load protocols (force control at the
contact), integrators and automatic time step (§5, K_i = kappa_i + 2 sum_j k_s). The heat solve
is irrelevant to it: :func:`mass_spring_model` passes a :class:`NullHeatSolve` (constant T0, no
work), so a step costs only the spring forces and the update.
"""

from __future__ import annotations

import numpy as np

from heatsim.closures import Closure, register
from heatsim.forces import signed_incidence, spring_forces

__all__ = ["MassSpring", "NullHeatSolve", "mass_spring_model", "spring_stiffness_of"]


def spring_stiffness_of(params) -> float:
    """Edge spring k_s (N/m): ``params.spring_stiffness``, or E * h when None (§4 E)."""
    if params.spring_stiffness is not None:
        return float(params.spring_stiffness)
    return float(params.young * params.thickness)


@register("M")
class MassSpring(Closure):
    """M: edge springs (and an optional tether) only, no heat; the mass-spring baseline."""

    uses_heat = False
    restoring = True

    def __init__(self, model):
        super().__init__(model)
        p = model.params
        self.k_s = spring_stiffness_of(p)
        self.tether = p.K_c is not None
        edges = np.asarray(model.kernel.edges)
        self._i, self._j = edges[:, 0], edges[:, 1]
        self.D = signed_incidence(edges, len(model.X))
        d0 = model.X[self._j] - model.X[self._i]
        self.L0 = np.sqrt(np.einsum("ij,ij->i", d0, d0))
        degree = np.asarray(model.kernel.incidence.sum(axis=1)).ravel()
        self.K_s = 2.0 * self.k_s * degree
        self._zero = np.zeros_like(model.X)

    def source(self, F_vec, F_mag, P, V) -> float:
        return 0.0

    def thermal(self, P, T):
        return self._zero.copy()

    def thermal_stiffness(self, P, T):
        return np.zeros(len(self.model.X))

    def internal_force(self, P, V, T):
        d = P[self._j] - P[self._i]
        L = np.sqrt(np.einsum("ij,ij->i", d, d))
        g = spring_forces(d, L, self.L0, self.k_s, self.D)
        if self.tether:
            m = self.model
            g += m.kappa[:, None] * (P - m.X)
        return g

    def stiffness(self, P, T):
        K = self.K_s.copy()
        if self.tether:
            K += self.model.kappa
        return K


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


def mass_spring_model(mesh, supports, contact, params=None, options=None):
    """A ``HeatAnalogyModel`` with closure "M" and the no-op heat solve (the baseline).

    ``options`` may carry any closure; it is replaced by "M" (integrator, dt, tolerances kept).
    """
    from heatsim.model import HeatAnalogyModel
    from heatsim.parameters import ModelOptions, ModelParameters

    params = params if params is not None else ModelParameters()
    options = (options if options is not None else ModelOptions()).with_values(
        closure="M", saturation=False, heat="steady")
    return HeatAnalogyModel(mesh, supports, contact, params, options,
                            heat_solve=NullHeatSolve(mesh.n_nodes, params.T0))
