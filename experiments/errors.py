"""Errors of the experiment layer (subclasses of the toolkit base in heatsim.errors)."""

from __future__ import annotations

from heatsim.errors import ParameterError

__all__ = ["SceneError"]


class SceneError(ParameterError):
    """A bad scene or sweep file; names the key, and the file and line when known."""
