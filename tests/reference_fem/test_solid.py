"""Solid meshes sharing the surface nodes: radial layers, plate extrusion, meshio, quality."""

from __future__ import annotations

import meshio
import numpy as np
import pytest
import skfem
from numpy.testing import assert_allclose, assert_array_equal

from heatsim.errors import MeshError, ParameterError
from heatsim.geometry.shapes import plane_trimesh, sphere_trimesh, superquadric_trimesh
from reference_fem import (
    extruded_plate,
    quality_report,
    radial_solid,
    solid_from_file,
    to_skfem,
    vector_basis,
)
from reference_fem.quality import dihedral_angles, signed_volumes


def enclosed_volume(surface) -> float:
    X, f = surface.points, surface.faces
    return float(np.einsum("ij,ij->", X[f[:, 0]], np.cross(X[f[:, 1]], X[f[:, 2]])) / 6.0)


def boundary_triangles(solid) -> set:
    m = solid.mesh
    return {tuple(sorted(t)) for t in m.facets[:, m.boundary_facets()].T.tolist()}


@pytest.fixture(scope="module")
def superquadric():
    return superquadric_trimesh()


@pytest.mark.parametrize("n_layers", [1, 2, 4])
@pytest.mark.parametrize("grading", [1.0, 1.5])
def test_radial_solid_boundary_is_the_surface(superquadric, n_layers, grading):
    solid = radial_solid(superquadric, n_layers=n_layers, grading=grading)
    n = superquadric.n_nodes
    assert_array_equal(solid.surface_to_fem, np.arange(n))
    assert_allclose(solid.points[:n], superquadric.points, rtol=0, atol=0)
    assert_array_equal(np.sort(solid.mesh.boundary_nodes()), np.arange(n))
    faces = {tuple(sorted(t)) for t in superquadric.faces.tolist()}
    assert boundary_triangles(solid) == faces  # conforming: no hanging facets inside
    vol = signed_volumes(solid.points, solid.tets)
    assert vol.min() > 0
    assert_allclose(vol.sum(), enclosed_volume(superquadric), rtol=1e-12)
    assert solid.n_tets == len(superquadric.faces) * (3 * (n_layers - 1) + 1)


def test_radial_solid_of_sphere_and_quality_improves_with_layers():
    s = sphere_trimesh(level=2, radius=0.05)
    q = [quality_report(radial_solid(s, n_layers=k)) for k in (2, 4)]
    assert q[0]["min_volume"] > 0
    assert q[1]["min_volume"] > 0
    assert q[1]["median_aspect_ratio"] < q[0]["median_aspect_ratio"]
    assert 0 < q[1]["min_dihedral_deg"] < 90


def test_quality_report_of_regular_tet():
    p = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], dtype=float)
    t = np.array([[0, 1, 2, 3]])
    if signed_volumes(p, t)[0] < 0:
        t = t[:, [1, 0, 2, 3]]
    assert_allclose(dihedral_angles(p, t), np.degrees(np.arccos(1 / 3)), rtol=1e-12)

    class Solid:
        points, tets = p, t

    q = quality_report(Solid)
    assert_allclose(q["max_aspect_ratio"], 1.0, rtol=1e-12)
    assert_allclose(q["min_volume"], 8 / 3, rtol=1e-12)


def test_inverted_tet_is_an_error_naming_the_element():
    p = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]], dtype=float)
    t = np.array([[0, 1, 2, 3], [1, 2, 3, 4]])
    to_skfem(p, t)  # both positive
    with pytest.raises(MeshError, match=r"tetrahedron 1 is inverted: vertices \[2, 1, 3, 4\]"):
        to_skfem(p, np.array([[0, 1, 2, 3], [2, 1, 3, 4]]))
    flat = p.copy()
    flat[4] = [1 / 3, 1 / 3, 1 / 3]  # on the plane of nodes 1, 2, 3
    with pytest.raises(MeshError, match="tetrahedron 1 is zero-volume"):
        to_skfem(flat, t)


def test_non_star_shaped_surface_is_an_error(superquadric):
    with pytest.raises(MeshError, match="tetrahedron [0-9]+ is (inverted|zero-volume)"):
        radial_solid(superquadric, centre=(0.07, 0.0, 0.0))  # not star-shaped about it


def test_bad_layer_options():
    s = sphere_trimesh(level=1)
    with pytest.raises(ParameterError, match="n_layers"):
        radial_solid(s, n_layers=0)
    with pytest.raises(ParameterError, match="grading"):
        radial_solid(s, grading=-1.0)
    with pytest.raises(ParameterError, match="two layers|>= 2"):
        extruded_plate(plane_trimesh(4, 4), thickness=0.01, n_layers=1)


def test_extruded_plate():
    plane = plane_trimesh(8, 8, size=(0.1, 0.1))
    solid = extruded_plate(plane, thickness=0.01, n_layers=3)
    q = quality_report(solid)
    assert_allclose(q["total_volume"], 0.1 * 0.1 * 0.01, rtol=1e-12)
    assert_allclose(solid.points[: plane.n_nodes], plane.points, rtol=0, atol=0)
    assert solid.points[:, 2].max() == pytest.approx(0.0)
    assert solid.points[:, 2].min() == pytest.approx(-0.01)
    clamp = solid.support_fem_nodes(plane.boundary_nodes)
    assert clamp.size == plane.boundary_nodes.size * 4  # whole columns through the thickness
    assert len(boundary_triangles(solid)) == 2 * plane.n_faces + 2 * 3 * plane.boundary_nodes.size


def test_solid_from_file_roundtrip(tmp_path):
    m = skfem.MeshTet.init_tensor(*(np.linspace(0, 1, 4),) * 3)
    path = tmp_path / "cube.vtu"
    meshio.write(path, meshio.Mesh(m.p.T, [("tetra", m.t.T[:, [1, 0, 2, 3]])]))  # flipped file
    solid = solid_from_file(path)
    assert solid.n_tets == m.t.shape[1]
    assert_allclose(quality_report(solid)["total_volume"], 1.0, rtol=1e-12)
    assert_array_equal(solid.surface_to_fem, np.sort(m.boundary_nodes()))
    assert_allclose(solid.points[solid.surface_to_fem], solid.surface.points, rtol=0, atol=0)
    assert_allclose(enclosed_volume(solid.surface), 1.0, rtol=1e-12)  # outward orientation


def test_p1_and_p2_on_the_same_mesh(superquadric):
    solid = radial_solid(superquadric, n_layers=2)
    b1, b2 = vector_basis(solid, 1), vector_basis(solid, 2)
    assert b1.N == 3 * solid.mesh.nvertices
    assert b2.N == 3 * (solid.mesh.nvertices + solid.mesh.edges.shape[1])
    assert_allclose(b2.doflocs[:, b2.nodal_dofs[0]], solid.mesh.p, rtol=0, atol=1e-15)
