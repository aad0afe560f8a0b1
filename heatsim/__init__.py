"""heatsim: the heat-conduction-analogy surface deformation model (Zhong et al., ICRA 2005).

Public API (see README.md and docs/CONTRACT.md):

- meshes and shapes: :class:`SurfaceMesh`, :class:`GridMesh`, :mod:`heatsim.shapes`
- heat conduction (Eq. 1-3, 9-12): :func:`heat_operator`, :func:`make_heat_solve`
- the model (Eq. 4-22, MODEL_SPEC §4-§5): :class:`HeatAnalogyModel`, :class:`ModelParameters`,
  :class:`ModelOptions`, the closure registry :data:`CLOSURES` / :func:`register`
- load protocols: :class:`ForceRamp`, :class:`StepHold`, :class:`DisplacementControl`
- results: :class:`Trajectory`
- real time: :class:`FusedStepper` (whole-step kernel), :class:`HapticSession` (probe in,
  force out at 1 kHz), :class:`ActiveRegion` (simulate only where the load reaches)
- errors and warnings: :mod:`heatsim.errors`
"""

from heatsim import mass_spring as _mass_spring  # noqa: F401  (registers closure "M")
from heatsim.active_region import ActiveRegion
from heatsim.closures import CLOSURES, register
from heatsim.conduction import explicit_heat_bound, heat_operator
from heatsim.errors import (
    DriftWarning,
    HeatsimError,
    MeshError,
    MeshQualityWarning,
    ParameterError,
    PointLoadWarning,
    SceneError,
    SolverError,
    StabilityError,
    TimeStepError,
)
from heatsim.haptic import HapticInterface, HapticSession
from heatsim.heat_solves import make_heat_solve
from heatsim.kernels import FusedStepper
from heatsim.loads import DisplacementControl, ForceRamp, StepHold
from heatsim.mesh import GridMesh, SurfaceMesh
from heatsim.model import HeatAnalogyModel
from heatsim.parameters import ModelOptions, ModelParameters
from heatsim.trajectory import Trajectory

__version__ = "0.1.0"

__all__ = [
    "SurfaceMesh",
    "GridMesh",
    "heat_operator",
    "explicit_heat_bound",
    "make_heat_solve",
    "CLOSURES",
    "register",
    "ModelParameters",
    "ModelOptions",
    "ForceRamp",
    "StepHold",
    "DisplacementControl",
    "Trajectory",
    "HeatAnalogyModel",
    "FusedStepper",
    "HapticSession",
    "HapticInterface",
    "ActiveRegion",
    "HeatsimError",
    "MeshError",
    "ParameterError",
    "TimeStepError",
    "StabilityError",
    "SolverError",
    "SceneError",
    "MeshQualityWarning",
    "DriftWarning",
    "PointLoadWarning",
]
