"""Turn a resolved Scene into heatsim and reference_fem objects (mesh, model, protocol, solid).

This is the one place that knows both the scene keys (docs/SCENES.md) and the library APIs
(docs/CONTRACT.md); every function takes the Scene and returns library objects.

Length: the one translation of scene keys into library objects (mesh, supports, contact,
parameters, protocol, solid, and the preflight that builds them cheaply); splitting it would
spread the knowledge of the keys over several modules.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from experiments.calibration.records import calibrated_parameters, load_calibration
from experiments.errors import SceneError
from experiments.inputs import check_surface_size
from experiments.run.context import current
from experiments.scene.scene import Scene
from experiments.scene.schema import AUTO

__all__ = [
    "resolution",
    "surface_file",
    "build_mesh",
    "build_supports",
    "build_contact",
    "conductivity_field",
    "build_parameters",
    "check_calibration_closure",
    "build_options",
    "build_protocol",
    "build_model",
    "fem_surface",
    "mesher",
    "check_mesher",
    "tetgen_options",
    "build_solid",
    "load_direction",
    "preflight",
]


def _auto(v):
    return None if v == AUTO else v


def resolution(scene: Scene) -> tuple[int, int]:
    """(n_u, n_v) after ``geometry.level`` doublings."""
    lv = scene["geometry.level"]
    return scene["geometry.n_u"] * 2**lv, scene["geometry.n_v"] * 2**lv


def _superquadric(scene: Scene):
    from heatsim.geometry.shapes import Superquadric

    return Superquadric(a=tuple(scene["geometry.a"]), eps=tuple(scene["geometry.eps"]))


def surface_file(scene: Scene) -> Path:
    """``geometry.file`` resolved against the scene file's folder (the working directory for a
    scene given as a table); SceneError naming the key when it is empty or not a file."""
    given = scene["geometry.file"]
    where = f"{scene.source}: " if scene.source else ""
    if not given:
        raise SceneError(f"{where}geometry.file must name a surface file (STL, OBJ, PLY, VTK, "
                         "VTU) with geometry.shape = 'file', got ''")
    base = Path(scene.source).resolve().parent if scene.source else Path.cwd()
    path = (base / given).resolve()
    if not path.is_file():
        raise SceneError(f"{where}geometry.file = {given!r}: no such file {path}")
    return check_surface_size(path, f"{where}geometry.file")


def _file_mesh(scene: Scene):
    """The closed surface of ``geometry.file`` (heatsim.geometry.files.read_surface)."""
    from heatsim.geometry.files import read_surface

    if scene["geometry.mesh"] != "triangle":
        raise SceneError(f"{scene.source or scene.name}: geometry.mesh must be 'triangle' for "
                         "geometry.shape = 'file', got 'grid'")
    remesh = scene["geometry.remesh"]
    return read_surface(surface_file(scene), scale=scene["geometry.scale"],
                        repair=tuple(scene["geometry.repair"]),
                        merge_tol=scene["geometry.merge_tolerance"], closed=True,
                        remesh=remesh if remesh > 0 else None)


def build_mesh(scene: Scene):
    """The HCA surface net: GridMesh (Eq. 9/10) or SurfaceMesh (Eq. 11/12), docs/MODEL.md §7."""
    from heatsim.geometry import shapes

    shape, kind = scene["geometry.shape"], scene["geometry.mesh"]
    n_u, n_v = resolution(scene)
    split = scene["geometry.split"]
    if shape == "file":
        return _file_mesh(scene)
    if shape == "superquadric":
        sq = _superquadric(scene)
        if kind == "grid":
            return shapes.superquadric_grid(sq, n_u=n_u, n_v=n_v)
        if split == "diagonal":
            raise SceneError("geometry.split = 'diagonal' is for planes; use 'delaunay', "
                             "'checkerboard' or 'short' on a superquadric")
        return shapes.superquadric_trimesh(sq, n_u=n_u, n_v=n_v, split=split)
    if shape == "plane":
        size = tuple(scene["geometry.size"])
        if kind == "grid":
            return shapes.plane_grid(n_x=n_u, n_y=n_v, size=size)
        if split == "short":
            split = "checkerboard"
        return shapes.plane_trimesh(n_x=n_u, n_y=n_v, size=size, split=split)
    return shapes.sphere_trimesh(level=max(scene["geometry.level"], 1),
                                 radius=scene["geometry.radius"])


def build_supports(scene: Scene, mesh) -> np.ndarray:
    """Support set B (Dirichlet and pinned): bottom rings, open border, or given nodes."""
    from heatsim.geometry.shapes import support_bottom

    kind = scene["supports.kind"]
    if kind == "bottom":
        nodes = support_bottom(mesh, scene["supports.fraction"])
    elif kind == "border":
        nodes = np.asarray(mesh.boundary_nodes)
    elif kind == "box":
        lo, hi = np.asarray(scene["supports.box.lo"]), np.asarray(scene["supports.box.hi"])
        if not (lo <= hi).all():
            k = int(np.flatnonzero(lo > hi)[0])
            raise SceneError(f"supports.box.lo must be <= supports.box.hi in every component; "
                             f"component {k}: lo = {lo[k]:g} > hi = {hi[k]:g} (m)")
        X = np.asarray(mesh.points)
        nodes = np.flatnonzero(np.all((X >= lo) & (X <= hi), axis=1))
        if nodes.size == 0:
            raise SceneError(f"supports.box holds no node: lo = {lo.tolist()}, hi = "
                             f"{hi.tolist()} (m); the body spans {X.min(axis=0).tolist()} to "
                             f"{X.max(axis=0).tolist()}")
    else:
        nodes = np.asarray(scene["supports.nodes"], dtype=np.int64)
        if nodes.max() >= mesh.n_nodes:
            raise SceneError(f"supports.nodes must be in [0, {mesh.n_nodes}), got node "
                             f"{int(nodes.max())}")
    return np.unique(np.asarray(nodes, dtype=np.int64))


def build_contact(scene: Scene, mesh) -> int:
    """Contact node c: top pole, plane centre, a given node, or the node nearest a point."""
    from heatsim.geometry.shapes import centre_node, top_node

    kind = scene["contact.kind"]
    if kind == "top":
        return int(top_node(mesh))
    if kind == "centre":
        return int(centre_node(mesh))
    if kind == "node":
        c = scene["contact.node"]
        if c >= mesh.n_nodes:
            raise SceneError(f"contact.node must be in [0, {mesh.n_nodes}), got {c}")
        return int(c)
    return int(mesh.nearest_node(np.asarray(scene["contact.point"])))


def conductivity_field(scene: Scene, mesh):
    """k: the scalar base value, or ``(n,)`` with the conductivity_map regions applied."""
    k0 = scene["model.conductivity"]
    regions = scene["model.conductivity_map"]
    if not regions:
        return k0
    X = np.asarray(mesh.points)
    k = np.full(len(X), k0)
    for reg in regions:
        if reg["shape"] == "box":
            inside = np.all((X >= reg["lo"]) & (X <= reg["hi"]), axis=1)
        else:
            inside = np.linalg.norm(X - np.asarray(reg["centre"]), axis=1) <= reg["radius"]
        k[inside] = k0 * reg["factor"]
    return k


def build_parameters(scene: Scene, mesh, calibration: dict | None = None):
    """heatsim.ModelParameters (SI) from the scene's material and model keys.

    With ``model.calibration`` set, the record ``calibration`` (default: read by name from the
    current run context's calibration folder, experiments.run.context) is applied; its
    closure must be model.closure.
    """
    from heatsim.model.parameters import ModelParameters

    lumped = scene["model.mass"] == "lumped"
    params = ModelParameters(
        mass=1.0 if lumped else scene["model.mass"],
        areal_density=scene["material.density"] * scene["model.thickness"] if lumped else None,
        damping=scene["model.damping"],
        conductivity=conductivity_field(scene, mesh),
        capacity=scene["model.capacity"],
        T0=scene["model.T0"],
        young=scene["material.E"],
        poisson=scene["material.nu"],
        K_c=_auto(scene["model.tether_stiffness"]),
        contact_radius=_auto(scene["contact.radius"]),
        thickness=scene["model.thickness"],
        spring_stiffness=_auto(scene["model.spring_stiffness"]),
        T_sat=_auto(scene["model.saturation_T"]),
        f_max=_auto(scene["model.saturation_f"]),
    )
    name = scene["model.calibration"]
    if name:
        record = calibration if calibration is not None else load_calibration(
            name, current().calibration_dir)
        check_calibration_closure(scene, record["closure"])
        params = calibrated_parameters(params, record)
    return params


def check_calibration_closure(scene: Scene, closure: str) -> None:
    """model.calibration must name a record fitted for model.closure."""
    if closure != scene["model.closure"]:
        raise SceneError(f"model.calibration = {scene['model.calibration']!r} was fitted for "
                         f"closure {closure!r}; model.closure is {scene['model.closure']!r}")


def build_options(scene: Scene):
    """heatsim.ModelOptions from the scene's model switches (docs/MODEL.md §4 switches)."""
    from heatsim.model.parameters import ModelOptions

    heat_options = {}
    if scene["geometry.mesh"] == "triangle":
        heat_options["weights"] = scene["model.weights"]
    if scene["model.relaxation_sweeps"] != AUTO:
        heat_options["sweeps"] = scene["model.relaxation_sweeps"]
    return ModelOptions(
        closure=scene["model.closure"],
        saturation=scene["model.saturation"],
        heat=_auto(scene["model.heat"]),
        anisotropy=scene["model.anisotropy"],
        source=scene["model.source"],
        sign=scene["model.sign"],
        edge_weighting=scene["model.edge_weighting"],
        integrator=scene["model.integrator"],
        geometry=scene["model.geometry"],
        target_direction=scene["model.target_direction"],
        energy_map=scene["model.energy_map"],
        dt=_auto(scene["model.dt"]),
        safety=scene["model.safety"],
        heat_options=heat_options,
    )


def load_direction(scene: Scene) -> np.ndarray:
    """Unit load direction: -z compressive, +z tensile (docs/MODEL.md §7)."""
    return np.array([0.0, 0.0, -1.0 if scene["load.direction"] == "compressive" else 1.0])


def build_protocol(scene: Scene):
    """ForceRamp, StepHold or DisplacementControl from the scene's load keys."""
    from heatsim.model import protocols as loads

    d = load_direction(scene)
    rate, peak, hold = scene["load.rate"], scene["load.peak"], scene["load.hold"]
    if scene["load.protocol"] == "step":
        return loads.StepHold(force=peak, hold=max(hold, 1e-12), direction=d)
    cls = loads.ForceRamp if scene["load.control"] == "force" else loads.DisplacementControl
    return cls(rate=rate, peak=peak, hold=hold, unload=scene["load.unload"], direction=d)


def build_model(scene: Scene, mesh=None):
    """(model, mesh, supports, contact) for the scene."""
    from heatsim.model import HeatAnalogyModel

    mesh = build_mesh(scene) if mesh is None else mesh
    supports = build_supports(scene, mesh)
    contact = build_contact(scene, mesh)
    model = HeatAnalogyModel(mesh, supports, contact, build_parameters(scene, mesh),
                             build_options(scene))
    return model, mesh, supports, contact


def fem_surface(scene: Scene, mesh):
    """The triangle net the FEM solid is built on (its first nodes are the HCA nodes for
    triangle nets); grid nets use the triangle net of the same shape and resolution."""
    from heatsim.geometry import shapes
    from heatsim.geometry.mesh import SurfaceMesh

    if isinstance(mesh, SurfaceMesh):
        surf = mesh
    elif scene["geometry.shape"] == "superquadric" and scene["geometry.split"] != "diagonal":
        n_u, n_v = resolution(scene)
        surf = shapes.superquadric_trimesh(_superquadric(scene), n_u=n_u, n_v=n_v,
                                           split=scene["geometry.split"])
    elif scene["geometry.shape"] == "superquadric":
        n_u, n_v = resolution(scene)
        surf = shapes.superquadric_trimesh(_superquadric(scene), n_u=n_u, n_v=n_v)
    else:
        n_u, n_v = resolution(scene)
        surf = shapes.plane_trimesh(n_x=n_u, n_y=n_v, size=tuple(scene["geometry.size"]))
    proj = _superquadric(scene).project_radially if scene["geometry.shape"] == "superquadric" \
        else None
    for _ in range(scene["references.level"]):
        surf = surf.refined(project=proj)
    return surf


def mesher(scene: Scene) -> str:
    """The solid filler of the scene: 'plate' (planes), else ``references.mesher`` with
    'auto' = 'tetgen' for file bodies and 'radial' for the built-in shapes (docs/FEM.md §3)."""
    if scene["geometry.shape"] == "plane":
        return "plate"
    m = scene["references.mesher"]
    if m == "auto":
        return "tetgen" if scene["geometry.shape"] == "file" else "radial"
    return m


def check_mesher(scene: Scene, surf) -> None:
    """SceneError when the radial filler is asked for a surface that is not star-shaped about
    its volume centroid (the radial layers would invert), naming the faces and the fix."""
    from heatsim.geometry.repair import star_violations

    if mesher(scene) != "radial" or not scene["references.models"]:
        return
    c, bad = star_violations(surf)
    if bad.size:
        raise SceneError(
            f"{scene.source or scene.name}: references.mesher = 'radial' needs a body that is "
            f"star-shaped about its centroid ({', '.join(f'{x:.4g}' for x in c)}) m; "
            f"{bad.size} face(s) turn away from it, the first face {int(bad[0])}; use "
            "references.mesher = 'tetgen'")


def tetgen_options(scene: Scene, surf) -> dict:
    """TetGen options of the scene: ``max_volume`` of a regular tetrahedron with edge
    ``references.tet_size`` x the mean surface edge length, ``min_ratio``, ``min_dihedral``."""
    edge = scene["references.tet_size"] * surf.mean_edge_length()
    dih = scene["references.min_dihedral"]
    return {"max_volume": edge**3 / (6.0 * np.sqrt(2.0)),
            "min_ratio": scene["references.min_ratio"],
            "min_dihedral": dih if dih > 0 else None}


def build_solid(scene: Scene, surf):
    """Conforming tetrahedral solid: an extruded plate (planes), radial layers (star-shaped
    bodies) or TetGen (any closed surface), by :func:`mesher`."""
    from reference_fem.meshing import build_solid as fill
    from reference_fem.solid import extruded_plate

    kind = mesher(scene)
    if kind == "plate":
        return extruded_plate(surf, scene["references.plate_thickness"],
                              n_layers=max(2, scene["references.n_layers"]))
    if kind == "tetgen":
        return fill(surf, "tetgen", **tetgen_options(scene, surf))
    check_mesher(scene, surf)
    return fill(surf, "radial", n_layers=scene["references.n_layers"],
                grading=scene["references.grading"])


#: ModelParameters fields -> the scene key that sets each (messages name the scene key)
_PARAMETER_KEYS = {"young": "material.E", "poisson": "material.nu", "mass": "model.mass",
                   "damping": "model.damping", "conductivity": "model.conductivity",
                   "capacity": "model.capacity", "T0": "model.T0",
                   "K_c": "model.tether_stiffness", "contact_radius": "contact.radius",
                   "thickness": "model.thickness", "spring_stiffness": "model.spring_stiffness",
                   "T_sat": "model.saturation_T", "f_max": "model.saturation_f"}


def _scene_names(message: str) -> str:
    """A heatsim message ``young: ...`` as ``material.E (ModelParameters.young): ...``."""
    head, sep, rest = message.partition(":")
    key = _PARAMETER_KEYS.get(head.split("[")[0])
    return f"{key} (ModelParameters.{head}){sep}{rest}" if key and sep else message


def preflight(scene: Scene, pending: dict | None = None) -> None:
    """Build the mesh, supports, contact, parameters and protocol (cheap), so that scene
    errors only found against the mesh (contact in B, node ids) are bad input, not runs.

    ``pending`` : {calibration record name: closure} of records that a study run before this
    scene will write; a scene naming one is checked against its closure instead of the file.
    The run's memory is estimated first (experiments.run.budget): a mesh beyond the machine
    is refused before it is built.
    """
    from experiments.run.budget import check_memory
    from heatsim.errors import HeatsimError
    from heatsim.geometry.surface import SurfaceMesh

    check_memory(scene)
    name = scene["model.calibration"]
    record = None
    if name and name in (pending or {}):
        check_calibration_closure(scene, pending[name])
        record = {"closure": pending[name], "parameters": {}}
    try:
        mesh = build_mesh(scene)
        supports = build_supports(scene, mesh)
        contact = build_contact(scene, mesh)
        build_parameters(scene, mesh, record)
        build_options(scene)
        build_protocol(scene)
        if isinstance(mesh, SurfaceMesh) and mesh.is_closed:
            check_mesher(scene, mesh)
    except SceneError:
        raise
    except HeatsimError as exc:
        raise SceneError(f"{scene.source or scene.name}: {_scene_names(str(exc))}") from exc
    if contact in set(supports.tolist()):
        raise SceneError(f"{scene.source or scene.name}: contact node {contact} is a support "
                         "node (docs/MODEL.md §6); change contact.* or supports.*")
