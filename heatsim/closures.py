"""How the internal forces close the dynamics (MODEL_SPEC §4): a registry of closures.

Each closure turns the temperature field into the net internal force g of Eq. 20,
m a + gamma v + g = F, and says how the contact is driven. A closure is a class registered
under a one-letter name; a new closure plugs in with `@register("X")` without touching the
model. Interface (all vectorised, arrays (n,) or (n, 3)):

- ``source(F_vec, F_mag, P, V) -> q_c``  heat source per area at the contact (Eq. 4-8)
- ``internal_force(P, V, T) -> g``        net internal force (n, 3)
- ``stiffness(P, T) -> K``                per-node stiffness bound (§5)
- ``contact_target(F_vec, F_mag) -> P_c or None``  kinematic contact position (T only)
- class flags: ``restoring`` (has a static equilibrium), ``rest_geometry`` (heat on X)

Closures: L literal, A tethered (default), T target displacement, E edge springs,
W energy-limited source; saturation S is a flag of the force kernel (A) or of theta (T).
"""

from __future__ import annotations

import numpy as np

from heatsim.errors import ParameterError
from heatsim.forces import saturate_temperature, signed_incidence, spring_forces

__all__ = ["Closure", "CLOSURES", "register", "make_closure",
           "Literal", "Tethered", "TargetDisplacement", "EdgeSprings", "EnergyLimited"]

CLOSURES: dict[str, type] = {}


def register(name: str):
    """Class decorator: register a closure under `name` (MODEL_SPEC §4)."""
    def deco(cls):
        cls.name = name
        CLOSURES[name] = cls
        return cls
    return deco


def make_closure(name: str, model) -> Closure:
    """Instantiate the closure `name` for a `HeatAnalogyModel` (its arrays are shared)."""
    try:
        cls = CLOSURES[name]
    except KeyError:
        raise ParameterError(f"closure: allowed values {sorted(CLOSURES)} (MODEL_SPEC §4); "
                             f"got {name!r}") from None
    return cls(model)


class Closure:
    """Base closure: the literal thermal force g^th (Eq. 19) and the Eq. 4 source.

    `model` gives: X (n,3) rest points, contact c, kernel (ThermalForceKernel), kappa (n,),
    K_H, A_c, params, options, edge_weights_at(P), source_q(F_mag, P).
    """

    name = "?"
    restoring = True
    rest_geometry = False
    kinematic_contact = False

    def __init__(self, model):
        self.model = model

    def source(self, F_vec, F_mag, P, V) -> float:
        return self.model.source_q(F_vec, F_mag, P)

    def thermal(self, P, T):
        m = self.model
        Pg = m.X if m.force_geometry_rest else P
        return m.kernel(T, Pg, m.edge_weights_at(Pg))

    def thermal_stiffness(self, P, T):
        m = self.model
        Pg = m.X if m.force_geometry_rest else P
        return m.kernel.stiffness(T, Pg, m.edge_weights_at(Pg))

    def internal_force(self, P, V, T):
        return self.thermal(P, T)

    def stiffness(self, P, T):
        return self.thermal_stiffness(P, T)

    def contact_target(self, F_vec, F_mag):
        return None


@register("L")
class Literal(Closure):
    """L: g = g^th only (Eq. 19-20); no static equilibrium (§3 F3); drift is detected."""

    restoring = False


@register("A")
class Tethered(Closure):
    """A (default): g = g^th + kappa_i (P_i - X_i), kappa_i = K_c A_i / A_c (§4 A)."""

    def internal_force(self, P, V, T):
        m = self.model
        Pg = m.X if m.force_geometry_rest else P
        return m.kernel(T, Pg, m.edge_weights_at(Pg), kappa=m.kappa, X=m.X, P_tether=P)

    def stiffness(self, P, T):
        return self.thermal_stiffness(P, T) + self.model.kappa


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

    def __init__(self, model):
        super().__init__(model)
        self._S = 0.0
        self._dir = np.zeros(3)

    def contact_target(self, F_vec, F_mag):
        m = self.model
        if F_mag == 0.0:
            self._S, self._dir = 0.0, np.zeros(3)
            return m.X[m.contact].copy()
        self._dir = F_vec / F_mag
        self._S = m.contact_displacement_magnitude(F_mag)
        return m.X[m.contact] + self._S * self._dir

    def targets(self, T):
        m = self.model
        T0 = m.params.T0
        if m.params.T_sat is not None:
            T = saturate_temperature(T, T0, m.params.T_sat)
        dTc = T[m.contact] - T0
        if self._S == 0.0 or dTc == 0.0:
            return m.X
        theta = np.clip((T - T0) / dTc, 0.0, None)
        if m.options.energy_map:
            theta = np.sqrt(theta)
        if m.options.target_direction == "force":
            d = self._dir[None, :]
        else:
            n = m.rest_normals
            s = 1.0 if float(np.dot(self._dir, n[m.contact])) >= 0.0 else -1.0
            d = s * n
        return m.X + (self._S * theta)[:, None] * d

    def internal_force(self, P, V, T):
        return self.model.kappa[:, None] * (P - self.targets(T))

    def stiffness(self, P, T):
        return self.model.kappa.copy()


@register("E")
class EdgeSprings(Closure):
    """E: g = g^th - sum_j k_s (L_ij - L0_ij) e_ij (§4 E), the mass-spring comparison."""

    def __init__(self, model):
        super().__init__(model)
        p = model.params
        self.k_s = p.spring_stiffness if p.spring_stiffness is not None else p.young * p.thickness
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


@register("W")
class EnergyLimited(Closure):
    """W: power source q_c = max(0, F . V_c)/A_c, transient heat draining into B (§4 W).

    No restoring term: creeps under constant load, keeps a permanent set (drift detected).
    """

    restoring = False

    def source(self, F_vec, F_mag, P, V):
        m = self.model
        return max(0.0, float(np.dot(F_vec, V[m.contact]))) / m.A_c
