"""SurfaceMesh and GridMesh: topology, geometry against closed forms, validation errors."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from heatsim.errors import MeshError
from heatsim.geometry.mesh import GridMesh, SurfaceMesh
from heatsim.geometry.shapes import (
    plane_grid,
    plane_trimesh,
    sphere_trimesh,
    superquadric_grid,
    superquadric_trimesh,
)

TET_P = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float)
TET_F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])


def test_closed_mesh_euler_characteristic_and_orientation():
    m = superquadric_trimesh()
    assert (m.n_nodes, m.n_faces, m.n_edges) == (402, 800, 1200)
    assert m.n_nodes - m.n_edges + m.n_faces == 2
    assert m.is_closed
    assert m.boundary_nodes.size == 0
    assert m.signed_volume() > 0
    assert (m.edge_faces >= 0).all()


def test_face_edges_are_opposite_their_vertex():
    m = superquadric_trimesh(n_u=8, n_v=6)
    e = m.edges[m.face_edges]  # (m, 3, 2)
    for k in range(3):
        assert not (e[:, k, :] == m.faces[:, k : k + 1]).any()


def test_incidence_sums_edge_values_to_both_ends():
    m = plane_trimesh(5, 4)
    f = np.arange(m.n_edges, dtype=float)
    g = m.incidence @ f
    expected = np.bincount(m.edges.ravel(), weights=np.repeat(f, 2), minlength=m.n_nodes)
    assert_allclose(g, expected, rtol=0, atol=0)
    indptr, idx = m.neighbours
    assert_allclose(np.diff(indptr), np.bincount(m.edges.ravel(), minlength=m.n_nodes))


def test_cotan_weights_have_linear_precision_on_a_flat_net():
    # sum_j w_ij (x_j - x_i) = 0 at interior nodes for any linear function (flat mesh)
    m = plane_trimesh(9, 7, size=(0.3, 0.2))
    rng = np.random.default_rng(0)
    P = m.points.copy()
    interior = np.setdiff1d(np.arange(m.n_nodes), m.boundary_nodes)
    P[interior, :2] += rng.uniform(-0.004, 0.004, (interior.size, 2))
    w = m.edge_weights(P)
    d = m.edge_vectors(P)
    # signed sum: +w d at node i, -w d at node j
    i, j = m.edges.T
    lap = np.zeros((m.n_nodes, 3))
    np.add.at(lap, i, w[:, None] * d)
    np.add.at(lap, j, -w[:, None] * d)
    assert_allclose(lap[interior], 0.0, atol=1e-15)


def test_equilateral_weights_and_areas():
    h = np.sqrt(3) / 2
    P = np.array([[0, 0, 0], [1, 0, 0], [0.5, h, 0], [1.5, h, 0]])
    m = SurfaceMesh(P, [[0, 1, 2], [1, 3, 2]])
    w = m.edge_weights()
    shared = np.flatnonzero((m.edges == [1, 2]).all(1))[0]
    assert_allclose(w[shared], 1 / np.sqrt(3), rtol=1e-14)
    assert_allclose(np.delete(w, shared), 0.5 / np.sqrt(3), rtol=1e-14)
    assert_allclose(m.control_areas().sum(), 2 * h / 2, rtol=1e-14)
    assert_allclose(
        m.control_areas()[0], h / 2 / 3, rtol=1e-14
    )  # acute: Voronoi = barycentric here


def test_mixed_area_rule_for_an_obtuse_triangle():
    m = SurfaceMesh([[0, 0, 0], [4, 0, 0], [2, 0.5, 0]], [[0, 1, 2]])
    assert_allclose(m.control_areas(), [0.25, 0.25, 0.5], rtol=1e-14)  # area 1, obtuse at node 2
    assert m.edge_weights()[np.flatnonzero((m.edges == [0, 1]).all(1))[0]] < 0


@pytest.mark.parametrize("mesh", [superquadric_trimesh(), sphere_trimesh(2), plane_trimesh(6, 5)])
def test_control_areas_partition_the_surface(mesh):
    assert_allclose(mesh.control_areas().sum(), mesh.face_areas().sum(), rtol=1e-12)
    assert (mesh.control_areas() > 0).all()


def test_sphere_normals_and_area_converge():
    errs = []
    for level in (1, 2, 3, 4):
        s = sphere_trimesh(level)
        n = s.vertex_normals()
        assert_allclose(np.einsum("ij,ij->i", n, s.points), 1.0, atol=0.02)
        errs.append(abs(s.face_areas().sum() - 4 * np.pi))
    rate = np.log2(errs[-2] / errs[-1])
    assert 1.8 < rate < 2.2  # area error O(h^2)


def test_refined_keeps_old_nodes_and_orientation():
    s = sphere_trimesh(1)
    r = s.refined()
    assert r.n_nodes == 4 * s.n_nodes - 6
    assert_allclose(r.points[: s.n_nodes], s.points)
    assert_allclose(r.face_areas().sum(), s.face_areas().sum(), rtol=1e-12)  # flat split keeps area
    assert r.signed_volume() > 0


def test_delaunay_flips_remove_negative_weights():
    m = superquadric_trimesh(n_u=12, n_v=10)
    assert (m.edge_weights() < 0).any()
    d = m.delaunay_flipped()
    assert (d.edge_weights() >= -1e-12).all()
    assert d.n_edges == m.n_edges
    assert d.is_closed
    assert d.signed_volume() > 0
    assert_allclose(d.points, m.points)


def test_grid_pole_wrap_neighbours():
    g = superquadric_grid()
    n_u, n_v = g.shape
    assert (g.degree == 4).all()
    assert g.is_closed
    assert g.v_minus[3] == 13  # ring 0: node i -> (i + 10) mod 20 on the same ring
    assert g.v_plus[(n_v - 1) * n_u + 15] == (n_v - 1) * n_u + 5
    assert g.u_minus[0] == 19
    assert g.u_plus[19] == 0
    assert g.u_plus[g.u_minus[57]] == 57


def test_open_grid_border_and_areas():
    g = plane_grid(11, 6, size=(1.0, 0.5))
    assert g.boundary_nodes.size == 2 * 11 + 2 * 4
    assert_allclose(g.control_areas().sum(), 0.5, rtol=1e-12)
    um, up, vm, vp = g.spacings()
    assert np.isnan(um[0])
    assert np.isnan(vm[0])
    assert_allclose(up[0], 0.1, rtol=1e-12)
    assert_allclose(vp[0], 0.1, rtol=1e-12)
    t = g.triangulated()
    assert_allclose(t.face_areas().sum(), 0.5, rtol=1e-12)


@pytest.mark.parametrize(
    ("points", "faces", "match"),
    [
        (np.r_[TET_P[:3], [[np.nan, 0, 1]]], TET_F, "node 3 has a non-finite"),
        (TET_P, np.r_[TET_F[:3], [[1, 2, 4]]], "face 3 has a node index out of range"),
        (TET_P, np.r_[TET_F[:3], [[1, 2, 2]]], "face 3 repeats a node"),
        (TET_P, np.r_[TET_F, [[2, 3, 1]]], "duplicated"),
        (np.r_[TET_P, [[5, 5, 5]]], TET_F, "node 4 belongs to no face"),
        (np.r_[TET_P, [[1, 0, 1e-13]]], np.r_[TET_F, [[4, 2, 3]]], "coincident"),
        (TET_P, np.r_[TET_F[:3], [[1, 3, 2]]], "inconsistent orientation"),
        ([[0, 0, 0], [1, 0, 0], [0.5, 1e-3, 0]], [[0, 1, 2]], "sliver"),
        (
            [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1]],
            [[0, 1, 2], [1, 0, 3], [0, 1, 4]],
            "non-manifold",
        ),
    ],
)
def test_invalid_meshes_are_named(points, faces, match):
    with pytest.raises(MeshError, match=match):
        SurfaceMesh(points, faces)


def test_mesh_is_immutable_and_does_not_freeze_the_callers_arrays():
    P = TET_P.copy()
    m = SurfaceMesh(P, TET_F)
    P[0, 0] = 1.0  # the caller's array stays writable and the mesh kept its own copy
    assert m.points[0, 0] == 0.0
    with pytest.raises(ValueError, match="read-only"):
        m.points[0, 0] = 2.0


def test_grid_shape_errors():
    with pytest.raises(MeshError, match="needs 12 points"):
        GridMesh(np.zeros((10, 3)), (3, 4))
    with pytest.raises(MeshError, match="pole_wrap"):
        GridMesh(np.random.default_rng(1).random((15, 3)), (5, 3), periodic_u=True, pole_wrap=True)
