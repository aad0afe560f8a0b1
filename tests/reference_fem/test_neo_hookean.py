"""Neo-Hookean and the pluggable laws: pointwise derivatives, assembled tangent against finite
differences, affine patch with reactions, hydrostatic and uniaxial closed forms, small-load
limit, and a third law registered without touching the solver (docs/FEM.md §2, §4)."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from heatsim.geometry.shapes import sphere_trimesh, superquadric_trimesh, support_bottom, top_node
from reference_fem import (
    LAWS,
    ElasticityAssembler,
    ForceLoad,
    NeoHookean,
    SaintVenantKirchhoff,
    get_law,
    neo_hookean_hydrostatic_stretch,
    neo_hookean_uniaxial_lateral_stretch,
    neo_hookean_uniaxial_stress,
    newton_path,
    radial_solid,
    register_law,
    solve_linear,
    solve_neo_hookean,
    solve_nonlinear,
    solve_svk,
    vector_basis,
)
from reference_fem.loads import node_set_dofs
from tests.conftest import MAT
from tests.reference_fem.test_patch import (
    TIGHT,
    affine_values,
    bar,
    bcs,
    boundary_load,
    dead_pressure,
    dilation,
    three_two_one,
)

F0 = np.eye(3) + np.array([[0.2, -0.1, 0.05], [0.04, -0.25, 0.1], [-0.1, 0.06, 0.15]])
F1 = np.array([[1.1, 0.05, 0.0], [-0.02, 0.95, 0.03], [0.01, 0.0, 1.02]])


@pytest.mark.parametrize("name", ["linear", "svk", "neo_hookean"])
def test_pointwise_stress_and_moduli_are_derivatives(name):
    law = get_law(name, MAT)
    h = 1e-6
    P_fd = np.zeros((3, 3))
    C_fd = np.zeros((3, 3, 3, 3))
    for k in range(3):
        for L in range(3):
            d = np.zeros((3, 3))
            d[k, L] = h
            P_fd[k, L] = (law.energy_density(F1 + d) - law.energy_density(F1 - d)) / (2 * h)
            C_fd[:, :, k, L] = (law.first_pk(F1 + d) - law.first_pk(F1 - d)) / (2 * h)
    P, C = law.first_pk(F1), law.moduli(F1)
    assert np.abs(P - P_fd).max() < 1e-7 * np.abs(P).max()
    assert np.abs(C - C_fd).max() < 1e-7 * np.abs(C).max()
    assert_allclose(law.first_pk(np.eye(3)), 0.0, atol=1e-12 * MAT.E)  # stress-free at rest
    # all laws share the linear moduli at F = I
    assert_allclose(C_fd * 0 + law.moduli(np.eye(3)), get_law("linear", MAT).moduli(np.eye(3)),
                    rtol=1e-12, atol=1e-12 * MAT.E)


def test_neo_hookean_closed_stress():
    lam, mu = MAT.lame
    J = np.linalg.det(F1)
    FiT = np.linalg.inv(F1).T
    assert_allclose(NeoHookean(MAT).first_pk(F1), mu * (F1 - FiT) + lam * np.log(J) * FiT,
                    rtol=1e-12, atol=1e-12 * MAT.E)
    W = mu / 2 * (np.sum(F1 * F1) - 3) - mu * np.log(J) + lam / 2 * np.log(J) ** 2
    assert_allclose(NeoHookean(MAT).energy_density(F1), W, rtol=1e-12)


@pytest.fixture(scope="module")
def coarse():
    return radial_solid(superquadric_trimesh(n_u=10, n_v=10), n_layers=2)


@pytest.mark.parametrize("order", [1, 2])
def test_neo_hookean_tangent_against_finite_differences(coarse, order):
    basis = vector_basis(coarse, order)
    asm = ElasticityAssembler(basis, MAT, law="neo_hookean")
    rng = np.random.default_rng(7)
    # a large affine field (|grad u| ~ 0.25) plus noise, det F > 0 everywhere
    u = affine_values(basis, np.arange(basis.N), F0) + 1e-5 * rng.standard_normal(basis.N)
    du = rng.standard_normal(basis.N)
    kin = asm.kinematics(u)
    assert kin.detF.min() > 0
    K = asm.tangent(kin)
    h = 1e-7
    fd = (asm.internal_force(asm.kinematics(u + h * du))
          - asm.internal_force(asm.kinematics(u - h * du))) / (2 * h)
    assert np.linalg.norm(fd - K @ du) / np.linalg.norm(K @ du) < 1e-6
    assert abs(K - K.T).max() <= 1e-12 * abs(K).max()
    # the structured terms and the full-moduli contraction give the same matrix
    assert abs(K - asm.tangent(kin, method="moduli")).max() <= 1e-12 * abs(K).max()
    dW = (asm.energy(asm.kinematics(u + h * du)) - asm.energy(asm.kinematics(u - h * du))) / (2 * h)
    assert_allclose(dW, asm.internal_force(kin) @ du, rtol=1e-6)
    svk = ElasticityAssembler(basis, MAT, law="svk")
    assert np.linalg.norm((svk.tangent(svk.kinematics(u)) - K) @ du) > 1e-3 * np.linalg.norm(K @ du)


@pytest.fixture(scope="module")
def ball():
    return radial_solid(sphere_trimesh(level=1, radius=0.05), n_layers=3)




@pytest.mark.parametrize("order", [1, 2])
def test_neo_hookean_affine_patch(ball, order):
    basis = vector_basis(ball, order)
    dofs = node_set_dofs(basis, ball.surface_to_fem).ravel()
    values = affine_values(basis, dofs, F0)
    exact = affine_values(basis, np.arange(basis.N), F0)
    asm = ElasticityAssembler(basis, MAT, law="neo_hookean")
    path = newton_path(asm, bcs(dofs, values, np.zeros(basis.N), basis.N), [0.5, 1.0], basis, TIGHT)
    u, f_int = path["u"][-1], path["f_int"][-1]
    interior = np.setdiff1d(np.arange(basis.N), dofs)
    assert_allclose(u[interior], exact[interior], rtol=0, atol=1e-10 * np.abs(exact).max())
    g = boundary_load(basis, NeoHookean(MAT).first_pk(F0))
    assert_allclose(f_int[dofs], g[dofs], rtol=0, atol=1e-8 * np.abs(g).max())


@pytest.fixture(scope="module")
def cushion():
    return radial_solid(superquadric_trimesh(n_u=12, n_v=12), n_layers=2)


@pytest.mark.parametrize("fraction", [0.5, -0.2])
def test_neo_hookean_hydrostatic_dead_pressure(cushion, fraction):
    basis = vector_basis(cushion, 1)
    p = fraction * MAT.bulk_modulus
    alpha = neo_hookean_hydrostatic_stretch(p, MAT)
    lam, mu = MAT.lame
    assert_allclose(mu * (alpha**2 - 1) + 3 * lam * np.log(alpha), -p * alpha,
                    atol=1e-12 * MAT.E)
    dofs = three_two_one(basis, cushion)
    f = dead_pressure(basis, p)
    asm = ElasticityAssembler(basis, MAT, law="neo_hookean")
    path = newton_path(asm, bcs(dofs, np.zeros(dofs.size), f, basis.N),
                       np.linspace(0.25, 1.0, 4), basis, TIGHT)
    exact = (alpha - 1.0) * dilation(basis, cushion)
    assert_allclose(path["u"][-1], exact, rtol=0, atol=1e-8 * np.abs(exact).max())


def test_neo_hookean_has_no_compression_limit(cushion):
    """A dead pressure of 0.8 K (beyond SVK's K / sqrt 3) compresses NH to a finite stretch."""
    alpha = neo_hookean_hydrostatic_stretch(0.8 * MAT.bulk_modulus, MAT)
    assert 0.5 < alpha < 0.9
    assert neo_hookean_hydrostatic_stretch(50 * MAT.bulk_modulus, MAT) > 0


@pytest.mark.parametrize("stretch", [0.6, 1.3])
@pytest.mark.parametrize("order", [1, 2])
def test_uniaxial_neo_hookean_bar_free_lateral_faces(stretch, order):
    solid, (L, W, H) = bar()
    basis = vector_basis(solid, order)
    X = solid.points
    left = np.flatnonzero(X[:, 0] < 1e-12)
    right = np.flatnonzero(X[:, 0] > L - 1e-12)
    origin = np.flatnonzero(np.linalg.norm(X, axis=1) < 1e-12)
    zaxis = np.flatnonzero((X[:, 0] < 1e-12) & (X[:, 1] < 1e-12) & (X[:, 2] > H - 1e-12))
    dl, dr = node_set_dofs(basis, left)[0], node_set_dofs(basis, right)[0]
    nd = basis.nodal_dofs
    dofs = np.concatenate([dl, dr, nd[1:, origin].ravel(), nd[1, zaxis]])
    values = np.concatenate([np.zeros(dl.size), np.full(dr.size, (stretch - 1) * L), np.zeros(3)])
    asm = ElasticityAssembler(basis, MAT, law="neo_hookean")
    path = newton_path(asm, bcs(dofs, values, np.zeros(basis.N), basis.N),
                       np.linspace(0.25, 1.0, 4), basis, TIGHT)
    lam2 = neo_hookean_uniaxial_lateral_stretch(stretch, MAT)
    lam, mu = MAT.lame
    assert_allclose(mu * (lam2**2 - 1) + lam * np.log(stretch * lam2**2), 0.0, atol=1e-12 * mu)
    exact = affine_values(basis, np.arange(basis.N), np.diag([stretch, lam2, lam2]))
    assert_allclose(path["u"][-1], exact, rtol=0, atol=1e-9 * L)
    reaction = path["f_int"][-1][dr].sum()
    assert_allclose(reaction, neo_hookean_uniaxial_stress(stretch, MAT) * W * H, rtol=1e-9)


def test_uniaxial_closed_form_is_the_pointwise_law():
    for l1 in (0.3, 0.6, 1.0, 1.5):
        l2 = neo_hookean_uniaxial_lateral_stretch(l1, MAT)
        P = NeoHookean(MAT).first_pk(np.diag([l1, l2, l2]))
        assert_allclose(P[1, 1], 0.0, atol=1e-9 * MAT.E)
        assert_allclose(P[0, 0], neo_hookean_uniaxial_stress(l1, MAT), rtol=1e-10, atol=1e-12)
    # monotone in compression: no limit point (unlike SVK's peak at 1/sqrt 3)
    s = np.linspace(0.1, 1.0, 50)
    assert np.all(np.diff(neo_hookean_uniaxial_stress(s, MAT)) > 0)


@pytest.mark.parametrize("order", [1, 2])
def test_neo_hookean_tends_to_linear_at_small_load(order):
    surface = superquadric_trimesh(n_u=10, n_v=10)
    solid = radial_solid(surface, n_layers=2)
    sup, top = support_bottom(surface), top_node(surface)
    ratios = []
    for F in (1e-5, 3e-2):
        load = ForceLoad((0.0, 0.0, -F))
        lin = solve_linear(solid, MAT, sup, top, load, order=order)
        nh = solve_neo_hookean(solid, MAT, sup, top, load, order=order,
                               n_steps=1 if F < 1e-3 else 3)
        assert nh.model == "fem_neo_hookean"
        ratios.append(nh.contact_stiffness / lin.contact_stiffness)
    assert_allclose(ratios[0], 1.0, rtol=1e-4)
    assert abs(ratios[1] - 1.0) > 10 * abs(ratios[0] - 1.0)


def test_linear_law_in_the_newton_solver_is_solve_linear(coarse):
    surface = coarse.surface
    sup, top = support_bottom(surface), top_node(surface)
    load = ForceLoad((0.0, 0.0, -0.05))
    a = solve_linear(coarse, MAT, sup, top, load, order=2)
    b = solve_nonlinear(coarse, MAT, sup, top, load, order=2, n_steps=1, material_model="linear")
    assert b.newton_iterations.tolist() == [1]
    assert_allclose(b.surface_displacement[-1], a.surface_displacement[-1], rtol=0,
                    atol=1e-8 * np.abs(a.surface_displacement).max())


class _SVKByModuli(SaintVenantKirchhoff):
    """A 'third' law that gives only the full moduli (no structured terms)."""

    def tangent_terms(self, F, data=None):
        return None

    def moduli(self, F, data=None):
        return SaintVenantKirchhoff.tangent_terms(self, F, data).moduli()


def test_a_registered_law_needs_no_solver_edit(coarse):
    register_law("test_svk_by_moduli")(_SVKByModuli)
    try:
        surface = coarse.surface
        sup, top = support_bottom(surface), top_node(surface)
        load = ForceLoad((0.0, 0.0, -0.05))
        a = solve_svk(coarse, MAT, sup, top, load, order=1, n_steps=2)
        b = solve_nonlinear(coarse, MAT, sup, top, load, order=1, n_steps=2,
                            material_model="test_svk_by_moduli")
        assert b.model == "fem_test_svk_by_moduli"
        assert_allclose(b.surface_displacement, a.surface_displacement, rtol=0,
                        atol=1e-9 * np.abs(a.surface_displacement).max())
    finally:
        LAWS.pop("test_svk_by_moduli", None)


def test_unknown_material_model_is_named():
    from heatsim.errors import ParameterError

    with pytest.raises(ParameterError, match="unknown material model 'mooney'"):
        get_law("mooney", MAT)
