"""Shapes of docs/MODEL.md §7: superquadric nets, plane, sphere, support and contact selection."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from heatsim.errors import ParameterError
from heatsim.geometry.shapes import (
    Superquadric,
    centre_node,
    plane_grid,
    plane_trimesh,
    resolution_for_nodes,
    superquadric_grid,
    superquadric_trimesh,
    support_bottom,
    top_node,
)


@pytest.mark.parametrize("eps", [(0.7, 0.7), (1.0, 1.0), (0.5, 0.5), (1.0, 0.5)])
def test_superquadric_points_lie_on_the_surface(eps):
    s = Superquadric(eps=eps)
    m = superquadric_trimesh(s)
    assert_allclose(s.inside_outside(m.points), 1.0, rtol=1e-10)
    g = superquadric_grid(s)
    assert_allclose(s.inside_outside(g.points), 1.0, rtol=1e-10)


def test_ellipsoid_normal_matches_the_gradient():
    s = Superquadric(a=(3.0, 2.0, 1.0), eps=(1.0, 1.0))
    eta, om = np.array([0.3, -1.0]), np.array([2.0, 0.5])
    x = s.point(eta, om)
    grad = x / np.array(s.a) ** 2
    assert_allclose(
        s.normal(eta, om), grad / np.linalg.norm(grad, axis=1, keepdims=True), rtol=1e-12
    )


def test_radial_projection_lands_on_the_surface():
    s = Superquadric()
    x = np.random.default_rng(3).normal(size=(50, 3))
    assert_allclose(s.inside_outside(s.project_radially(x)), 1.0, rtol=1e-10)


def test_paper_resolutions():
    assert superquadric_grid().n_nodes == 400
    m = superquadric_trimesh()
    assert m.n_nodes == 402
    assert_allclose(m.points[-1], [0, 0, 0.04]) and top_node(m) == 401
    assert_allclose(m.points[-2], [0, 0, -0.04])


@pytest.mark.slow
def test_refined_superquadric_keeps_poles_last_and_reaches_200k_nodes():
    r = resolution_for_nodes(200_000)
    assert r["n_u"] <= 80
    # the checkerboard net: the default's Delaunay flips move no node and cost 2.5 s per
    # rebuild of a 100k-node net (test_default_net_is_delaunay_and_mirror_symmetric covers them)
    m = superquadric_trimesh(**r, split="checkerboard")
    assert m.n_nodes >= 150_000
    assert top_node(m) == m.n_nodes - 1
    assert_allclose(Superquadric().inside_outside(m.points), 1.0, rtol=1e-9)
    g = superquadric_grid(n_u=448, n_v=448)
    assert g.n_nodes == 200_704
    assert (g.degree == 4).all()


def test_support_is_the_bottom_rings():
    m = superquadric_trimesh()
    B = support_bottom(m)
    assert_allclose(B, np.flatnonzero(m.points[:, 2] <= -0.04 + 0.3 * 0.04))
    assert (m.n_nodes - 2) in B
    assert (m.n_nodes - 1) not in B


def test_plane_nets_share_nodes_and_contact():
    g, t = plane_grid(), plane_trimesh()
    assert_allclose(g.points, t.points)
    assert centre_node(g) == centre_node(t)
    assert (t.face_normals()[:, 2] > 0).all()
    assert_allclose(t.face_areas().sum(), 0.01, rtol=1e-12)


def test_checkerboard_plane_is_symmetric_about_the_centre():
    t = plane_trimesh(9, 9, split="checkerboard")
    c = centre_node(t)
    # the 180-degree rotation about the centre maps the edge set onto itself
    P = t.points - t.points[c]
    idx = np.array([t.nearest_node(-p + t.points[c]) for p in P])
    e = np.sort(idx[t.edges], axis=1)
    assert {tuple(r) for r in e.tolist()} == {tuple(r) for r in t.edges.tolist()}


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: Superquadric(a=(1, -1, 1)), "positive"),
        (lambda: Superquadric(eps=(0.0, 1.0)), "exponents"),
        (lambda: superquadric_grid(n_u=7), "even n_u"),
        (lambda: superquadric_trimesh(split="zigzag"), "split"),
        (lambda: plane_grid(1, 5), "n_x, n_y >= 2"),
    ],
)
def test_bad_shape_parameters(call, match):
    with pytest.raises(ParameterError, match=match):
        call()


def test_default_net_is_delaunay_and_mirror_symmetric():
    """split='delaunay' (default): no negative cotangent weight at rest, the checkerboard's
    mirror symmetry x -> -x kept (the short split breaks it), poles last, 144 edges flipped."""
    from scipy.spatial import cKDTree

    m = superquadric_trimesh()
    c = superquadric_trimesh(split="checkerboard")
    assert m.edge_weights().min() > -1e-12
    assert (c.edge_weights() < -1e-10).sum() == 144
    assert len(set(map(tuple, c.edges.tolist())) - set(map(tuple, m.edges.tolist()))) == 144
    assert top_node(m) == m.n_nodes - 1
    for mesh, symmetric in ((m, True), (superquadric_trimesh(split="short"), False)):
        mirror = cKDTree(mesh.points).query(mesh.points * [-1.0, 1.0, 1.0])[1]
        e = {tuple(sorted(x)) for x in mirror[mesh.edges].tolist()}
        assert (e == set(map(tuple, mesh.edges.tolist()))) == symmetric
    m1 = superquadric_trimesh(level=1)
    assert m1.edge_weights().min() > -1e-12
    assert top_node(m1) == m1.n_nodes - 1
