"""The surface mass-spring baseline as a model: closure "M" with the no-op heat solve."""

from __future__ import annotations

from heatsim.heat.null import NullHeatSolve

__all__ = ["mass_spring_model"]


def mass_spring_model(mesh, supports, contact, params=None, options=None):
    """A ``HeatAnalogyModel`` with closure "M" and the no-op heat solve (the baseline).

    ``options`` may carry any closure; it is replaced by "M" (integrator, dt, tolerances kept).
    """
    from heatsim.model.model import HeatAnalogyModel
    from heatsim.model.parameters import ModelOptions, ModelParameters

    params = params if params is not None else ModelParameters()
    options = (options if options is not None else ModelOptions()).with_values(
        closure="M", saturation=False, heat="steady")
    return HeatAnalogyModel(mesh, supports, contact, params, options,
                            heat_solve=NullHeatSolve(mesh.n_nodes, params.T0))
