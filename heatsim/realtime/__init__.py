"""Real-time stepping: the fused whole-step stepper (one more stepper over the model's
ModelState), the haptic session, the active region."""

from heatsim.realtime.active_region import ActiveRegion
from heatsim.realtime.fused import FusedStepper
from heatsim.realtime.haptic import HapticInterface, HapticSession

__all__ = ["FusedStepper", "HapticSession", "HapticInterface", "ActiveRegion"]
