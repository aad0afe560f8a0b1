"""The closures of MODEL_SPEC §4: how the internal forces close the dynamics.

Every closure module registers itself on import (``@register("X")``, as meshio's format
packages do); this list is the one place that names them all. Adding a closure touches its own
module and this list.
"""

from heatsim.dynamics.closures import (  # noqa: F401  (each registers its closure)
    energy,
    literal,
    mass_spring,
    springs,
    target,
    tethered,
)
from heatsim.dynamics.closures.base import CLOSURES, Closure, make_closure, register

__all__ = ["CLOSURES", "Closure", "make_closure", "register"]
