"""Mechanics of the heat analogy: the source (Eq. 4-8, ``source``), the thermal forces
(Eq. 14-19, ``forces``), the closures (docs/MODEL.md §4, ``closures/``), time integration
(Eq. 20-22, ``integrate``) and the runtime guards (§5, §6, ``guards``)."""
