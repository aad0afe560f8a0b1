"""Scenes: the schema of every key (units, ranges, defaults), loading a scene file and resolving
it to SI, the unit table. The names below load on first use (PEP 562)."""

from __future__ import annotations

import importlib

_EXPORTS = {"Scene": "experiments.scene.scene", "load_scene": "experiments.scene.scene",
            "read_toml": "experiments.scene.scene", "SCHEMA": "experiments.scene.schema",
            "Field": "experiments.scene.schema"}

__all__ = list(_EXPORTS)


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'experiments.scene' has no attribute {name!r}")
