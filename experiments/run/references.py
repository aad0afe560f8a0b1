"""The one FEM set-up: the problem a scene poses to reference_fem, solved linear, SVK or
neo-Hookean.

:func:`fem_problem` builds, from a scene and its surface net, the FEM surface (the net refined
``references.level`` times; its first nodes are the net's nodes), the conforming solid
(radial layers, TetGen or an extruded plate: experiments.run.build.mesher), the supports,
the contact patch (``contact.radius``), the material and the load at the path's peak
(``references.peak``, default ``load.peak``): a traction for force control, or the patch as a
rigid punch for displacement control (``references.punch``: every component of the patch
nodes prescribed, "bonded", or only the one along the load, "frictionless"; the force is the
patch reaction, docs/FEM.md §4).

:func:`solve` solves it (``"linear"``, ``"svk"`` or ``"neo_hookean"``) along its load path:
the states at ``references.load_factors`` (or ``references.svk_steps`` equal steps), every
state recorded, so that one path serves every level read from it. A nonlinear path that
Newton cannot follow to its end (SVK past its compressive limit stretch, docs/FEM.md §2)
keeps its converged states and the SolverError text in ``info["stopped"]``; ``solve``
raises that SolverError unless the caller asks for the partial path. Solves go through the
FEM cache of the current run context (experiments.run.fem_cache) when there is one, one
process at a time per problem (a lock file), so that runs in parallel workers that pose the
same problem wait for one solve instead of repeating it; partial paths are cached too.

:func:`run_reference` reads a scene's reference at the state of its own ``load.peak``;
:func:`surface_field` reads a state's displacement on the surface net's nodes;
:func:`prefactored_solve_time` times one back-substitution with the linear stiffness
factorised in advance. The peers ``"condensed_linear"`` and ``"corotational"`` of
experiments.run.peers are solved through :func:`solve` too. The scene runs
(experiments.run.simulate), the calibration targets, the speed-against-error, invalidation
and large-deformation studies all build their FEM through here.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

from experiments.errors import SceneError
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
from experiments.scene.schema import AUTO

__all__ = ["FEM_KINDS", "NONLINEAR_KINDS", "REFERENCE_KINDS", "PUNCH_COMPONENTS", "FEMProblem",
           "fem_problem", "check_path_keys", "path_factors", "solve", "state_index", "up_to",
           "surface_field",
           "solid_quality", "QUALITY_KEYS",
           "run_reference", "prefactored_solve_time"]

#: the nonlinear (hyperelastic) solve kinds: reference_fem law names
NONLINEAR_KINDS = ("svk", "neo_hookean")
#: solve kinds of :func:`solve` (the curve models are ``fem_<kind>``)
FEM_KINDS = ("linear",) + NONLINEAR_KINDS
#: references.punch -> the components of reference_fem.DisplacementLoad
PUNCH_COMPONENTS = {"bonded": "full", "frictionless": "direction"}
#: relative tolerance of matching a load factor to a state of the path
_FACTOR_RTOL = 1e-9
#: every kind of :func:`solve`: the FEM references and their peers (experiments.run.peers;
#: curve models by :func:`experiments.run.peers.reference_name`)
REFERENCE_KINDS = FEM_KINDS + PEER_KINDS


@dataclass(frozen=True)
class FEMProblem:
    """What an FEM reference solves, built from a scene (:func:`fem_problem`).

    surface : SurfaceMesh, the FEM surface; solid : reference_fem.SolidMesh on it;
    supports : (k,) surface node ids; patch : reference_fem.ContactPatch; material,
    load : reference_fem Material and ForceLoad / DisplacementLoad at the path's peak;
    order : 1 or 2; svk_steps : equal load steps of the nonlinear solves;
    contact : the contact node on the FEM surface; load_factors : the states of the path
    (fractions of the peak, increasing, the last 1; () = ``svk_steps`` equal steps);
    newton_budget : Newton iterations per load step; compare_factor : the load factor of the
    scene's own load.peak (a state of the path); mesh_time : seconds spent building the
    solid; corotational_steps : load steps of the co-rotational peer; quality : for a
    TetGen solid, its tetrahedron quality (:func:`solid_quality`), else an empty dict.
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
    load_factors: tuple = ()
    newton_budget: int = 40
    compare_factor: float = 1.0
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


def _check_factors(scene: Scene, factors) -> tuple:
    where = f"{scene.source or scene.name}: "
    lf = tuple(float(x) for x in factors)
    if lf and (any(b <= a for a, b in zip(lf, lf[1:], strict=False)) or lf[-1] != 1.0):
        raise SceneError(f"{where}references.load_factors must increase and end at 1, got "
                         f"{list(lf)}")
    return lf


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
    factors = _check_factors(scene, scene["references.load_factors"])
    peak = scene["load.peak"] if scene["references.peak"] == AUTO else scene["references.peak"]
    compare = _compare_factor(scene, factors, peak)
    vector = tuple(peak * load_direction(scene))
    load = ForceLoad(vector) if scene["load.control"] == "force" else DisplacementLoad(
        vector, PUNCH_COMPONENTS[scene["references.punch"]])
    return FEMProblem(surf, solid, supports, patch, material, load,
                      scene["references.order"], scene["references.svk_steps"], c_fem,
                      mesh_time, factors, scene["references.newton_budget"], compare,
                      scene["references.corotational_steps"], quality)


def _compare_factor(scene: Scene, factors: tuple, peak: float) -> float:
    """load.peak / the path's peak, which must be a state of the path."""
    where = f"{scene.source or scene.name}: "
    f = scene["load.peak"] / peak
    if f > 1.0 + _FACTOR_RTOL:
        raise SceneError(f"{where}references.peak ({peak:g}) must be at least load.peak "
                         f"({scene['load.peak']:g})")
    if abs(f - 1.0) <= _FACTOR_RTOL:
        return 1.0
    states = np.asarray(factors) if factors else np.linspace(
        0.0, 1.0, scene["references.svk_steps"] + 1)
    if not np.any(np.isclose(states, f, rtol=_FACTOR_RTOL, atol=0.0)):
        raise SceneError(f"{where}load.peak / references.peak = {f:.6g} is not a state of the "
                         f"FEM load path (load factors {np.round(states, 6).tolist()})")
    return float(f)


def check_path_keys(scene: Scene) -> None:
    """The references.* keys of the load path are consistent (a SceneError naming the key
    otherwise): load factors increasing to 1, load.peak a state of a path to
    references.peak. Cheap; the preflight of the studies that solve references."""
    factors = _check_factors(scene, scene["references.load_factors"])
    peak = scene["load.peak"] if scene["references.peak"] == AUTO else scene["references.peak"]
    _compare_factor(scene, factors, peak)


def path_factors(problem: FEMProblem, kind: str) -> np.ndarray:
    """The load factors of the states :func:`solve` records, 0 first."""
    if problem.load_factors:
        return np.r_[0.0, problem.load_factors]
    if kind == "linear":
        return np.array([0.0, 1.0])
    return np.linspace(0.0, 1.0, int(problem.svk_steps) + 1)


def _linear_path(res, s: np.ndarray):
    """The linear solution (states 0 and 1) scaled to the load factors ``s``."""
    s = np.asarray(s, float)
    n = len(s) - 1
    info = dict(res.info)
    info["support_reactions"] = s[:, None, None] * np.asarray(info["support_reactions"])[-1][None]
    return replace(
        res, force=s * res.force[-1], displacement=s * res.displacement[-1],
        surface_displacement=s[:, None, None] * res.surface_displacement[-1][None],
        newton_iterations=np.ones(n, dtype=np.int64), load_factors=s,
        contact_reaction=s[:, None] * res.contact_reaction[-1][None],
        support_reaction=s[:, None] * res.support_reaction[-1][None],
        step_wall_times=np.full(n, res.wall_time / n), info=info,
        solution=None if res.solution is None else s[:, None] * res.solution[-1][None])


def _nonlinear_path(problem: FEMProblem, kind: str):
    """The hyperelastic path of ``kind`` through :func:`path_factors` (as
    reference_fem.solve_nonlinear); a SolverError after converged states keeps them, with
    its text in ``info["stopped"]``; ``info["force_peak"]`` is the state of a force maximum
    passed (reference_fem.punch.force_peak) or None."""
    from reference_fem.assembler import ElasticityAssembler
    from reference_fem.errors import SolverError
    from reference_fem.laws import get_law
    from reference_fem.loads import boundary_conditions, vector_basis
    from reference_fem.newton import NewtonOptions, newton_path
    from reference_fem.nonlinear import path_result
    from reference_fem.punch import force_peak

    t0 = time.perf_counter()
    law = get_law(kind, problem.material)
    s = path_factors(problem, kind)
    basis = vector_basis(problem.solid, problem.order)
    bc = boundary_conditions(problem.solid, basis, problem.supports, problem.patch,
                             problem.load)
    options = NewtonOptions(max_step_iterations=int(problem.newton_budget))
    stopped = None
    try:
        path = newton_path(ElasticityAssembler(basis, law), bc, s[1:], basis, options)
    except SolverError as exc:
        part = getattr(exc, "partial", None)
        if not part or not part["u"]:
            raise
        path, stopped = part, str(exc)
        s = s[: len(path["u"]) + 1]
    res = path_result(problem.solid, basis, bc, path, s, f"fem_{law.name}", problem.order,
                      options, time.perf_counter() - t0)
    res.info.update({"stopped": stopped, "force_peak": force_peak(res.force)})
    return res


def _solve_now(problem: FEMProblem, kind: str):
    if kind == "linear":
        from reference_fem.linear import solve_linear

        res = solve_linear(problem.solid, problem.material, problem.supports, problem.patch,
                           problem.load, order=problem.order)
        return _linear_path(res, path_factors(problem, kind)) if problem.load_factors else res
    if kind in NONLINEAR_KINDS:
        return _nonlinear_path(problem, kind)
    if kind in PEER_KINDS:
        return solve_peer(problem, kind)
    raise ValueError(f"FEM kind must be one of {REFERENCE_KINDS}, got {kind!r}")


def solve(problem: FEMProblem, kind: str, cache: bool = True, partial: bool = False):
    """Solve ``problem`` by ``kind`` along its path; a FEMResult. ``cache``: read and write
    the FEM cache of the current run context (if it has one); a hit emits the solve's
    warnings again. A path that stopped early raises its SolverError unless ``partial``
    (then the converged states are returned, ``info["stopped"]`` the error text)."""
    from reference_fem.errors import SolverError

    cache_dir = current().fem_cache if cache else None
    if cache_dir is None:
        res = _solve_now(problem, kind)
    else:
        res = fem_cache.cached(cache_dir, fem_cache.problem_key(kind, problem),
                               lambda: _solve_now(problem, kind))
    stopped = res.info.get("stopped")
    if stopped and not partial:
        raise SolverError(stopped)
    return res


def state_index(res, factor: float) -> int | None:
    """The index of the state of ``res`` at load factor ``factor``; None when the path has
    no such state (it stopped before it)."""
    lf = getattr(res, "load_factors", None)
    if lf is None:  # a one-state solve (a peer): its end is load factor 1
        return len(res.force) - 1 if abs(factor - 1.0) <= _FACTOR_RTOL else None
    hit = np.flatnonzero(np.isclose(np.asarray(lf, float), factor,
                                    rtol=_FACTOR_RTOL, atol=1e-15))
    return int(hit[0]) if hit.size else None


def up_to(res, k: int):
    """``res`` cut after its state ``k`` (complete to there: ``info["stopped"]`` cleared)."""
    n = k + 1
    info = dict(res.info, stopped=None)
    if "support_reactions" in info:
        info["support_reactions"] = np.asarray(info["support_reactions"])[:n]
    return replace(
        res, force=res.force[:n], displacement=res.displacement[:n],
        surface_displacement=res.surface_displacement[:n],
        newton_iterations=res.newton_iterations[:k], load_factors=res.load_factors[:n],
        contact_reaction=res.contact_reaction[:n], support_reaction=res.support_reaction[:n],
        step_wall_times=res.step_wall_times[:k], info=info,
        solution=None if res.solution is None else res.solution[:n])


def surface_field(problem: FEMProblem, mesh, res, state: int = -1) -> np.ndarray:
    """The FEM surface displacement of ``state`` (default the last) on the nodes of ``mesh``
    ``(n, 3)``: node by node for triangle nets (the FEM surface keeps them first), else at
    the closest point of the FEM surface."""
    from heatsim.geometry.mesh import SurfaceMesh

    u_fem = np.asarray(res.surface_displacement[state])
    if isinstance(mesh, SurfaceMesh):
        return u_fem[: mesh.n_nodes]
    surf = problem.surface
    return interpolate_on_surface(mesh.points, np.asarray(surf.points),
                                  np.asarray(surf.faces), u_fem)


def run_reference(scene: Scene, kind: str, mesh, contact: int, partial: bool = False):
    """Solve one FEM reference of ``scene`` (a kind of :data:`REFERENCE_KINDS`) and read it at the
    state of the scene's load.peak; (FEMResult cut there, FEM surface, u_ref (n, 3) on the
    nodes of ``mesh`` at that state). A path that stopped before that state raises its
    SolverError, unless ``partial``: then the converged states are returned (with
    ``info["stopped"]``) and u_ref is the last of them. A TetGen solid's quality
    (:func:`solid_quality`) is in ``FEMResult.info["mesh_quality"]``."""
    from reference_fem.errors import SolverError

    problem = fem_problem(scene, mesh, contact)
    res = solve(problem, kind, partial=True)
    k = state_index(res, problem.compare_factor)
    if k is not None and (k < len(res.force) - 1 or res.info.get("stopped")):
        res = up_to(res, k)
    elif k is None and not res.info.get("stopped"):  # pragma: no cover - fem_problem checks
        raise SceneError(f"load factor {problem.compare_factor} is not a state of the path")
    if res.info.get("stopped") and not partial:
        raise SolverError(res.info["stopped"])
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
