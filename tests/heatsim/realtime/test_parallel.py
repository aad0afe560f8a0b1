"""The parallel phases of the fused kernel (heatsim._compiled.step_phases) against the serial ones.

Tolerance: none. The force phase adds each node's edges in edge order from 0 whatever the
chunking (owner-computes: no atomic, no race), the other phases write each node from one loop
iteration, and the reductions are combined block by block in block order, so the parallel
copies give the same bits on 1 and 2 threads and as the serial copy (and as the edge scatter
of the serial kernel before the phases were split). Any difference is a defect.
"""

import warnings

import numpy as np
import pytest

import heatsim.realtime.fused as fused
from heatsim._compiled import step_phases as ph
from heatsim._compiled import whole_step as kernel
from heatsim._compiled._jit import MAX_THREADS, get_num_threads, set_num_threads
from heatsim.errors import MeshQualityWarning, ParameterError
from heatsim.geometry.shapes import superquadric_trimesh, support_bottom, top_node
from heatsim.model import HeatAnalogyModel
from heatsim.model.parameters import ModelOptions, ModelParameters
from heatsim.realtime.fused import FusedStepper

needs_two = pytest.mark.skipif(MAX_THREADS < 2, reason="numba's pool has one thread")
F = np.array([0.0, 0.0, -4e-3])


@pytest.fixture(scope="module")
def sq():
    # 3,202 nodes: two blocks of the node passes (BLOCK = 2048)
    mesh = superquadric_trimesh(n_u=80, n_v=40)
    return mesh, support_bottom(mesh), top_node(mesh)


@pytest.fixture
def small_blocks(monkeypatch):
    """Run the parallel copies on the small test mesh, with several node blocks."""
    monkeypatch.setattr(fused, "PARALLEL_MIN_NODES", 1)


def _model(sq, params=None, **opts):
    mesh, sup, c = sq
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MeshQualityWarning)
        return HeatAnalogyModel(mesh, sup, c, params or ModelParameters(),
                                ModelOptions(**opts))


def _state(m):
    st = m.state
    return [st.P, st.V, st.T, st.g, st.R, st.v2, st.reaction, m.heat.theta]


CASES = [
    dict(closure="A", heat="relaxation", heat_options=dict(refresh_tol=1e-3)),
    dict(closure="L", heat="relaxation", heat_options=dict(sweeps=3)),
    dict(closure="A", heat="relaxation", heat_options=dict(method="gauss_seidel", sweeps=2)),
    dict(closure="A", heat="explicit"),
    dict(closure="L", heat="steady"),
    dict(closure="A", heat="relaxation", integrator="symplectic_euler"),
]


@needs_two
@pytest.mark.parametrize("opts", CASES, ids=lambda o: f"{o['closure']}-{o['heat']}-"
                         f"{len(o.get('heat_options', {}))}-{o.get('integrator', 'fe')}")
def test_two_threads_equal_one(sq, small_blocks, opts):
    runs = []
    for threads in (1, 2):
        m = _model(sq, **opts)
        fs = FusedStepper(m, threads=threads)
        assert fs.parallel == (threads == 2)
        dt = 2.5 * m.heat.explicit_bound() if opts["heat"] == "explicit" else 2e-3
        fs.advance(F, dt, 30)
        fs.drive(dt, np.tile(F, (25, 1)) * np.linspace(1.0, 2.0, 25)[:, None], speed=True)
        runs.append((_state(m), fs.log_speed[:25].copy(), fs.stats["refreshes"]))
    assert np.abs(runs[0][0][0] - sq[0].points).max() > 0
    for a, b in zip(runs[0][0], runs[1][0], strict=True):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(runs[0][1], runs[1][1])  # block sums of the speeds
    assert runs[0][2] == runs[1][2]
    if opts["heat"] == "relaxation" and "refresh_tol" in opts.get("heat_options", {}):
        assert runs[0][2] > 0  # the run crosses re-assemblies of the heat operator


@needs_two
def test_two_threads_literal_anisotropy_displacement_control(sq, small_blocks):
    mesh = sq[0]
    k = 0.2 + 0.4 * (mesh.points[:, 0] > 0)
    runs = []
    for threads in (1, 2):
        m = _model(sq, ModelParameters(conductivity=k), closure="A", heat="relaxation",
                   anisotropy="literal")
        fs = FusedStepper(m, threads=threads)
        c, X_c = m.contact, mesh.points[m.contact]
        targets = X_c + np.outer(np.arange(1, 31), [0.0, 0.0, -1e-5])
        vel = np.diff(np.vstack([X_c, targets]), axis=0) / 1e-3
        fs.drive(1e-3, m.K_H * (targets - X_c), targets, vel)
        runs.append(_state(m) + [fs.log_force[:30].copy(), m.P[c].copy()])
    for a, b in zip(*runs, strict=True):
        np.testing.assert_array_equal(a, b)


@needs_two
def test_two_threads_active_region(sq, small_blocks):
    runs = []
    for threads in (1, 2):
        m = _model(sq, closure="A", heat="relaxation")
        fs = FusedStepper(m, threads=threads)
        region = np.linalg.norm(m.X - m.X[m.contact], axis=1) < 6 * m.L_bar
        fs.set_region(region)
        assert fs.ghost.size > 0
        fs.advance(F, 2e-3, 40)
        runs.append(_state(m))
    for a, b in zip(*runs, strict=True):
        np.testing.assert_array_equal(a, b)


def _scatter_reference(P, T, edges, k):
    """g of Eq. 19 by the edge scatter in edge order (the serial kernel's order)."""
    g = np.zeros_like(P)
    for a, b in edges:
        d = P[b] - P[a]
        c = k * (T[a] - T[b]) / float(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
        f = c * d
        g[a] += f
        g[b] += f
    return g


@needs_two
@pytest.mark.parametrize("n_chunks", [1, 2, 3, 7])
def test_force_chunks_equal_the_edge_scatter(sq, n_chunks):
    """Every chunking, serial or parallel copy, 1 or 2 threads: the scatter's bits."""
    mesh = sq[0]
    rng = np.random.default_rng(3)
    P = mesh.points + 1e-4 * rng.standard_normal(mesh.points.shape)
    T = rng.random(mesh.n_nodes)
    n, e = mesh.n_nodes, mesh.edges
    nodes, elist = np.arange(n, dtype=np.int64), np.arange(len(e), dtype=np.int64)
    ch = kernel.edge_chunks(e, nodes, elist, n_chunks, np.full(len(e), 0.4), np.zeros(n),
                            False)
    ref = _scatter_reference(P, T, e, 0.4)
    old = get_num_threads()
    try:
        for threads in (1, 2):
            set_num_threads(threads)
            for force in (ph.force_s, ph.force_p):
                g = np.full((n, 3), np.nan)
                force(P, T, 1.0, 0.0, ch, g, nodes, True)
                np.testing.assert_array_equal(g, ref)
    finally:
        set_num_threads(old)


@needs_two
def test_node_phases_one_and_two_threads(sq):
    """The parallel update phase on 1 and 2 threads: same state and reduction rows."""
    m = _model(sq, closure="A", heat="relaxation")
    fs = FusedStepper(m)
    fs.advance(F, 2e-3, 20)
    n = m.n
    nodes = np.arange(n, dtype=np.int64)
    out = []
    old = get_num_threads()
    try:
        for threads, update in ((1, ph.update_s), (1, ph.update_p), (2, ph.update_p)):
            set_num_threads(threads)
            P, V, g = m.P.copy(), m.V.copy(), m.g.copy()
            red = kernel.reduction_rows(n)
            update(P, V, g, (m.X, 1.0 / m.masses, m.damping, ~m.free, False),
                   (True, m.kappa), m.contact, F, False, np.zeros(3), np.zeros(3), 2e-3,
                   m.X, n, nodes, True, True, m.masses, True, red)
            out.append((P, V, g, red))
    finally:
        set_num_threads(old)
    assert len(out[0][3]) > 1  # several blocks
    for other in out[1:]:
        for a, b in zip(out[0], other, strict=True):
            np.testing.assert_array_equal(a, b)


def test_threads_are_validated(sq):
    m = _model(sq, closure="A", heat="relaxation")
    with pytest.raises(ParameterError, match="threads"):
        FusedStepper(m, threads=0)
    with pytest.raises(ParameterError, match="threads"):
        FusedStepper(m, threads=MAX_THREADS + 1)
    fs = FusedStepper(m, threads=MAX_THREADS)
    assert fs.parallel is False  # below PARALLEL_MIN_NODES: the serial copies
