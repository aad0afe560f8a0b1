"""The memory a scene's run will ask for, estimated before anything is built.

A scene may ask for a mesh far beyond the machine (``geometry.n_u = n_v = 2000`` at
``geometry.level = 6`` is 1.6e10 nodes: 122 GiB for the first array alone). :func:`check_memory`
estimates the run's memory from its keys, without building anything, and refuses a scene whose
estimate exceeds the machine's physical memory (a SceneError naming the keys, the node count,
the estimate and the memory; exit status 2), so a hopeless run is one line of error instead of
minutes of swapping and an out-of-memory kill.

The estimate (measured on this toolkit, 2026; the marginal cost of a larger mesh):

- surface model: :data:`BYTES_PER_SURFACE_NODE` per node of the surface net (points,
  velocities, forces, the edge net, the heat operator and its factorisation); nodes after the
  ``geometry.level`` doublings: superquadric triangle net n_u n_v + 2, grid and plane n_u n_v,
  icosphere 10 * 4**level + 2;
- FEM references (``references.models``, and the FEM of a calibration or pareto study):
  :data:`BYTES_PER_FEM_DOF` per degree of freedom (assembly and the sparse direct solve:
  about 20 KiB per P1 dof at 14k and 58k dofs), 3 per solid node; solid nodes = FEM surface
  nodes (the surface net refined ``references.level`` times, 4x nodes each) times
  (``references.n_layers`` + 1), about 8x that for P2 elements.

The estimate is meant to refuse only the impossible: it is a lower bound of what a run takes.
"""

from __future__ import annotations

import os

from experiments.errors import SceneError

__all__ = ["BYTES_PER_SURFACE_NODE", "BYTES_PER_FEM_DOF", "surface_nodes", "fem_dofs",
           "estimate_bytes", "physical_memory", "check_memory"]

#: marginal memory per surface-net node of the surface model (bytes)
BYTES_PER_SURFACE_NODE = 4096
#: marginal memory per FEM degree of freedom (bytes)
BYTES_PER_FEM_DOF = 16384


def surface_nodes(values) -> float:
    """Nodes of the surface net (a float: it may be astronomically many)."""
    shape, lv = values["geometry.shape"], values["geometry.level"]
    if shape == "sphere":
        return 10.0 * 4.0 ** max(lv, 1) + 2
    n = float(values["geometry.n_u"]) * float(values["geometry.n_v"]) * 4.0 ** lv
    if shape == "superquadric" and values["geometry.mesh"] == "triangle":
        n += 2
    return n


def _uses_fem(values) -> bool:
    return bool(values["references.models"]) or values["study.kind"] != "scene"


def fem_dofs(values) -> float:
    """Degrees of freedom of the largest FEM solve the scene asks for (0 without FEM)."""
    if not _uses_fem(values):
        return 0.0
    base = surface_nodes(values)
    levels = [(values["references.level"], values["references.n_layers"],
               values["references.order"])]
    if values["study.kind"] == "pareto":
        levels.append((values["study.reference.level"], values["study.reference.n_layers"],
                       values["study.reference.order"]))
    dofs = 0.0
    for level, layers, order in levels:
        nodes = base * 4.0 ** level * (max(layers, 2) + 1) * (8.0 if order == 2 else 1.0)
        dofs = max(dofs, 3.0 * nodes)
    return dofs


def estimate_bytes(values) -> float:
    """The estimated memory of one run of the scene (bytes)."""
    return (surface_nodes(values) * BYTES_PER_SURFACE_NODE
            + fem_dofs(values) * BYTES_PER_FEM_DOF)


def physical_memory() -> float | None:
    """This machine's physical memory (bytes), or None when it cannot be read."""
    try:
        return float(os.sysconf("SC_PHYS_PAGES")) * float(os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return None


def _gib(x: float) -> str:
    return f"{x / 2**30:.3g} GiB"


def check_memory(scene, limit: float | None = None) -> None:
    """SceneError when the estimated memory of ``scene`` exceeds ``limit`` (default: the
    physical memory; no check when that is unknown)."""
    limit = physical_memory() if limit is None else limit
    if limit is None:
        return
    values = scene.values
    need = estimate_bytes(values)
    if need <= limit:
        return
    n, dofs = surface_nodes(values), fem_dofs(values)
    fem = (f" and FEM references of {dofs:.3g} degrees of freedom (references.level, "
           "references.n_layers, references.order)") if dofs else ""
    raise SceneError(f"{scene.source or scene.name}: the run would need about {_gib(need)} of "
                     f"memory, more than this machine's {_gib(limit)}: a surface net of "
                     f"{n:.3g} nodes (geometry.n_u, geometry.n_v, geometry.level){fem}; "
                     "choose a coarser mesh")
