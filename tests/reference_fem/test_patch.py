"""Closed-form checks of docs/FEM.md §4: affine patch test, hydrostatic dead pressure, SVK bar."""

from __future__ import annotations

import numpy as np
import pytest
import skfem
from numpy.testing import assert_allclose
from skfem.helpers import dot, mul

from heatsim.errors import ParameterError, SolverError
from heatsim.geometry.shapes import sphere_trimesh, superquadric_trimesh
from reference_fem import (
    BoundaryConditions,
    ElasticityAssembler,
    NewtonOptions,
    linear_stiffness,
    newton_path,
    radial_solid,
    solve_constrained,
    svk_first_pk,
    svk_hydrostatic_stretch,
    svk_uniaxial_lateral_stretch,
    svk_uniaxial_stress,
    to_skfem,
    vector_basis,
)
from reference_fem.loads import node_set_dofs
from reference_fem.quality import signed_volumes
from reference_fem.solid import SolidMesh
from tests.conftest import MAT

TIGHT = NewtonOptions(rtol=1e-11)  # closed forms are checked to 1e-8: converge further
F0 = np.eye(3) + np.array([[0.04, -0.02, 0.03], [0.01, -0.05, 0.02], [-0.03, 0.02, 0.06]])


def bcs(dofs, values, f_ext, n):
    dofs = np.asarray(dofs)
    order = np.argsort(dofs)
    return BoundaryConditions(
        dofs=dofs[order], values=np.asarray(values, float)[order], f_ext=f_ext,
        support_dofs=np.sort(dofs), contact_dofs=np.sort(dofs), contact_node_dofs=dofs[:3],
        direction=np.array([0.0, 0.0, 1.0]), control="displacement",
    )


def affine_values(basis, dofs, F):
    return ((F - np.eye(3)) @ basis.doflocs[:, dofs])[dofs % 3, np.arange(dofs.size)]


def boundary_load(basis, P):
    """Consistent nodal load of the traction P N on the whole boundary (N)."""
    fb = skfem.FacetBasis(basis.mesh, basis.elem, intorder=2 * basis.elem.maxdeg)

    @skfem.LinearForm
    def traction(v, w):
        return dot(mul(P[:, :, None, None], w.n), v)

    return traction.assemble(fb)


def linear_stress(F):
    lam, mu = MAT.lame
    eps = 0.5 * (F - np.eye(3) + (F - np.eye(3)).T)
    return lam * np.trace(eps) * np.eye(3) + 2 * mu * eps


@pytest.fixture(scope="module")
def ball():
    return radial_solid(sphere_trimesh(level=1, radius=0.05), n_layers=3)


@pytest.mark.parametrize("order", [1, 2])
@pytest.mark.parametrize("model", ["linear", "svk"])
def test_affine_patch(ball, order, model):
    basis = vector_basis(ball, order)
    dofs = node_set_dofs(basis, ball.surface_to_fem).ravel()
    values = affine_values(basis, dofs, F0)
    exact = affine_values(basis, np.arange(basis.N), F0)
    if model == "linear":
        K = linear_stiffness(basis, MAT)
        u, _ = solve_constrained(K, np.zeros(basis.N), dofs, values, "direct", basis)
        f_int, P = K @ u, linear_stress(F0)
    else:
        asm = ElasticityAssembler(basis, MAT)
        bc = bcs(dofs, values, np.zeros(basis.N), basis.N)
        path = newton_path(asm, bc, [0.5, 1.0], basis, TIGHT)
        u, f_int, P = path["u"][-1], path["f_int"][-1], svk_first_pk(F0, MAT)
    interior = np.setdiff1d(np.arange(basis.N), dofs)
    assert interior.size > 0
    assert_allclose(u[interior], exact[interior], rtol=0, atol=1e-10 * np.abs(exact).max())
    g = boundary_load(basis, P)  # the reaction equals P(F0) N dA, node by node
    assert_allclose(f_int[dofs], g[dofs], rtol=0, atol=1e-8 * np.abs(g).max())
    assert np.abs(g).max() > 1e-3 * MAT.E * 0.05**2 * 0.01


def three_two_one(basis, solid):
    """Minimal constraints compatible with a dilation about the centre node (the last node).

    The centre is fixed; two nodes in the plane y = y_c with independent (x, z) offsets keep
    u_y = 0 (no rotation about x or z); one node in the plane x = x_c keeps u_x = 0 (none
    about y).
    """
    X = solid.points - solid.points[-1]
    tol = 1e-9 * np.abs(X).max()
    y0 = np.flatnonzero((np.abs(X[:, 1]) < tol) & (np.linalg.norm(X, axis=1) > tol))
    a = y0[np.argmax(X[y0, 0])]
    b = y0[np.argmax(np.abs(np.cross(X[a], X[y0])[:, 1]))]
    x0 = np.flatnonzero(np.abs(X[:, 0]) < tol)
    c = x0[np.argmax(np.abs(X[x0, 2]))]
    nd = basis.nodal_dofs
    return np.concatenate([nd[:, len(X) - 1], [nd[1, a], nd[1, b], nd[0, c]]])


def dilation(basis, solid):
    """The DOF vector of u = X - X_centre."""
    X = basis.doflocs - solid.points[-1][:, None]
    return X[np.arange(basis.N) % 3, np.arange(basis.N)]


def dead_pressure(basis, p):
    fb = skfem.FacetBasis(basis.mesh, basis.elem, intorder=2 * basis.elem.maxdeg)

    @skfem.LinearForm
    def pressure(v, w):
        return -p * dot(w.n, v)

    return pressure.assemble(fb)


@pytest.fixture(scope="module")
def cushion():
    """A coarse default-shape superquadric (12 x 12 rings + 2 poles) keeps P2 fast."""
    return radial_solid(superquadric_trimesh(n_u=12, n_v=12), n_layers=2)


@pytest.mark.parametrize("order", [1, 2])
def test_hydrostatic_dead_pressure_linear(cushion, order):
    basis = vector_basis(cushion, order)
    p = 0.02 * MAT.E
    dofs = three_two_one(basis, cushion)
    K = linear_stiffness(basis, MAT)
    u, _ = solve_constrained(K, dead_pressure(basis, p), dofs, np.zeros(dofs.size), "direct", basis)
    exact = -p * (1 - 2 * MAT.nu) / MAT.E * dilation(basis, cushion)
    assert_allclose(u, exact, rtol=0, atol=1e-9 * np.abs(exact).max())


@pytest.mark.parametrize(
    ("order", "fraction"), [(1, 0.3), (1, -0.3), pytest.param(2, 0.3, marks=pytest.mark.slow)]
)
def test_hydrostatic_dead_pressure_svk(cushion, order, fraction):
    basis = vector_basis(cushion, order)
    p = fraction * MAT.bulk_modulus  # below the SVK limit K / sqrt(3) = 0.577 K
    alpha = svk_hydrostatic_stretch(p, MAT)
    dofs = three_two_one(basis, cushion)
    f = dead_pressure(basis, p)
    path = newton_path(ElasticityAssembler(basis, MAT), bcs(dofs, np.zeros(dofs.size), f, basis.N),
                       np.linspace(0.2, 1.0, 5 if order == 1 else 2), basis, TIGHT)
    exact = (alpha - 1.0) * dilation(basis, cushion)
    assert_allclose(path["u"][-1], exact, rtol=0, atol=1e-8 * np.abs(exact).max())
    assert_allclose(1.5 * MAT.bulk_modulus * alpha * (alpha**2 - 1), -p, rtol=1e-12)


def test_dead_pressure_beyond_the_svk_limit_is_a_limit_point(cushion):
    basis = vector_basis(cushion, 1)
    p = 0.65 * MAT.bulk_modulus  # > K / sqrt(3)
    with pytest.raises(ParameterError, match="exceeds the SVK limit"):
        svk_hydrostatic_stretch(p, MAT)
    dofs = three_two_one(basis, cushion)
    f = dead_pressure(basis, p)
    with pytest.raises(SolverError, match=r"load step \d+ .*relative residual .*limit point"):
        newton_path(ElasticityAssembler(basis, MAT), bcs(dofs, np.zeros(dofs.size), f, basis.N),
                    np.linspace(0.1, 1.0, 10), basis,
                    NewtonOptions(max_cutbacks=4))


def bar(n=(6, 2, 2), length=(0.1, 0.02, 0.02)):
    axes = (np.linspace(0, L, k + 1) for k, L in zip(n, length, strict=True))
    m = skfem.MeshTet.init_tensor(*axes)
    t = m.t.T.copy()
    neg = signed_volumes(m.p.T, t) < 0
    t[neg] = t[neg][:, [1, 0, 2, 3]]
    return SolidMesh(to_skfem(m.p.T, t), np.arange(0), None, None, "file"), length


@pytest.mark.parametrize("stretch", [0.7, 1.3])
@pytest.mark.parametrize("order", [1, 2])
def test_uniaxial_svk_bar_free_lateral_faces(stretch, order):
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
    bc = bcs(dofs, values, np.zeros(basis.N), basis.N)
    path = newton_path(ElasticityAssembler(basis, MAT), bc,
                       np.linspace(0.25, 1.0, 4), basis, TIGHT)
    u = path["u"][-1]
    lam2 = svk_uniaxial_lateral_stretch(stretch, MAT)
    exact = affine_values(basis, np.arange(basis.N), np.diag([stretch, lam2, lam2]))
    assert_allclose(u, exact, rtol=0, atol=1e-9 * L)
    reaction = path["f_int"][-1][dr].sum()
    assert_allclose(reaction, svk_uniaxial_stress(stretch, MAT) * W * H, rtol=1e-9)
