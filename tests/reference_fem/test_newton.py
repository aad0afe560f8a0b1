"""Newton control: the slender cantilever in one load step, the energy merit with a Dirichlet
increment, the per-sub-step cut-back budget, and the iteration / wall-time budget."""

from __future__ import annotations

import time

import numpy as np
import pytest
import skfem
from numpy.testing import assert_allclose

from heatsim.errors import ParameterError, SolverError
from heatsim.geometry.shapes import superquadric_trimesh, support_bottom, top_node
from reference_fem import (
    DisplacementLoad,
    ElasticityAssembler,
    ForceLoad,
    Material,
    NewtonOptions,
    boundary_conditions,
    radial_solid,
    solid_from_arrays,
    solve_nonlinear,
    solve_svk,
    vector_basis,
)
from reference_fem import linesearch as ls
from reference_fem.newton import TangentSystem
from tests.conftest import MAT

E_BEAM, L, B = 1.0e6, 1.0, 0.05
P_TIP = E_BEAM * B**4 / 12 / L**2  # P L^2 / (E I) = 1
# Bisshopp & Drucker (1945) elastica for P L^2 / EI = 1: tip deflection / L
ELASTICA_W, ELASTICA_U = 0.30172, 0.05643


@pytest.fixture(scope="module")
def cantilever():
    """20 x 1 x 1 hexahedra of 6 tets each (MeshTet.init_tensor), L = 1, section 0.05^2."""
    m = skfem.MeshTet.init_tensor(np.linspace(0, L, 21), np.linspace(0, B, 2),
                                  np.linspace(0, B, 2))
    solid = solid_from_arrays(m.p.T, m.t.T)
    S = solid.surface.points
    return solid, np.flatnonzero(S[:, 0] < 1e-12), np.flatnonzero(S[:, 0] > L - 1e-12)


def test_cantilever_tip_load_converges_in_one_step(cantilever):
    """Issue 12: the old residual line search stopped at load factor 0.73; plain Newton
    takes 7 iterations. Energy search + watchdog: at most 15, no cut-back."""
    solid, clamp, tip = cantilever
    r = solve_nonlinear(solid, Material(E_BEAM, 0.0), clamp, tip, ForceLoad((0, 0, -P_TIP)),
                        order=2, n_steps=1)
    assert r.newton_iterations.tolist()[0] <= 15
    assert r.info["cutbacks"] == [0]
    assert r.info["substeps"] == [1]
    u_tip = r.surface_displacement[-1][tip].mean(axis=0)
    assert_allclose(-u_tip[2] / L, ELASTICA_W, rtol=3e-3)  # large rotation: w/L = 0.30
    assert_allclose(-u_tip[0] / L, ELASTICA_U, rtol=5e-3)  # and the shortening u/L = 0.056


def test_cantilever_with_newton_tangent_is_plain_newton(cantilever):
    solid, clamp, tip = cantilever
    r = solve_nonlinear(solid, Material(E_BEAM, 0.0), clamp, tip, ForceLoad((0, 0, -P_TIP)),
                        order=2, n_steps=1, options=NewtonOptions(tangent="newton"))
    assert r.newton_iterations.tolist() == [7]  # every full step taken (watchdog)


def test_failing_solve_ends_within_seconds_naming_the_step(cantilever):
    """The residual line search cannot do the cantilever: the iteration budget ends it."""
    solid, clamp, tip = cantilever
    opts = NewtonOptions(line_search="residual", max_cutbacks=40)
    t0 = time.perf_counter()
    with pytest.raises(SolverError, match=r"load step 1 \(load factor [0-9.]+\).*iteration "
                                          r"budget of 40 Newton iterations exhausted"):
        solve_nonlinear(solid, Material(E_BEAM, 0.0), clamp, tip, ForceLoad((0, 0, -P_TIP)),
                        order=2, n_steps=1, options=opts)
    assert time.perf_counter() - t0 < 20.0


def test_wall_time_budget(cantilever):
    solid, clamp, tip = cantilever
    opts = NewtonOptions(line_search="residual", max_cutbacks=40, max_step_iterations=10**6,
                         max_step_seconds=0.5)
    t0 = time.perf_counter()
    with pytest.raises(SolverError, match=r"load step 1 .*wall-time budget of 0.5 s"):
        solve_nonlinear(solid, Material(E_BEAM, 0.0), clamp, tip, ForceLoad((0, 0, -P_TIP)),
                        order=2, n_steps=1, options=opts)
    assert time.perf_counter() - t0 < 10.0


@pytest.fixture(scope="module")
def cushion():
    s = superquadric_trimesh(n_u=10, n_v=10)
    return s, radial_solid(s, n_layers=2)


def test_cutback_budget_is_reset_after_each_converged_substep(cushion):
    """With 3 iterations per sub-step the step needs 4 halvings in all, but never more
    than ``max_cutbacks`` in a row (the old single budget failed here)."""
    s, solid = cushion
    opts = NewtonOptions(max_iterations=3, max_cutbacks=2, predictor=False, tangent="newton")
    r = solve_svk(solid, MAT, support_bottom(s), top_node(s), ForceLoad((0, 0, -0.3)),
                  n_steps=1, options=opts)
    assert r.info["cutbacks"][0] > opts.max_cutbacks
    assert r.info["substeps"][0] > 1
    assert max(r.info["relative_residual"]) <= opts.rtol


def test_energy_slope_with_a_dirichlet_increment_is_minus_du_K_du(cushion):
    """phi'(0) of the merit (docs/FEM.md §2) equals -du . K du for a Newton step whose
    Dirichlet part carries a prescribed increment."""
    s, solid = cushion
    basis = vector_basis(solid, 1)
    bc = boundary_conditions(solid, basis, support_bottom(s), top_node(s),
                             DisplacementLoad((0, 0, -3e-3)))
    asm = ElasticityAssembler(basis, MAT, law="neo_hookean")
    free = np.ones(basis.N, bool)
    free[bc.dofs] = False
    rng = np.random.default_rng(1)
    u = np.zeros(basis.N)
    u[free] = 1e-5 * rng.standard_normal(free.sum())
    start = ls.evaluate(asm, u, np.zeros(basis.N), free, True)
    K = asm.tangent(start.kin)
    lin = TangentSystem(K, free, "direct", basis)
    R = start.r_int
    du = np.zeros(basis.N)
    du[~free] = bc.values - u[~free]
    du[free] = lin.solve(-R[free] - lin.K_fd @ du[~free])
    d = ls.direction(start, du, R, np.zeros(basis.N), free, lin, True)
    assert d.dirichlet
    assert d.energy_ok
    assert_allclose(d.slope, -du @ (K @ du), rtol=1e-8)
    # and the merit's derivative at 0 is that slope (finite differences of phi)
    h = 1e-6
    t = ls.evaluate(asm, u + h * du, np.zeros(basis.N), free, True)
    assert_allclose(ls.merit(d, t, h) / h, d.slope, rtol=1e-4)


def test_new_newton_options_validated():
    with pytest.raises(ParameterError, match="line_search"):
        NewtonOptions(line_search="wolfe")
    with pytest.raises(ParameterError, match="max_step_seconds"):
        NewtonOptions(max_step_seconds=0)
    with pytest.raises(ParameterError, match="watchdog"):
        NewtonOptions(watchdog=-1)
    with pytest.raises(ParameterError, match="max_step_iterations"):
        NewtonOptions(max_step_iterations=0)
