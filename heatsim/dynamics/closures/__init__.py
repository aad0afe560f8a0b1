"""The closures of docs/MODEL.md §4: how the internal forces close the dynamics.

Every closure module registers itself on import (``@register("X")``, as meshio's format
packages do); this list is the one place that names them all. Adding a closure touches its own
module and this list: the model, the simulate loop and the fused stepper ask a closure through
its methods and declarations (``heatsim.dynamics.closures.base``), never by its name.
"""

from heatsim.dynamics.closures import (  # noqa: F401  (each registers its closure)
    energy,
    literal,
    mass_spring,
    springs,
    target,
    tethered,
)
from heatsim.dynamics.closures.base import (
    CLOSURES,
    Closure,
    ClosureContext,
    make_closure,
    register,
)

__all__ = ["CLOSURES", "Closure", "ClosureContext", "make_closure", "register"]
