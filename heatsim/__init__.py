"""heatsim: the heat-conduction-analogy surface deformation model (Zhong et al., ICRA 2005).

Public API (README.md, docs/CONTRACT.md), by wing:

- ``heatsim.geometry``: :class:`SurfaceMesh`, :class:`GridMesh`, the seed paper's shapes and
  node selection
- ``heatsim.heat``: heat operators (Eq. 1-3, 9-12) :func:`heat_operator`,
  :func:`explicit_heat_bound`, and the solves :func:`make_heat_solve`
- ``heatsim.dynamics``: source (Eq. 4-8), forces (Eq. 14-19), the closure registry
  :data:`CLOSURES` / :func:`register`, integrators and guards (Eq. 20-22)
- ``heatsim.model``: :class:`HeatAnalogyModel`, its :class:`ModelState`, :class:`ModelParameters`,
  :class:`ModelOptions`, the load protocols :class:`ForceRamp`, :class:`StepHold`,
  :class:`DisplacementControl`, and :class:`Trajectory`
- ``heatsim.realtime``: :class:`FusedStepper`, :class:`HapticSession`, :class:`ActiveRegion`
- ``heatsim.errors``: the error and warning types (the base module, it imports nothing)

The names are loaded on first use (PEP 562), so ``import heatsim.errors`` or
``import heatsim.geometry`` does not load the model.
"""

from __future__ import annotations

import importlib
import warnings

__version__ = "0.1.0"

#: public name -> module that defines it
_EXPORTS = {
    "SurfaceMesh": "heatsim.geometry.surface",
    "GridMesh": "heatsim.geometry.grid",
    "heat_operator": "heatsim.heat.operators",
    "explicit_heat_bound": "heatsim.heat.operators",
    "make_heat_solve": "heatsim.heat.solves",
    "CLOSURES": "heatsim.dynamics.closures",
    "register": "heatsim.dynamics.closures",
    "ModelParameters": "heatsim.model.parameters",
    "ModelOptions": "heatsim.model.parameters",
    "ForceRamp": "heatsim.model.protocols",
    "StepHold": "heatsim.model.protocols",
    "DisplacementControl": "heatsim.model.protocols",
    "Trajectory": "heatsim.model.trajectory",
    "HeatAnalogyModel": "heatsim.model.model",
    "ModelState": "heatsim.model.state",
    "FusedStepper": "heatsim.realtime.fused",
    "HapticSession": "heatsim.realtime.haptic",
    "HapticInterface": "heatsim.realtime.haptic",
    "ActiveRegion": "heatsim.realtime.active_region",
    "HeatsimError": "heatsim.errors",
    "MeshError": "heatsim.errors",
    "ParameterError": "heatsim.errors",
    "TimeStepError": "heatsim.errors",
    "StabilityError": "heatsim.errors",
    "SolverError": "heatsim.errors",
    "MeshQualityWarning": "heatsim.errors",
    "DriftWarning": "heatsim.errors",
}

#: names that moved to the package that raises them; still importable from here, with a
#: DeprecationWarning (the only place heatsim names another package, and only on request)
_MOVED = {
    "SceneError": "experiments.errors",
    "PointLoadWarning": "reference_fem.errors",
}

__all__ = list(_EXPORTS)


def __getattr__(name: str):
    if name in _EXPORTS:
        value = getattr(importlib.import_module(_EXPORTS[name]), name)
        globals()[name] = value
        return value
    if name in _MOVED:
        warnings.warn(f"heatsim.{name} moved to {_MOVED[name]}.{name}; import it from there",
                      DeprecationWarning, stacklevel=2)
        return getattr(importlib.import_module(_MOVED[name]), name)
    raise AttributeError(f"module 'heatsim' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__))
