"""Linear elasticity reference: stiffness, solvers, supports, contact patch, loads, results."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from heatsim.errors import ParameterError
from heatsim.geometry.shapes import plane_trimesh, superquadric_trimesh, support_bottom, top_node
from reference_fem import (
    DisplacementLoad,
    ForceLoad,
    Material,
    PointLoad,
    boundary_conditions,
    contact_patch,
    extruded_plate,
    linear_stiffness,
    radial_solid,
    rigid_body_modes,
    solve_linear,
    vector_basis,
)
from reference_fem.errors import PointLoadWarning
from tests.conftest import MAT


@pytest.fixture(scope="module")
def surface():
    return superquadric_trimesh()


@pytest.fixture(scope="module")
def solid(surface):
    return radial_solid(surface, n_layers=2)


@pytest.mark.parametrize("order", [1, 2])
def test_vectorised_stiffness_equals_skfem_linear_elasticity(order):
    basis = vector_basis(radial_solid(superquadric_trimesh(n_u=12, n_v=12), n_layers=2), order)
    K_fast = linear_stiffness(basis, MAT)
    K_skfem = linear_stiffness(basis, MAT, method="skfem")
    scale = abs(K_skfem).max()
    assert abs(K_fast - K_skfem).max() <= 1e-12 * scale
    # rigid-body modes are in the kernel
    assert_allclose(K_fast @ rigid_body_modes(basis), 0.0, rtol=0, atol=1e-10 * scale * 0.05)


@pytest.mark.parametrize(
    ("E", "nu"), [(0.0, 0.3), (-1.0, 0.3), (1.0, 0.5), (1.0, -1.0), (1.0, float("nan"))]
)
def test_bad_material_is_a_parameter_error(E, nu):
    with pytest.raises(ParameterError, match=r"Material\.(E|nu)"):
        Material(E, nu)


def test_default_contact_patch(surface):
    top = top_node(surface)
    patch = contact_patch(surface, top)
    r_c = np.sqrt(surface.control_areas()[top] / np.pi)
    assert_allclose(patch.radius, r_c, rtol=1e-12)
    ring = np.unique(surface.faces[(surface.faces == top).any(axis=1)])
    assert np.isin(ring, patch.nodes).all()
    assert patch.node == top
    assert patch.area > surface.control_areas()[top]
    wide = contact_patch(surface, top, radius=0.02)
    assert wide.nodes.size > patch.nodes.size
    assert wide.area > patch.area


def test_force_load_is_balanced_by_the_supports(surface, solid):
    sup, top = support_bottom(surface), top_node(surface)
    F = np.array([0.02, -0.01, -0.5])
    r = solve_linear(solid, MAT, sup, top, ForceLoad(tuple(F)), n_steps=4)
    basis = vector_basis(solid, 1)
    bc = boundary_conditions(solid, basis, sup, top, ForceLoad(tuple(F)))
    f_total = np.bincount(np.arange(basis.N) % 3, weights=bc.f_ext)
    assert_allclose(f_total, F, rtol=1e-12, atol=1e-15)  # traction F / A over the patch
    assert_allclose(r.support_reaction[-1], -F, rtol=1e-8, atol=1e-10)
    assert_allclose(r.force, np.linspace(0, np.linalg.norm(F), 5), rtol=1e-12)
    assert r.displacement[-1] > 0  # moves along the load
    assert r.surface_displacement.shape == (5, surface.n_nodes, 3)
    assert_allclose(r.surface_displacement[:, sup], 0.0, atol=0)
    assert r.model == "fem_linear"
    assert r.newton_iterations.tolist() == [1, 1, 1, 1]


@pytest.mark.parametrize("components", ["full", "direction"])
def test_displacement_load_reaction(surface, solid, components):
    sup, top = support_bottom(surface), top_node(surface)
    d = -1e-3
    r = solve_linear(solid, MAT, sup, top, DisplacementLoad((0, 0, d), components))
    assert_allclose(r.displacement[-1], -d, rtol=1e-12)
    assert_allclose(r.surface_displacement[-1, top, 2], d, rtol=1e-12)
    assert r.force[-1] > 0
    # action = reaction between patch and supports
    assert_allclose(r.contact_reaction[-1] + r.support_reaction[-1], 0.0, atol=1e-9 * r.force[-1])
    # force and displacement control agree on the secant stiffness within the patch model
    rf = solve_linear(solid, MAT, sup, top, ForceLoad((0, 0, -r.force[-1])))
    assert 0.5 < rf.displacement[-1] / r.displacement[-1] < 2.0


def test_direct_and_amg_agree(surface, solid):
    sup, top = support_bottom(surface), top_node(surface)
    load = ForceLoad((0, 0, -0.1))
    a = solve_linear(solid, MAT, sup, top, load, order=1, solver="direct")
    b = solve_linear(solid, MAT, sup, top, load, order=1, solver="amg")
    assert b.info["solver"] == "amg"
    assert a.info["solver"] == "direct"
    assert_allclose(b.surface_displacement, a.surface_displacement, rtol=0,
                    atol=1e-7 * np.abs(a.surface_displacement).max())


def test_point_load_warns(surface, solid):
    sup, top = support_bottom(surface), top_node(surface)
    with pytest.warns(PointLoadWarning, match="singular"):
        r = solve_linear(solid, MAT, sup, top, PointLoad((0, 0, -0.1)))
    patch = solve_linear(solid, MAT, sup, top, ForceLoad((0, 0, -0.1)))
    assert r.displacement[-1] > patch.displacement[-1]  # the point load is more local


def test_bad_loads():
    with pytest.raises(ParameterError, match="ForceLoad"):
        ForceLoad((0, 0, 0))
    with pytest.raises(ParameterError, match="components"):
        DisplacementLoad((0, 0, 1e-3), components="normal")


def test_plate_clamped_border():
    plane = plane_trimesh(10, 10, size=(0.1, 0.1))
    solid = extruded_plate(plane, thickness=0.005, n_layers=2)
    centre = int(np.argmin(np.linalg.norm(plane.points, axis=1)))
    r1 = solve_linear(solid, MAT, plane.boundary_nodes, centre, ForceLoad((0, 0, -1e-3)), order=1)
    r2 = solve_linear(solid, MAT, plane.boundary_nodes, centre, ForceLoad((0, 0, -1e-3)), order=2)
    assert_allclose(r1.support_reaction[-1], [0, 0, 1e-3], atol=1e-12)
    # P1 locks in bending: stiffer than P2 on the same mesh
    assert 0 < r1.displacement[-1] < r2.displacement[-1]


def test_bad_supports_and_contact_are_named_errors(surface, solid):
    sup, top = support_bottom(surface), top_node(surface)
    load = ForceLoad((0.0, 0.0, -0.05))
    with pytest.raises(ParameterError, match="supports: empty"):
        solve_linear(solid, MAT, [], top, load)
    with pytest.raises(ParameterError, match=rf"contact: node {int(sup[0])} is a support"):
        solve_linear(solid, MAT, sup, int(sup[0]), load)
    with pytest.raises(ParameterError, match=r"supports: node 9999 out of range \[0, 402\)"):
        solve_linear(solid, MAT, np.r_[sup, 9999], top, load)
