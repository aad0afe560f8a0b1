"""Calibration records: the stored fits that a scene names with ``model.calibration``.

A record is a JSON object (``results/calibration/<name>.json``, written by the calibration
study's finishing step, experiments.calibration.study) with at least ``name``, ``closure`` and
``parameters`` (``ModelParameters`` field -> fitted value). :func:`load_calibration` reads one
and checks it (:func:`check_record`: a JSON object with a name, a closure and parameters that
are ModelParameters fields with finite positive values; read through experiments.inputs, so a
truncated, binary or huge file is one clear error naming it), :func:`calibrated_parameters`
applies it. Record names are plain file names (experiments.paths.check_name) and each record
is written inside its folder. This module imports no other experiments module but the errors,
the input reader, the path checks and the atomic writer, so that building a scene can read a
record without loading the calibration machinery.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from experiments.atomic import atomic_write_json
from experiments.errors import SceneError
from experiments.inputs import read_text
from experiments.paths import check_name, inside

__all__ = ["CALIBRATION_DIR", "record_path", "save_calibration", "load_calibration",
           "check_record", "calibrated_parameters"]

#: where calibration records live by default (relative to the working directory)
CALIBRATION_DIR = Path("results") / "calibration"


def record_path(name: str, root=None) -> Path:
    """The file of record ``name`` (a name in ``root``, default :data:`CALIBRATION_DIR`, or a
    path ending in .json)."""
    p = Path(name)
    if p.suffix == ".json":
        return p
    root = Path(root) if root is not None else CALIBRATION_DIR
    return inside(root, f"{check_name(name, 'calibration record name')}.json")


def save_calibration(record: dict, root=None) -> Path:
    """Write ``<root>/<record['name']>.json`` atomically (root default results/calibration)."""
    root = Path(root) if root is not None else CALIBRATION_DIR
    path = inside(root, f"{check_name(record.get('name'), 'calibration record name')}.json")
    root.mkdir(parents=True, exist_ok=True)
    return atomic_write_json(path, record)


def _parameter_names() -> set[str]:
    from dataclasses import fields

    from heatsim.model.parameters import ModelParameters

    return {f.name for f in fields(ModelParameters)}


def check_record(record, where: str = "calibration record") -> dict:
    """``record`` if it is a usable calibration record, else a SceneError naming what is
    wrong: not an object, a missing or wrong-typed name, closure or parameters, a parameter
    that is not a ModelParameters field, a value that is not a finite number > 0."""
    if not isinstance(record, dict):
        raise SceneError(f"{where}: must be a JSON object with name, closure and parameters, "
                         f"got a {type(record).__name__}")
    for key in ("name", "closure", "parameters"):
        if key not in record:
            raise SceneError(f"{where}: missing key {key!r} (a record has name, closure and "
                             "parameters)")
    if not isinstance(record["name"], str) or not isinstance(record["closure"], str) or \
            not record["closure"]:
        raise SceneError(f"{where}: name and closure must be strings, got "
                         f"{record['name']!r}, {record['closure']!r}")
    params = record["parameters"]
    if not isinstance(params, dict):
        raise SceneError(f"{where}: parameters must be an object (parameter -> value), got "
                         f"{params!r}")
    known = _parameter_names()
    for k, v in params.items():
        if k not in known:
            raise SceneError(f"{where}: unknown parameter {k!r} (ModelParameters has "
                             f"{', '.join(sorted(known))})")
        ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) \
            and v > 0
        if not ok:
            raise SceneError(f"{where}: parameters.{k} must be a finite number > 0, got {v!r}")
    return record


def load_calibration(name: str, root=None) -> dict:
    """The stored calibration ``name`` (a name in ``root`` or results/calibration, or a .json
    path), checked by :func:`check_record`."""
    p = record_path(name, root)
    if not p.exists():
        raise SceneError(f"calibration {name!r} not found (looked for {p}); run "
                         "`heatsim calibrate`, or the calibration sweep that writes it "
                         "(study.kind = 'calibration', e.g. experiments/sweeps/"
                         "pareto_calibration.toml), first")
    text = read_text(p, "calibration record")
    try:
        record = json.loads(text)
    except ValueError as exc:
        raise SceneError(f"{p}: not a JSON calibration record ({exc})") from exc
    return check_record(record, str(p))


def calibrated_parameters(params, record: dict):
    """``ModelParameters`` with the calibrated values of ``record`` applied."""
    return params.with_values(**{k: float(v) for k, v in record["parameters"].items()})
