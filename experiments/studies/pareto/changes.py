"""The changes of the invalidation study: what each one does to the scene, the surface net and
the FEM problem (docs/SPEED_VS_ERROR.md "Where the heat analogy can win").

``study.change``:

- ``"stiffness"``: the material changes everywhere, E -> ``study.change_E`` and
  nu -> ``study.change_nu`` (a change of nu cannot be absorbed by rescaling a linear
  solution: every stiffness, factor and compliance column is invalid). reference_fem has
  isotropic, homogeneous materials only, so a local stiffening or an anisotropy change of
  the FEM body is not available; the surface models see E and nu through the punch stiffness
  K_H = 2 r_c E / (1 - nu^2) (docs/MODEL.md §4 A); calibrated parameters are rescaled
  (:func:`rescaled_calibration`).
- ``"cut"``: elements are removed: the surface faces whose centroid lies within
  ``study.change_cut_radius`` of the surface node nearest ``study.change_cut_point``
  (never a loaded face of the contact patch), and on the radial FEM solid every prism under
  those faces in the outer ``study.change_cut_layers`` layers (a notch; its walls become new
  FEM surface). Nodes left in no face (no tetrahedron) are dropped.
- ``"contact"``: the contact moves to the surface node nearest ``study.change_contact``
  (its own patch of radius ``contact.radius``).
"""

from __future__ import annotations

import numpy as np

from experiments.errors import SceneError

__all__ = ["CHANGES", "post_scene", "rescaled_calibration", "cut_faces", "cut_net",
           "cut_problem"]

#: the values of ``study.change``
CHANGES = ("stiffness", "cut", "contact")


def post_scene(scene):
    """The scene after a ``stiffness`` or ``contact`` change (a plain scene; the cut changes
    the meshes, not the keys: the scene itself)."""
    from experiments.scene.scene import load_scene

    kind = scene["study.change"]
    given = dict(scene.given)
    if kind == "stiffness":
        given.update({"material.E": scene["study.change_E"],
                      "material.nu": scene["study.change_nu"]})
    elif kind == "contact":
        given.update({"contact.kind": "point", "contact.point": scene["study.change_contact"]})
    elif kind != "cut":
        raise SceneError(f"study.change must be one of {CHANGES}, got {kind!r}")
    return load_scene(given, name=f"{scene.name}-after")


def rescaled_calibration(params, before, after):
    """Calibrated surface-model parameters carried to a new material: the fitted moduli and
    stiffnesses scaled with the punch stiffness of the material (``young`` by E'/E; ``K_c``
    and ``spring_stiffness`` by K_H'/K_H = (E'/(1 - nu'^2)) / (E/(1 - nu^2))), the rule a
    user without an FEM reference would apply. ``before`` / ``after`` are scenes."""
    E0, n0 = before["material.E"], before["material.nu"]
    E1, n1 = after["material.E"], after["material.nu"]
    k = (E1 / (1 - n1 ** 2)) / (E0 / (1 - n0 ** 2))
    changes = {"young": params.young * E1 / E0}
    if params.K_c is not None:
        changes["K_c"] = params.K_c * k
    if params.spring_stiffness is not None:
        changes["spring_stiffness"] = params.spring_stiffness * k
    return params.with_values(**changes)


def cut_faces(scene, mesh, patch_faces) -> np.ndarray:
    """Boolean mask (n_faces,) of the surface faces the cut removes; SceneError when it would
    remove a loaded face of the contact patch or nothing."""
    X = np.asarray(mesh.points)
    F = np.asarray(mesh.faces, dtype=np.int64)
    centre = X[mesh.nearest_node(np.asarray(scene["study.change_cut_point"], float))]
    removed = np.linalg.norm(X[F].mean(axis=1) - centre, axis=1) < scene[
        "study.change_cut_radius"]
    key = {tuple(sorted(f)) for f in F[removed].tolist()}
    if any(tuple(sorted(f)) in key for f in np.asarray(patch_faces).tolist()):
        raise SceneError("study.change_cut_point / _radius: the cut would remove a loaded face "
                         "of the contact patch")
    if not removed.any():
        raise SceneError("study.change_cut_radius: the cut removes no face")
    return removed


def cut_net(mesh, supports, contact, removed):
    """(SurfaceMesh without the removed faces, supports, contact, kept (old ids of its nodes))
    : nodes left in no face are dropped, the others keep their order."""
    from heatsim.geometry.surface import SurfaceMesh

    F = np.asarray(mesh.faces, dtype=np.int64)[~removed]
    used = np.zeros(mesh.n_nodes, dtype=bool)
    used[F.ravel()] = True
    new = np.cumsum(used) - 1
    if not used[contact]:
        raise SceneError("study.change_cut_*: the cut removes the contact node")
    sup = np.asarray(supports, dtype=np.int64)
    net = SurfaceMesh(np.asarray(mesh.points)[used], new[F])
    return net, new[sup[used[sup]]], int(new[contact]), np.flatnonzero(used)


def _prism_faces(solid, n_surface: int):
    """(face key per tet or None, outer layer index per tet) of a radial solid: a prism tet
    spans node layers l and l + 1 over one surface face (docs/FEM.md §3)."""
    T = np.asarray(solid.tets, dtype=np.int64)
    centre = len(solid.points) - 1
    lay = T // n_surface
    prism = (T != centre).all(axis=1) & (lay.max(axis=1) - lay.min(axis=1) == 1)
    return T % n_surface, lay.min(axis=1), prism


def _original_index(P, Q, n: int) -> np.ndarray:
    """For each point of Q, the index i < n with P[i] == Q (exactly), else -1."""
    allp = np.concatenate([P[:n], Q])
    _, inv = np.unique(allp, axis=0, return_inverse=True)
    inv = inv.ravel()
    first = np.full(inv.max() + 1, -1, dtype=np.int64)
    first[inv[:n][::-1]] = np.arange(n)[::-1]
    return first[inv[n:]]


def cut_problem(problem, mesh, removed, layers: int):
    """The FEM problem after the cut, and the FEM surface id of every surface-net node (-1
    where the node left the FEM surface): the prisms of the radial solid under the removed
    faces in the outer ``layers`` layers are removed (solid_from_arrays rebuilds the boundary,
    the notch walls included); supports and the patch keep their nodes."""
    from dataclasses import replace

    from reference_fem.loads import as_patch
    from reference_fem.solid import solid_from_arrays

    solid = problem.solid
    if solid.kind != "radial":
        raise SceneError("study.change = 'cut' needs the radial FEM solid (a closed body)")
    n = mesh.n_nodes
    if len(problem.surface.points) != n:
        raise SceneError("study.change = 'cut' needs the FEM surface to be the net itself "
                         "(references.level = 0)")
    Tm, layer, prism = _prism_faces(solid, n)
    F = np.asarray(mesh.faces, dtype=np.int64)
    code = np.sort(F, axis=1) @ np.array([n * n, n, 1])
    cut_codes = code[removed]
    srt = np.sort(Tm, axis=1)  # a prism tet: its face's three nodes, one of them twice
    a, c = srt[:, 0], srt[:, 3]
    b = np.where((srt[:, 1] != a) & (srt[:, 1] != c), srt[:, 1], srt[:, 2])
    tcode = a * n * n + b * n + c
    gone = prism & (layer < layers) & np.isin(tcode, cut_codes)
    P = np.asarray(solid.points)
    new = solid_from_arrays(P, np.asarray(solid.tets)[~gone], kind="radial-cut")
    # surface-net node i sits at P[i]; its FEM surface id on the new boundary
    s2f = np.asarray(new.surface_to_fem)
    ids = np.full(n, -1, dtype=np.int64)
    orig = _original_index(P, np.asarray(new.points)[s2f], n)
    ids[orig[orig >= 0]] = np.flatnonzero(orig >= 0)
    sup = ids[np.asarray(problem.supports)]
    if (sup < 0).any() or (ids[problem.patch.nodes] < 0).any():
        raise SceneError("study.change_cut_*: the cut removes a support or patch node")
    patch = replace(as_patch(new.surface, ids[problem.patch.nodes]),
                    node=int(ids[problem.patch.node]), radius=problem.patch.radius)
    return replace(problem, surface=new.surface, solid=new, supports=np.unique(sup),
                   patch=patch, contact=int(ids[problem.contact])), ids
