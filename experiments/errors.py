"""Errors of the experiment layer (subclasses of the toolkit base in heatsim.errors)."""

from __future__ import annotations

from heatsim.errors import HeatsimError, ParameterError

__all__ = ["SceneError", "RunFailed"]


class SceneError(ParameterError):
    """A bad scene or sweep file; names the key, and the file and line when known."""


class RunFailed(HeatsimError):
    """A command's runs were stored as failed (the message names them); not bad input."""
