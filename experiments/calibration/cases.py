"""Load cases of a calibration: named variants of one scene, fitted or held out.

A case is a name and a table of dotted scene keys in the scene's units; in a scene the fitted
and held-out cases are the ``study.fit`` and ``study.held_out`` keys. :func:`standard_cases`
derives the usual set from a base scene: two magnitudes fitted, the other direction, a third
magnitude, an off-axis contact and another shape held out.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["LoadCase", "case_scene", "standard_cases", "scene_cases", "as_table"]


@dataclass(frozen=True)
class LoadCase:
    """A named variant of the base scene: dotted scene overrides (scene units)."""

    name: str
    overrides: dict
    role: str = "fit"  # "fit" or "held_out"


def as_table(case: LoadCase) -> dict:
    """The case as an entry of ``study.fit`` / ``study.held_out``."""
    return {"name": case.name, "set": dict(case.overrides)}


def scene_cases(scene) -> list[LoadCase]:
    """The fitted then the held-out cases of a calibration scene."""
    return ([LoadCase(c["name"], dict(c["set"]), "fit") for c in scene["study.fit"]]
            + [LoadCase(c["name"], dict(c["set"]), "held_out") for c in scene["study.held_out"]])


def case_scene(base, case: LoadCase):
    """The Scene of ``case``: the base scene's given keys with the case's overrides (a plain
    scene named ``<base>-<case>``)."""
    from experiments.scene.scene import load_scene

    given = {k: v for k, v in base.given.items() if not k.startswith("study.")}
    given.update(case.overrides)
    given.pop("name", None)
    return load_scene(given, name=f"{base.name}-{case.name}")


def standard_cases(base) -> list[LoadCase]:
    """Fit on the base load (compressive) at two magnitudes; hold out the other direction,
    a third magnitude, an off-axis contact point and the ellipsoid (eps = 1, 1)."""
    peak = float(base.given.get("load.peak", base["load.peak"]))
    direction = base["load.direction"]
    other = "tensile" if direction == "compressive" else "compressive"
    a = base["geometry.a"]
    off = [0.5 * a[0], 0.0, a[2]]
    return [
        LoadCase("small", {"load.peak": peak}, "fit"),
        LoadCase("large", {"load.peak": 4.0 * peak}, "fit"),
        LoadCase("other_direction", {"load.peak": 4.0 * peak, "load.direction": other},
                 "held_out"),
        LoadCase("other_magnitude", {"load.peak": 2.5 * peak}, "held_out"),
        LoadCase("other_contact", {"load.peak": 2.0 * peak, "contact.kind": "point",
                                   "contact.point": off}, "held_out"),
        LoadCase("other_shape", {"load.peak": 2.0 * peak, "geometry.eps": [1.0, 1.0]},
                 "held_out"),
    ]
