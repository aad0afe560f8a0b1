"""Rigid punch under displacement control (docs/FEM.md §4): frictionless and bonded, the
reaction from the patch, the small-depth limit, SVK's stop naming the limit stretch."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from heatsim.errors import ParameterError, SolverError
from heatsim.geometry.shapes import superquadric_trimesh, support_bottom, top_node
from reference_fem import DisplacementLoad, contact_patch, radial_solid, solve_linear
from reference_fem.punch import cushion_punch, force_peak, punch_curve
from tests.conftest import MAT


@pytest.fixture(scope="module")
def coarse():
    s = superquadric_trimesh(n_u=10, n_v=10)
    solid = radial_solid(s, n_layers=2)
    return s, solid, support_bottom(s), contact_patch(s, top_node(s))


def test_force_peak():
    assert force_peak([0, 1, 2, 3]) is None
    assert force_peak([0, 1, 3, 2]) == 2
    assert force_peak([0, 2, 2]) is None


@pytest.mark.parametrize("order", [1, 2])
def test_punch_tends_to_linear_at_small_depth(coarse, order):
    s, solid, sup, patch = coarse
    d = 1e-6
    nh = punch_curve(solid, MAT, sup, patch, d, "bonded", "neo_hookean", order=order, n_steps=1)
    lin = solve_linear(solid, MAT, sup, patch, DisplacementLoad((0, 0, -d), "full"), order=order)
    assert_allclose(nh.force[-1], lin.force[-1], rtol=1e-4)
    assert_allclose(nh.displacement, [0, d], rtol=1e-12)


def test_neo_hookean_punch_to_30_percent_p1(coarse):
    s, solid, sup, patch = coarse
    H = np.ptp(s.points[:, 2])
    fr = punch_curve(solid, MAT, sup, patch, 0.3 * H, "frictionless", "neo_hookean", order=1,
                     n_steps=10)
    bo = punch_curve(solid, MAT, sup, patch, 0.3 * H, "bonded", "neo_hookean", order=1,
                     n_steps=10)
    for r in (fr, bo):
        assert r.model == "fem_neo_hookean"
        assert_allclose(r.displacement[-1], 0.3 * H, rtol=1e-12)
        assert np.all(np.diff(r.force) > 0)  # no force peak: neo-Hookean keeps stiffening
        assert r.info["force_peak"] is None
        assert r.info["stopped"] is None
        assert_allclose(r.contact_reaction[-1] + r.support_reaction[-1], 0.0,
                        atol=1e-7 * r.force[-1])
        assert min(r.info["min_detF"]) > 0
    # the bonded punch also holds the sides: stiffer at small depth (at large depth the
    # forces need not be ordered; only the stored energies are); within 5 % at 30 %
    assert bo.force[1] > fr.force[1] * 1.001
    assert_allclose(bo.force[-1], fr.force[-1], rtol=0.05)
    lateral = fr.surface_displacement[-1][patch.nodes, :2]
    assert np.abs(lateral).max() > 1e-4  # frictionless: the patch nodes slide
    assert_allclose(bo.surface_displacement[-1][patch.nodes, :2], 0.0, atol=1e-15)


def test_svk_punch_stops_naming_the_limit_stretch(coarse):
    s, solid, sup, patch = coarse
    H = np.ptp(s.points[:, 2])
    with pytest.raises(SolverError, match=r"load step \d+ .*smallest principal stretch reached "
                                          r"0\.[0-9]+.*1/sqrt\(3\) = 0\.5774"):
        punch_curve(solid, MAT, sup, patch, 0.3 * H, "frictionless", "svk", order=1, n_steps=10)
    r = punch_curve(solid, MAT, sup, patch, 0.3 * H, "frictionless", "svk", order=1, n_steps=10,
                    partial=True)
    assert "SVK Newton cannot go on" in r.info["stopped"]
    assert 1 < len(r.force) < 11
    assert r.info["principal_stretch"][-1][0] < 0.75


def test_punch_arguments_are_checked(coarse):
    s, solid, sup, patch = coarse
    with pytest.raises(ParameterError, match="punch mode"):
        punch_curve(solid, MAT, sup, patch, 1e-3, "sticky")
    with pytest.raises(ParameterError, match="punch depth"):
        punch_curve(solid, MAT, sup, patch, -1e-3)


@pytest.mark.slow
def test_cushion_reference_reaches_30_percent_neo_hookean():
    """The P2 reference cushion (25,239 DOFs) indented to 30 % (about 70 s)."""
    r = cushion_punch(0.3, "frictionless", "neo_hookean", order=2, n_steps=12)
    assert r.info["stopped"] is None
    assert_allclose(r.force[-1], 2.39, rtol=0.02)
