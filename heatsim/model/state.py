"""ModelState: what changes as the heat-analogy model steps (docs/MODEL.md §2 loop, Eq. 20-22).

State is data (as jax-md's ``NVEState`` and warp.sim's ``State``): the model
(`heatsim.model.model.HeatAnalogyModel`) holds what does not change (mesh, parameters, options,
masses, the closure, the heat solve) and one `ModelState`; only stepping code writes it: the
model's reference stepper (`heatsim.model.stepper.ReferenceStepper`), the fused whole-step
stepper (`heatsim.realtime.fused.FusedStepper`) and the simulate loop (which reads it). The
heat field itself (theta = T - T0, and its factorisations) is the heat solve's state; ``T``
here is the temperature of the last step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["ModelState"]


@dataclass(eq=False)
class ModelState:
    """The stepping state of a `HeatAnalogyModel` (SI units; n nodes).

    Attributes
    ----------
    P : (n, 3) positions (m); V : (n, 3) velocities (m/s)
    T : (n,) temperature of the last step (K; the supports hold T0)
    g : (n, 3) net internal force of the last step (N, Eq. 19 plus the closure's terms)
    R : (n, 3) residual F - g of the last step (N; 0 at a displacement-controlled contact)
    reaction : (3,) contact force vector: the applied force (force control) or the reaction
        F_c = m_c a_c + gamma_c V_c + g_c (displacement control) (N)
    v2 : (n,) |V_i|^2 after the last step (m^2/s^2; 0 on pinned nodes)
    imax : the fastest node of the last step (-(k + 1): node k has a NaN speed)
    time : simulated time (s); n_steps : steps taken since the last reset
    """

    P: np.ndarray
    V: np.ndarray
    T: np.ndarray
    g: np.ndarray
    R: np.ndarray
    reaction: np.ndarray
    v2: np.ndarray
    imax: int = 0
    time: float = 0.0
    n_steps: int = 0

    @classmethod
    def at_rest(cls, X: np.ndarray, T0: float) -> ModelState:
        """The rest state on the rest points X (n, 3): P = X, V = 0, T = T0, no force, t = 0."""
        n = len(X)
        return cls(P=X.copy(), V=np.zeros_like(X), T=np.full(n, T0), g=np.zeros_like(X),
                   R=np.zeros_like(X), reaction=np.zeros(3), v2=np.zeros(n))

    def copy(self) -> ModelState:
        """An independent copy (every array copied), e.g. to keep a snapshot."""
        return ModelState(P=self.P.copy(), V=self.V.copy(), T=self.T.copy(), g=self.g.copy(),
                          R=self.R.copy(), reaction=np.array(self.reaction, copy=True),
                          v2=self.v2.copy(), imax=int(self.imax), time=float(self.time),
                          n_steps=int(self.n_steps))
