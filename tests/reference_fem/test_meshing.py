"""The TetGen interior mesher: surface nodes first, conforming boundary, volumes, sizes,
quality against the radial layers (docs/FEM.md §3)."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from heatsim.errors import MeshError, ParameterError
from heatsim.geometry.shapes import plane_trimesh, superquadric_trimesh
from reference_fem import (
    build_solid,
    linear_stiffness,
    quality_report,
    reference_solid,
    solve_constrained,
    tetgen_solid,
    vector_basis,
)
from reference_fem.loads import node_set_dofs
from reference_fem.meshing import tetgen_switches
from reference_fem.quality import signed_volumes
from tests.conftest import MAT
from tests.reference_fem.test_patch import affine_values


@pytest.fixture(scope="module")
def surface():
    return superquadric_trimesh()


@pytest.fixture(scope="module")
def tet(surface):
    return tetgen_solid(surface)


def test_tetgen_keeps_the_surface_nodes_first(surface, tet):
    n = surface.n_nodes
    assert tet.kind == "tetgen"
    assert_array_equal(tet.surface_to_fem, np.arange(n))
    assert_allclose(tet.points[:n], surface.points, rtol=0, atol=0)
    assert_array_equal(np.sort(tet.mesh.boundary_nodes()), np.arange(n))
    m = tet.mesh
    bf = {tuple(sorted(t)) for t in m.facets[:, m.boundary_facets()].T.tolist()}
    assert bf == {tuple(sorted(t)) for t in surface.faces.tolist()}  # the net, unsplit
    vol = signed_volumes(tet.points, tet.tets)
    assert vol.min() > 0
    assert_allclose(vol.sum(), surface.signed_volume(), rtol=1e-12)
    assert tet.mesh.nvertices > n  # interior nodes were added


def test_max_volume_refines_the_interior(surface, tet):
    fine = tetgen_solid(surface, max_volume=1e-7)
    assert fine.n_tets > 2 * tet.n_tets
    inner = ~(fine.tets < surface.n_nodes).any(axis=1)  # 'Y': tets on the net are not split
    assert inner.sum() > fine.n_tets / 2
    vol = signed_volumes(fine.points, fine.tets[inner])
    assert np.median(vol) < 1e-7  # a target size: mesh optimisation may exceed it locally
    assert vol.max() < 2e-7
    assert_array_equal(fine.points[: surface.n_nodes], surface.points)


def test_quality_report_compares_the_meshers(surface, tet):
    radial = reference_solid(surface)
    qr, qt = quality_report(radial), quality_report(tet)
    # the radial core: every core tet (one per surface face) shares the centre node
    assert qr["max_tets_per_node"] == len(surface.faces) == 800
    assert qr["node_max_tets"] == radial.mesh.nvertices - 1
    assert qt["max_tets_per_node"] < 100
    for q in (qr, qt):
        assert 0 < q["min_dihedral_deg"] < 90
        assert q["n_dihedral_below_5deg"] >= 0


def test_affine_field_on_the_tetgen_solid(tet):
    """Patch test on the TetGen mesh (P1): an affine field imposed on the surface is
    reproduced inside (a valid, conforming mesh)."""
    basis = vector_basis(tet, 1)
    F0 = np.array([[0.01, 0.002, 0.0], [-0.003, 0.02, 0.001], [0.0, 0.004, -0.01]]) + np.eye(3)
    dofs = node_set_dofs(basis, tet.surface_to_fem).ravel()
    u, _ = solve_constrained(linear_stiffness(basis, MAT), np.zeros(basis.N), dofs,
                             affine_values(basis, dofs, F0), "direct", basis)
    exact = affine_values(basis, np.arange(basis.N), F0)
    assert_allclose(u, exact, rtol=0, atol=1e-10 * np.abs(exact).max())


def test_build_solid_and_errors(surface):
    assert build_solid(surface, "radial", n_layers=2).kind == "radial"
    assert build_solid(surface, "tetgen", min_ratio=2.0).kind == "tetgen"
    with pytest.raises(ParameterError, match="mesher must be one of"):
        build_solid(surface, "gmsh")
    with pytest.raises(ParameterError, match="max_volume"):
        tetgen_switches(max_volume=-1.0)
    with pytest.raises(ParameterError, match="min_ratio"):
        tetgen_switches(min_ratio=0.5)
    assert tetgen_switches(1e-7, 1.4, 12) == "pYq1.4/12a1e-07Q"
    with pytest.raises(MeshError, match="closed surface"):
        tetgen_solid(plane_trimesh(4, 4))
