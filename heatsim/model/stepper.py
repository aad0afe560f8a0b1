"""The model's reference stepper: one step of the literal loop (docs/MODEL.md §2) in numpy and the
closure's own force functions, for every closure and heat solve.

A step: set q_c from the contact force (Eq. 4-8, the closure's ``source``), advance the heat
field (Eq. 9-12, the heat solve's ``advance``), the net internal force g (Eq. 17-19 plus §4,
the closure's ``internal_force``), then the Eq. 22 (or symplectic) update with the supports
pinned (``heatsim.dynamics.integrate.fused_step``); with a kinematic contact (displacement
control, or closure T) the contact is placed at its target and the reaction
``F_c = m_c a_c + gamma_c V_c + g_c`` (Eq. 20) is recorded. The result is written into
``model.state`` (`heatsim.model.state.ModelState`).

``heatsim.realtime.fused.FusedStepper`` is the other stepper over the same state: it matches
this one within 1e-12 relative for the configurations it covers
(tests/heatsim/realtime/test_fused.py).
"""

from __future__ import annotations

import math

import numpy as np

from heatsim.dynamics.integrate import fused_step
from heatsim.errors import ParameterError

__all__ = ["ReferenceStepper"]


class ReferenceStepper:
    """Steps a `HeatAnalogyModel` with numpy and the closure's force functions.

    Parameters
    ----------
    model : HeatAnalogyModel (its closure, heat solve, masses, damping, supports, options)
    """

    def __init__(self, model):
        self.model = model
        self.inv_m = 1.0 / model.masses
        self.pinned = ~model.free
        self.symplectic = model.options.integrator == "symplectic_euler"
        self.backend = model.options.backend
        self._q = np.zeros(model.n)
        self._zero3 = np.zeros(3)

    def step(self, force, dt: float, target=None, target_velocity=None, F_mag=None) -> None:
        """One step of length dt (s) under the contact force vector `force` (3,) (N), or with
        the contact displacement-controlled at `target` (m) with `target_velocity` (m/s).
        F_mag: |force| when known (N)."""
        m = self.model
        st = m.state
        c = m.contact
        P, V = st.P, st.V
        if F_mag is None:
            F_mag = math.sqrt(float(force @ force))
        closure = m.closure
        if closure.kinematic_contact:
            new = closure.contact_target(force, F_mag)  # also sets the closure's S_H, F_hat
            if target is None:
                target_velocity = (new - P[c]) / dt
                target = new
        self._q[c] = closure.source(force, F_mag, P, V)
        T = m.heat.advance(m.X if m.force_geometry_rest else P, self._q, dt)
        st.T = T
        g = closure.internal_force(P, V, T)
        st.g = g
        kin = target is not None
        if kin:
            Vc_old = V[c].copy()
        st.imax = fused_step(P, V, g, self._zero3 if kin else force, c, self.inv_m, m.damping,
                             dt, self.pinned, m.X, self.symplectic, st.R, st.v2, self.backend)
        if kin:
            P[c] = target
            V[c] = target_velocity
            if closure.kinematic_contact:
                # the contact is placed, not pushed: its node carries no internal force (T's
                # g_c vanishes at its own target), so the reaction is the force that places it
                # there, K_H u under displacement control (docs/MODEL.md §8.17)
                st.reaction = np.array(force, dtype=float, copy=True)
            else:
                st.reaction = (m.masses[c] * (V[c] - Vc_old) / dt + m.damping[c] * V[c]
                               + g[c])
            st.R[c] = 0.0
            st.v2[c] = float(V[c] @ V[c])
            if st.v2[c] > st.v2[st.imax]:
                st.imax = c
        else:
            st.reaction = force
        st.time += dt
        st.n_steps += 1

    def advance(self, force, dt: float, n_steps: int = 1, target=None, target_velocity=None):
        """`n_steps` steps (as ``FusedStepper.advance``; without the runtime guards).

        Returns the contact force vector (applied, or the reaction under displacement control;
        then n_steps must be 1).
        """
        force = np.ascontiguousarray(force, dtype=float).reshape(3)
        if target is not None and n_steps != 1:
            raise ParameterError("n_steps: displacement control advances one step per call")
        for _ in range(int(n_steps)):
            self.step(force, float(dt), target, target_velocity)
        return np.array(self.model.state.reaction, copy=True)
