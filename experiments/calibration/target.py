"""FEM targets of calibration and of the speed-against-error study (linear, SVK or
neo-Hookean).

A :class:`Reference` is what a surface model is measured against: the contact force and
displacement at chosen load steps of an FEM solve, and the surface displacement at the last
one, on the surface model's nodes. :func:`fem_target` solves it from a scene through the one
FEM set-up (experiments.run.references, so equal problems share a cached solve).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np

from experiments.calibration.staircase import unit_direction

__all__ = ["Reference", "reference_from_fem", "load_levels", "fem_target", "svk_reference"]


@dataclass(frozen=True)
class Reference:
    """An FEM target: load levels, contact displacements and the final surface field.

    forces, displacement : (k,) contact force magnitude (N) and displacement along the load
    direction (m) at the matched load levels (the zero state excluded); field : (n, 3) surface
    displacement at the last level, on the surface model's nodes; direction : (3,) unit load
    direction; meta : solver details (model, level, dofs, wall time).
    """

    case: str
    forces: np.ndarray
    displacement: np.ndarray
    field: np.ndarray
    direction: np.ndarray
    meta: dict = field(default_factory=dict)

    @property
    def scale(self) -> float:
        """|contact displacement| at the final load (m): the normalisation of every error."""
        return abs(float(self.displacement[-1]))


def reference_from_fem(case: str, res, n_nodes: int, direction, levels=None,
                       field_nodes: np.ndarray | None = None) -> Reference:
    """A :class:`Reference` from an ``FEMResult``: its load steps ``levels`` (indices into the
    path, default every step but 0) and the final surface displacement of the first ``n_nodes``
    surface nodes (or ``field_nodes`` (n, 3), already interpolated)."""
    f = np.abs(np.asarray(res.force, float))
    d = np.asarray(res.displacement, float)
    idx = np.arange(1, len(f)) if levels is None else np.asarray(levels, dtype=np.int64)
    U = (np.asarray(res.surface_displacement[-1])[:n_nodes] if field_nodes is None
         else np.asarray(field_nodes, float))
    meta = {"model": res.model, "n_dofs": int(res.n_dofs), "n_tets": int(res.n_tets),
            "wall_time": float(res.wall_time), "order": int(res.order)}
    return Reference(case, f[idx], d[idx], np.ascontiguousarray(U),
                     unit_direction(direction), meta)


def load_levels(n_steps: int, rule: str = "last_four") -> list[int]:
    """The load steps a target keeps (``study.levels``): ``"last_four"`` every
    ``n_steps // 4``-th step, the last four of them (8 steps: 2, 4, 6, 8); ``"final"`` the
    last one (as index -1); ``"all"`` every step (1 .. n_steps)."""
    if rule == "final":
        return [-1]
    if rule == "all":
        return list(range(1, n_steps + 1))
    step = max(1, n_steps // 4)
    return list(range(step, n_steps + 1, step))[-4:]


def fem_target(scene, kind: str = "svk", levels="last_four") -> Reference:
    """The FEM reference of ``scene`` on its surface model's nodes, at the load steps
    ``levels``: indices into the load path (read up to the state of the scene's load.peak,
    experiments.run.references.run_reference), or a rule of :func:`load_levels`."""
    from experiments.run.build import build_contact, build_mesh, load_direction
    from experiments.run.references import run_reference

    mesh = build_mesh(scene)
    contact = build_contact(scene, mesh)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res, _, u_ref = run_reference(scene, kind, mesh, contact)
    if isinstance(levels, str):
        levels = load_levels(len(res.force) - 1, levels)
    ref = reference_from_fem(scene.name, res, mesh.n_nodes, load_direction(scene), levels,
                             field_nodes=u_ref)
    ref.meta["references.level"] = int(scene["references.level"])
    ref.meta["references.n_layers"] = int(scene["references.n_layers"])
    return ref


def svk_reference(scene, levels="last_four") -> Reference:
    """:func:`fem_target` of the SVK reference."""
    return fem_target(scene, "svk", levels)
