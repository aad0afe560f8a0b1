"""Heat conduction on the surface net: operators (Eq. 1-3, 9-12), the Dirichlet split and the
time advance of the field (steady, implicit, explicit, relaxation, none)."""

from heatsim.heat.operators import explicit_heat_bound, heat_operator
from heatsim.heat.solves import HEAT_SOLVE_KINDS, make_heat_solve

__all__ = ["heat_operator", "explicit_heat_bound", "make_heat_solve", "HEAT_SOLVE_KINDS"]
