"""Errors and warnings of the FEM references (subclasses of the toolkit base in heatsim.errors).

Importing this module loads no solver: ``heatsim.errors`` imports nothing.
"""

from __future__ import annotations

from heatsim.errors import HeatsimError, MeshError, ParameterError, SolverError

__all__ = ["HeatsimError", "MeshError", "ParameterError", "SolverError", "PointLoadWarning"]


class PointLoadWarning(UserWarning):
    """A nodal point load on a 3-D solid: singular, the loaded node's displacement diverges."""
