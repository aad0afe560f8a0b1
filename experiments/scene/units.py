"""Scene units: cm and kgf to SI, and the seed-units preset (docs/MODEL.md §8.1).

Inside the toolkit everything is SI. A scene may give lengths in cm and forces in kgf
(``[units] length = "cm", force = "kgf"``); every dimensional key of the schema carries a
dimension name, and loading a scene multiplies by ``force_unit**p * length_unit**q`` for that
dimension. Time is always in seconds, so a time step, a hold time or a damping time scale
``m / gamma`` keeps its value.

The one unit table is :data:`DIMENSIONS` (``F`` the force unit, ``L`` the length unit):
for example geometry.a is a length (L), material.E a modulus (F/L^2), model.mass a mass per node
(F s^2/L), model.T0 a temperature (F/L: k T is an energy with k ~ L^2). docs/SCENES.md prints
each key's unit from it.

The conductivity is scaled so that the heat time scale ``a L^2 / k`` (docs/MODEL.md §3 F1) is
the same in both unit systems with the capacity ``a`` unchanged.

The seed-units preset (``[units] preset = "seed"``) is the paper's own system: lengths in cm,
forces in kgf, m_i = 1, a = 1, T0 = 0, k = 0.4, gamma = 10 (docs/MODEL.md §8.1-§8.3). In SI
a seed mass of 1 is 980.665 kg and a seed damping of 10 is 9806.65 N s/m; the ratio
m / gamma = 0.1 s is the same in both.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = [
    "KGF",
    "LENGTH_UNITS",
    "FORCE_UNITS",
    "Dimension",
    "DIMENSIONS",
    "LOAD_DIMENSIONS",
    "SEED_PRESET",
    "dimension_of",
    "unit_factor",
]

#: One kilogram-force in newtons (standard gravity).
KGF = 9.80665

#: Length units accepted in ``units.length``, in metres.
LENGTH_UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}

#: Force units accepted in ``units.force``, in newtons.
FORCE_UNITS = {"N": 1.0, "kgf": KGF}


@dataclass(frozen=True)
class Dimension:
    """A value's dimension in scene units: ``F**force * L**length`` (time always in s)."""

    force: int
    length: int
    symbol: str


#: The unit table: dimension name -> exponents of the force and length units, and the unit
#: as docs/SCENES.md prints it.
DIMENSIONS: dict[str, Dimension] = {
    "none": Dimension(0, 0, ""),
    "time": Dimension(0, 0, "s"),
    "length": Dimension(0, 1, "L"),
    "force": Dimension(1, 0, "F"),
    "stiffness": Dimension(1, -1, "F/L"),
    "modulus": Dimension(1, -2, "F/L^2"),
    "mass": Dimension(1, -1, "F s^2/L"),
    "damping": Dimension(1, -1, "F s/L"),
    "density": Dimension(1, -4, "F s^2/L^4"),
    "conductivity": Dimension(0, 2, "L^2 (k/a: L^2/s)"),
    "temperature": Dimension(1, -1, "F/L"),
    "force_rate": Dimension(1, 0, "F/s"),
    "length_rate": Dimension(0, 1, "L/s"),
}

#: Dimensions set by ``load.control``: name -> (under force control, under displacement
#: control, the unit as docs/SCENES.md prints it).
LOAD_DIMENSIONS: dict[str, tuple[str, str, str]] = {
    "load": ("force", "length", "F or L (load.control)"),
    "load_rate": ("force_rate", "length_rate", "F/s or L/s"),
}

#: Defaults set by ``units.preset = "seed"`` (values in seed units: cm, kgf, s).
SEED_PRESET: dict[str, object] = {
    "units.length": "cm",
    "units.force": "kgf",
    "model.mass": 1.0,
    "model.capacity": 1.0,
    "model.T0": 0.0,
    "model.conductivity": 0.4,
    "model.damping": 10.0,
}


def dimension_of(dim: str, control: str = "force") -> str:
    """The dimension of a schema ``dim`` under ``load.control = control`` ("load" and
    "load_rate" follow the control; every other name is itself).

    >>> dimension_of("load", "displacement")
    'length'
    """
    if dim in LOAD_DIMENSIONS:
        by_force, by_displacement, _ = LOAD_DIMENSIONS[dim]
        return by_force if control == "force" else by_displacement
    return dim


def unit_factor(dimension: str, length: str = "m", force: str = "N") -> float:
    """Factor that converts a value of ``dimension`` from (length, force) units to SI.

    >>> round(unit_factor("damping", "cm", "kgf"), 3)
    980.665
    >>> unit_factor("length", "cm", "N")
    0.01
    """
    d = DIMENSIONS[dimension]
    return FORCE_UNITS[force] ** d.force * LENGTH_UNITS[length] ** d.length
