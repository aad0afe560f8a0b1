"""The large-deformation study (``study.kind = "large_deformation"``, docs/LARGE_DEFORMATION.md):
every model driven quasi-statically through the states of one FEM load path (the cushion
indented by a rigid punch from 1 % to 30 % of its height) and compared at each state
(``run``), and the tables its finishing step derives from the stored runs (``tables``).
This file imports nothing."""
