"""Scene files: read TOML, validate every key, resolve defaults and units to a frozen Scene.

A scene is resolved in this order: file -> flattened dotted keys -> the scene's ``[quick]``
table (``quick=True``) -> sweep overrides -> every given value checked -> the generic quick
caps :data:`QUICK_LIMITS` (``quick=True``; a value out of range is an error, not capped)
-> the seed-units preset
-> shape-dependent defaults -> schema defaults -> type and range checks -> cross-key checks ->
conversion to SI. Any error raises :class:`heatsim.errors.SceneError` naming the file, the key,
the allowed range and the value; nothing is built or written before a scene validates.
"""

from __future__ import annotations

import copy
import hashlib
import json
import os
import sys
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from experiments.errors import SceneError, SceneWarning
from experiments.inputs import read_text
from experiments.paths import check_name
from experiments.scene.schema import (
    AUTO,
    SCHEMA,
    flatten,
    unknown_key_message,
    validate_value,
)
from experiments.scene.units import SEED_PRESET, dimension_of, unit_factor

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["Scene", "load_scene", "read_toml", "flatten", "QUICK_LIMITS", "canonical_json"]

#: Generic coarsening of ``--quick``: key -> upper bound (scenes add their own [quick] table).
QUICK_LIMITS = {
    "geometry.n_u": 10,
    "geometry.n_v": 10,
    "geometry.level": 0,
    "references.order": 1,
    "references.level": 0,
    "references.n_layers": 2,
    "references.svk_steps": 4,
    "model.snapshots": 2,
    "study.reference.level": 0,
    "study.reference.order": 1,
    "study.reference.n_layers": 2,
}

#: keys that do not change the computation (left out of the run id)
_NOT_HASHED = ("name", "description")


@dataclass(frozen=True)
class Scene:
    """A validated scene, resolved to SI.

    Attributes
    ----------
    name : str
        Scene name (the file stem unless ``name`` is given).
    values : dict
        Every schema key (dotted) -> SI value; "auto" stays "auto".
    given : dict
        The dotted keys as written (scene units), after overrides and quick.
    source : str
        The file the scene came from ("" for a dict).
    quick : bool
        Whether ``--quick`` coarsening was applied.
    """

    name: str
    values: dict = field(repr=False)
    given: dict = field(repr=False)
    source: str = ""
    quick: bool = False

    def __getitem__(self, key: str) -> Any:
        return self.values[key]

    @property
    def run_id(self) -> str:
        """sha256 (first 16 hex digits) of the canonical JSON of the resolved scene (without
        name, description and the keys marked ``hashed_at_default = False`` that have their
        default)."""
        payload = {k: v for k, v in self.values.items() if k not in _NOT_HASHED
                   and (SCHEMA[k].hashed_at_default or v != SCHEMA[k].default)}
        return hashlib.sha256(canonical_json(payload).encode()).hexdigest()[:16]

    def to_dict(self) -> dict:
        """Plain data (picklable, JSON-able) that :func:`load_scene` turns back into the Scene."""
        return {"name": self.name, "values": copy.deepcopy(self.values),
                "given": copy.deepcopy(self.given), "source": self.source, "quick": self.quick}

    @classmethod
    def from_dict(cls, d: Mapping) -> Scene:
        return cls(d["name"], dict(d["values"]), dict(d["given"]), d.get("source", ""),
                   bool(d.get("quick", False)))


def canonical_json(obj) -> str:
    """Sorted keys, no spaces, floats by repr: the same data always give the same text."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False)


def read_toml(path: str | os.PathLike, what: str = "scene file") -> dict:
    """Parse a TOML file read through experiments.inputs.read_text (size cap, UTF-8 text);
    syntax errors become SceneError naming the file, line and column."""
    path = Path(path)
    text = read_text(path, what)
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SceneError(f"{path}: invalid TOML: {exc}") from exc


def _where(source: str) -> str:
    return f"{source}: " if source else "scene: "


def load_scene(spec: str | os.PathLike | Mapping, quick: bool = False,
               overrides: Mapping | None = None, name: str | None = None) -> Scene:
    """Load, validate and resolve a scene (a TOML path or a nested/dotted dict).

    Parameters
    ----------
    spec : path or mapping
        The scene file, or its content.
    quick : bool
        Apply the generic coarsening :data:`QUICK_LIMITS` and the scene's ``[quick]`` table.
    overrides : mapping, optional
        Dotted key -> value in scene units (a sweep's grid point), applied before quick.
    name : str, optional
        Overrides the scene name.
    """
    if isinstance(spec, Scene):
        return spec
    if isinstance(spec, Mapping):
        data, source, stem = copy.deepcopy(dict(spec)), "", "scene"
    else:
        path = Path(spec)
        if not path.exists():
            raise FileNotFoundError(f"scene file not found: {path}")
        data, source, stem = read_toml(path), str(path), path.stem
        if not data:
            warnings.warn(f"{path}: the scene file is empty; every key takes its default "
                          "(docs/SCENES.md)", SceneWarning, stacklevel=2)
    where = _where(source)
    quick_table = data.pop("quick", {}) or {}
    if not isinstance(quick_table, Mapping):
        raise SceneError(f"{where}quick must be a table of scene keys, got {quick_table!r}")
    given = flatten(data, where)
    quick_given = flatten(quick_table, where + "[quick] ")
    if quick:
        given.update(quick_given)
    for k, v in (overrides or {}).items():  # a sweep's settings beat the scene's [quick]
        if k not in SCHEMA:
            raise SceneError(unknown_key_message(k, where + "override: "))
        given[k] = v
    for k, v in given.items():  # every value is checked as given, before any quick cap
        validate_value(SCHEMA[k], v, where)
    if quick:  # the hard caps of --quick apply last (study.* keys only in a study's runs)
        study = given.get("study.kind", SCHEMA["study.kind"].default) != "scene"
        for k, bound in QUICK_LIMITS.items():
            if k.startswith("study.") and not study:
                continue
            cur = given.get(k, SCHEMA[k].default)
            if isinstance(cur, int) and not isinstance(cur, bool) and cur > bound:
                given[k] = bound
    else:
        # validate the [quick] table even when not used: a bad scene is bad either way
        for k, v in quick_given.items():
            validate_value(SCHEMA[k], v, where + "[quick] ")
    values = _resolve(given, where)
    scene_name = check_name(name or values.get("name") or stem, f"{where}scene name",
                            reserved=True)
    values["name"] = scene_name
    return Scene(scene_name, values, given, source, quick)


def _shape_defaults(given: Mapping) -> dict:
    shape = given.get("geometry.shape", SCHEMA["geometry.shape"].default)
    if shape == "plane":
        return {"supports.kind": "border", "contact.kind": "centre"}
    return {}


def _resolve(given: Mapping, where: str) -> dict:
    raw: dict[str, Any] = {}
    if given.get("units.preset") == "seed":
        raw.update(SEED_PRESET)
    raw.update(_shape_defaults(given))
    raw.update(given)
    values: dict[str, Any] = {}
    for key, fld in SCHEMA.items():
        v = raw.get(key, fld.default)
        values[key] = validate_value(fld, v, where)
    _cross_check(values, where)
    return _to_si(values, set(raw))


def _cross_check(v: dict, where: str) -> None:
    if v["model.damping"] == 0.0 and v["model.integrator"] == "forward_euler":
        raise SceneError(
            f"{where}model.damping must be > 0 with model.integrator = 'forward_euler' "
            "(forward Euler is unstable at gamma = 0 for any dt, docs/MODEL.md §5), got 0.0")
    if v["model.saturation"] and v["model.closure"] not in ("A", "T"):
        raise SceneError(f"{where}model.saturation = true needs model.closure 'A' or 'T' "
                         f"(docs/MODEL.md §4 S), got {v['model.closure']!r}")
    if v["model.anisotropy"] == "literal" and v["model.T0"] != 0.0:
        raise SceneError(f"{where}model.T0 must be 0 with model.anisotropy = 'literal' "
                         f"(docs/MODEL.md §4 switches, §6 zero load), got {v['model.T0']!r}")
    shape = v["geometry.shape"]
    if shape == "sphere" and v["geometry.mesh"] == "grid":
        raise SceneError(f"{where}geometry.mesh must be 'triangle' for geometry.shape = "
                         "'sphere', got 'grid'")
    if shape == "plane" and v["supports.kind"] == "bottom":
        raise SceneError(f"{where}supports.kind must be 'border' or 'nodes' for a plane, "
                         "got 'bottom'")
    if shape != "plane" and v["supports.kind"] == "border":
        raise SceneError(f"{where}supports.kind = 'border' needs an open net (geometry.shape "
                         f"= 'plane'), got geometry.shape = {shape!r}")
    if shape == "plane" and v["contact.kind"] == "top":
        raise SceneError(f"{where}contact.kind must be 'centre', 'node' or 'point' for a "
                         "plane, got 'top'")
    if v["supports.kind"] == "nodes" and not v["supports.nodes"]:
        raise SceneError(f"{where}supports.nodes must list at least one node with "
                         "supports.kind = 'nodes', got []")
    if v["model.relaxation_sweeps"] != AUTO and v["model.heat"] != "relaxation":
        raise SceneError(f"{where}model.relaxation_sweeps needs model.heat = 'relaxation', "
                         f"got model.heat = {v['model.heat']!r}")
    if v["load.protocol"] == "step" and v["load.control"] != "force":
        raise SceneError(f"{where}load.protocol = 'step' needs load.control = 'force', got "
                         f"{v['load.control']!r}")


def _to_si(v: dict, given_keys) -> dict:
    """Convert the given values to SI; schema defaults are SI already."""
    length, force = v["units.length"], v["units.force"]
    out: dict[str, Any] = {}
    for key, fld in SCHEMA.items():
        x = v[key]
        if key not in given_keys:
            out[key] = x
            continue
        dim = dimension_of(fld.dim, v["load.control"])
        if key == "model.conductivity_map":
            s = unit_factor("length", length, force)
            x = [{rk: ([c * s for c in rv] if rk in ("lo", "hi", "centre") else
                       rv * s if rk == "radius" else rv) for rk, rv in reg.items()}
                 for reg in x]
        elif dim != "none" and x != AUTO and not isinstance(x, str):
            s = unit_factor(dim, length, force)
            x = [c * s for c in x] if isinstance(x, list) else x * s
        out[key] = x
    return out
