"""Sweep files: a base scene plus a grid of dotted scene keys, expanded to hashed runs.

A sweep file (TOML)::

    name = "fig5"                       # default: the file stem
    scene = "../scenes/fig5.toml"       # base scene, relative to this file
    mode = "product"                    # or "zip" (axes of equal length side by side)
    [set]                               # fixed overrides of the base scene
    "model.closure" = "A"
    [grid]                              # one axis per dotted key: a list or a range
    "model.damping" = [1, 2, 4, 5, 6, 7, 9, 10]
    "model.conductivity" = {start = 0.1, stop = 1.0, num = 4}   # linspace (log = true: geomspace)
    "geometry.level" = {start = 0, stop = 2, step = 1}           # inclusive arange
    [[variant]]                         # optional: each variant (a table of overrides)
    "geometry.mesh" = "grid"            #   is crossed with the whole grid
    [[extra]]                           # optional: single runs added to the grid's
    "load.rate" = 0.005                 #   (with the [set] overrides)
    [quick]                             # replaces grid / set / variant / extra under --quick
    grid = {"model.damping" = [1, 10]}

and, optional, ``cost = 150`` (top level): the estimated run time of the whole sweep in
seconds on one core (the sum of its runs' ``time.total`` in a measured ``make reproduce``).
``heatsim reproduce`` submits the sweeps on its critical path first and, within that, the
longest first by this estimate (experiments.sweep.plan); it changes no result.

Values are in the base scene's units. Every expanded scene is validated before anything runs;
runs that resolve to the same scene (same run id) are kept once. The number of grid points is
computed before anything is expanded (:func:`count_axis`) and a grid above ``max_points``
(default :data:`MAX_GRID_POINTS`; ``heatsim sweep --max-points N`` raises it) is refused,
so that ``num = 1e12`` or ``step = 1e-300`` is one line of error, not a machine out of memory.
The sweep's name names its results folder: a plain file-name component
(experiments.paths.check_name).
"""

from __future__ import annotations

import difflib
import hashlib
import itertools
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from experiments.errors import SceneError
from experiments.paths import check_name
from experiments.scene.scene import Scene, load_scene, read_toml
from experiments.scene.schema import SCHEMA, merge_keys, unknown_key_message

__all__ = ["Sweep", "load_sweep", "expand_axis", "expand_grid", "file_hash", "count_axis",
           "MAX_GRID_POINTS"]

#: the largest grid a sweep expands without ``max_points`` raised (expansion and validation
#: cost about 0.7 ms per point; the largest shipped sweep has 88)
MAX_GRID_POINTS = 10_000

_SWEEP_KEYS = ("name", "description", "scene", "mode", "set", "grid", "variant", "extra",
               "quick", "cost")
_RANGE_KEYS = {"start", "stop", "num", "step", "log"}


@dataclass(frozen=True)
class Sweep:
    """An expanded sweep: its scenes (unique run ids, in grid order) and provenance."""

    name: str
    scenes: tuple[Scene, ...]
    axes: dict = field(default_factory=dict)
    source: str = ""
    base: str = ""
    hash: str = ""
    quick: bool = False
    #: "sweep" (results/<name>/), "scene" (one scene: results/scenes/<name>/) or
    #: "calibration" (heatsim calibrate: <calibration folder>/<name>/)
    kind: str = "sweep"
    #: estimated run time of all its runs on one core (s); orders reproduce's work only
    cost: float = 0.0

    @property
    def run_ids(self) -> list[str]:
        return [s.run_id for s in self.scenes]

    @classmethod
    def from_scene(cls, scene: Scene) -> Sweep:
        """The sweep of one scene (``heatsim run``, and each shipped scene of ``reproduce``):
        named after the scene, hashed over its file."""
        return cls(scene.name, (scene,), {}, scene.source, scene.source,
                   file_hash(scene.source), scene.quick, kind="scene")


def file_hash(*paths) -> str:
    """sha256 of the concatenated bytes of the files (the sweep file and its base scene)."""
    h = hashlib.sha256()
    for p in paths:
        if p:
            h.update(Path(p).read_bytes())
    return h.hexdigest()


def _flatten_keys(table: Mapping, where: str, prefix: str = "") -> dict:
    """Flatten nested grid/set tables to dotted keys; range tables are leaves."""
    out: dict = {}

    def merge(part: dict) -> None:
        merge_keys(out, part, where)

    for k, v in table.items():
        key = prefix + k
        if key in SCHEMA:
            merge({key: v})
        elif isinstance(v, Mapping) and not (set(v) <= _RANGE_KEYS and "start" in v):
            merge(_flatten_keys(v, where, key + "."))
        else:
            raise SceneError(unknown_key_message(key, where))
    return out


def _override_list(spec, where: str) -> list[dict]:
    """A list of override tables (``[[variant]]``, ``[[extra]]``), flattened and checked."""
    if not isinstance(spec, list) or not all(isinstance(t, Mapping) for t in spec):
        raise SceneError(f"{where} must be a list of tables of scene keys, got {spec!r}")
    return [_flatten_keys(t, f"{where}[{i}]: ") for i, t in enumerate(spec)]


def count_axis(key: str, spec, where: str = "") -> float:
    """The number of values of an axis, computed without expanding it (a float: a range may
    hold more values than an integer should be made of); checks the range table."""
    if isinstance(spec, list):
        if not spec:
            raise SceneError(f"{where}grid.{key} must not be empty")
        return float(len(spec))
    _check_range(key, spec, where)
    if "num" in spec:
        return float(spec["num"])
    start, stop, step = spec["start"], spec["stop"], spec["step"]
    n = (stop - start) / step
    return math.floor(n + 1e-9) + 1.0 if math.isfinite(n) else math.inf


def _check_range(key: str, spec, where: str) -> None:
    """A range table {start, stop, num | step [, log]} with finite numbers."""
    if not isinstance(spec, Mapping):
        raise SceneError(f"{where}grid.{key} must be a list or a range table "
                         f"{{start, stop, num | step}}, got {spec!r}")
    extra = set(spec) - _RANGE_KEYS
    if extra:
        raise SceneError(f"{where}grid.{key}: unknown range key '{sorted(extra)[0]}' "
                         f"(allowed: start, stop, num, step, log)")
    if "start" not in spec or "stop" not in spec:
        raise SceneError(f"{where}grid.{key}: a range needs start and stop")
    nums = (spec["start"], spec["stop"]) + tuple(spec[k] for k in ("num", "step") if k in spec)
    if not all(isinstance(x, (int, float)) and not isinstance(x, bool)
               and abs(x) <= 1e100 and math.isfinite(x) for x in nums):
        raise SceneError(f"{where}grid.{key}: start, stop, num, step must be finite numbers "
                         f"of magnitude at most 1e100, got {dict(spec)!r}")
    if ("num" in spec) == ("step" in spec):
        raise SceneError(f"{where}grid.{key}: give exactly one of num or step")
    if "num" in spec:
        num = spec["num"]
        if not isinstance(num, int) or num < 1:
            raise SceneError(f"{where}grid.{key}.num must be an integer >= 1, got {num!r}")
        if spec.get("log", False) and (spec["start"] <= 0 or spec["stop"] <= 0):
            raise SceneError(f"{where}grid.{key}: log range needs start, stop > 0")
    else:
        step = spec["step"]
        if step == 0 or (spec["stop"] - spec["start"]) * step < 0:
            raise SceneError(f"{where}grid.{key}.step must be non-zero and point from start "
                             f"to stop, got {step!r}")


def expand_axis(key: str, spec, where: str = "", max_values: float = math.inf) -> list:
    """A list stays a list; a range table {start, stop, num | step [, log]} is expanded
    (refused when it holds more than ``max_values`` values)."""
    n = count_axis(key, spec, where)
    if n > max_values:
        raise SceneError(f"{where}grid.{key} holds {n:.4g} values, more than the "
                         f"{max_values:.0f} grid points allowed (--max-points N raises it)")
    if isinstance(spec, list):
        return list(spec)
    start, stop = spec["start"], spec["stop"]
    if "num" in spec:
        num = spec["num"]
        if spec.get("log", False):
            vals = np.geomspace(start, stop, num)
        else:
            vals = np.linspace(start, stop, num)
        return [float(x) for x in vals]
    step = spec["step"]
    vals = [start + i * step for i in range(int(n))]
    if all(isinstance(x, int) for x in (start, stop, step)):
        return [int(x) for x in vals]
    return [float(x) for x in vals]


def expand_grid(axes: Mapping[str, list], mode: str = "product") -> list[dict]:
    """Grid points (dicts dotted key -> value) in row-major order of the axes."""
    keys = list(axes)
    if not keys:
        return [{}]
    if mode == "zip":
        lengths = {len(axes[k]) for k in keys}
        if len(lengths) != 1:
            raise SceneError("mode = 'zip' needs grid axes of equal length, got "
                             + ", ".join(f"{k}: {len(axes[k])}" for k in keys))
        cols = zip(*(axes[k] for k in keys), strict=True)
        return [dict(zip(keys, vals, strict=True)) for vals in cols]
    prod = itertools.product(*(axes[k] for k in keys))
    return [dict(zip(keys, vals, strict=True)) for vals in prod]


def load_sweep(path: str | os.PathLike, quick: bool = False,
               max_points: int = MAX_GRID_POINTS) -> Sweep:
    """Read, expand and validate a sweep; every scene is validated before returning.

    ``max_points``: the most grid points expanded (variants x grid + extra runs); a larger
    sweep is a SceneError stating its size, found before anything is expanded.
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"sweep file not found: {path}")
    data = read_toml(path, "sweep file")
    where = f"{path}: "
    for k in data:
        if k not in _SWEEP_KEYS:
            close = difflib.get_close_matches(k, _SWEEP_KEYS, n=1)
            hint = f" (did you mean '{close[0]}'?)" if close else ""
            raise SceneError(f"{where}unknown sweep key '{k}'{hint}")
    if "scene" not in data or not isinstance(data["scene"], str):
        raise SceneError(f"{where}scene must name the base scene file (a string)")
    base = (path.parent / data["scene"]).resolve()
    if not base.exists():
        raise SceneError(f"{where}scene: base scene file not found: {base}")
    mode = data.get("mode", "product")
    if mode not in ("product", "zip"):
        raise SceneError(f"{where}mode must be one of 'product', 'zip', got {mode!r}")
    cost = _cost(data.get("cost", 0.0), where)
    fixed = _flatten_keys(data.get("set", {}), where + "set: ")
    grid = _flatten_keys(data.get("grid", {}), where + "grid: ")
    variants = _override_list(data.get("variant", [{}]), where + "variant")
    extra = _override_list(data.get("extra", []), where + "extra")
    qt = data.get("quick", {})
    if not isinstance(qt, Mapping) or set(qt) - {"set", "grid", "variant", "extra"}:
        raise SceneError(f"{where}quick may only hold 'set', 'grid', 'variant' and 'extra', "
                         f"got {qt!r}")
    q_fixed = _flatten_keys(qt.get("set", {}), where + "quick.set: ")
    q_grid = _flatten_keys(qt.get("grid", {}), where + "quick.grid: ")
    q_variants = _override_list(qt.get("variant", [{}]), where + "quick.variant")
    q_extra = _override_list(qt.get("extra", []), where + "quick.extra")
    if quick:
        fixed.update(q_fixed)
        grid.update(q_grid)
        variants = q_variants if "variant" in qt else variants
        extra = q_extra if "extra" in qt else extra
    counts = {k: count_axis(k, v, where) for k, v in grid.items()}
    n_points = float(len(variants)) * (math.prod(counts.values()) if mode == "product"
                                       else max(counts.values(), default=1.0)) + len(extra)
    if n_points > max_points:
        sizes = " x ".join(f"{k}: {n:.4g}" for k, n in counts.items())
        raise SceneError(f"{where}the sweep has {n_points:.4g} grid points ({len(variants)} "
                         f"variant(s) x {sizes or 'no axis'}, + {len(extra)} extra), more "
                         f"than the {max_points} allowed (--max-points N raises it)")
    axes = {k: expand_axis(k, v, where) for k, v in grid.items()}
    name = data.get("name", path.stem)
    check_name(name, f"{where}sweep name", reserved=True)
    scenes: list[Scene] = []
    seen: set[str] = set()
    points = [{**var, **pt} for var in variants for pt in expand_grid(axes, mode)] + extra
    for point in points:
        over = {**fixed, **point}
        label = ", ".join(f"{k}={v!r}" for k, v in point.items())
        try:
            sc = load_scene(base, quick=quick, overrides=over)
        except SceneError as exc:
            raise SceneError(f"{where}grid point ({label}): {exc}") from exc
        if sc.run_id not in seen:
            seen.add(sc.run_id)
            scenes.append(sc)
    return Sweep(name, tuple(scenes), axes, str(path), str(base), file_hash(path, base), quick,
                 cost=cost)


def _cost(value, where: str) -> float:
    """The sweep's ``cost``: a finite number of seconds >= 0."""
    ok = isinstance(value, (int, float)) and not isinstance(value, bool)
    if not ok or not 0.0 <= float(value) < math.inf:
        raise SceneError(f"{where}cost must be a finite number of seconds >= 0 (the estimated "
                         f"run time of the sweep on one core), got {value!r}")
    return float(value)
