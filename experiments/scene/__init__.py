"""Scenes: the schema of every key (units, ranges, defaults), loading a scene file and resolving
it to SI, the unit table."""

from experiments.scene.scene import Scene, load_scene, read_toml
from experiments.scene.schema import SCHEMA, Field

__all__ = ["Scene", "load_scene", "read_toml", "SCHEMA", "Field"]
