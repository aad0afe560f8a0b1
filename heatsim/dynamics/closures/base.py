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

from heatsim.errors import ParameterError

__all__ = ["Closure", "CLOSURES", "register", "make_closure"]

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
