"""The heat solve a model builds from its options (docs/MODEL.md §4 switch "heat", §8.5, §8.11-12).

The rules in one place, for the model and for callers that build the same solve themselves
(e.g. with kind-specific options, see ``heatsim.heat.solves.split_heat_options``):

* anisotropy: the conservative form with one scalar k is the isotropic operator (same matrix,
  cheaper assembly); otherwise the option ``anisotropy`` as given;
* geometry: "rest" when the forces use the rest geometry (option ``geometry="rest"`` or a
  closure that declares ``rest_geometry``, e.g. T), else "current";
* options: ``ModelOptions.heat_options``; a solve of another kind than the model's (the steady
  probe of the time-step bound, §5) gets only the options common to all kinds.
"""

from __future__ import annotations

import numpy as np

from heatsim.dynamics.closures import CLOSURES
from heatsim.heat.solves import COMMON_OPTIONS, make_heat_solve

__all__ = ["heat_anisotropy", "heat_geometry", "make_model_heat_solve"]


def heat_anisotropy(options, conductivity) -> str:
    """The heat operator's form: "isotropic" for ``anisotropy="conservative"`` with a scalar
    conductivity, else ``options.anisotropy`` (§3 F5, §8.12)."""
    if options.anisotropy == "conservative" and not isinstance(conductivity, np.ndarray):
        return "isotropic"
    return options.anisotropy


def heat_geometry(options) -> str:
    """"rest" when heat and forces use the rest geometry (§8.11; closure T always), else
    "current"."""
    rest = options.geometry == "rest" or CLOSURES[options.closure].rest_geometry
    return "rest" if rest else "current"


def make_model_heat_solve(mesh, supports, params, options, kind: str | None = None,
                          geometry: str | None = None, **extra_options):
    """The heat solve of a model on `mesh` with Dirichlet `supports` (Eq. 3).

    kind : heat solve kind (default ``options.heat_kind``); geometry : default
    `heat_geometry` (options); extra_options : more ``make_heat_solve`` options (e.g. the
    kind-specific ones), added to ``options.heat_options``. Raises ParameterError for an
    option the kind does not take.
    """
    model_kind = options.heat_kind
    kind = model_kind if kind is None else kind
    opts = dict(options.heat_options)
    if kind != model_kind:  # e.g. the steady probe solve of the dt bound: common options only
        opts = {k: v for k, v in opts.items() if k in COMMON_OPTIONS}
    opts.update(extra_options)
    return make_heat_solve(kind, mesh, params.conductivity, params.capacity, supports,
                           T0=params.T0, anisotropy=heat_anisotropy(options, params.conductivity),
                           geometry=geometry or heat_geometry(options), **opts)
