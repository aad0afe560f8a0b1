"""The automatic time step of a model (docs/MODEL.md §5).

The per-node bound of the damped oscillator m_i, gamma_i, K_i
(``heatsim.dynamics.integrate.stable_time_step``) with K_i the closure's stiffness bound at
the steady temperature of the peak load on the rest geometry (an upper bound of the
transient), and the speed limit ``|V| dt <= speed_fraction * L_min`` with the terminal speed
``|F| / gamma_c``. The steady temperature is linear in q_c on the rest geometry, so one solve
for q_c = 1 (cached) serves every load: ``T = T0 + q_c theta_unit``.
"""

from __future__ import annotations

import numpy as np

from heatsim.dynamics.integrate import check_time_step, stable_time_step
from heatsim.model.heat_setup import make_model_heat_solve

__all__ = ["TimeStepBounds"]


class TimeStepBounds:
    """Stiffness and time-step bounds of one model (§5); caches the unit steady field.

    Parameters
    ----------
    model : HeatAnalogyModel (closure, masses, damping, mech_free, options, L_min, heat)
    """

    def __init__(self, model):
        self.model = model
        self._probe_heat = None
        self._theta_unit = None

    def stiffness(self, F_mag: float, direction=(0.0, 0.0, -1.0), P=None, T=None):
        """Per-node K_i (N/m) for a load |F| = F_mag: from (P, T) when given, else from the
        steady temperature of that load on the rest geometry (upper bound of the transient)."""
        m = self.model
        if T is None:
            d = np.asarray(direction, float)
            d = d / np.linalg.norm(d)
            q = m.closure.source_bound(F_mag * d, F_mag)
            T = m.params.T0 + q * self.unit_temperature() if q != 0.0 else \
                np.full(m.n, m.params.T0)
            P = m.X
        return m.closure.stiffness(m.X if P is None else P, T)

    def unit_temperature(self) -> np.ndarray:
        """Steady T - T0 (n,) for q_c = 1 on the rest geometry (cached; F^2 scaling of §5).

        Uses the model's own heat solve when it is steady on the rest geometry (its field is
        reset afterwards), else a steady probe solve with the common heat options.
        """
        m = self.model
        if self._theta_unit is None:
            if self._probe_heat is None:
                self._probe_heat = (m.heat if m.heat_kind == "steady"
                                    and m.heat_geometry == "rest"
                                    else make_model_heat_solve(m.mesh, m.supports, m.params,
                                                               m.options, kind="steady",
                                                               geometry="rest"))
            qv = np.zeros(m.n)
            qv[m.contact] = 1.0
            self._theta_unit = np.array(self._probe_heat.advance(m.X, qv, 1.0),
                                        copy=True) - m.params.T0
            self._probe_heat.reset()
        return self._theta_unit

    def bound(self, F_mag: float, direction=(0.0, 0.0, -1.0)) -> tuple[float, int, str]:
        """Automatic Delta t (s) for the load magnitude F_mag (N): (dt, node, which)."""
        m = self.model
        K = self.stiffness(F_mag, direction)
        dt, node, which = stable_time_step(m.masses, m.damping, K, m.mech_free,
                                           m.options.integrator, m.options.safety)
        if F_mag > 0:  # |V| dt <= 0.1 L_min with the terminal speed |F|/gamma_c (§5)
            dt_v = m.options.speed_fraction * m.L_min * m.damping[m.contact] / F_mag
            if dt_v < dt:
                dt, node, which = dt_v, m.contact, "speed"
        return dt, node, which

    def check(self, dt: float, F_mag: float, direction=(0.0, 0.0, -1.0)) -> None:
        """Raise TimeStepError when dt is above the §5 bound for load F_mag."""
        m = self.model
        K = self.stiffness(F_mag, direction)
        check_time_step(dt, m.masses, m.damping, K, m.mech_free, m.options.integrator,
                        m.options.safety)
