"""Scene units: cm and kgf to SI, and the seed-units preset (MODEL_SPEC §8 item 1).

Inside the toolkit everything is SI. A scene may give lengths in cm and forces in kgf
(``[units] length = "cm", force = "kgf"``); every dimensional key of the schema carries a
dimension name, and :func:`to_si` multiplies by ``force_unit**p * length_unit**q`` for that
dimension. Time is always in seconds, so a time step, a hold time or a damping time scale
``m / gamma`` keeps its value.

Dimensions (``F`` force unit, ``L`` length unit, time in s):

========================  ==============  ============================================
dimension                 factor          keys (examples)
========================  ==============  ============================================
length                    L               geometry.a, contact.radius
force                     F               load.peak (force control)
stiffness                 F / L           model.tether_stiffness, model.spring_stiffness
modulus                   F / L^2         material.E
mass                      F s^2 / L       model.mass (per node)
damping                   F s / L         model.damping
density                   F s^2 / L^4     material.density
conductivity              L^2             model.conductivity (k / a is a diffusivity)
temperature               F / L           model.T0 (k T is an energy, k ~ L^2)
========================  ==============  ============================================

The conductivity is scaled so that the heat time scale ``a L^2 / k`` (MODEL_SPEC §3 F1) is
the same in both unit systems with the capacity ``a`` unchanged.

The seed-units preset (``[units] preset = "seed"``) is the paper's own system: lengths in cm,
forces in kgf, m_i = 1, a = 1, T0 = 0, k = 0.4, gamma = 10 (MODEL_SPEC §8 items 1-3). In SI
a seed mass of 1 is 980.665 kg and a seed damping of 10 is 9806.65 N s/m; the ratio
m / gamma = 0.1 s is the same in both.
"""

from __future__ import annotations

__all__ = [
    "KGF",
    "LENGTH_UNITS",
    "FORCE_UNITS",
    "DIMENSIONS",
    "SEED_PRESET",
    "unit_factor",
]

#: One kilogram-force in newtons (standard gravity).
KGF = 9.80665

#: Length units accepted in ``units.length``, in metres.
LENGTH_UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}

#: Force units accepted in ``units.force``, in newtons.
FORCE_UNITS = {"N": 1.0, "kgf": KGF}

#: dimension name -> (exponent of the force unit, exponent of the length unit)
DIMENSIONS: dict[str, tuple[int, int]] = {
    "none": (0, 0),
    "length": (0, 1),
    "force": (1, 0),
    "stiffness": (1, -1),
    "modulus": (1, -2),
    "mass": (1, -1),
    "damping": (1, -1),
    "density": (1, -4),
    "conductivity": (0, 2),
    "temperature": (1, -1),
    "force_rate": (1, 0),
    "length_rate": (0, 1),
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


def unit_factor(dimension: str, length: str = "m", force: str = "N") -> float:
    """Factor that converts a value of ``dimension`` from (length, force) units to SI.

    >>> round(unit_factor("damping", "cm", "kgf"), 3)
    980.665
    >>> unit_factor("length", "cm", "N")
    0.01
    """
    p, q = DIMENSIONS[dimension]
    return FORCE_UNITS[force] ** p * LENGTH_UNITS[length] ** q
