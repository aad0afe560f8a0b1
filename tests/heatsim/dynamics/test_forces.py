"""Internal forces from the temperature field (Eq. 17-19, docs/MODEL.md §3 F2, §4 E/S, §5)."""

import numpy as np
import pytest
import scipy.sparse as sp
from numpy.testing import assert_allclose

from heatsim.dynamics.forces import (
    ThermalForceKernel,
    clamp_coefficients,
    edge_conductivity,
    saturate_temperature,
    signed_incidence,
    spring_forces,
    thermal_coefficients,
    thermal_forces,
    thermal_stiffness,
)
from heatsim.geometry.shapes import plane_trimesh, superquadric_trimesh


def _edge_incidence(edges, n):
    ne = len(edges)
    return sp.csr_matrix((np.ones(2 * ne), (edges.T.ravel(), np.r_[np.arange(ne), np.arange(ne)])),
                         shape=(n, ne))


def test_eq18_single_edge_by_hand():
    """f_ij = k (T_i - T_j)(P_j - P_i)/L^2, added to both ends (F2)."""
    P = np.array([[0.0, 0.0, 0.0], [0.3, 0.4, 0.0]])
    T = np.array([2.0, 0.5])
    edges = np.array([[0, 1]])
    g = thermal_forces(T, P, edges, _edge_incidence(edges, 2), 0.4)
    f = 0.4 * (2.0 - 0.5) * np.array([0.3, 0.4, 0.0]) / 0.25
    assert_allclose(g, [f, f], rtol=1e-14)
    # literal anisotropic: (k_i T_i - k_j T_j)
    k = np.array([0.4, 2.0])
    gl = thermal_forces(T, P, edges, _edge_incidence(edges, 2), k, anisotropy="literal")
    fl = (0.4 * 2.0 - 2.0 * 0.5) * np.array([0.3, 0.4, 0.0]) / 0.25
    assert_allclose(gl, [fl, fl], rtol=1e-14)
    # conservative: harmonic mean of k
    assert_allclose(edge_conductivity(k, edges), [2 * 0.4 * 2.0 / 2.4], rtol=1e-14)


def test_uniform_k_literal_equals_conservative():
    mesh = plane_trimesh(n_x=6, n_y=6)
    T = np.random.default_rng(0).random(mesh.n_nodes)
    a = thermal_forces(T, mesh.points, mesh.edges, mesh.incidence, 0.7)
    b = thermal_forces(T, mesh.points, mesh.edges, mesh.incidence,
                       np.full(mesh.n_nodes, 0.7), anisotropy="literal")
    assert_allclose(a, b, rtol=1e-12, atol=1e-14)


def test_uniform_temperature_gives_no_force():
    mesh = plane_trimesh(n_x=6, n_y=6)
    g = thermal_forces(np.full(mesh.n_nodes, 3.0), mesh.points, mesh.edges, mesh.incidence, 0.4)
    assert np.abs(g).max() == 0.0


def test_stiffness_bound_is_twice_sum_abs():
    mesh = plane_trimesh(n_x=5, n_y=5)
    rng = np.random.default_rng(1)
    T = rng.random(mesh.n_nodes)
    d = mesh.edge_vectors()
    c = thermal_coefficients(T, mesh.edges, np.einsum("ij,ij->i", d, d),
                             edge_conductivity(0.4, mesh.edges))
    K = thermal_stiffness(c, mesh.incidence)
    node = 12
    e = np.flatnonzero((mesh.edges == node).any(axis=1))
    assert_allclose(K[node], 2 * np.abs(c[e]).sum(), rtol=1e-14)


def test_saturation_and_clamp():
    """§4 S: T <- T0 + T_s sat((T - T0)/T_s), sat(x) = (|x+1| - |x-1|)/2; |f| <= f_max."""
    T = np.array([-5.0, 0.5, 1.0, 9.0])
    x = (T - 1.0) / 2.0
    assert_allclose(saturate_temperature(T, 1.0, 2.0), 1.0 + 2.0 * 0.5 * (np.abs(x + 1)
                    - np.abs(x - 1)), rtol=1e-14)
    c = np.array([10.0, -10.0, 0.1])
    L = np.array([1.0, 2.0, 1.0])
    clamp_coefficients(c, L, 3.0)
    assert_allclose(np.abs(c) * L, [3.0, 3.0, 0.1], rtol=1e-14)


def test_spring_forces_restore():
    """E: a stretched edge pulls its ends together (g_i = -k_s (L - L0) e_ij)."""
    P = np.array([[0.0, 0.0, 0.0], [1.5, 0.0, 0.0]])
    edges = np.array([[0, 1]])
    d = P[1:] - P[:1]
    g = spring_forces(d, np.array([1.5]), np.array([1.0]), 2.0, signed_incidence(edges, 2))
    assert_allclose(g, [[-1.0, 0, 0], [1.0, 0, 0]], rtol=1e-14)  # drive -g: 0 -> +x, 1 -> -x


@pytest.mark.filterwarnings("ignore::heatsim.errors.MeshQualityWarning")
@pytest.mark.parametrize("anisotropy", ["conservative", "literal"])
@pytest.mark.parametrize("weighted", [False, True])
@pytest.mark.parametrize("sat", [(None, None), (0.3, None), (None, 5e-4), (0.3, 50.0)])
def test_numba_kernel_matches_numpy(anisotropy, weighted, sat):
    """The fused numba kernel and the numpy reference agree within 1e-12 relative."""
    mesh = superquadric_trimesh()
    rng = np.random.default_rng(0)
    n = mesh.n_nodes
    T = rng.random(n)
    P = mesh.points + 1e-3 * rng.random((n, 3))
    k = 0.4 if anisotropy == "conservative" else rng.random(n) + 0.1
    w = mesh.edge_weights() if weighted else None
    kappa = rng.random(n)
    out = []
    for backend in ("numba", "numpy"):
        ker = ThermalForceKernel(mesh.edges, mesh.incidence, k, anisotropy, weights=w,
                                 T_sat=sat[0], f_max=sat[1], backend=backend)
        out.append((ker(T, P), ker(T, P, kappa=kappa, X=mesh.points), ker.stiffness(T, P)))
    for a, b in zip(out[0], out[1], strict=True):
        assert_allclose(a, b, rtol=1e-12, atol=1e-12 * np.abs(b).max())
