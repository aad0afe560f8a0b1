"""Heat solves (docs/MODEL.md §4 switch "heat", §5, §8.5): explicit, implicit and relaxation
converge to the steady field, Dirichlet nodes hold T0, the explicit bound is sharp, the
factorisation is reused as documented, bad options raise named errors."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from heatsim.errors import ParameterError, TimeStepError
from heatsim.geometry import shapes
from heatsim.heat.solves import make_heat_solve

K_COND, CAP, T0 = 0.4, 2.0, 0.25


def _plane(n=15, split="checkerboard"):
    t = shapes.plane_trimesh(n, n, size=(1.0, 1.0), split=split)
    q = np.zeros(t.n_nodes)
    q[shapes.centre_node(t)] = 3.0
    return t, q


def _solve(kind, mesh, **kw):
    return make_heat_solve(kind, mesh, K_COND, CAP, mesh.boundary_nodes, T0=T0, **kw)


@pytest.fixture(scope="module")
def plane():
    t, q = _plane()
    T_ss = _solve("steady", t).advance(None, q, None)
    return t, q, T_ss


# ------------------------------------------------------------------ convergence to steady
@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_explicit_converges_to_steady(plane, backend):
    t, q, T_ss = plane
    s = _solve("explicit", t, backend=backend)
    # slowest mode decays like exp(-2 pi^2 (k/a) t): t = 10 gives exp(-39)
    for _ in range(20):
        T = s.advance(t.points, q, 0.5)
    assert s.stats["substeps"] > 20  # dt = 2 is far above the bound: sub-stepped
    assert_allclose(T, T_ss, rtol=1e-10, atol=1e-12)


def test_implicit_converges_to_steady(plane):
    t, q, T_ss = plane
    s = _solve("implicit", t)
    for _ in range(40):
        T = s.advance(t.points, q, 1.0)
    assert_allclose(T, T_ss, rtol=1e-10, atol=1e-12)
    assert s.stats["factorisations"] == 1
    assert s.stats["reuses"] == 39


@pytest.mark.parametrize(("method", "backend", "sweeps", "steps"), [
    ("jacobi", "numba", 50, 200), ("gauss_seidel", "numba", 20, 150),
    ("jacobi", "numpy", 50, 200),  # numpy Gauss-Seidel: same iterates, see the next test
])
def test_relaxation_converges_to_steady(plane, method, backend, sweeps, steps):
    t, q, T_ss = plane
    s = _solve("relaxation", t, method=method, sweeps=sweeps, backend=backend)
    for _ in range(steps):
        T = s.advance(t.points, q, None)
    assert s.stats["sweeps"] == sweeps * steps
    assert_allclose(T, T_ss, rtol=1e-8, atol=1e-12)


def test_gauss_seidel_backends_give_the_same_iterates(plane):
    t, q, _ = plane
    a = _solve("relaxation", t, method="gauss_seidel", sweeps=3, omega=1.5)
    b = _solve("relaxation", t, method="gauss_seidel", sweeps=3, omega=1.5, backend="numpy")
    for _ in range(4):
        assert_allclose(a.advance(None, q, None), b.advance(None, q, None), rtol=1e-12)
    assert np.abs(a.T - T0).max() > 1e-3


def test_gauss_seidel_beats_jacobi_per_sweep(plane):
    t, q, T_ss = plane
    err = {}
    for method in ("jacobi", "gauss_seidel"):
        s = _solve("relaxation", t, method=method, sweeps=100)
        err[method] = np.abs(s.advance(None, q, None) - T_ss).max()
    assert err["gauss_seidel"] < 0.5 * err["jacobi"]


def test_grid_net_solves_converge_to_steady():
    """Eq. 9 (non-symmetric rows, LU) with per-direction k: all kinds reach the same field."""
    g = shapes.plane_grid(12, 9, size=(1.0, 0.8))
    k = np.column_stack([np.full(g.n_nodes, 0.5), np.linspace(0.2, 1.0, g.n_nodes)])
    q = np.zeros(g.n_nodes)
    q[g.nearest_node((0.1, 0.0, 0.0))] = 1.0
    mk = lambda kind, **kw: make_heat_solve(kind, g, k, CAP, g.boundary_nodes, T0=T0, **kw)  # noqa: E731
    T_ss = mk("steady").advance(None, q, None)
    ex, im = mk("explicit"), mk("implicit")
    gs = mk("relaxation", method="gauss_seidel", sweeps=40)
    for _ in range(60):  # t = 6: slowest mode ~ exp(-4 t)
        ex.advance(None, q, 0.1)
        im.advance(None, q, 0.1)
        gs.advance(None, q, None)
    for s in (ex, im, gs):
        assert_allclose(s.T, T_ss, rtol=1e-9, atol=1e-12)


# -------------------------------------------------------------------------- Dirichlet (Eq. 3)
@pytest.mark.parametrize("kind", ["steady", "implicit", "explicit", "relaxation"])
def test_supports_hold_T0(plane, kind):
    t, q, _ = plane
    s = _solve(kind, t)
    B = t.boundary_nodes
    assert_allclose(s.T, T0, rtol=0, atol=0)
    rng = np.random.default_rng(0)
    s.reset(rng.uniform(-1.0, 1.0, t.n_nodes))
    assert_allclose(s.T[B], T0, rtol=0, atol=0)
    for _ in range(3):
        T = s.advance(t.points, q, 0.01)
        assert_allclose(T[B], T0, rtol=0, atol=0)
    assert np.abs(T - T0).max() > 1e-3


# ---------------------------------------------------------------------- explicit bound (§5)
def _run_explicit(mesh, supports, factor, steps=300):
    """Step with dt = factor x (bound without safety) from a rough field, no source."""
    s = make_heat_solve("explicit", mesh, K_COND, CAP, supports, safety=1.0, on_large_dt="allow")
    s.reset(np.random.default_rng(1).uniform(-1.0, 1.0, mesh.n_nodes))
    amp0 = np.abs(s.T).max()
    dt = factor * s.explicit_bound()
    amp = np.array([np.abs(s.advance(None, 0.0, dt)).max() for _ in range(steps)])
    return amp0, amp, s


@pytest.mark.parametrize("net", ["grid", "tri"])
def test_explicit_bound_is_sharp(net):
    """docs/MODEL.md §5: stable (maximum principle) at 1.0 x bound, blows up at 2 x bound."""
    if net == "grid":  # Eq. 9 as printed: a h^2 / (4k)
        m = shapes.plane_grid(15, 15, size=(1.0, 1.0))
        B = m.boundary_nodes
    else:  # icosphere (all w_ij > 0), bottom cap supported
        m = shapes.sphere_trimesh(2)
        B = shapes.support_bottom(m, 0.3)
    amp0, amp, s = _run_explicit(m, B, 1.0)
    assert s.stats["substeps"] == 300  # exactly one step per advance at 1.0 x bound
    assert amp.max() <= amp0 * (1 + 1e-12)  # never grows
    amp0, amp, _ = _run_explicit(m, B, 2.0)
    assert amp[-1] > 1e6 * amp0  # the highest mode grows


def test_explicit_bound_value_uniform_grid():
    g = shapes.plane_grid(11, 11, size=(1.0, 1.0))
    s = make_heat_solve("explicit", g, K_COND, CAP, g.boundary_nodes)
    assert_allclose(s.explicit_bound(), CAP * 0.1**2 / (4 * K_COND), rtol=1e-12)
    assert_allclose(s.explicit_bound(g.points * 2.0), CAP * 0.2**2 / (4 * K_COND), rtol=1e-12)
    for kind in ("steady", "implicit", "relaxation"):
        assert make_heat_solve(kind, g, K_COND, CAP, g.boundary_nodes).explicit_bound() == np.inf


def test_explicit_substeps_and_raise(plane):
    t, q, _ = plane
    s = _solve("explicit", t)
    bound = s.explicit_bound()
    s.advance(None, q, 10.0 * bound)
    assert s.stats["substeps"] == int(np.ceil(10.0 / 0.9))
    r = _solve("explicit", t, on_large_dt="raise")
    r.advance(None, q, 0.9 * bound)
    with pytest.raises(TimeStepError, match="explicit heat bound"):
        r.advance(None, q, 0.91 * bound)


def test_explicit_single_step_is_eq11(plane):
    """One forward-Euler step equals Eq. 11 written out per node: a A_0 (T^{n+1} - T^n)/dt =
    sum_j k w_0j (T_j - T_0) + q_0 A_0, from T = T0 + random (supports reset to T0)."""
    t, q, _ = plane
    s = _solve("explicit", t)
    rng = np.random.default_rng(2)
    T_n = T0 + rng.uniform(0.0, 1.0, t.n_nodes)
    s.reset(T_n)
    T_n = s.T
    dt = 0.5 * s.explicit_bound()
    T_1 = s.advance(None, q, dt)
    i, j = t.edges.T
    flux = K_COND * t.edge_weights() * (T_n[j] - T_n[i])
    net = np.bincount(i, flux, t.n_nodes) - np.bincount(j, flux, t.n_nodes)
    A = t.control_areas()
    expect = T_n + dt * (net + q * A) / (CAP * A)
    free = np.setdiff1d(np.arange(t.n_nodes), t.boundary_nodes)
    assert_allclose(T_1[free], expect[free], rtol=1e-13)


# --------------------------------------------------------------- factorisation reuse (§5)
def test_steady_reuses_factorisation_below_refresh_tol():
    m = shapes.sphere_trimesh(2)
    sup = shapes.support_bottom(m, 0.3)
    q = np.zeros(m.n_nodes)
    q[shapes.top_node(m)] = 1.0
    L = m.mean_edge_length()
    s = make_heat_solve("steady", m, K_COND, CAP, sup)  # refresh_tol = 0.05
    T_rest = s.advance(m.points, q, None)
    P = m.points.copy()
    P[shapes.top_node(m), 2] -= 0.04 * L  # below 0.05 L: old factor and old geometry reused
    assert_allclose(s.advance(P, q, None), T_rest, rtol=0, atol=0)
    assert (s.stats["factorisations"], s.stats["reuses"]) == (1, 1)
    P[shapes.top_node(m), 2] -= 0.02 * L  # now 0.06 L: re-assembled and re-factorised
    T_moved = s.advance(P, q, None)
    assert (s.stats["factorisations"], s.stats["assemblies"]) == (2, 2)
    assert np.abs(T_moved - T_rest).max() > 1e-6 * np.abs(T_rest).max()
    fresh = make_heat_solve("steady", m, K_COND, CAP, sup, refresh_tol=0.0)
    assert_allclose(fresh.advance(P, q, None), T_moved, rtol=1e-12)
    fresh.advance(P, q, None)  # unchanged P: reused even with refresh_tol = 0
    fresh.advance(P * 1.0001, q, None)
    assert (fresh.stats["factorisations"], fresh.stats["reuses"]) == (2, 1)
    rest = make_heat_solve("steady", m, K_COND, CAP, sup, geometry="rest")
    rest.advance(P * 1.5, q, None)
    assert_allclose(rest.advance(P * 2.0, q, None), T_rest, rtol=1e-12)
    assert rest.stats["factorisations"] == 1


def test_implicit_factorisation_cached_per_geometry_and_dt(plane):
    t, q, _ = plane
    s = _solve("implicit", t, refresh_tol=0.0)
    s.advance(None, q, 0.1)
    s.advance(None, q, 0.1)
    s.advance(None, q, 0.2)
    s.advance(t.points * 1.01, q, 0.2)
    assert (s.stats["factorisations"], s.stats["reuses"]) == (3, 1)


def test_implicit_is_backward_euler(plane):
    """(C/dt + K) (T^{n+1} - T0) = C (T^n - T0)/dt + Q on free nodes."""
    from heatsim.heat.operators import heat_operator
    t, q, _ = plane
    s = _solve("implicit", t)
    s.reset(T0 + np.random.default_rng(3).uniform(0, 1, t.n_nodes))
    Tn = s.T
    dt = 0.05
    T1 = s.advance(None, q, dt)
    op = heat_operator(t, None, K_COND)
    C = CAP * op.area
    res = C * (T1 - Tn) / dt + op.K @ (T1 - T0) - q * op.area
    free = np.setdiff1d(np.arange(t.n_nodes), t.boundary_nodes)
    assert_allclose(res[free], 0.0, atol=1e-12 * np.abs(C * Tn / dt).max())


# ---------------------------------------------------------------------------- bad options
def test_bad_solve_options():
    t, _ = _plane(5)
    B = t.boundary_nodes
    with pytest.raises(ParameterError, match="kind"):
        make_heat_solve("crank_nicolson", t, 1.0, 1.0, B)
    with pytest.raises(ParameterError, match="sweeps"):
        make_heat_solve("steady", t, 1.0, 1.0, B, sweeps=3)
    with pytest.raises(ParameterError, match="safety"):
        make_heat_solve("explicit", t, 1.0, 1.0, B, safety=1.5)
    with pytest.raises(ParameterError, match="method"):
        make_heat_solve("relaxation", t, 1.0, 1.0, B, method="sor")
    with pytest.raises(ParameterError, match="geometry"):
        make_heat_solve("steady", t, 1.0, 1.0, B, geometry="deformed")
    with pytest.raises(ParameterError, match="dt"):
        make_heat_solve("implicit", t, 1.0, 1.0, B).advance(None, 0.0, 0.0)
    with pytest.raises(ParameterError, match="q"):
        make_heat_solve("steady", t, 1.0, 1.0, B).advance(None, np.ones(3), None)


# ------------------------------------------------- time stepping on a discrete eigenvector
@pytest.mark.parametrize("kind", ["explicit", "implicit"])
def test_time_steps_on_a_discrete_eigenmode(kind):
    """u = sin(pi x) sin(pi y) on a uniform net is an eigenvector of Eq. 9 with
    -Lap_h u = lambda_h u, lambda_h = (8/h^2) sin^2(pi h/2). Forward Euler multiplies it by
    (1 - dt k lambda_h / a) per step, backward Euler by 1/(1 + dt k lambda_h / a), exactly."""
    n = 13
    g = shapes.plane_grid(n, n, size=(1.0, 1.0))
    h = 1.0 / (n - 1)
    x, y = g.points[:, 0] + 0.5, g.points[:, 1] + 0.5
    u = np.sin(np.pi * x) * np.sin(np.pi * y)
    lam = 8.0 / h**2 * np.sin(np.pi * h / 2) ** 2
    s = make_heat_solve(kind, g, K_COND, CAP, g.boundary_nodes)
    s.reset(u)
    dt = 0.7 * s.explicit_bound() if kind == "explicit" else 0.05
    r = dt * K_COND * lam / CAP
    factor = (1.0 - r) if kind == "explicit" else 1.0 / (1.0 + r)
    for _ in range(10):
        T = s.advance(None, 0.0, dt)
    free = np.setdiff1d(np.arange(g.n_nodes), g.boundary_nodes)
    assert_allclose(T[free], factor**10 * u[free], rtol=1e-10)
    assert factor**10 < 0.9


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_clamped_weights_keep_the_maximum_principle(seed):
    """Obtuse cushion mesh, random per-node k, q >= 0: with weights="clamped" (an M-matrix,
    docs/MODEL.md §5, §6) the steady and explicit fields never fall below T0."""
    m = shapes.superquadric_trimesh()
    k = np.random.default_rng(seed).uniform(0.01, 1.0, m.n_nodes)
    q = np.zeros(m.n_nodes)
    q[shapes.top_node(m)] = 1.0
    kw = dict(T0=T0, weights="clamped")
    B = shapes.support_bottom(m)
    T = make_heat_solve("steady", m, k, CAP, B, **kw).advance(None, q, None)
    ex = make_heat_solve("explicit", m, k, CAP, B, **kw)
    lows = [(ex.advance(None, q, 0.5 * ex.explicit_bound()) - T0).min() for _ in range(20)]
    assert (T - T0).min() >= 0.0
    assert min(lows) >= 0.0
    assert T.max() > T0 + 1e-5  # rise ~1e-4 on the 5 cm cushion
