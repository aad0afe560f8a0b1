"""Exception and warning types of heatsim, and the base of every toolkit error.

Every error message names the offending item (node, face or edge index, key, bound and
value), so that a user can find it without a debugger. Library code raises; only the command
line turns an error into one line and exit status 2.

This module imports nothing, so importing an error type never loads a solver. The other
packages own their errors as subclasses of these: ``reference_fem.errors`` (e.g.
``PointLoadWarning``) and ``experiments.errors`` (``SceneError``).
"""

from __future__ import annotations

__all__ = [
    "HeatsimError",
    "MeshError",
    "ParameterError",
    "TimeStepError",
    "StabilityError",
    "SolverError",
    "MeshQualityWarning",
    "DriftWarning",
    "SnapThroughWarning",
]


class HeatsimError(Exception):
    """Base class of all toolkit errors."""


class MeshError(HeatsimError, ValueError):
    """An invalid mesh; the message names the face, node or edge and the value."""


class ParameterError(HeatsimError, ValueError):
    """A bad parameter or option; the message names the key, the allowed range and the value."""


class TimeStepError(ParameterError):
    """A requested time step above the stability bound of docs/MODEL.md §5.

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
    """A solve could not go on (a singular system, a Newton failure); names the step and residual.

    Shared by the heat solves and the FEM references (``reference_fem.errors`` re-exports it).
    """


class MeshQualityWarning(UserWarning):
    """A mesh that works but loses a property, e.g. negative cotangent weights.

    See docs/MODEL.md §6.
    """


class DriftWarning(UserWarning):
    """The literal closure drifts: the mean speed does not decay (docs/MODEL.md §3 F3, §4 L)."""


class SnapThroughWarning(UserWarning):
    """The contact's thermal negative stiffness exceeds half the tether (docs/MODEL.md §4 A, §6)."""
