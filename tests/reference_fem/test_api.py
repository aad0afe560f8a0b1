"""The FEM API of issue 12: solids from arrays, per-component and moving supports, several
loads in one solve, the full solution at any point, checked contact ids."""

from __future__ import annotations

import numpy as np
import pytest
import skfem
from numpy.testing import assert_allclose

from heatsim.errors import MeshError, ParameterError
from heatsim.geometry.shapes import superquadric_trimesh, support_bottom, top_node
from reference_fem import (
    BodyForce,
    ContactPatch,
    DisplacementLoad,
    ForceLoad,
    Material,
    Pressure,
    Support,
    SurfaceTraction,
    boundary_conditions,
    neo_hookean_uniaxial_lateral_stretch,
    neo_hookean_uniaxial_stress,
    radial_solid,
    solid_from_arrays,
    solve_linear,
    solve_neo_hookean,
    vector_basis,
)
from reference_fem.punch import punch_curve
from tests.conftest import MAT
from tests.reference_fem.test_patch import dead_pressure

SIDE = 0.02


@pytest.fixture(scope="module")
def cube():
    m = skfem.MeshTet.init_tensor(*(np.linspace(0, SIDE, 4),) * 3)
    solid = solid_from_arrays(m.p.T, m.t.T)
    S = solid.surface.points
    faces = {name: np.flatnonzero(np.abs(S[:, k] - v) < 1e-12)
             for name, k, v in [("x0", 0, 0), ("y0", 1, 0), ("z0", 2, 0), ("z1", 2, SIDE)]}
    return solid, faces


def test_solid_from_arrays(cube):
    solid, _ = cube
    assert solid.kind == "arrays"
    assert solid.surface.n_nodes == 4**3 - 2**3  # the boundary nodes of a 3x3x3 cube
    assert_allclose(solid.surface.signed_volume(), SIDE**3, rtol=1e-12)  # outward faces
    assert_allclose(solid.points[solid.surface_to_fem], solid.surface.points, rtol=0, atol=0)
    with pytest.raises(MeshError, match="tetrahedron 0 has a vertex index out of range"):
        solid_from_arrays(solid.points, np.array([[0, 1, 2, 10**6]]))


def symmetric_supports(faces):
    """Three symmetry planes x = 0, y = 0, z = 0 (rollers): the cube may contract freely."""
    return [Support(faces["x0"], "x"), Support(faces["y0"], "y"), Support(faces["z0"], (2,))]


@pytest.mark.parametrize("order", [1, 2])
def test_rollers_and_frictionless_punch_give_uniaxial_stress(cube, order):
    """A frictionless punch on z = SIDE over symmetry rollers is a uniaxial compression test:
    linear u = (nu d x, nu d y, -d z) / SIDE; neo-Hookean the closed form with l2 from P22 = 0."""
    solid, faces = cube
    d = 0.3 * SIDE
    lin = solve_linear(solid, MAT, symmetric_supports(faces), faces["z1"],
                       DisplacementLoad((0, 0, -d * 1e-3), "direction"), order=order)
    X = solid.surface.points
    exact = 1e-3 * d / SIDE * np.c_[MAT.nu * X[:, 0], MAT.nu * X[:, 1], -X[:, 2]]
    assert_allclose(lin.surface_displacement[-1], exact, rtol=0, atol=1e-10 * d)
    assert_allclose(lin.force[-1], MAT.E * 1e-3 * d / SIDE * SIDE**2, rtol=1e-9)
    nh = punch_curve(solid, MAT, symmetric_supports(faces), faces["z1"], d, "frictionless",
                     "neo_hookean", order=order, n_steps=3)
    l1 = 1 - d / SIDE
    l2 = neo_hookean_uniaxial_lateral_stretch(l1, MAT)
    u = nh.surface_displacement[-1]
    assert_allclose(u, np.c_[(l2 - 1) * X[:, :2], (l1 - 1) * X[:, 2]], rtol=0, atol=1e-9 * d)
    assert_allclose(nh.force[-1], -neo_hookean_uniaxial_stress(l1, MAT) * SIDE**2, rtol=1e-8)
    # the roller reactions balance the punch (per support: x0, y0, z0)
    R = nh.info["support_reactions"][-1]
    assert_allclose(R[2, 2], nh.force[-1], rtol=1e-8)  # internal force on the z0 roller
    assert_allclose(R[0, 0], 0.0, atol=1e-8 * nh.force[-1])  # free lateral faces: no x force


def test_moving_support_is_a_prescribed_displacement(cube):
    """The same compression applied by a moving support instead of a contact load."""
    solid, faces = cube
    d = 1e-5
    sup = symmetric_supports(faces) + [Support(faces["z1"], "z", (0.0, 0.0, -d))]
    r = solve_linear(solid, MAT, sup, None, None, order=1)
    X = solid.surface.points
    exact = d / SIDE * np.c_[MAT.nu * X[:, 0], MAT.nu * X[:, 1], -X[:, 2]]
    assert_allclose(r.surface_displacement[-1], exact, rtol=0, atol=1e-10 * d)
    R = r.info["support_reactions"][-1]
    assert_allclose(R[3, 2], -MAT.E * d / SIDE * SIDE**2, rtol=1e-9)  # the top is pushed down
    assert_allclose(R.sum(axis=0), 0.0, atol=1e-9 * abs(R[3, 2]))
    with pytest.raises(ParameterError, match="prescribed twice with different displacements"):
        solve_linear(solid, MAT, sup + [Support(faces["z1"], "z")], None, None)
    with pytest.raises(ParameterError, match="no load given"):
        solve_linear(solid, MAT, symmetric_supports(faces), None, None)


@pytest.fixture(scope="module")
def cushion():
    s = superquadric_trimesh(n_u=10, n_v=10)
    return s, radial_solid(s, n_layers=2)


def test_several_loads_in_one_solve(cushion):
    s, solid = cushion
    sup, top = support_bottom(s), top_node(s)
    side = np.flatnonzero(s.points[:, 0] > 0.03)
    loads = [ForceLoad((0, 0, -0.05)), BodyForce((0.0, 0.0, -9.81 * 1000.0)),
             SurfaceTraction(side, (-20.0, 0.0, 0.0))]
    both = solve_linear(solid, MAT, sup, top, loads, order=1)
    parts = [solve_linear(solid, MAT, sup, top, loads[0], order=1),
             solve_linear(solid, MAT, sup, None, loads[1], order=1),
             solve_linear(solid, MAT, sup, None, loads[2], order=1)]
    assert_allclose(both.surface_displacement[-1], sum(p.surface_displacement[-1] for p in parts),
                    rtol=0, atol=1e-9 * np.abs(both.surface_displacement).max())
    assert_allclose(both.force[-1], 0.05, rtol=1e-12)  # the contact force alone
    basis = vector_basis(solid, 1)
    bc = boundary_conditions(solid, basis, sup, top, loads)
    total = np.bincount(np.arange(basis.N) % 3, weights=bc.f_ext)
    weight = 9.81 * 1000.0 * solid.surface.signed_volume()
    area = s.face_areas()[(np.isin(s.faces, side)).all(axis=1)].sum()
    assert_allclose(total, [-20.0 * area, 0.0, -0.05 - weight], rtol=1e-10, atol=1e-12)
    assert_allclose(both.support_reaction[-1], -total, rtol=1e-8, atol=1e-10)


def test_pressure_is_the_dead_pressure_load(cushion):
    s, solid = cushion
    basis = vector_basis(solid, 2)
    bc = boundary_conditions(solid, basis, support_bottom(s), None,
                             Pressure(np.arange(s.n_nodes), 250.0))
    assert_allclose(bc.f_ext, dead_pressure(basis, 250.0), rtol=0, atol=1e-14)


def test_full_solution_and_evaluation_anywhere(cushion):
    s, solid = cushion
    r = solve_neo_hookean(solid, MAT, support_bottom(s), top_node(s), ForceLoad((0, 0, -0.05)),
                          order=2, n_steps=2)
    assert r.solution.shape == (3, r.n_dofs)
    assert_allclose(r.displacement_at(s.points), r.surface_displacement[-1], rtol=0,
                    atol=1e-15)
    assert_allclose(r.displacement_at(s.points, step=1), r.surface_displacement[1], atol=1e-15)
    inner = 0.5 * s.points[:5]  # inside the star-shaped body
    u = r.displacement_at(inner)
    assert u.shape == (5, 3)
    assert np.isfinite(u).all()
    assert np.abs(u).max() > 0
    with pytest.raises(ParameterError, match="outside the solid"):
        r.displacement_at([[1.0, 1.0, 1.0]])


@pytest.mark.parametrize(
    ("contact", "message"),
    [([], r"contact: empty"), ([5, 9999], r"contact: node 9999 out of range \[0, 102\)"),
     (-1, r"contact: node -1 out of range"), ([-3, 4], r"contact: node -3 out of range"),
     (9999, r"contact: node 9999 out of range"), (2.5, r"contact: node id must be an integer"),
     (ContactPatch(101, np.array([101, 500]), np.array([0]), 1.0, 1.0),
      r"contact: node 500 out of range")],
)
def test_contact_ids_are_checked_like_support_ids(cushion, contact, message):
    s, solid = cushion
    with pytest.raises(ParameterError, match=message):
        solve_linear(solid, MAT, support_bottom(s), contact, ForceLoad((0, 0, -0.05)))


def test_bad_supports_and_loads_are_named():
    with pytest.raises(ParameterError, match="Support.components"):
        Support([1, 2], "w")
    with pytest.raises(ParameterError, match="Support.displacement"):
        Support([1], "z", (0, 0))
    with pytest.raises(ParameterError, match="BodyForce.density"):
        BodyForce((0, 0, 0))
    with pytest.raises(ParameterError, match="Pressure.pressure"):
        Pressure([1, 2, 3], float("nan"))
    m = Material(1.0, 0.3)
    assert m.lame[1] > 0
