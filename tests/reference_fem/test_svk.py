"""St Venant-Kirchhoff: tangent against finite differences, small-load limit, Newton control."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from heatsim.errors import ParameterError, SolverError
from heatsim.geometry.shapes import superquadric_trimesh, support_bottom, top_node
from reference_fem import (
    DisplacementLoad,
    ElasticityAssembler,
    ForceLoad,
    NewtonOptions,
    linear_stiffness,
    radial_solid,
    solve_linear,
    solve_svk,
    svk_energy_density,
    svk_first_pk,
    vector_basis,
)
from reference_fem.svk import limit_load_factor
from tests.conftest import MAT


@pytest.fixture(scope="module")
def surface():
    return superquadric_trimesh()


@pytest.fixture(scope="module")
def solid(surface):
    return radial_solid(surface, n_layers=2)


@pytest.fixture(scope="module")
def coarse():
    return radial_solid(superquadric_trimesh(n_u=10, n_v=10), n_layers=2)


@pytest.mark.parametrize("order", [1, 2])
def test_tangent_against_finite_differences(coarse, order):
    basis = vector_basis(coarse, order)
    asm = ElasticityAssembler(basis, MAT)
    rng = np.random.default_rng(7)
    u = 2e-3 * rng.standard_normal(basis.N)  # |grad u| ~ 0.1: well into the nonlinear range
    du = rng.standard_normal(basis.N)
    K = asm.tangent(asm.kinematics(u))
    h = 1e-7
    fd = (asm.internal_force(asm.kinematics(u + h * du))
          - asm.internal_force(asm.kinematics(u - h * du))) / (2 * h)
    err = np.linalg.norm(fd - K @ du) / np.linalg.norm(K @ du)
    assert err < 1e-6
    assert abs(K - K.T).max() <= 1e-12 * abs(K).max()  # symmetric
    lin = linear_stiffness(basis, MAT)
    assert np.linalg.norm((lin - K) @ du) > 1e-3 * np.linalg.norm(K @ du)  # not the linear one


def test_residual_is_the_energy_gradient(coarse):
    basis = vector_basis(coarse, 1)
    asm = ElasticityAssembler(basis, MAT)
    rng = np.random.default_rng(3)
    u, du = 1e-3 * rng.standard_normal(basis.N), rng.standard_normal(basis.N)
    h = 1e-8
    dW = (asm.energy(asm.kinematics(u + h * du)) - asm.energy(asm.kinematics(u - h * du))) / (2 * h)
    assert_allclose(dW, asm.internal_force(asm.kinematics(u)) @ du, rtol=1e-6)


def test_pointwise_stress_formulas():
    F = np.array([[1.1, 0.05, 0.0], [-0.02, 0.95, 0.03], [0.01, 0.0, 1.02]])
    h = 1e-7
    P_fd = np.zeros((3, 3))
    for i in range(3):
        for j in range(3):
            dF = np.zeros((3, 3))
            dF[i, j] = h
            dW = svk_energy_density(F + dF, MAT) - svk_energy_density(F - dF, MAT)
            P_fd[i, j] = dW / (2 * h)
    assert_allclose(svk_first_pk(F, MAT), P_fd, rtol=1e-6)


@pytest.mark.parametrize("order", [1, 2])
def test_svk_tends_to_linear_at_small_load(order):
    surface = superquadric_trimesh(n_u=10, n_v=10)
    solid = radial_solid(surface, n_layers=2)
    sup, top = support_bottom(surface), top_node(surface)
    ratios = []
    for F in (1e-5, 3e-2):
        load = ForceLoad((0.0, 0.0, -F))
        lin = solve_linear(solid, MAT, sup, top, load, order=order)
        svk = solve_svk(solid, MAT, sup, top, load, order=order, n_steps=1 if F < 1e-3 else 3)
        ratios.append(svk.contact_stiffness / lin.contact_stiffness)
    assert_allclose(ratios[0], 1.0, rtol=1e-4)
    assert abs(ratios[1] - 1.0) > 10 * abs(ratios[0] - 1.0)  # the difference grows with load


def test_force_controlled_load_path(surface, solid):
    sup, top = support_bottom(surface), top_node(surface)
    r = solve_svk(solid, MAT, sup, top, ForceLoad((0, 0, -0.05)), n_steps=5)
    assert r.model == "fem_svk"
    assert r.force.shape == r.displacement.shape == (6,)
    assert r.surface_displacement.shape == (6, surface.n_nodes, 3)
    assert_allclose(r.force, np.linspace(0, 0.05, 6), rtol=1e-12)
    assert np.all(np.diff(r.displacement) > 0)
    assert r.newton_iterations.min() >= 1
    assert r.newton_iterations.max() <= 6
    assert_allclose(r.support_reaction[1:, 2], r.force[1:], rtol=1e-6)
    assert min(r.info["min_detF"]) > 0
    assert max(r.info["relative_residual"]) <= 1e-8
    assert r.step_wall_times.shape == (5,)
    assert r.wall_time > 0


def test_displacement_controlled_load_path(surface, solid):
    sup, top = support_bottom(surface), top_node(surface)
    r = solve_svk(solid, MAT, sup, top, DisplacementLoad((0, 0, -2e-3)), n_steps=4)
    assert_allclose(r.displacement, np.linspace(0, 2e-3, 5), rtol=1e-12)
    assert np.all(np.diff(r.force) > 0)
    assert_allclose(r.contact_reaction[-1] + r.support_reaction[-1], 0.0,
                    atol=1e-7 * r.force[-1])


def test_newton_failure_names_the_load_step(surface, solid):
    sup, top = support_bottom(surface), top_node(surface)
    message = r"load step 1 \(load factor [0-9.e-]+\): relative residual"
    with pytest.raises(SolverError, match=message):
        solve_svk(solid, MAT, sup, top, ForceLoad((0, 0, -0.05)), n_steps=2,
                  options=NewtonOptions(max_iterations=1, max_cutbacks=1))


def test_newton_options_validated():
    with pytest.raises(ParameterError, match="rtol"):
        NewtonOptions(rtol=0.0)
    with pytest.raises(ParameterError, match="solver"):
        NewtonOptions(solver="cholesky")


def test_limit_load_factor_extrapolation():
    s = np.array([0.5, 0.6])
    k = np.sqrt(0.8 - s)  # a fold at s = 0.8
    assert_allclose(limit_load_factor(list(zip(s, k, strict=True))), 0.8, rtol=1e-12)
    assert limit_load_factor([(0.1, 1.0), (0.2, 1.1)]) == np.inf


def test_svk_plate_clamped_border():
    from heatsim.geometry.shapes import plane_trimesh
    from reference_fem import extruded_plate

    plane = plane_trimesh(8, 8, size=(0.1, 0.1))
    solid = extruded_plate(plane, thickness=0.01, n_layers=2)
    centre = int(np.argmin(np.linalg.norm(plane.points, axis=1)))
    load = ForceLoad((0.0, 0.0, -1e-3))
    lin = solve_linear(solid, MAT, plane.boundary_nodes, centre, load)
    svk = solve_svk(solid, MAT, plane.boundary_nodes, centre, load, n_steps=2)
    assert_allclose(svk.displacement[-1], lin.displacement[-1], rtol=0.02)
    assert_allclose(svk.surface_displacement[-1, plane.boundary_nodes], 0.0, atol=0)
