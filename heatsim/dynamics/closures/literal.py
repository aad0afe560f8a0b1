"""Closure L: the literal model, g = g^th only (docs/MODEL.md §4 L)."""

from __future__ import annotations

from heatsim.dynamics.closures.base import Closure, register


@register("L")
class Literal(Closure):
    """L: g = g^th only (Eq. 19-20); no static equilibrium (§3 F3); drift is detected."""

    restoring = False
    fused_form = "thermal"
