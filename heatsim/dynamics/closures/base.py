"""How the internal forces close the dynamics (docs/MODEL.md §4): the closure interface, its
narrow context and the registry.

Each closure turns the temperature field into the net internal force g of Eq. 20,
m a + gamma v + g = F, and says how the contact is driven. A closure is a class registered
under a one-letter name (``@register("X")``) that receives a frozen `ClosureContext` (what a
closure may read of the model), never the model itself; the model, the simulate loop and the
fused stepper ask the closure through the methods and declarations below and never branch on
its name. Adding a closure touches its own module and the list in
``heatsim.dynamics.closures.__init__``.

Interface (all vectorised, arrays ``(n,)`` or ``(n, 3)``):

- ``source(F_vec, F_mag, P, V) -> q_c``  heat source per area at the contact (Eq. 4-8)
- ``source_bound(F_vec, F_mag) -> q_c``  the source the time-step bound assumes (§5)
- ``internal_force(P, V, T) -> g``        net internal force (n, 3) (N)
- ``stiffness(P, T) -> K``                per-node stiffness bound (§5) (N/m)
- ``contact_target(F_vec, F_mag) -> P_c or None``  kinematic contact position (T only)
- ``check_load(F_mag, d_hat)``            warnings before a run (A: snap-through, §6)
- ``bookkeeping(P, T, g, free) -> dict``  the closure's force terms of §9
- declarations: ``restoring`` (has a static equilibrium), ``rest_geometry`` (heat and forces
  on X), ``kinematic_contact``, ``uses_heat`` (False: the no-op heat solve), ``default_heat``
  (the heat solve of ``heat=None``), ``transient_heat_only`` (steady heat rejected),
  ``saturation`` (combines with the S flag), ``fused_form`` (the fused kernel's force form
  that computes exactly this g: "thermal" = g^th, "tethered" = g^th + kappa (P - X); None =
  not fused; "springs" = closure M's edge springs, "springs_tethered" = the springs plus
  kappa (P - X); "target" = closure T's kappa (P - P*) with its contact placed).

Closures: L literal, A tethered (default), T target displacement, E edge springs,
W energy-limited source, M mass-spring baseline; saturation S is a flag of the force kernel
(A) or of theta (T).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from heatsim.errors import ParameterError

__all__ = ["Closure", "ClosureContext", "CLOSURES", "register", "make_closure"]

CLOSURES: dict[str, type] = {}


def register(name: str):
    """Class decorator: register a closure under `name` (docs/MODEL.md §4)."""
    def deco(cls):
        cls.name = name
        CLOSURES[name] = cls
        return cls
    return deco


@dataclass(frozen=True, eq=False)
class ClosureContext:
    """What a closure may read of its model (frozen; the arrays are the model's, read only).

    Attributes
    ----------
    X : (n, 3) rest points (m); rest_normals : (n, 3) unit rest normals
    contact : the contact node c; kappa : (n,) tether stiffness kappa_i = K_c A_i / A_c (N/m)
    K_H : rigid-punch stiffness (N/m, Eq. 6-8); A_c : loaded area (m^2, Eq. 4)
    L_bar : mean rest edge length (m); contact_damping : gamma_c (N s/m)
    params : ModelParameters; energy_map, target_direction : the options of closure T
    thermal : ``heatsim.dynamics.forces.ThermalForce``, g^th (Eq. 17-19) on the force geometry
    source : ``heatsim.dynamics.source.ContactSource``, q_c of Eq. 4-8 with the source and sign
        options
    edges : (n_e, 2) int64; incidence : (n, n_e) CSR of ones (the springs of E and M)
    """

    X: np.ndarray
    rest_normals: np.ndarray
    contact: int
    kappa: np.ndarray
    K_H: float
    A_c: float
    L_bar: float
    contact_damping: float
    params: Any
    energy_map: bool
    target_direction: str
    thermal: Any
    source: Callable
    edges: np.ndarray
    incidence: Any


def make_closure(name: str, ctx: ClosureContext) -> Closure:
    """Instantiate the closure `name` on a `ClosureContext`."""
    try:
        cls = CLOSURES[name]
    except KeyError:
        raise ParameterError(f"closure: allowed values {sorted(CLOSURES)} (docs/MODEL.md §4); "
                             f"got {name!r}") from None
    return cls(ctx)


class Closure:
    """Base closure: the literal thermal force g^th (Eq. 19) and the Eq. 4 source.

    ``self.ctx`` is the `ClosureContext`.
    """

    name = "?"
    restoring = True
    rest_geometry = False
    kinematic_contact = False
    uses_heat = True
    default_heat = "steady"
    transient_heat_only = False
    saturation = False
    fused_form: str | None = None

    def __init__(self, ctx: ClosureContext):
        self.ctx = ctx

    def source(self, F_vec, F_mag, P, V) -> float:
        return self.ctx.source(F_vec, F_mag, P)

    def source_bound(self, F_vec, F_mag) -> float:
        """q_c for the time-step bound (§5): the Hooke value when the source depends on the
        state, else the source of F (``ContactSource.estimate``)."""
        return self.ctx.source.estimate(F_vec, F_mag)

    def thermal(self, P, T):
        return self.ctx.thermal(P, T)

    def thermal_stiffness(self, P, T):
        return self.ctx.thermal.stiffness(P, T)

    def internal_force(self, P, V, T):
        return self.thermal(P, T)

    def stiffness(self, P, T):
        return self.thermal_stiffness(P, T)

    def contact_target(self, F_vec, F_mag):
        return None

    def check_load(self, F_mag: float, d_hat, stacklevel: int = 2) -> None:
        """Warn before a run at peak load F_mag along d_hat when the closure is known to fail
        there (default: nothing)."""

    def bookkeeping(self, P, T, g, free) -> dict:
        """Force terms of §9 on the state (P, T) with the net force g and the free-node mask:
        default ``sum_free_g_th``, the net thermal thrust over the free nodes."""
        return {"sum_free_g_th": self.thermal(P, T)[free].sum(axis=0)}
