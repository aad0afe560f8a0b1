"""St Venant-Kirchhoff reference solve (docs/FEM.md §2).

``solve_svk`` is :func:`reference_fem.nonlinear.solve_nonlinear` with the SVK law; the
Newton machinery (``NewtonOptions``, ``newton_path``, ``limit_load_factor``) lives in
:mod:`reference_fem.newton` and is re-exported here for the callers of this module.
"""

from __future__ import annotations

from reference_fem.limit_point import limit_load_factor
from reference_fem.newton import DEFAULT_OPTIONS, NewtonOptions, newton_path
from reference_fem.nonlinear import solve_nonlinear
from reference_fem.result import FEMResult

__all__ = ["NewtonOptions", "newton_path", "limit_load_factor", "solve_svk"]


def solve_svk(
    solid,
    material,
    supports,
    contact,
    load,
    order: int = 1,
    n_steps: int = 20,
    options: NewtonOptions = DEFAULT_OPTIONS,
) -> FEMResult:
    """St Venant-Kirchhoff reference solve along ``n_steps`` equal load steps (model
    ``"fem_svk"``).

    Arguments as :func:`reference_fem.linear.solve_linear`. ``info`` of the result holds the
    cut-backs, the minimum det F per step, the load-path stiffness and ``limit_point``
    (first step whose stiffness fell below ``options.limit_ratio`` of the initial, or None).
    """
    return solve_nonlinear(solid, material, supports, contact, load, order, n_steps, options,
                           "svk")
