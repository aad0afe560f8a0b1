"""Hard meshes (docs/MODEL.md §6): each is either handled within tolerance or a named MeshError.

Already covered elsewhere (docs/HARD_CASES.md): slivers, non-manifold edges, inconsistent
orientation on a tetrahedron, a node in no face, coincident nodes
(tests/heatsim/geometry/test_mesh.py::test_invalid_meshes_are_named); negative cotangent
weights warn, clamp and flip
(tests/heatsim/heat/test_operators.py::test_negative_cotangent_weights_warn_and_clamp); a component
without support and an isolated node in the heat solve (tests/heatsim/heat/test_operators.py::
test_component_without_support_is_an_error, ::test_isolated_node_is_a_mesh_error).
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from numpy.testing import assert_allclose

from heatsim.errors import MeshError, MeshQualityWarning, ParameterError
from heatsim.geometry import shapes
from heatsim.geometry.mesh import GridMesh, SurfaceMesh
from heatsim.heat.operators import explicit_heat_bound
from heatsim.heat.solves import make_heat_solve
from heatsim.model import HeatAnalogyModel
from heatsim.model.parameters import ModelOptions
from heatsim.model.protocols import StepHold
from tests.conftest import PARAMS


def test_degenerate_collinear_face_is_named():
    """Zero area (three collinear nodes): the area test fires before the angle test."""
    P = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [0, 1, 0]], dtype=float)
    F = [[0, 1, 3], [1, 0, 2]]
    with pytest.raises(MeshError, match=r"face 1 \[1, 0, 2\] is degenerate: area 0 <"):
        SurfaceMesh(P, F)
    P[2] = [0.5, -1.0, 0.0]  # perturbed: node 2 off the line, a valid two-face patch
    assert SurfaceMesh(P, F).n_faces == 2


def test_sliver_just_above_one_degree_is_accepted_and_below_is_named():
    """The 1-degree threshold of §6, checked on both sides (tan 1.01 deg vs tan 0.99 deg)."""
    ok = np.tan(np.radians(1.01)) * 0.5
    SurfaceMesh([[0, 0, 0], [1, 0, 0], [0.5, ok, 0]], [[0, 1, 2]])
    thin = np.tan(np.radians(0.99)) * 0.5
    with pytest.raises(MeshError, match=r"face 0 \[0, 1, 2\] is a sliver: smallest angle 0.99"):
        SurfaceMesh([[0, 0, 0], [1, 0, 0], [0.5, thin, 0]], [[0, 1, 2]])


def _duplicated_pole(m: SurfaceMesh):
    """Append a copy of the north pole and hang half of its fan on the copy."""
    top = m.n_nodes - 1
    P = np.vstack([m.points, m.points[top]])
    F = m.faces.copy()
    fan = np.flatnonzero((F == top).any(axis=1))
    half = fan[: len(fan) // 2]
    F[half] = np.where(F[half] == top, m.n_nodes, F[half])
    return P, F


def test_duplicated_pole_nodes_are_named_coincident():
    m = shapes.superquadric_trimesh(n_u=8, n_v=6)
    P, F = _duplicated_pole(m)
    n = m.n_nodes
    with pytest.raises(MeshError, match=rf"nodes {n - 1} and {n} are coincident .*merge them"):
        SurfaceMesh(P, F)
    P[n, 2] += 0.5 * m.mean_edge_length()  # perturbed: two distinct nodes are no longer an
    split = SurfaceMesh(P, F)  # error; the split fan is a valid open surface with a slit
    assert not split.is_closed
    assert split.boundary_nodes.size > 0


def test_grid_with_a_duplicated_node_is_named():
    g = shapes.plane_grid(4, 4)
    P = g.points.copy()
    P[5] = P[6]
    with pytest.raises(MeshError, match="nodes 5 and 6 are coincident"):
        GridMesh(P, (4, 4))
    GridMesh(g.points, (4, 4))  # unperturbed: valid


def test_flipped_face_on_a_closed_superquadric_is_named():
    m = shapes.superquadric_trimesh(n_u=8, n_v=6)
    F = m.faces.copy()
    F[3] = F[3, [0, 2, 1]]
    with pytest.raises(MeshError, match=r"inconsistent orientation across edge \(\d+, \d+\) "
                       r"between faces \[3, \d+\]"):
        SurfaceMesh(m.points, F)


def test_node_with_no_neighbour_is_named():
    m = shapes.plane_trimesh(4, 4)
    P = np.vstack([m.points, [[0.5, 0.5, 0.5]]])
    with pytest.raises(MeshError, match=f"node {m.n_nodes} belongs to no face"):
        SurfaceMesh(P, m.faces)


def test_component_without_support_is_refused_by_the_model():
    """Two disjoint plates, supports on the first only: the model names the second."""
    a = shapes.plane_trimesh(5, 5, size=(0.1, 0.1))
    b = a.translated((0.3, 0.0, 0.0))
    two = SurfaceMesh(np.vstack([a.points, b.points]), np.vstack([a.faces, b.faces + a.n_nodes]))
    with pytest.raises(ParameterError, match=rf"component of node {a.n_nodes} \(25 nodes\) "
                       "holds no Dirichlet node"):
        HeatAnalogyModel(two, a.boundary_nodes, 12, PARAMS)
    sup = np.r_[a.boundary_nodes, b.boundary_nodes + a.n_nodes]
    HeatAnalogyModel(two, sup, 12, PARAMS)  # one support set per component: accepted


def test_obtuse_triangles_warn_and_the_model_stays_finite():
    """The checkerboard cushion has negative cotangent weights: a MeshQualityWarning naming
    the count, and a finite, pinned result; clamped weights run without a warning, and so does
    the default (Delaunay) net."""
    m = shapes.superquadric_trimesh(n_u=10, n_v=10, split="checkerboard")
    w = m.edge_weights()
    n_neg = int((w < -1e-10 * np.abs(w).mean()).sum())
    assert n_neg > 0
    sup, top = shapes.support_bottom(m), shapes.top_node(m)
    with pytest.warns(MeshQualityWarning, match=rf"{n_neg} edge\(s\) with negative cotangent"):
        mdl = HeatAnalogyModel(m, sup, top, PARAMS, ModelOptions(geometry="rest"))
    tr = mdl.simulate(StepHold(0.02, 0.05))
    assert tr.status == "ok"
    assert np.isfinite(tr.final_positions).all()
    assert_allclose(tr.final_positions[sup], m.points[sup], rtol=0, atol=0)
    assert tr.displacement[-1] > 0
    with warnings.catch_warnings():
        warnings.simplefilter("error", MeshQualityWarning)
        HeatAnalogyModel(m, sup, top, PARAMS, ModelOptions(geometry="rest",
                                                            heat_options={"weights": "clamped"}))
        d = shapes.superquadric_trimesh(n_u=10, n_v=10)
        HeatAnalogyModel(d, shapes.support_bottom(d), shapes.top_node(d), PARAMS,
                         ModelOptions(geometry="rest"))


def test_very_fine_mesh_explicit_heat_step_collapses_and_the_substeps_follow():
    """Halving h divides the explicit heat bound by 4 (§5, a h^2 / 4k); the explicit solve
    sub-steps automatically and still reaches the steady field."""
    coarse = shapes.plane_trimesh(9, 9, size=(1.0, 1.0))
    fine = shapes.plane_trimesh(17, 17, size=(1.0, 1.0))
    b_c = explicit_heat_bound(coarse, None, 0.4, 1.0)
    b_f = explicit_heat_bound(fine, None, 0.4, 1.0)
    assert_allclose(b_c / b_f, 4.0, rtol=1e-10)
    q = np.zeros(fine.n_nodes)
    q[shapes.centre_node(fine)] = 1.0
    steady = make_heat_solve("steady", fine, 0.4, 1.0, fine.boundary_nodes).advance(None, q, None)
    ex = make_heat_solve("explicit", fine, 0.4, 1.0, fine.boundary_nodes)
    dt = 40.0 * b_c  # a step sized for the coarse mesh: 160 x the fine bound
    for _ in range(30):
        T = ex.advance(None, q, dt)
    assert ex.stats["substeps"] == 30 * int(np.ceil(dt / (0.9 * b_f)))
    assert np.isfinite(T).all()
    assert_allclose(T, steady, rtol=0, atol=1e-6 * steady.max())
