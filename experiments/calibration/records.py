"""Calibration records: the stored fits that a scene names with ``model.calibration``.

A record is a JSON object (``results/calibration/<name>.json``, written by the calibration
study's finishing step, experiments.calibration.study) with at least ``name``, ``closure`` and
``parameters`` (``ModelParameters`` field -> fitted value). :func:`load_calibration` reads one,
:func:`calibrated_parameters` applies it. This module imports no other experiments module but
the errors and the atomic writer, so that building a scene can read a record without loading
the calibration machinery.
"""

from __future__ import annotations

import json
from pathlib import Path

from experiments.atomic import atomic_write_json
from experiments.errors import SceneError

__all__ = ["CALIBRATION_DIR", "record_path", "save_calibration", "load_calibration",
           "calibrated_parameters"]

#: where calibration records live by default (relative to the working directory)
CALIBRATION_DIR = Path("results") / "calibration"


def record_path(name: str, root=None) -> Path:
    """The file of record ``name`` (a name in ``root``, default :data:`CALIBRATION_DIR`, or a
    path ending in .json)."""
    p = Path(name)
    if p.suffix == ".json":
        return p
    return (Path(root) if root is not None else CALIBRATION_DIR) / f"{name}.json"


def save_calibration(record: dict, root=None) -> Path:
    """Write ``<root>/<record['name']>.json`` atomically (root default results/calibration)."""
    root = Path(root) if root is not None else CALIBRATION_DIR
    root.mkdir(parents=True, exist_ok=True)
    return atomic_write_json(root / f"{record['name']}.json", record)


def load_calibration(name: str, root=None) -> dict:
    """The stored calibration ``name`` (a name in ``root`` or results/calibration, or a .json
    path)."""
    p = record_path(name, root)
    if not p.exists():
        raise SceneError(f"calibration {name!r} not found (looked for {p}); run "
                         "`heatsim calibrate`, or the calibration sweep that writes it "
                         "(study.kind = 'calibration', e.g. experiments/sweeps/"
                         "pareto_calibration.toml), first")
    with open(p, encoding="utf-8") as fh:
        return json.load(fh)


def calibrated_parameters(params, record: dict):
    """``ModelParameters`` with the calibrated values of ``record`` applied."""
    return params.with_values(**{k: float(v) for k, v in record["parameters"].items()})
