"""Hard cases of the FEM references (docs/FEM.md §2): Newton cut-back, inversion, locking at
nu = 0.49, and bad supports/contacts.

Already covered elsewhere (docs/HARD_CASES.md): Newton failure naming the load step
(tests/reference_fem/test_svk.py::test_newton_failure_names_the_load_step), inverted and
zero-volume tetrahedra named
(tests/reference_fem/test_solid.py::test_inverted_tet_is_an_error_naming_the_element,
::test_non_star_shaped_surface_is_an_error), the SVK dead-pressure limit point
(tests/reference_fem/test_patch.py::test_dead_pressure_beyond_the_svk_limit_is_a_limit_point), the
nodal point-load warning (tests/reference_fem/test_linear.py::test_point_load_warns).
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from heatsim.errors import ParameterError, SolverError
from heatsim.geometry.shapes import superquadric_trimesh, support_bottom, top_node
from reference_fem import ForceLoad, Material, NewtonOptions, radial_solid, solve_linear, solve_svk
from tests.conftest import MAT


@pytest.fixture(scope="module")
def blob():
    surface = superquadric_trimesh(n_u=10, n_v=10, split="checkerboard")
    return radial_solid(surface, n_layers=2), support_bottom(surface), top_node(surface)


def test_newton_failure_is_cut_back_and_converges_to_the_same_state(blob):
    """One SVK load step of 0.5 N with at most 5 Newton iterations: the full step fails, two
    halvings recover, and the end state equals the 25-iteration solve to 1e-6."""
    solid, sup, top = blob
    load = ForceLoad((0.0, 0.0, -0.5))
    cut = solve_svk(solid, MAT, sup, top, load, n_steps=1, options=NewtonOptions(max_iterations=5))
    assert cut.info["cutbacks"] == [2]
    assert max(cut.info["relative_residual"]) <= 1e-8
    assert min(cut.info["min_detF"]) > 0
    ref = solve_svk(solid, MAT, sup, top, load, n_steps=1)
    assert ref.info["cutbacks"] == [0]
    assert_allclose(cut.displacement, ref.displacement, rtol=1e-6)
    assert_allclose(cut.surface_displacement[-1], ref.surface_displacement[-1], rtol=0,
                    atol=1e-6 * abs(ref.displacement[-1]))
    # perturbed: with 3 iterations the cut-backs run out and the error names the load step
    with pytest.raises(SolverError, match=r"load step 1 \(load factor [0-9.e-]+\): relative "
                       r"residual [0-9.e+-]+ after cut-backs"):
        solve_svk(solid, MAT, sup, top, load, n_steps=1, options=NewtonOptions(max_iterations=3))


def test_load_that_would_invert_elements_is_a_named_solver_error(blob):
    """1 N on the coarse blob: the line search keeps det F > 0 and gives up; the error names
    the load step and load factor, no inverted state is returned."""
    solid, sup, top = blob
    with pytest.raises(SolverError, match=r"SVK Newton cannot go on at load step 1 \(load factor "
                       r"0\.[0-9]+\).*\((line search found no decrease|det F <= 0)"):
        solve_svk(solid, MAT, sup, top, ForceLoad((0.0, 0.0, -1.0)), n_steps=1,
                  options=NewtonOptions(max_iterations=6))


def test_nearly_incompressible_p1_locks_against_p2(blob):
    """nu = 0.49 vs 0.3 under the same patch load: P2 softens by (1 - nu^2)-like 0.80, P1
    over-stiffens on top of it (locking index P1/P2 of the nu-ratios ~0.94)."""
    solid, sup, top = blob
    u = {}
    for nu in (0.3, 0.49):
        for order in (1, 2):
            r = solve_linear(solid, Material(E=5.0e3, nu=nu), sup, top,
                             ForceLoad((0.0, 0.0, -0.05)), order=order)
            u[nu, order] = r.displacement[-1]
    assert all(v > 0 for v in u.values())
    assert u[0.3, 1] < u[0.3, 2]
    assert u[0.49, 1] < u[0.49, 2]
    ratio_p1 = u[0.49, 1] / u[0.3, 1]
    ratio_p2 = u[0.49, 2] / u[0.3, 2]
    assert_allclose(ratio_p2, 0.80, atol=0.02)
    locking = ratio_p1 / ratio_p2
    assert_allclose(locking, 0.943, atol=0.01)
    assert locking < 0.96  # P1 loses more stiffness-consistency than P2 as nu -> 0.5


def test_fem_with_empty_supports_is_refused(blob):
    solid, _, top = blob
    with pytest.raises(ParameterError, match="supports: empty"):
        solve_linear(solid, MAT, [], top, ForceLoad((0.0, 0.0, -0.05)))


def test_fem_contact_on_a_support_is_refused(blob):
    solid, sup, _ = blob
    with pytest.raises(ParameterError, match=rf"contact: node {int(sup[0])} is a support"):
        solve_linear(solid, MAT, sup, int(sup[0]), ForceLoad((0.0, 0.0, -0.05)))


def test_fem_support_out_of_range_is_a_named_parameter_error(blob):
    solid, sup, top = blob
    with pytest.raises(ParameterError, match=r"supports: node 9999 out of range \[0, 102\)"):
        solve_linear(solid, MAT, np.r_[sup, 9999], top, ForceLoad((0.0, 0.0, -0.05)))
