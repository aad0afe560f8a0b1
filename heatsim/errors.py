"""Exception and warning types of the toolkit.

Every error message names the offending item (node, face or edge index, key, bound and
value), so that a user can find it without a debugger. Library code raises; only the command
line turns an error into one line and exit status 2.
"""

from __future__ import annotations

__all__ = [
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
    "SnapThroughWarning",
]


class HeatsimError(Exception):
    """Base class of all toolkit errors."""


class MeshError(HeatsimError, ValueError):
    """An invalid mesh; the message names the face, node or edge and the value."""


class ParameterError(HeatsimError, ValueError):
    """A bad parameter or option; the message names the key, the allowed range and the value."""


class TimeStepError(ParameterError):
    """A requested time step above the stability bound of MODEL_SPEC §5.

    The message names the node, its mass, damping and stiffness bound, and the bound.
    """


class StabilityError(HeatsimError, RuntimeError):
    """A runtime guard tripped (NaN, energy growth, inversion, a node moving too far).

    Attributes
    ----------
    step : int or None
        The time step at which the guard tripped.
    node : int or None
        The offending node, when one can be named.
    """

    def __init__(self, message: str, step: int | None = None, node: int | None = None):
        super().__init__(message)
        self.step = step
        self.node = node


class SolverError(HeatsimError, RuntimeError):
    """A solve could not go on (singular system, Newton failure); names the step and residual."""


class SceneError(ParameterError):
    """A bad scene or sweep file; names the key, and the file and line when known."""


class MeshQualityWarning(UserWarning):
    """A mesh that works but loses a property, e.g. negative cotangent weights (MODEL_SPEC §6)."""


class DriftWarning(UserWarning):
    """The literal closure drifts: the mean speed does not decay (MODEL_SPEC §3 F3, §4 L)."""


class SnapThroughWarning(UserWarning):
    """The contact's thermal negative stiffness exceeds half the tether (MODEL_SPEC §4 A, §6)."""


class PointLoadWarning(UserWarning):
    """A nodal point load on a 3-D solid: singular, the loaded node's displacement diverges."""
