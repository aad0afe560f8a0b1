"""Findings F1-F6 (docs/MODEL.md §3) and the validation invariants of §9, one test each."""

import numpy as np
import pytest
import scipy.sparse as sp
from numpy.testing import assert_allclose

from heatsim.dynamics.forces import signed_incidence, thermal_forces
from heatsim.dynamics.integrate import forward_euler_step
from heatsim.errors import DriftWarning
from heatsim.geometry.shapes import centre_node, plane_trimesh
from heatsim.heat.solves import make_heat_solve
from heatsim.model import HeatAnalogyModel
from heatsim.model.parameters import ModelOptions
from heatsim.model.protocols import ForceRamp, StepHold
from tests.conftest import PARAMS


def plane(n=11, split="checkerboard"):
    mesh = plane_trimesh(n_x=n, n_y=n, size=(0.1, 0.1), split=split)
    return mesh, mesh.boundary_nodes, centre_node(mesh)


def steady_T(mesh, supports, c, k, anisotropy="isotropic", Q=1.0):
    hs = make_heat_solve("steady", mesh, k, 1.0, supports, T0=0.0, anisotropy=anisotropy,
                         geometry="rest")
    q = np.zeros(mesh.n_nodes)
    q[c] = Q
    return np.array(hs.advance(mesh.points, q, 1.0))


def test_F1_steady_isotropic_forces_independent_of_k():
    """F1: T - T0 ~ q/k and f ~ k dT, so the steady forces do not depend on k."""
    mesh, sup, c = plane(15)
    g = []
    for k in (0.4, 4.0):
        T = steady_T(mesh, sup, c, k)
        g.append(thermal_forces(T, mesh.points, mesh.edges, mesh.incidence, k))
    assert np.abs(g[0]).max() > 0
    assert_allclose(g[1], g[0], rtol=1e-10, atol=1e-12 * np.abs(g[0]).max())


def test_F2_non_reciprocal_net_force():
    """F2: f_ji = f_ij as a vector, so sum g != 0 (supports on one side only)."""
    mesh = plane_trimesh(n_x=11, n_y=11, size=(0.1, 0.1), split="diagonal")
    X = mesh.points
    sup = np.flatnonzero(X[:, 0] <= X[:, 0].min() + 1e-12)
    c = mesh.nearest_node([0.03, 0.0, 0.0])
    T = steady_T(mesh, sup, c, 0.4)
    edges = mesh.edges
    # one edge by hand: the same vector at both ends
    e = 7
    i, j = edges[e]
    d = X[j] - X[i]
    f_ij = 0.4 * (T[i] - T[j]) * d / (d @ d)
    f_ji = 0.4 * (T[j] - T[i]) * (-d) / (d @ d)
    assert_allclose(f_ji, f_ij, rtol=1e-14)
    g = thermal_forces(T, X, edges, mesh.incidence, 0.4)
    free = np.ones(mesh.n_nodes, bool)
    free[sup] = False
    net = g[free].sum(axis=0)
    assert np.linalg.norm(net) > 0.1 * np.abs(g).sum(axis=1).max()
    # a reciprocal (antisymmetric) assembly would cancel exactly
    D = signed_incidence(edges, mesh.n_nodes)
    dv = X[edges[:, 1]] - X[edges[:, 0]]
    c_e = 0.4 * (T[edges[:, 0]] - T[edges[:, 1]]) / np.einsum("ij,ij->i", dv, dv)
    recip = D @ (c_e[:, None] * dv)
    assert_allclose(recip.sum(axis=0), 0.0, atol=1e-12 * np.abs(recip).max())


def test_F3_chain_steady_force_never_vanishes_and_L_drifts():
    """F3: on a 1-D chain with uniform steady flux Q, every interior node gets g = 2Q x
    whatever the spacing; the literal closure L therefore drifts and is flagged."""
    rng = np.random.default_rng(3)
    x = np.cumsum(rng.uniform(0.5, 2.0, 12))
    X = np.c_[x, np.zeros_like(x), np.zeros_like(x)]
    n = len(x)
    edges = np.c_[np.arange(n - 1), np.arange(1, n)]
    inc = sp.csr_matrix((np.ones(2 * (n - 1)), (edges.T.ravel(), np.r_[np.arange(n - 1),
                        np.arange(n - 1)])), shape=(n, n - 1))
    k, Q = 0.4, 1.3
    # steady flux Q from the source at the right end to the sink at x[0]
    T = Q * (x - x[0]) / k
    g = thermal_forces(T, X, edges, inc, k)
    assert_allclose(g[1:-1], np.tile([-2 * Q, 0, 0], (n - 2, 1)), rtol=1e-12)
    # the literal closure on a plane: flagged as drifting, A is not
    mesh, sup, c = plane(11)
    opts = dict(heat_options={"weights": "clamped"})
    mL = HeatAnalogyModel(mesh, sup, c, PARAMS, ModelOptions(closure="L", **opts))
    with pytest.warns(DriftWarning):
        trL = mL.simulate(StepHold(0.05, 0.3))
    assert trL.drifting
    assert not trL.equilibrium
    mA = HeatAnalogyModel(mesh, sup, c, PARAMS, ModelOptions(closure="A", **opts))
    trA = mA.simulate(StepHold(0.05, 3.0))
    assert not trA.drifting
    assert trA.equilibrium


def test_F4_negative_stiffness_at_contact():
    """F4: with T fixed, sinking the hot contact node makes g_z grow: dg_z/dz_c = -sum_j c_j."""
    mesh, sup, c = plane(11)
    T = steady_T(mesh, sup, c, 0.4)
    X = mesh.points
    h = 1e-6 * mesh.mean_edge_length()
    P = X.copy()
    P[c, 2] -= h
    g0 = thermal_forces(T, X, mesh.edges, mesh.incidence, 0.4)
    g1 = thermal_forces(T, P, mesh.edges, mesh.incidence, 0.4)
    slope = (g1[c, 2] - g0[c, 2]) / (-h)
    e = np.flatnonzero((mesh.edges == c).any(axis=1))
    i, j = mesh.edges[e].T
    d = X[j] - X[i]
    cs = 0.4 * np.abs(T[i] - T[j]) / np.einsum("ij,ij->i", d, d)
    assert slope < 0
    assert_allclose(slope, -cs.sum(), rtol=1e-5)


def test_F5_literal_anisotropy_hides_materials_at_steady_state():
    """F5: literal lap(kT) steady forces do not depend on k (T0 = 0); conservative ones do."""
    mesh, sup, c = plane(15)
    X = mesh.points
    k_patch = np.where((X[:, 0] > 0.01) & (X[:, 1] > 0.01), 0.004, 0.4)
    k_unif = np.full(mesh.n_nodes, 0.4)
    g = {}
    for form in ("literal", "conservative"):
        for name, k in (("patch", k_patch), ("unif", k_unif)):
            T = steady_T(mesh, sup, c, k, anisotropy=form)
            g[form, name] = thermal_forces(T, X, mesh.edges, mesh.incidence, k, anisotropy=form)
    scale = np.abs(g["literal", "unif"]).max()
    assert_allclose(g["literal", "patch"], g["literal", "unif"], rtol=1e-8, atol=1e-10 * scale)
    diff = np.abs(g["conservative", "patch"] - g["conservative", "unif"]).max()
    assert diff > 0.1 * np.abs(g["conservative", "unif"]).max()


def test_F6_ramp_response_closed_form_and_damping_order():
    """F6: overdamped tethered DOF under F = beta t: u(F) = [F - b tau (1 - e^{-F/(b tau)})]/K,
    larger gamma lies further left (smaller u at the same F)."""
    K, beta, F_end = 100.0, 2.0, 1.0
    u_end = {}
    for gamma in (1.0, 4.0, 10.0):
        tau = gamma / K
        m = 0.01 * gamma**2 / K  # overdamped: m K / gamma^2 = 0.01
        dt = 0.002 * tau
        n = int(round(F_end / beta / dt))
        P = np.zeros((1, 3))
        V = np.zeros((1, 3))
        acc = np.empty((1, 3))
        for s in range(n):  # test driver only: a single DOF
            R = np.array([[beta * s * dt - K * P[0, 0], 0.0, 0.0]])
            forward_euler_step(P, V, R, 1.0 / m, gamma, dt, acc)
        F = beta * n * dt
        closed = (F - beta * tau * (1 - np.exp(-F / (beta * tau)))) / K
        assert_allclose(P[0, 0], closed, rtol=5e-3)
        u_end[gamma] = P[0, 0]
    assert u_end[1.0] > u_end[4.0] > u_end[10.0]


def test_F6_model_ramp_order_with_damping():
    """F6 on the model (closure A): at the same ramp force, more damping, less displacement."""
    mesh, sup, c = plane(9)
    u = []
    for gamma in (0.5, 2.0, 8.0):
        p = PARAMS.with_values(damping=gamma)
        mdl = HeatAnalogyModel(mesh, sup, c, p, ModelOptions(closure="A", geometry="rest"))
        tr = mdl.simulate(ForceRamp(rate=1.0, peak=0.05))
        u.append(tr.displacement[-1])
    assert u[0] > u[1] > u[2] > 0


@pytest.mark.parametrize("closure", ["A", "L", "T", "E"])
def test_zero_load_zero_motion(closure):
    """§9: zero load gives exactly zero motion (also for the literal anisotropic form, T0 = 0)."""
    mesh, sup, c = plane(9)
    k = np.linspace(0.1, 1.0, mesh.n_nodes)
    p = PARAMS.with_values(conductivity=k)
    mdl = HeatAnalogyModel(mesh, sup, c, p, ModelOptions(closure=closure, anisotropy="literal"))
    tr = mdl.simulate(StepHold(0.0, 0.05))
    assert tr.n_steps > 5
    assert np.abs(tr.final_positions - mesh.points).max() == 0.0


def test_force_bookkeeping_at_equilibrium():
    """§9: at equilibrium F = sum_free g = sum_free g^th + sum_free kappa u (closure A)."""
    mesh, sup, c = plane(11)
    mdl = HeatAnalogyModel(mesh, sup, c, PARAMS,
                           ModelOptions(closure="A", heat_options={"weights": "clamped"}))
    F = 0.05
    tr = mdl.simulate(StepHold(F, 5.0))
    assert tr.equilibrium
    b = tr.bookkeeping
    assert_allclose(b["sum_free_g"], [0, 0, -F], atol=1e-6 * F * mesh.n_nodes)
    assert_allclose(b["sum_free_g_th"] + b["sum_free_tether"], [0, 0, -F],
                    atol=1e-6 * F * mesh.n_nodes)
    assert np.linalg.norm(b["sum_free_g_th"]) > 1e-3 * F  # the thermal thrust is not zero


@pytest.mark.parametrize("closure", ["A", "T"])
def test_static_state_independent_of_damping(closure):
    """§9: the static state does not depend on gamma (A, T); the transient does."""
    mesh, sup, c = plane(9)
    finals, early = [], []
    for gamma in (0.5, 2.0):
        p = PARAMS.with_values(damping=gamma)
        mdl = HeatAnalogyModel(mesh, sup, c, p, ModelOptions(closure=closure, geometry="rest"))
        tr = mdl.simulate(StepHold(0.05, 20.0), output_times=[0.004])
        assert tr.equilibrium
        finals.append(tr.final_positions)
        early.append(tr.positions[0.004])
    scale = np.abs(finals[0] - mesh.points).max()
    assert_allclose(finals[1] - mesh.points, finals[0] - mesh.points, atol=1e-5 * scale)
    assert np.abs(early[1] - early[0]).max() > 1e-2 * scale


def test_radial_symmetry_on_checkerboard_plane():
    """§9: the symmetric (checkerboard) split gives a 4-fold symmetric static field."""
    mesh, sup, c = plane(11)
    mdl = HeatAnalogyModel(mesh, sup, c, PARAMS, ModelOptions(closure="A", geometry="rest"))
    tr = mdl.simulate(StepHold(0.05, 20.0))
    assert tr.equilibrium
    X = mesh.points
    u = tr.final_positions - X
    R = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # 90 degrees about z
    Xr = X @ R.T
    perm = np.array([mesh.nearest_node(x) for x in Xr])
    assert_allclose(X[perm], Xr, atol=1e-12)
    assert_allclose(u[perm], u @ R.T, atol=1e-9 * np.abs(u).max())
