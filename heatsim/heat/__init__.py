"""Heat conduction on the surface net: operators (Eq. 1-3, 9-12), the Dirichlet split and the
time advance of the field (steady, implicit, explicit, relaxation, none)."""

from heatsim.heat.base import HeatOperatorView, HeatSolve
from heatsim.heat.operators import explicit_heat_bound, heat_operator
from heatsim.heat.solves import (
    COMMON_OPTIONS,
    HEAT_SOLVE_KINDS,
    KIND_OPTIONS,
    make_heat_solve,
    split_heat_options,
)

__all__ = ["heat_operator", "explicit_heat_bound", "make_heat_solve", "HEAT_SOLVE_KINDS",
           "HeatSolve", "HeatOperatorView", "COMMON_OPTIONS", "KIND_OPTIONS",
           "split_heat_options"]
