"""The one FEM set-up: the problem a scene poses to reference_fem, solved linear or SVK.

:func:`fem_problem` builds, from a scene and its surface net, the FEM surface (the net refined
``references.level`` times; its first nodes are the net's nodes), the conforming solid
(radial layers, TetGen or an extruded plate: experiments.run.build.mesher), the
supports, the contact patch (``contact.radius``),
the material and the load at ``load.peak`` (a traction for force control, the patch moved for
displacement control). :func:`solve` solves it (``"linear"`` or ``"svk"`` with
``references.svk_steps`` load steps; the peers ``"condensed_linear"`` and
``"corotational"`` of experiments.run.peers), through the FEM cache of the current run context
(experiments.run.fem_cache) when there is one; :func:`surface_field` reads the final
displacement on the surface net's nodes; :func:`prefactored_solve_time` times one
back-substitution with the linear stiffness factorised in advance. The scene runs
(experiments.run.simulate), the calibration targets and the speed-against-error study all
build their FEM through here.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field, replace

import numpy as np

from experiments.run import fem_cache
from experiments.run.build import (
    build_solid,
    build_supports,
    fem_surface,
    load_direction,
    mesher,
)
from experiments.run.context import current
from experiments.run.metrics import interpolate_on_surface
from experiments.run.peers import PEER_KINDS, solve_peer
from experiments.scene.scene import Scene

__all__ = ["FEM_KINDS", "REFERENCE_KINDS", "FEMProblem", "fem_problem", "solve", "surface_field",
           "solid_quality", "QUALITY_KEYS",
           "run_reference", "prefactored_solve_time"]

#: solve kinds of :func:`solve` (the curve models are ``fem_<kind>``)
FEM_KINDS = ("linear", "svk", "neo_hookean")
#: every kind of :func:`solve`: the FEM references and their peers (experiments.run.peers;
#: curve models by :func:`experiments.run.peers.reference_name`)
REFERENCE_KINDS = FEM_KINDS + PEER_KINDS


@dataclass(frozen=True)
class FEMProblem:
    """What an FEM reference solves, built from a scene (:func:`fem_problem`).

    surface : SurfaceMesh, the FEM surface; solid : reference_fem.SolidMesh on it;
    supports : (k,) surface node ids; patch : reference_fem.ContactPatch; material,
    load : reference_fem Material and ForceLoad / DisplacementLoad; order : 1 or 2;
    svk_steps : SVK (and neo-Hookean) load steps; contact : the contact node on the FEM
    surface; mesh_time : seconds spent building the solid; corotational_steps : load steps of
    the co-rotational peer; quality : for a TetGen solid, its tetrahedron quality
    (:func:`solid_quality`), else an empty dict.
    """

    surface: object
    solid: object
    supports: np.ndarray
    patch: object
    material: object
    load: object
    order: int
    svk_steps: int
    contact: int
    mesh_time: float = field(default=0.0, compare=False)
    corotational_steps: int = 4
    quality: dict = field(default_factory=dict, compare=False)


#: the quality_report entries a TetGen solid reports in the run's metrics (docs/FEM.md §3)
QUALITY_KEYS = ("n_nodes", "n_tets", "min_dihedral_deg", "p01_min_dihedral_deg",
                "max_aspect_ratio", "median_aspect_ratio", "n_dihedral_below_5deg")


def solid_quality(solid) -> dict:
    """``{mesh_<key>: value}`` of reference_fem.quality_report for :data:`QUALITY_KEYS`."""
    from reference_fem.quality import quality_report

    q = quality_report(solid)
    return {f"mesh_{k}": q[k] for k in QUALITY_KEYS}


def fem_problem(scene: Scene, mesh, contact: int) -> FEMProblem:
    """The FEM problem of ``scene`` on the surface net ``mesh`` with contact node ``contact``
    (for grid nets the FEM contact is the nearest node of the triangle net)."""
    from heatsim.geometry.mesh import SurfaceMesh
    from reference_fem.loads import DisplacementLoad, ForceLoad, contact_patch
    from reference_fem.materials import Material

    surf = fem_surface(scene, mesh)
    t0 = time.perf_counter()
    solid = build_solid(scene, surf)
    mesh_time = time.perf_counter() - t0
    quality = solid_quality(solid) if mesher(scene) == "tetgen" else {}
    supports = build_supports(scene, surf)
    c_fem = contact if isinstance(mesh, SurfaceMesh) else int(
        surf.nearest_node(mesh.points[contact]))
    r = scene["contact.radius"]
    patch = contact_patch(surf, c_fem, None if r == "auto" else r)
    material = Material(scene["material.E"], scene["material.nu"])
    vector = tuple(scene["load.peak"] * load_direction(scene))
    load = ForceLoad(vector) if scene["load.control"] == "force" else DisplacementLoad(vector)
    return FEMProblem(surf, solid, supports, patch, material, load,
                      scene["references.order"], scene["references.svk_steps"], c_fem,
                      mesh_time, scene["references.corotational_steps"], quality)


def _solve_now(problem: FEMProblem, kind: str):
    if kind == "linear":
        from reference_fem.linear import solve_linear

        return solve_linear(problem.solid, problem.material, problem.supports, problem.patch,
                            problem.load, order=problem.order)
    if kind == "svk":
        from reference_fem.svk import solve_svk

        return solve_svk(problem.solid, problem.material, problem.supports, problem.patch,
                         problem.load, order=problem.order, n_steps=problem.svk_steps)
    if kind == "neo_hookean":
        from reference_fem.nonlinear import solve_neo_hookean

        return solve_neo_hookean(problem.solid, problem.material, problem.supports,
                                 problem.patch, problem.load, order=problem.order,
                                 n_steps=problem.svk_steps)
    if kind in PEER_KINDS:
        return solve_peer(problem, kind)
    raise ValueError(f"FEM kind must be one of {REFERENCE_KINDS}, got {kind!r}")


def solve(problem: FEMProblem, kind: str, cache: bool = True):
    """Solve ``problem`` by ``kind``; a FEMResult. ``cache``: read and write the FEM cache of
    the current run context (if it has one); a hit emits the solve's warnings again."""
    cache_dir = current().fem_cache if cache else None
    if cache_dir is None:
        return _solve_now(problem, kind)
    key = fem_cache.problem_key(kind, problem)
    res = fem_cache.load_solve(cache_dir, key)
    if res is not None:
        return res
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = _solve_now(problem, kind)
    fem_cache.save_solve(cache_dir, key, res, caught)
    for w in caught:  # to the caller's filters, as an uncached solve would
        warnings.warn_explicit(w.message, w.category, w.filename, w.lineno, source=w.source)
    return res


def surface_field(problem: FEMProblem, mesh, res) -> np.ndarray:
    """The final FEM surface displacement on the nodes of ``mesh`` ``(n, 3)``: node by node
    for triangle nets (the FEM surface keeps them first), else at the closest point of the
    FEM surface."""
    from heatsim.geometry.mesh import SurfaceMesh

    u_fem = np.asarray(res.surface_displacement[-1])
    if isinstance(mesh, SurfaceMesh):
        return u_fem[: mesh.n_nodes]
    surf = problem.surface
    return interpolate_on_surface(mesh.points, np.asarray(surf.points),
                                  np.asarray(surf.faces), u_fem)


def run_reference(scene: Scene, kind: str, mesh, contact: int):
    """Solve one FEM reference of ``scene`` (a kind of :data:`REFERENCE_KINDS`); (FEMResult,
    FEM surface, u_ref (n, 3) on the nodes of ``mesh``). A TetGen solid's quality
    (:func:`solid_quality`) is in ``FEMResult.info["mesh_quality"]``."""
    problem = fem_problem(scene, mesh, contact)
    res = solve(problem, kind)
    if problem.quality:
        res = replace(res, info={**res.info, "mesh_quality": dict(problem.quality)})
    return res, problem.surface, surface_field(problem, mesh, res)


def prefactored_solve_time(problem: FEMProblem, repeats: int) -> float:
    """Median time (s) of one back-substitution with the condensed linear stiffness factorised
    in advance (the real-time use of linear FEM: only the right-hand side changes), over
    ``max(repeats, 5)`` solves."""
    from scipy.sparse.linalg import splu

    from reference_fem.linear import linear_stiffness
    from reference_fem.loads import boundary_conditions, vector_basis

    basis = vector_basis(problem.solid, problem.order)
    bc = boundary_conditions(problem.solid, basis, problem.supports, problem.patch,
                             problem.load)
    K = linear_stiffness(basis, problem.material).tocsr()
    free = np.ones(K.shape[0], dtype=bool)
    free[bc.dofs] = False
    lu = splu(K[free][:, free].tocsc())
    rhs = bc.f_ext[free]
    walls = []
    for _ in range(max(repeats, 5)):
        t0 = time.perf_counter()
        lu.solve(rhs)
        walls.append(time.perf_counter() - t0)
    return float(np.median(walls))
