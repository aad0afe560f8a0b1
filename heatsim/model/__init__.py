"""The heat-analogy model: parameters and options, its state (ModelState), the model and its
reference stepper, the simulate loop, the time-step bounds, load protocols, and the Trajectory
it returns."""

from heatsim.model.model import HeatAnalogyModel
from heatsim.model.parameters import OPTION_TABLE, ModelOptions, ModelParameters
from heatsim.model.protocols import DisplacementControl, ForceRamp, StepHold
from heatsim.model.state import ModelState
from heatsim.model.trajectory import Trajectory

__all__ = ["HeatAnalogyModel", "ModelState", "ModelParameters", "ModelOptions", "OPTION_TABLE",
           "ForceRamp", "StepHold", "DisplacementControl", "Trajectory"]
