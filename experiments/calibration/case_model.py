"""The surface model of one load case, rebuilt for each parameter set a fit tries."""

from __future__ import annotations

__all__ = ["CaseModel", "STAIRCASE_ENERGY_GROWTH", "initial_value"]

#: energy-growth limit of the blow-up guard in staircase runs: a new level after an
#: equilibrium multiplies the kinetic energy by ~1e11, which is not an instability
STAIRCASE_ENERGY_GROWTH = 1e30


def initial_value(key: str, model) -> float:
    """The model's own value of a free parameter (K_c = K_H when not given, k_s = E h)."""
    p = model.params
    if key == "K_c":
        return float(model.K_c)
    if key == "spring_stiffness":
        return float(p.spring_stiffness if p.spring_stiffness is not None
                     else p.young * p.thickness)
    return float(getattr(p, key))


class CaseModel:
    """Builds the surface model of one scene for parameter sets (mesh, supports, contact built
    once); ``closure`` may differ from the scene's (e.g. "M", the mass-spring baseline);
    ``option_changes`` are ``ModelOptions`` fields. Kind-specific heat options (relaxation
    sweeps) go through ``heat_options``: the model passes only the common ones to its steady
    probe solve."""

    def __init__(self, scene, closure: str | None = None, option_changes: dict | None = None):
        from experiments.run.build import (
            build_contact,
            build_mesh,
            build_options,
            build_parameters,
            build_supports,
        )

        self.scene = scene
        self.mesh = build_mesh(scene)
        self.supports = build_supports(scene, self.mesh)
        self.contact = build_contact(scene, self.mesh)
        self.params = build_parameters(scene, self.mesh)
        opts = build_options(scene)
        self.closure = closure or opts.closure
        changes = {"closure": self.closure, "energy_growth": STAIRCASE_ENERGY_GROWTH}
        if self.closure == "M":
            changes.update(saturation=False, heat="steady")
        changes.update(option_changes or {})
        self.options = opts.with_values(**changes)
        self._default = None

    def model(self, values: dict | None = None):
        """A fresh model with ``ModelParameters`` fields ``values`` changed."""
        from heatsim.model import HeatAnalogyModel

        p = self.params.with_values(**values) if values else self.params
        if self.closure == "M":
            from heatsim.model.mass_spring import mass_spring_model

            if "K_c" not in (values or {}) and p.K_c is None:
                p = p.with_values(K_c=self.default_model().K_H)
            return mass_spring_model(self.mesh, self.supports, self.contact, p, self.options)
        return HeatAnalogyModel(self.mesh, self.supports, self.contact, p, self.options)

    def default_model(self):
        """The model with the scene's parameters (closure A for the mass-spring baseline)."""
        if self._default is None:
            from heatsim.model import HeatAnalogyModel

            opts = self.options if self.closure != "M" else self.options.with_values(closure="A")
            self._default = HeatAnalogyModel(self.mesh, self.supports, self.contact,
                                             self.params, opts)
        return self._default

    def initial(self, keys) -> dict:
        """Starting values of the free parameters ``keys`` (:func:`initial_value`)."""
        m = self.default_model()
        return {k: initial_value(k, m) for k in keys}
