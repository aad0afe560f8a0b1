"""The scene schema: the dotted keys of :data:`SCHEMA`, validating a value against its key, the
"did you mean" message, flattening nested tables, and docs/SCENES.md's key table.

The keys themselves are the table of experiments.scene.fields. :func:`validate_value` checks
one value against its :class:`Field` and :func:`unknown_key_message` builds the "did you mean"
message (difflib). docs/SCENES.md is generated from the table by :func:`schema_markdown`.

Rules that hold for every key, whatever its table entry says (docs/SCENES.md "Keys"):

- a number is 0 or has a magnitude in [:data:`MIN_MAGNITUDE`, :data:`MAX_MAGNITUDE`]
  (1e-100 to 1e100): beyond, squares and products of scene values overflow or underflow in
  double precision (a coordinate of 1e308, a subnormal mass), so the value cannot be computed
  with; an integer lies in [-2**53, 2**53] (exact in a double, as runs.csv stores it);
- -0.0 is stored as 0.0 (one value, one run id);
- the keys of :data:`NAME_KEYS` name files, so their values are plain file-name components
  (experiments.paths.check_name);
- a key given twice, as a quoted dotted key and inside its table, is an error (:func:`flatten`).
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Mapping
from typing import Any

from experiments.errors import SceneError
from experiments.paths import check_name
from experiments.scene.fields import AUTO, FIELDS, STUDY_KINDS, Field
from experiments.scene.units import DIMENSIONS, LOAD_DIMENSIONS

__all__ = ["AUTO", "Field", "SCHEMA", "SECTIONS", "STUDY_KINDS", "validate_value",
           "unknown_key_message", "merge_keys", "flatten", "schema_markdown", "MIN_MAGNITUDE",
           "MAX_MAGNITUDE", "MAX_INTEGER", "NAME_KEYS"]

#: smallest non-zero magnitude and largest magnitude of a number in a scene
MIN_MAGNITUDE = 1e-100
MAX_MAGNITUDE = 1e100
#: largest magnitude of an integer in a scene (exact in a double)
MAX_INTEGER = 2**53
#: keys whose value names a file: key -> (what the name is, also a .json path allowed);
#: "" (the default) stays allowed
NAME_KEYS = {"name": ("scene name", False),
             "study.record": ("study.record (a calibration record name)", False),
             "model.calibration": ("model.calibration (a calibration record name)", True)}

#: dotted key -> Field
SCHEMA: dict[str, Field] = {f.key: f for f in FIELDS}
#: top-level tables of a scene
SECTIONS = tuple(sorted({k.split(".")[0] for k in SCHEMA if "." in k}))
#: keys whose "auto" is allowed in addition; mass also takes "lumped"
MASS_WORDS = ("lumped",)


def unknown_key_message(key: str, where: str = "") -> str:
    """``unknown key 'model.dampng' (did you mean 'model.damping'?)``."""
    prefixes = {k.rsplit(".", 1)[0] for k in SCHEMA if "." in k}
    candidates = list(SCHEMA) + sorted(prefixes) + ["quick"]
    close = difflib.get_close_matches(key, candidates, n=1, cutoff=0.6)
    if not close:  # try the last part alone within the same section
        leaf = key.split(".")[-1]
        leaves = {k.split(".")[-1]: k for k in SCHEMA}
        m = difflib.get_close_matches(leaf, list(leaves), n=1, cutoff=0.6)
        close = [leaves[m[0]]] if m else []
    hint = f" (did you mean '{close[0]}'?)" if close else ""
    return f"{where}unknown key '{key}'{hint}"


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _check_magnitude(v, where: str, label: str) -> None:
    """The rules for every number (module docstring): finite, 0 or 1e-100..1e100; integers
    within 2**53."""
    if isinstance(v, int):
        if abs(v) > MAX_INTEGER:
            raise SceneError(f"{where}{label} must be an integer of magnitude at most 2**53 "
                             f"= {MAX_INTEGER} (every integer in a scene), got {v!r}")
        return
    if math.isfinite(v) and v != 0.0 and not (MIN_MAGNITUDE <= abs(v) <= MAX_MAGNITUDE):
        raise SceneError(f"{where}{label} = {v!r} is outside the magnitudes a scene accepts "
                         f"(0, or 1e-100 to 1e100 in size: beyond, products of scene values "
                         "overflow or underflow in double precision)")


def _as_float(v, where: str, label: str) -> float:
    """A TOML number as a float (an integer too large for a double is refused by name)."""
    if isinstance(v, int) and abs(v) > 10**100:
        raise SceneError(f"{where}{label} = {v:.3e} is outside the magnitudes a scene accepts "
                         "(0, or 1e-100 to 1e100 in size)")
    return float(v)


def _check_number(field: Field, v, where: str, label: str):
    if not isinstance(v, int) and not math.isfinite(v):
        raise SceneError(f"{where}{label} must be {field.range_text()}, got {v!r}")
    lo, hi = field.lo, field.hi
    bad = (lo is not None and (v < lo or (field.open_lo and v == lo))) or (
        hi is not None and (v > hi or (field.open_hi and v == hi)))
    if bad:
        raise SceneError(f"{where}{label} must be {field.range_text()}, got {v!r}")
    _check_magnitude(v, where, label)


def validate_value(field: Field, v: Any, where: str = "") -> Any:
    """Check ``v`` against ``field``; return it normalised (float for float keys, lists)."""
    key = field.key
    bad = f"{where}{key} must be {field.range_text()}, got {v!r}"
    if field.auto and v == AUTO:
        return AUTO
    if key == "model.mass" and v in MASS_WORDS:
        return v
    if key in NAME_KEYS and isinstance(v, str) and v:
        what, json_path = NAME_KEYS[key]
        if not (json_path and v.endswith(".json")):
            check_name(v, f"{where}{what}", reserved=key == "name")
    k = field.kind
    if k == "float":
        if not _is_number(v):
            raise SceneError(bad)
        x = _as_float(v, where, key)
        _check_number(field, x, where, key)
        return x + 0.0  # -0.0 -> 0.0
    if k == "int":
        if not isinstance(v, int) or isinstance(v, bool):
            raise SceneError(bad)
        _check_number(field, v, where, key)
        return int(v)
    if k == "bool":
        if not isinstance(v, bool):
            raise SceneError(bad)
        return v
    if k == "str":
        if not isinstance(v, str):
            raise SceneError(bad)
        return v
    if k == "choice":
        if v not in field.choices:
            close = difflib.get_close_matches(str(v), [str(c) for c in field.choices], n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise SceneError(bad + hint)
        return v
    if k in ("floats", "ints", "strs"):
        if not isinstance(v, (list, tuple)):
            raise SceneError(bad)
        if field.size is not None and len(v) != field.size:
            raise SceneError(bad)
        out = []
        for idx, x in enumerate(v):
            label = f"{key}[{idx}]"
            if k == "floats":
                if not _is_number(x):
                    raise SceneError(bad)
                xf = _as_float(x, where, label)
                _check_number(field, xf, where, label)
                out.append(xf + 0.0)
            elif k == "ints":
                if not isinstance(x, int) or isinstance(x, bool):
                    raise SceneError(bad)
                _check_number(field, x, where, label)
                out.append(int(x))
            else:
                if not isinstance(x, str) or (field.choices and x not in field.choices):
                    raise SceneError(bad)
                out.append(x)
        return out
    if k == "regions":
        return _validate_regions(field, v, where)
    if k == "cases":
        return _validate_cases(field, v, where)
    raise AssertionError(k)  # pragma: no cover


_REGION_KEYS = {"box": {"shape", "lo", "hi", "factor"},
                "sphere": {"shape", "centre", "radius", "factor"}}


def _validate_regions(field: Field, v, where: str) -> list[dict]:
    key = field.key
    if not isinstance(v, (list, tuple)):
        raise SceneError(f"{where}{key} must be {field.range_text()}, got {v!r}")
    out = []
    for idx, reg in enumerate(v):
        label = f"{where}{key}[{idx}]"
        if not isinstance(reg, dict) or reg.get("shape") not in _REGION_KEYS:
            raise SceneError(f"{label} must be a table with shape = 'box' or 'sphere', "
                             f"got {reg!r}")
        allowed = _REGION_KEYS[reg["shape"]]
        for rk in reg:
            if rk not in allowed:
                close = difflib.get_close_matches(rk, sorted(allowed), n=1)
                hint = f" (did you mean '{close[0]}'?)" if close else ""
                raise SceneError(f"{label}: unknown key '{rk}'{hint}")
        for rk in sorted(allowed - {"shape"}):
            if rk not in reg:
                raise SceneError(f"{label}: missing key '{rk}'")
        r = {"shape": reg["shape"]}
        for rk in sorted(allowed - {"shape"}):
            x = reg[rk]
            if rk in ("lo", "hi", "centre"):
                ok = (isinstance(x, (list, tuple)) and len(x) == 3
                      and all(_is_number(c) and math.isfinite(c) for c in x))
                if not ok:
                    raise SceneError(f"{label}.{rk} must be 3 finite numbers, got {x!r}")
                for i, c in enumerate(x):
                    _check_magnitude(float(c), "", f"{label}.{rk}[{i}]")
                r[rk] = [float(c) + 0.0 for c in x]
            else:
                if not (_is_number(x) and math.isfinite(x) and x > 0):
                    raise SceneError(f"{label}.{rk} must be a finite number > 0, got {x!r}")
                _check_magnitude(float(x), "", f"{label}.{rk}")
                r[rk] = float(x)
        out.append(r)
    return out


def _validate_cases(field: Field, v, where: str) -> list[dict]:
    """A list of {name, set}: unique non-empty names, ``set`` a table of scene keys (not
    study.* or name); values are checked when the case's scene is loaded."""
    key = field.key
    if not isinstance(v, (list, tuple)):
        raise SceneError(f"{where}{key} must be {field.range_text()}, got {v!r}")
    out, names = [], set()
    for idx, case in enumerate(v):
        label = f"{where}{key}[{idx}]"
        if not isinstance(case, Mapping) or set(case) - {"name", "set"} or "name" not in case:
            raise SceneError(f"{label} must be a table {{name = '...', set = {{scene keys}}}}, "
                             f"got {case!r}")
        name = case["name"]
        if not isinstance(name, str) or not name or name in names:
            raise SceneError(f"{label}.name must be a non-empty string not used before, "
                             f"got {name!r}")
        names.add(name)
        table = case.get("set", {})
        if not isinstance(table, Mapping):
            raise SceneError(f"{label}.set must be a table of scene keys, got {table!r}")
        over = flatten(table, f"{label}.set: ")
        bad = sorted(k for k in over if k == "name" or k.startswith("study."))
        if bad:
            raise SceneError(f"{label}.set: {bad[0]} cannot be set by a case")
        out.append({"name": name, "set": over})
    return out


def _is_prefix(key: str) -> bool:
    pre = key + "."
    return any(k.startswith(pre) for k in SCHEMA)


def merge_keys(out: dict, part: dict, where: str = "") -> None:
    """Add the dotted keys of ``part`` to ``out``; a key already there (given both as a quoted
    dotted key and inside its table) is a SceneError naming it."""
    twice = sorted(set(part) & set(out))
    if twice:
        raise SceneError(f"{where}{twice[0]} is given twice (as a quoted dotted key and "
                         "inside its table); give it once")
    out.update(part)


def flatten(data, where: str = "", prefix: str = "") -> dict:
    """Nested tables -> dotted keys; an unknown key raises with a did-you-mean hint.

    A key may also be written dotted and quoted (``"model.damping" = 4``); a key given both
    ways (``"model.damping" = 4`` and ``[model] damping = 5``) is an error naming it.
    """
    out: dict[str, Any] = {}

    def merge(part: dict) -> None:
        merge_keys(out, part, where)

    for k, v in data.items():
        key = f"{prefix}{k}"
        if key in SCHEMA:
            merge({key: v})
        elif isinstance(v, Mapping) and _is_prefix(key):
            merge(flatten(v, where, key + "."))
        elif "." in k:
            parts = k.split(".")
            nested: Any = v
            for p in reversed(parts[1:]):
                nested = {p: nested}
            merge(flatten({parts[0]: nested}, where, prefix))
        else:
            raise SceneError(unknown_key_message(key, where))
    return out


def schema_markdown() -> str:
    """The scene schema as a Markdown table (the body of docs/SCENES.md)."""
    lines = ["| key | type / allowed | default | unit | docs/MODEL.md | meaning |",
             "|---|---|---|---|---|---|"]
    for f in FIELDS:
        default = f.default if not isinstance(f.default, str) else f'"{f.default}"'
        unit = (LOAD_DIMENSIONS[f.dim][2] if f.dim in LOAD_DIMENSIONS
                else DIMENSIONS[f.dim].symbol)
        lines.append(f"| `{f.key}` | {f.range_text()} | `{default}` | {unit} | {f.spec} | "
                     f"{f.doc} |")
    return "\n".join(lines) + "\n"
