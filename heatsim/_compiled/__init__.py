"""Compiled kernels of heatsim: the one sub-package that imports numba (``_jit.py``).

One module per concept, each kernel with its plain-numpy twin next to it (or named in its
docstring when the twin is the public reference implementation elsewhere):

* ``heat``: operator assembly on moved points (Eq. 9-12), the refresh test, the explicit
  sub-steps and the Gauss-Seidel / SOR sweeps of the heat solves;
* ``forces``: the Eq. 18 force of one edge (``edge_force``, the single compiled copy) and the
  one-pass thermal force and stiffness bound (Eq. 19, §5);
* ``guards``: the inverted-face check (docs/MODEL.md §6);
* ``steps``: the Eq. 22 / symplectic update of every node with the supports pinned;
* ``whole_step``: the fused whole step of ``heatsim.realtime.fused.FusedStepper`` (heat, force,
  update, speed and refresh tests in one call).

Kernels take a few argument groups (plain tuples, typed by the builder functions next to each
kernel) rather than dozens of positional arrays; plain tuples because numba types them in its
C fast path (a ``NamedTuple`` costs microseconds of Python typing per call).
"""

from heatsim._compiled._jit import HAVE_NUMBA

__all__ = ["HAVE_NUMBA"]
