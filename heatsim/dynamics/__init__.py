"""Mechanics of the heat analogy: the source (Eq. 4-8), the thermal forces (Eq. 14-19), the
closures (MODEL_SPEC §4) and time integration with its guards (Eq. 20-22, §5)."""
