"""Metrics against FEM: exact values on constructed inputs (each fails when perturbed)."""

from __future__ import annotations

import numpy as np
import pytest

from experiments.run import metrics as M


def test_field_errors_exact():
    u_ref = np.zeros((4, 3))
    u = np.zeros((4, 3))
    u[0] = [0.0, 0.0, 0.2]  # one node off by 0.2, reference contact displacement 0.5
    rms, mx = M.field_errors(u, u_ref, -0.5)
    np.testing.assert_allclose([rms, mx], [0.2 / 2 / 0.5, 0.4], rtol=1e-14)
    rms2, _ = M.field_errors(u * 1.01, u_ref, -0.5)
    assert abs(rms2 - rms) > 1e-4


def test_curve_l2_zero_for_identical_and_exact_for_scaled_force():
    d = np.linspace(0, 1e-3, 30)
    f = 5.0 * d + 2e3 * d**2
    assert M.curve_l2_error(d, f, d, f) == pytest.approx(0.0, abs=1e-14)
    assert M.curve_l2_error(d, 1.1 * f, d, f) == pytest.approx(0.1, rel=1e-9)
    # sampled at other displacements, a linear curve interpolates exactly
    d2 = np.linspace(0, 2e-3, 7)
    assert M.curve_l2_error(d2, 5.0 * d2, d, 5.0 * d) == pytest.approx(0.0, abs=1e-12)


def test_stiffness_ratio_and_nonlinearity_index():
    d = np.linspace(0, 1.0, 101)
    assert M.stiffness_ratio(d, 2 * d, d, d) == pytest.approx(2.0, rel=1e-12)
    assert M.nonlinearity_index(d, 3 * d) == pytest.approx(0.0, abs=1e-12)
    # F = d^2 on [0, 1]: max |d^2 - d| = 1/4 at d = 1/2
    assert M.nonlinearity_index(d, d**2) == pytest.approx(0.25, rel=1e-12)
    # only the loading branch counts: an unloading tail does not change it
    d_cyc = np.concatenate([d, d[::-1]])
    f_cyc = np.concatenate([d**2, 0.5 * d[::-1] ** 2])
    assert M.nonlinearity_index(d_cyc, f_cyc) == pytest.approx(0.25, rel=1e-12)


def test_closest_point_interpolation_reproduces_a_linear_field():
    rng = np.random.default_rng(1)
    from heatsim.geometry.shapes import Superquadric, superquadric_grid, superquadric_trimesh

    sq = Superquadric()
    tri = superquadric_trimesh(sq, n_u=16, n_v=16)
    grid = superquadric_grid(sq, n_u=12, n_v=10)
    A = rng.normal(size=(3, 3))
    u_tri = tri.points @ A
    u = M.interpolate_on_surface(grid.points, tri.points, tri.faces, u_tri)
    # u is linear on each triangle, so at the closest point q it equals q A exactly and the
    # error at x is |(q - x) A| <= |q - x| ||A||_2 (q from interpolating the identity)
    q = M.interpolate_on_surface(grid.points, tri.points, tri.faces, tri.points)
    dist = np.linalg.norm(q - grid.points, axis=1)
    err = np.linalg.norm(u - grid.points @ A, axis=1)
    assert (err <= dist * np.linalg.norm(A, 2) * (1 + 1e-9) + 1e-15).all()
    assert dist.max() < 0.2 * tri.mean_edge_length()
    err_perturbed = np.linalg.norm(1.01 * u - grid.points @ A, axis=1)
    assert not (err_perturbed <= dist * np.linalg.norm(A, 2) * (1 + 1e-9) + 1e-15).all()
    # on the triangle nodes themselves it is exact
    u_nodes = M.interpolate_on_surface(tri.points, tri.points, tri.faces, u_tri)
    np.testing.assert_allclose(u_nodes, u_tri, rtol=0, atol=1e-12)
