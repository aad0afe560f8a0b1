"""Heat operators (Eq. 1-3, 9-12; docs/MODEL.md §2, §3 F1/F5, §6): exact and manufactured
solutions with observed convergence rates, grid/triangle agreement, anisotropy forms, bad
inputs and the numba/numpy backends."""

import warnings

import numpy as np
import pytest
import scipy.sparse as sp
from numpy.testing import assert_allclose

from heatsim.errors import MeshError, MeshQualityWarning, ParameterError
from heatsim.geometry import shapes
from heatsim.geometry.mesh import GridMesh, SurfaceMesh
from heatsim.heat.operators import (
    OperatorAssembler,
    dirichlet_partition,
    explicit_heat_bound,
    heat_operator,
)
from heatsim.heat.solves import make_heat_solve


def _rate(h, err):
    """Observed order: least-squares slope of log(err) against log(h)."""
    return np.polyfit(np.log(h), np.log(err), 1)[0]


def _mapped_grid(n, R=1.0):
    """Non-uniform tensor-product grid on [0, 1]^2 (smooth stretching in x and y), z = 0."""
    s = np.linspace(0.0, 1.0, n)
    x = s + 0.2 * s * (1.0 - s)
    y = s + 0.3 * s * (1.0 - s) * (1.0 - 2.0 * s)
    X, Y = np.meshgrid(x, y, indexing="xy")  # node index j * n + i
    return GridMesh(np.stack([X.ravel(), Y.ravel(), np.zeros(X.size)], 1), (n, n))


def _tensor_trimesh(grid):
    """The grid's nodes split into right triangles (one diagonal per cell)."""
    n_u, n_v = grid.shape
    i, j = np.meshgrid(np.arange(n_u - 1), np.arange(n_v - 1), indexing="xy")
    a = (j * n_u + i).ravel()
    b, c, d = a + 1, a + 1 + n_u, a + n_u
    faces = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    return SurfaceMesh(grid.points, faces)


# ----------------------------------------------------------------- exact solutions and rates
def test_sphere_eigenfunction_second_order():
    """Y_2^0 = 3 z^2/R^2 - 1 on an icosphere: -Lap Y = 6/R^2 Y (Laplace-Beltrami eigenfunction).

    Steady solve of Eq. 11 with q = 6 k Y / R^2 and one Dirichlet node (the top, T0 = Y = 2):
    the exact solution is Y itself. The nodal max error falls at second order.
    """
    R, k = 2.0, 0.7
    h, err = [], []
    for level in (2, 3, 4):
        m = shapes.sphere_trimesh(level, R)
        Y = 3.0 * (m.points[:, 2] / R) ** 2 - 1.0
        top = shapes.top_node(m)
        s = make_heat_solve("steady", m, k, 1.0, [top], T0=Y[top], anisotropy="isotropic")
        T = s.advance(m.points, 6.0 * k * Y / R**2, None)
        h.append(m.mean_edge_length())
        err.append(np.abs(T - Y).max())
    assert 1.85 < _rate(h, err) < 2.15, (h, err)
    assert err[-1] < 6e-3  # measured 5.33e-3 at 2562 nodes


def test_sphere_rayleigh_quotient_second_order():
    """The discrete Rayleigh quotient Y^T K Y / Y^T A Y -> l(l+1)/R^2 = 6/R^2 at second order."""
    R = 1.5
    h, err = [], []
    for level in (2, 3, 4):
        m = shapes.sphere_trimesh(level, R)
        Y = 3.0 * (m.points[:, 2] / R) ** 2 - 1.0
        op = heat_operator(m, None, 1.0)
        rq = Y @ (op.K @ Y) / (Y @ (op.area * Y))
        h.append(m.mean_edge_length())
        err.append(abs(rq * R**2 - 6.0))
    assert 1.85 < _rate(h, err) < 2.15, (h, err)
    assert err[-1] < 1e-2  # measured 8.5e-3


def test_plane_grid_manufactured_second_order():
    """Eq. 9 on a non-uniform (stretched) plane grid: T = T0 + sin(pi x') sin(pi y') ...

    Manufactured: on the stretched unit square, u(x, y) = sin(pi X(x)) sin(pi Y(y)) is awkward,
    so use u = sin(pi x / Lx) sin(pi y / Ly) on [0, Lx] x [0, Ly], zero on the border, with
    q = k pi^2 (1/Lx^2 + 1/Ly^2) u. Border = supports (T0). Observed order 2.
    """
    k, T0 = 0.4, 0.3
    h, err = [], []
    for n in (11, 21, 41, 81):
        g = _mapped_grid(n)
        x, y = g.points[:, 0], g.points[:, 1]
        Lx, Ly = x.max(), y.max()
        u = np.sin(np.pi * x / Lx) * np.sin(np.pi * y / Ly)
        q = k * np.pi**2 * (1 / Lx**2 + 1 / Ly**2) * u
        s = make_heat_solve("steady", g, k, 1.0, g.boundary_nodes, T0=T0)
        T = s.advance(g.points, q, None)
        h.append(1.0 / (n - 1))
        err.append(np.abs(T - T0 - u).max())
    assert 1.9 < _rate(h, err) < 2.1, (h, err)
    assert err[-1] < 2e-4  # measured 1.60e-4 at 81 x 81


def test_grid_directional_conductivity_eq1():
    """Eq. 1 with k_u != k_v on a grid net: q = pi^2 (k_u/Lx^2 + k_v/Ly^2) u reproduces u."""
    g0 = _mapped_grid(41)
    g = GridMesh(g0.points * [1.0, 2.0, 1.0], g0.shape)  # Lx = 1, Ly = 2
    x, y = g.points[:, 0], g.points[:, 1]
    Lx, Ly = x.max(), y.max()
    u = np.sin(np.pi * x / Lx) * np.sin(np.pi * y / Ly)
    ku, kv = 2.0, 0.5
    q = np.pi**2 * (ku / Lx**2 + kv / Ly**2) * u
    k = np.column_stack([np.full(g.n_nodes, ku), np.full(g.n_nodes, kv)])
    T = make_heat_solve("steady", g, k, 1.0, g.boundary_nodes).advance(g.points, q, None)
    assert_allclose(T, u, rtol=0, atol=1e-3)  # measured 5.5e-4; swapping k_u, k_v gives 1.13


# ------------------------------------------------------------ grid vs triangle discretisation
def test_grid_and_triangle_nets_agree_on_a_plane():
    """On a tensor-product plane net, Eq. 9 (grid) and Eq. 11 (right triangles) coincide:

    the cotangent of the right angle is 0, w = 1/2 (dV- + dV+)/dU, and the Voronoi area is
    1/4 (dU- + dU+)(dV- + dV+) (docs/MODEL.md §2 (9)). Same steady field to rounding.
    """
    g = _mapped_grid(17)
    t = _tensor_trimesh(g)
    og, ot = heat_operator(g, None, 0.4), heat_operator(t, None, 0.4)
    assert_allclose(og.area, ot.area, rtol=1e-12)
    assert_allclose(og.area, g.control_areas(), rtol=1e-12)
    assert_allclose(og.K.toarray(), ot.K.toarray(), rtol=0, atol=1e-12 * abs(og.K).max())
    q = np.zeros(g.n_nodes)
    q[g.nearest_node((0.5, 0.5, 0.0))] = 1.0
    Tg = make_heat_solve("steady", g, 0.4, 1.0, g.boundary_nodes).advance(None, q, None)
    Tt = make_heat_solve("steady", t, 0.4, 1.0, t.boundary_nodes).advance(None, q, None)
    assert_allclose(Tg, Tt, rtol=1e-10)


def test_grid_and_triangle_nets_on_a_curved_surface():
    """Sphere, Y_2^0, the same ring nodes: the triangle net (Eq. 11) and the grid net with
    grid_form="midpoint" converge at about second order and agree with each other to
    discretisation error; the printed grid form (Eq. 9: chord spacings, node dual length on
    both faces, no metric term) does not converge: its error stays O(1) under refinement."""
    S = shapes.Superquadric(a=(1.0, 1.0, 1.0), eps=(1.0, 1.0))
    err = {"printed": [], "midpoint": [], "tri": []}
    gap, h = [], []
    for n_v in (10, 20, 40):
        g = shapes.superquadric_grid(S, 2 * n_v, n_v)
        t = shapes.superquadric_trimesh(S, 2 * n_v, n_v)
        T = {}
        for key, m, form in (("printed", g, "printed"), ("midpoint", g, "midpoint"),
                             ("tri", t, "printed")):
            Y = 3.0 * m.points[:, 2] ** 2 - 1.0
            s = make_heat_solve("steady", m, 1.0, 1.0, [0], T0=Y[0], grid_form=form)
            T[key] = s.advance(None, 6.0 * Y, None)[: g.n_nodes]
            err[key].append(np.abs(T[key] - Y[: g.n_nodes]).max())
        gap.append(np.abs(T["midpoint"] - T["tri"]).max())
        h.append(np.pi / n_v)
    assert 1.7 < _rate(h, err["tri"]) < 2.2, err
    assert 1.6 < _rate(h, err["midpoint"]) < 2.2, err
    assert err["tri"][-1] < 0.05  # measured 0.041
    assert err["midpoint"][-1] < 0.04  # measured 0.031
    assert 1.7 < _rate(h, gap) < 2.3, gap
    assert gap[-1] < 0.015, gap  # measured 0.0132
    assert min(err["printed"]) > 1.0, err  # measured ~14.9 at every level


def test_grid_forms_coincide_on_a_flat_tensor_net():
    g = _mapped_grid(9)
    a = heat_operator(g, None, 0.4).K.toarray()
    b = heat_operator(g, None, 0.4, grid_form="midpoint").K.toarray()
    assert_allclose(a, b, rtol=0, atol=1e-12 * np.abs(a).max())


# ------------------------------------------------------------------------ anisotropy forms
def _plane_problem(n=15):
    t = shapes.plane_trimesh(n, n, size=(1.0, 1.0))
    q = np.zeros(t.n_nodes)
    q[shapes.centre_node(t)] = 1.0
    return t, q


def test_f1_isotropic_steady_temperature_scales_as_one_over_k():
    """docs/MODEL.md §3 F1 prerequisite: T - T0 is proportional to 1/k (so k T is k-free)."""
    t, q = _plane_problem()
    T1 = make_heat_solve("steady", t, 0.4, 1.0, t.boundary_nodes).advance(None, q, None)
    T2 = make_heat_solve("steady", t, 4.0, 1.0, t.boundary_nodes).advance(None, q, None)
    assert_allclose(0.4 * T1, 4.0 * T2, rtol=1e-12, atol=0)
    assert T1.max() > 1e-3


def test_literal_and_conservative_agree_for_uniform_k():
    t, q = _plane_problem()
    kw = dict(supports=t.boundary_nodes, capacity=1.0)
    Tl = make_heat_solve("steady", t, 0.4, anisotropy="literal", **kw).advance(None, q, None)
    Tc = make_heat_solve("steady", t, 0.4, anisotropy="conservative", **kw).advance(None, q, None)
    Ti = make_heat_solve("steady", t, 0.4, anisotropy="isotropic", **kw).advance(None, q, None)
    assert_allclose(Tl, Tc, rtol=1e-12)
    assert_allclose(Ti, Tc, rtol=1e-12)


def test_literal_and_conservative_differ_for_per_node_k_f5():
    """Per-node k (a low-k block, k = 0.01 as in Fig. 4): the forms differ. The literal form
    (Eq. 12) solves Lap(kT) = -q, so k T equals the uniform k = 1 field (docs/MODEL.md §3 F5)."""
    t, q = _plane_problem()
    x, y = t.points[:, 0], t.points[:, 1]
    k = np.where((x > 0.1) & (y > 0.1), 0.01, 1.0)
    kw = dict(supports=t.boundary_nodes, capacity=1.0)
    Tl = make_heat_solve("steady", t, k, anisotropy="literal", **kw).advance(None, q, None)
    Tc = make_heat_solve("steady", t, k, anisotropy="conservative", **kw).advance(None, q, None)
    T1 = make_heat_solve("steady", t, 1.0, **kw).advance(None, q, None)
    assert np.abs(Tl - Tc).max() > 0.5 * np.abs(Tc).max()
    assert_allclose(k * Tl, T1, rtol=1e-10, atol=1e-14)
    assert not np.allclose(k * Tc, T1, rtol=0.05)


def test_conservative_edge_conductivity_is_harmonic_mean():
    """K_ij = -2 k_i k_j / (k_i + k_j) w_ij off the diagonal, rows sum to 0 (MODEL.md §3 F5)."""
    m = shapes.sphere_trimesh(1)
    k = np.random.default_rng(3).uniform(0.1, 2.0, m.n_nodes)
    op = heat_operator(m, None, k, "conservative")
    i, j = m.edges.T
    kij = 2 * k[i] * k[j] / (k[i] + k[j])
    assert_allclose(op.edge_conductivity, kij, rtol=1e-14)
    assert_allclose(np.asarray(op.K[i, j]).ravel(), -kij * m.edge_weights(), rtol=1e-12)
    assert_allclose(op.K @ np.ones(m.n_nodes), 0.0, atol=1e-12 * abs(op.K).max())
    assert abs(op.K - op.K.T).max() < 1e-14 * abs(op.K).max()


def test_literal_rows_carry_each_nodes_conductivity_eq10():
    """Eq. 10: row (i, j) of the grid net is k_nb T_nb / (dU (dU- + dU+)) ... - k_ij T_ij (...),
    i.e. K_rc = -k_c omega_rc and K_rr = k_r sum omega (times 2 A_i, see conduction)."""
    g = _mapped_grid(6)
    k = np.random.default_rng(4).uniform(0.5, 2.0, g.n_nodes)
    op = heat_operator(g, None, k, "literal")
    op1 = heat_operator(g, None, 1.0)
    W = -op1.K.toarray()
    np.fill_diagonal(W, 0.0)
    Kl = op.K.toarray()
    off = ~np.eye(g.n_nodes, dtype=bool)
    assert_allclose(Kl[off], -(W * k[None, :])[off], rtol=1e-12, atol=1e-15)
    assert_allclose(np.diag(Kl), k * W.sum(axis=1), rtol=1e-12)
    # interior node, printed coefficients: 2 A_i k_{i+1,j} / (dU_i (dU_{i-1} + dU_i))
    node = 2 * 6 + 2
    um, up, vm, vp = (s[node] for s in g.spacings())
    A = 0.25 * (um + up) * (vm + vp)
    nb = g.u_plus[node]
    assert_allclose(-Kl[node, nb], 2 * A * k[nb] / (up * (um + up)), rtol=1e-12)
    assert_allclose(Kl[node, node], 2 * A * k[node] * (1 / (um * up) + 1 / (vm * vp)), rtol=1e-12)


# ---------------------------------------------------------------------- mesh quality, errors
def test_negative_cotangent_weights_warn_and_clamp():
    m = shapes.superquadric_trimesh(split="checkerboard")  # the paper-literal net is obtuse
    w = m.edge_weights()
    n_neg = int((w < -1e-10 * np.abs(w).mean()).sum())
    assert n_neg == 144
    with pytest.warns(MeshQualityWarning, match=f"{n_neg} edge"):
        op = heat_operator(m, None, 1.0)
    assert op.n_negative_weights == n_neg
    with warnings.catch_warnings():
        warnings.simplefilter("error", MeshQualityWarning)
        again = heat_operator(m, None, 2.0)  # the same mesh: warned once already
        opc = heat_operator(m, None, 1.0, weights="clamped")
        flipped = heat_operator(m.delaunay_flipped(), None, 1.0)
        default = heat_operator(shapes.superquadric_trimesh(), None, 1.0)
    assert again.n_negative_weights == n_neg  # still counted
    off = opc.K - sp.diags(opc.K.diagonal())
    assert off.max() <= 0.0
    assert opc.n_negative_weights == 0
    assert flipped.n_negative_weights == 0
    assert default.n_negative_weights == 0  # the default net is Delaunay
    with pytest.warns(MeshQualityWarning, match=f"{n_neg} edge"):  # another mesh object warns
        heat_operator(shapes.superquadric_trimesh(split="checkerboard"), None, 1.0)


@pytest.mark.parametrize("mesh", ["cushion", "icosphere"])
def test_intrinsic_delaunay_equals_cotan_on_a_delaunay_net(mesh):
    """robust-laplacian's intrinsic Delaunay Laplacian is the cotangent Laplacian where the net
    is Delaunay already (the default cushion, an icosphere): same pattern, same values."""
    m = shapes.superquadric_trimesh() if mesh == "cushion" else shapes.sphere_trimesh(3, 0.05)
    a = heat_operator(m, None, 0.4)
    b = heat_operator(m, None, 0.4, weights="intrinsic_delaunay")
    assert b.K.nnz == a.K.nnz
    scale = np.abs(a.K.data).max()
    assert np.abs((a.K - b.K).toarray()).max() < 1e-12 * scale
    assert_allclose(b.area, a.area, rtol=1e-13)


def test_intrinsic_delaunay_weights_on_the_checkerboard_net():
    """The 144 non-Delaunay edges are flipped intrinsically: 144 couplings leave the mesh edges
    for the opposite vertex pairs; K stays symmetric with zero row sums, off-diagonals <= 0,
    and equals the cotangent operator of the extrinsically flipped net to 1e-3 (the quads are
    nearly planar)."""
    m = shapes.superquadric_trimesh(split="checkerboard")
    with warnings.catch_warnings():
        warnings.simplefilter("error", MeshQualityWarning)
        op = heat_operator(m, None, 1.0, weights="intrinsic_delaunay")
    asm = OperatorAssembler(m, 1.0, weights="intrinsic_delaunay")
    assert asm._intrinsic.n_extra == 144
    K = op.K.toarray()
    off = K - np.diag(np.diag(K))
    assert off.max() <= 0.0
    assert np.abs(K - K.T).max() < 1e-14
    assert np.abs(K.sum(axis=1)).max() < 1e-13
    ref = heat_operator(m.delaunay_flipped(), None, 1.0).K.toarray()
    assert np.abs(K - ref).max() < 1e-3 * np.abs(ref).max()
    assert op.n_negative_weights == 0


@pytest.mark.parametrize("weights", ["cotan", "intrinsic_delaunay"])
def test_intrinsic_delaunay_removes_the_maximum_principle_violation(weights):
    """Checkerboard cushion, heat put in at one end of its most negative edge, explicit steps:
    the signed cotangent weights push the other end below T0 (the maximum principle fails, by
    0.3 % of the peak here); the intrinsic-Delaunay weights never do."""
    m = shapes.superquadric_trimesh(split="checkerboard")
    w = m.edge_weights()
    i = int(m.edges[np.argmin(w), 0])
    q = np.zeros(m.n_nodes)
    q[i] = 1.0
    B = shapes.support_bottom(m)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MeshQualityWarning)
        ex = make_heat_solve("explicit", m, 0.4, 1.0, B, T0=0.0, weights=weights)
    T = [ex.advance(None, q, 0.5 * ex.explicit_bound()).copy() for _ in range(5)]
    low = min(t.min() for t in T) / max(t.max() for t in T)
    if weights == "cotan":
        assert low < -1e-9
    else:
        assert low >= 0.0


def test_intrinsic_delaunay_backends_agree_on_a_deformed_net():
    m = shapes.superquadric_trimesh(split="checkerboard")
    P = m.points * np.array([1.0, 1.0, 0.8]) + 1e-3 * np.sin(40 * m.points[:, [1, 2, 0]])
    a = OperatorAssembler(m, 0.4, weights="intrinsic_delaunay", backend="numba")
    b = OperatorAssembler(m, 0.4, weights="intrinsic_delaunay", backend="numpy")
    (da, aa, wa), (db, ab, _wb) = a.assemble(P), b.assemble(P)
    assert_allclose(da, db, rtol=1e-11, atol=1e-14)
    assert_allclose(aa, ab, rtol=1e-12)
    assert wa.min() >= 0.0


def test_bad_inputs_raise_named_errors():
    t, _ = _plane_problem(6)
    with pytest.raises(ParameterError, match="supports: empty"):
        make_heat_solve("steady", t, 1.0, 1.0, [])
    with pytest.raises(ParameterError, match="out of range"):
        make_heat_solve("steady", t, 1.0, 1.0, [t.n_nodes])
    k = np.ones(t.n_nodes)
    k[7] = 1e-7
    with pytest.raises(ParameterError, match="node 7"):
        make_heat_solve("steady", t, k, 1.0, t.boundary_nodes)
    k[7] = 0.5
    with pytest.raises(ParameterError, match="isotropic"):
        make_heat_solve("steady", t, k, 1.0, t.boundary_nodes, anisotropy="isotropic")
    with pytest.raises(ParameterError, match="T0"):
        make_heat_solve("steady", t, k, 1.0, t.boundary_nodes, T0=1.0, anisotropy="literal")
    with pytest.raises(ParameterError, match="anisotropy"):
        heat_operator(t, None, 1.0, "harmonic")
    with pytest.raises(ParameterError, match="conductivity"):
        heat_operator(t, None, np.ones((t.n_nodes, 2)))  # (k_u, k_v) only on grid nets
    with pytest.raises(ParameterError, match="capacity"):
        make_heat_solve("steady", t, 1.0, -1.0, t.boundary_nodes)


def test_component_without_support_is_an_error():
    a = shapes.plane_trimesh(4, 4, size=(1.0, 1.0))
    b = a.translated((3.0, 0.0, 0.0))
    two = SurfaceMesh(np.vstack([a.points, b.points]), np.vstack([a.faces, b.faces + a.n_nodes]))
    with pytest.raises(ParameterError, match=f"node {a.n_nodes} "):
        make_heat_solve("steady", two, 1.0, 1.0, [0])
    make_heat_solve("steady", two, 1.0, 1.0, [0, a.n_nodes])  # one support per component: ok


def test_isolated_node_is_a_mesh_error():
    K = sp.csr_matrix(np.array([[1.0, -1.0, 0.0], [-1.0, 1.0, 0.0], [0.0, 0.0, 0.0]]))
    with pytest.raises(MeshError, match="node 2 is isolated"):
        dirichlet_partition(K, [0])
    p = dirichlet_partition(K, [2, 0, 0])
    assert p.supports.tolist() == [0, 2]
    assert p.free.tolist() == [1]
    assert dirichlet_partition(K, np.array([True, False, True])).supports.tolist() == [0, 2]
    with pytest.raises(ParameterError, match="supports: empty"):
        dirichlet_partition(K, np.zeros(3, dtype=bool))


# ------------------------------------------------------------------------- backends, bound
@pytest.mark.parametrize("anisotropy", ["isotropic", "conservative", "literal"])
@pytest.mark.parametrize("net", ["grid", "grid_midpoint", "tri", "tri_clamped"])
def test_numba_and_numpy_assembly_agree(net, anisotropy):
    rng = np.random.default_rng(5)
    form = "midpoint" if net == "grid_midpoint" else "printed"
    if net.startswith("grid"):
        m = shapes.superquadric_grid(n_u=12, n_v=8)
        k = rng.uniform(0.5, 2.0, (m.n_nodes, 2))
        weights = "cotan"
    else:
        m = shapes.sphere_trimesh(2)
        k = rng.uniform(0.5, 2.0, m.n_nodes)
        weights = "clamped" if net == "tri_clamped" else "cotan"
    if anisotropy == "isotropic":
        k = 0.7
    P = m.points + 0.05 * m.mean_edge_length() * rng.standard_normal(m.points.shape)
    a1 = OperatorAssembler(m, k, anisotropy, weights, backend="numba", grid_form=form)
    a2 = OperatorAssembler(m, k, anisotropy, weights, backend="numpy", grid_form=form)
    d1, ar1, w1 = a1.assemble(P)
    d2, ar2, w2 = a2.assemble(P)
    assert_allclose(ar1, ar2, rtol=1e-12)
    assert_allclose(w1, w2, rtol=1e-10, atol=1e-12)
    assert_allclose(d1, d2, rtol=1e-10, atol=1e-12 * np.abs(d2).max())


def test_explicit_bound_formula_uniform_grid():
    """docs/MODEL.md §5: a h^2 / (4 k) on a uniform net (Eq. 9 as printed)."""
    g = shapes.plane_grid(9, 9, size=(0.8, 0.8))
    h, a, k = 0.1, 2.0, 0.4
    assert_allclose(explicit_heat_bound(g, None, k, a), a * h**2 / (4 * k), rtol=1e-12)
    t = shapes.plane_trimesh(9, 9, size=(0.8, 0.8))
    assert_allclose(explicit_heat_bound(t, None, k, a), a * h**2 / (4 * k), rtol=1e-12)
