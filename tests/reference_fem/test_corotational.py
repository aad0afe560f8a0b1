"""Co-rotational FEM: linear at small load, objective, invariant under a rigid rotation of the
whole problem, right where linear FEM fails (a cantilever at large rotation), and its
implicit dynamic step."""

from __future__ import annotations

import numpy as np
import pytest
import skfem
from numpy.testing import assert_allclose
from scipy.integrate import simpson, solve_bvp
from scipy.spatial.transform import Rotation

from heatsim.errors import ParameterError, SolverError
from heatsim.geometry.mesh import SurfaceMesh
from heatsim.geometry.shapes import superquadric_trimesh, support_bottom, top_node
from reference_fem import (
    BoundaryConditions,
    Corotational,
    CorotationalAssembler,
    CorotationalOptions,
    DisplacementLoad,
    ForceLoad,
    Material,
    contact_patch,
    corotational_path,
    implicit_step,
    linear_stiffness,
    polar_rotation,
    radial_solid,
    solve_corotational,
    solve_linear,
    to_skfem,
    vector_basis,
)
from reference_fem.loads import node_set_dofs, traction_vector
from reference_fem.quality import signed_volumes
from reference_fem.solid import SolidMesh
from tests.conftest import MAT

TIGHT = CorotationalOptions(rtol=1e-11)
Q = Rotation.from_rotvec([0.4, -1.1, 0.8]).as_matrix()  # a generic rigid rotation


@pytest.fixture(scope="module")
def surface():
    return superquadric_trimesh(n_u=12, n_v=12)


@pytest.fixture(scope="module")
def solid(surface):
    return radial_solid(surface, n_layers=3, grading=2.0)


@pytest.fixture(scope="module")
def patch(surface):
    return contact_patch(surface, top_node(surface), radius=0.016)


def rel(a, b):
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


def test_polar_rotation():
    rng = np.random.default_rng(1)
    S = np.eye(3) + 0.2 * rng.standard_normal((50, 3, 3))
    S = 0.5 * (S + S.transpose(0, 2, 1)) + 2 * np.eye(3)  # SPD stretch
    R0 = Rotation.random(50, random_state=2).as_matrix()
    R = polar_rotation(R0 @ S)
    assert_allclose(R, R0, atol=1e-12)
    inv = polar_rotation(R0 @ np.diag([1.0, 1.0, -0.1]))  # inverted: still a rotation
    assert_allclose(np.linalg.det(inv), 1.0, atol=1e-12)


@pytest.mark.parametrize("order", [1, 2])
def test_tangent_at_rest_and_objectivity(solid, order):
    basis = vector_basis(solid, order)
    asm = CorotationalAssembler(basis, MAT)
    K = linear_stiffness(basis, MAT)
    assert abs(asm.tangent() - K).max() <= 1e-12 * abs(K).max()
    assert abs(asm.tangent(asm.rotations(np.zeros(basis.N))) - K).max() <= 1e-12 * abs(K).max()
    X = basis.doflocs[:, ::3].T
    # a rigid motion stores no force (linear FEM: K u is of the order of K |u|)
    u_rigid = ((X - X.mean(0)) @ Q.T + X.mean(0) + [0.01, -0.02, 0.03] - X).ravel()
    R = asm.rotations(u_rigid)
    assert_allclose(R, np.broadcast_to(Q, R.shape), atol=1e-12)
    scale = np.abs(K @ u_rigid).max()
    assert scale > 1.0
    assert np.abs(asm.internal_force(u_rigid, R)).max() <= 1e-12 * scale
    # a rigid motion of a deformed state rotates the internal force: f(Q x) = Q f(x)
    u = 2e-3 * np.random.default_rng(3).standard_normal(basis.N)
    x = X + u.reshape(-1, 3)
    f = asm.internal_force(u, asm.rotations(u)).reshape(-1, 3)
    u_q = (x @ Q.T - X).ravel()
    f_q = asm.internal_force(u_q, asm.rotations(u_q)).reshape(-1, 3)
    assert_allclose(f_q, f @ Q.T, rtol=0, atol=1e-10 * np.abs(f).max())


@pytest.mark.parametrize("order", [1, 2])
def test_equals_linear_at_small_load(surface, solid, patch, order):
    """u_cr - u_lin is second order in the load: the relative difference grows like F."""
    sup = support_bottom(surface)
    diff = []
    for F in (1e-4, 2e-4):
        load = ForceLoad((0.0, 0.0, -F))
        cr = solve_corotational(solid, MAT, sup, patch, load, order=order, options=TIGHT)
        lin = solve_linear(solid, MAT, sup, patch, load, order=order)
        diff.append(rel(cr.surface_displacement[-1], lin.surface_displacement[-1]))
        assert cr.model == "fem_corotational"
        assert cr.info["factorisations"] >= 1
    assert diff[0] < 1e-4  # 6e-6 (P1) and 1.6e-5 (P2) measured at 1e-4 N (0.05 % strain)
    assert 1.8 < diff[1] / diff[0] < 2.2


def _rotated(surface, Q, t):
    return SurfaceMesh(surface.points @ Q.T + t, surface.faces)


@pytest.mark.parametrize("control", ["force", "displacement"])
def test_invariant_under_a_rigid_rotation_of_the_whole_body(surface, solid, patch, control):
    """Rotate rest mesh, supports and load: the displacement field rotates exactly."""
    sup = support_bottom(surface)
    t = np.array([0.3, -0.1, 0.2])
    solid_q = radial_solid(_rotated(surface, Q, t), n_layers=3, grading=2.0)
    patch_q = contact_patch(solid_q.surface, top_node(surface), radius=patch.radius)
    assert np.array_equal(patch_q.nodes, patch.nodes)
    v = np.array([0.05, 0.02, -0.2]) if control == "force" else np.array([2e-3, 0.0, -6e-3])
    make = ForceLoad if control == "force" else DisplacementLoad
    a = solve_corotational(solid, MAT, sup, patch, make(tuple(v)), options=TIGHT)
    b = solve_corotational(solid_q, MAT, sup, patch_q, make(tuple(Q @ v)), options=TIGHT)
    U, U_q = a.surface_displacement[-1], b.surface_displacement[-1]
    assert_allclose(U_q, U @ Q.T, rtol=0, atol=1e-9 * np.abs(U).max())
    assert_allclose(b.contact_reaction[-1], Q @ a.contact_reaction[-1], rtol=0,
                    atol=1e-9 * np.abs(a.contact_reaction[-1]).max())
    # not trivially so: the rotated problem is far from the unrotated one, and nonlinear
    assert rel(U_q, U) > 0.5
    lin = solve_linear(solid, MAT, sup, patch, make(tuple(v)))
    assert rel(U, lin.surface_displacement[-1]) > 1e-3


def _beam(L=0.1, h=0.01, n=(16, 2, 2)):
    """A box L x h x h of 6 n_x n_y n_z positive tets (no surface net)."""
    m = skfem.MeshTet.init_tensor(np.linspace(0, L, n[0] + 1), np.linspace(0, h, n[1] + 1),
                                  np.linspace(0, h, n[2] + 1))
    t = m.t.T.copy()
    neg = signed_volumes(m.p.T, t) < 0
    t[neg] = t[neg][:, [1, 0, 2, 3]]
    return SolidMesh(to_skfem(m.p.T, t), np.zeros(0, dtype=np.int64), None, None, "file")


def _elastica(alpha):
    """Tip (vertical, axial) deflection / L of the inextensible cantilever under a dead end
    load with alpha = P L^2 / EI: EI theta'' = -P cos theta, theta(0) = 0, theta'(L) = 0."""
    s = np.linspace(0.0, 1.0, 401)
    sol = solve_bvp(lambda s, y: np.vstack([y[1], -alpha * np.cos(y[0])]),
                    lambda a, b: np.array([a[0], b[1]]), s, np.zeros((2, s.size)), tol=1e-10)
    th = sol.sol(s)[0]
    return simpson(np.sin(th), x=s), 1.0 - simpson(np.cos(th), x=s)


def _cantilever(alpha, L=0.1, h=0.01):
    """A P2 box beam clamped at x = 0 with a dead tip load, alpha = P L^2 / EI."""
    mat = Material(1.0e6, 0.3)
    P = alpha * mat.E * h**4 / 12.0 / L**2
    solid = _beam(L, h)
    basis = vector_basis(solid, 2)
    mesh = solid.mesh
    clamp = np.sort(node_set_dofs(basis, np.flatnonzero(mesh.p[0] < 1e-9)).ravel())
    tip = mesh.facets_satisfying(lambda x: x[0] > L - 1e-9, boundaries_only=True)
    f = traction_vector(basis, tip, np.array([0.0, 0.0, -P / h**2]))
    axis = np.flatnonzero((np.abs(mesh.p[1] - h / 2) < 1e-9) & (np.abs(mesh.p[2] - h / 2) < 1e-9))
    axis = axis[np.argsort(mesh.p[0, axis])]
    end = basis.nodal_dofs[:, axis[-1]]
    bc = BoundaryConditions(clamp, np.zeros(clamp.size), f, clamp, end, end,
                            np.array([0.0, 0.0, -1.0]), "force")
    asm = CorotationalAssembler(basis, mat)
    K = linear_stiffness(basis, mat)
    free = np.setdiff1d(np.arange(basis.N), clamp)
    u_lin = np.zeros(basis.N)
    u_lin[free] = np.linalg.solve(K[free][:, free].toarray(), f[free])

    def tip_and_length(u):
        """Tip deflection down and inward (/ L) and the stretch of the beam's axis."""
        x = mesh.p[:, axis].T + u[basis.nodal_dofs[:, axis]].T
        length = np.linalg.norm(np.diff(x, axis=0), axis=1).sum()
        return -u[end[2]] / L, -u[end[0]] / L, length / L - 1.0

    return asm, bc, u_lin, tip_and_length


@pytest.mark.slow
def test_cantilever_large_rotation():
    """alpha = P L^2 / EI = 2 (tip rotation 46 deg): the elastica tip moves 0.493 L down and
    0.161 L inward; linear FEM goes 2/3 L straight down and stretches the axis by 20 %."""
    alpha = 2.0
    asm, bc, u_lin, measure = _cantilever(alpha)
    path = corotational_path(asm, bc, np.linspace(0.25, 1.0, 4),
                             CorotationalOptions(rtol=1e-9, tangent="consistent"))
    v_ref, w_ref = _elastica(alpha)
    v, w, stretch = measure(path["u"][-1])
    v_lin, w_lin, stretch_lin = measure(u_lin)
    # measured +1.8 % and +2.9 %: transverse shear (+0.8 % at alpha -> 0) and the 16-element mesh
    assert abs(v - v_ref) < 0.03 * v_ref
    assert abs(w - w_ref) < 0.04 * w_ref
    assert abs(stretch) < 0.005  # lengths are kept (measured 0.1 %)
    assert abs(v_lin - alpha / 3) < 0.03 * alpha / 3  # linear: P L^3 / 3 EI, straight down
    assert abs(w_lin) < 1e-3
    assert stretch_lin > 0.1
    assert max(path["iterations"]) <= 8  # Newton: quadratic convergence
    # the usual tangent reaches the same equilibrium where its linear rate is below 1
    asm1, bc1, _, _ = _cantilever(1.0)
    a = corotational_path(asm1, bc1, [0.5, 1.0], CorotationalOptions(rtol=1e-9))
    b = corotational_path(asm1, bc1, [0.5, 1.0], CorotationalOptions(rtol=1e-9,
                                                                      tangent="consistent"))
    assert_allclose(a["u"][-1], b["u"][-1], rtol=0, atol=1e-7 * np.abs(b["u"][-1]).max())
    assert sum(a["iterations"]) > 2 * sum(b["iterations"])  # linear against quadratic


@pytest.mark.parametrize("order", [1, 2])
def test_consistent_tangent_is_the_derivative(order):
    solid = radial_solid(superquadric_trimesh(n_u=8, n_v=8), n_layers=2)
    basis = vector_basis(solid, order)
    asm = CorotationalAssembler(basis, MAT)
    rng = np.random.default_rng(4)
    X = basis.doflocs[:, ::3].T
    u = ((X - X.mean(0)) @ Q.T + X.mean(0) - X).ravel() + 1e-3 * rng.standard_normal(basis.N)
    R = asm.rotations(u)
    Kc = asm.consistent_tangent(u, R)
    v = rng.standard_normal(basis.N)
    h = 1e-7
    fd = (asm.internal_force(u + h * v, asm.rotations(u + h * v))
          - asm.internal_force(u - h * v, asm.rotations(u - h * v))) / (2 * h)
    assert rel(Kc @ v, fd) < 1e-6
    assert rel(asm.tangent(R) @ v, fd) > 1e-2  # the usual tangent misses the rotation
    if order == 1:  # the Hessian of the co-rotated energy
        assert abs(Kc - Kc.T).max() <= 1e-12 * abs(Kc).max()


def test_dynamic_step_limits(solid):
    basis = vector_basis(solid, 1)
    asm = CorotationalAssembler(basis, MAT)
    M = asm.mass(1000.0)
    assert_allclose(M.sum() / 3, 1000.0 * asm.volume.sum(), rtol=1e-12)
    n = basis.N
    # free flight under a uniform body force: backward Euler's exact rigid translation
    a = np.array([0.0, 1.0, -9.81])
    f = M @ np.tile(a, n // 3)
    u, v, dt = np.zeros(n), np.zeros(n), 1e-2
    none = np.zeros(0, dtype=np.int64)
    for _ in range(5):
        u, v, _ = implicit_step(asm, M, u, v, dt, f, none, np.zeros(0))
    k = 5
    assert_allclose(u.reshape(-1, 3), np.broadcast_to(dt**2 * k * (k + 1) / 2 * a, (n // 3, 3)),
                    rtol=0, atol=1e-9 * dt**2 * k * (k + 1) / 2 * np.abs(a).max())
    assert_allclose(v.reshape(-1, 3), np.broadcast_to(k * dt * a, (n // 3, 3)), rtol=0,
                    atol=1e-9 * k * dt * np.abs(a).max())
    # a huge step from rest is one static iteration: the linear solution
    sup = node_set_dofs(basis, solid.surface_to_fem[support_bottom(solid.surface)]).ravel()
    g = np.zeros(n)
    g[basis.nodal_dofs[2, solid.surface_to_fem[top_node(solid.surface)]]] = -0.01
    u1, _, _ = implicit_step(asm, M, np.zeros(n), np.zeros(n), 1e8, g, np.sort(sup),
                             np.zeros(sup.size))
    free = np.setdiff1d(np.arange(n), sup)
    K = linear_stiffness(basis, MAT)
    u_lin = np.zeros(n)
    u_lin[free] = np.linalg.solve(K[free][:, free].toarray(), g[free])
    assert_allclose(u1, u_lin, rtol=0, atol=1e-8 * np.abs(u_lin).max())


def test_runner_equilibrium_steps_and_continuation(surface, solid, patch):
    sup = support_bottom(surface)
    model = Corotational(solid, MAT, sup, order=1, density=1000.0, rayleigh=(40.0, 0.0),
                         options=TIGHT)
    model.prepare(patch)
    ref = solve_corotational(solid, MAT, sup, patch, ForceLoad((0, 0, -0.2)), options=TIGHT)
    model.equilibrium(force=(0, 0, -0.1))  # continuation: 0.1 N first, then 0.2 N
    U, force = model.equilibrium(force=(0, 0, -0.2))
    assert_allclose(U, ref.surface_displacement[-1], rtol=0, atol=1e-9 * np.abs(U).max())
    assert_allclose(force, [0, 0, -0.2], atol=1e-12)
    d = (0.0, 0.0, -4e-3)  # from the force-controlled state straight to a displacement
    U, force = model.equilibrium(displacement=d, n_steps=2)
    ref = solve_corotational(solid, MAT, sup, patch, DisplacementLoad(d), options=TIGHT)
    assert_allclose(U, ref.surface_displacement[-1], rtol=0, atol=1e-9 * np.abs(U).max())
    assert_allclose(force, ref.contact_reaction[-1], rtol=0, atol=1e-8 * np.abs(force).max())
    # damped implicit steps settle to the quasi-static equilibrium
    model.reset()
    for _ in range(40):
        U, force = model.step(0.05, displacement=d)
    assert_allclose(U, ref.surface_displacement[-1], rtol=0, atol=1e-6 * np.abs(U).max())
    assert_allclose(force, ref.contact_reaction[-1], rtol=0, atol=1e-5 * np.abs(force).max())
    s = model.stats
    assert model.model_name == "fem_corotational"
    assert (s.equilibria, s.steps) == (3, 40)
    assert s.factorisations >= 3
    assert s.seconds_setup > 0


def test_errors(surface, solid, patch):
    with pytest.raises(ParameterError, match="tangent must be newton|auto|consistent"):
        CorotationalOptions(tangent="bfgs")
    with pytest.raises(ParameterError, match="rtol"):
        CorotationalOptions(rtol=0.0)
    model = Corotational(solid, MAT, support_bottom(surface))
    with pytest.raises(ParameterError, match="no contact prepared"):
        model.equilibrium(force=(0, 0, -0.1))
    model.prepare(patch)
    with pytest.raises(ParameterError, match="exactly one"):
        model.equilibrium()
    with pytest.raises(ParameterError, match="axis-aligned"):
        model.step(0.01, displacement=(1e-3, 0, 1e-3), components="direction")
    with pytest.raises(ParameterError, match="displacement must be a finite 3-vector"):
        model.equilibrium(displacement=(0.0, np.nan, 1e-3))
    with pytest.raises(ParameterError, match="dt must be > 0"):
        model.step(0.0, force=(0, 0, -0.1))
    with pytest.raises(SolverError, match="load step 1"):
        solve_corotational(solid, MAT, support_bottom(surface), patch, ForceLoad((0, 0, -0.2)),
                           options=CorotationalOptions(max_iterations=1, max_cutbacks=0))
