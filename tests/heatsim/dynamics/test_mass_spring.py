"""The mass-spring baseline, closure "M" (heatsim.dynamics.closures.mass_spring)."""

import warnings

import numpy as np
import pytest
from numpy.testing import assert_allclose

from heatsim.dynamics.closures import CLOSURES
from heatsim.dynamics.closures.mass_spring import MassSpring
from heatsim.geometry.shapes import superquadric_trimesh, support_bottom, top_node
from heatsim.heat.null import NullHeatSolve
from heatsim.model import HeatAnalogyModel
from heatsim.model.mass_spring import mass_spring_model
from heatsim.model.parameters import ModelOptions, ModelParameters
from heatsim.model.protocols import StepHold
from heatsim.realtime.fused import FusedStepper


@pytest.fixture(scope="module")
def setup():
    mesh = superquadric_trimesh(n_u=10, n_v=10)
    return mesh, support_bottom(mesh, 0.3), int(top_node(mesh))


def _model(setup, K_c=40.0, k_s=30.0, **opt):
    mesh, sup, c = setup
    p = ModelParameters(mass=1e-3, damping=1.0, young=5000.0, spring_stiffness=k_s, K_c=K_c)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return mass_spring_model(mesh, sup, c, p, ModelOptions(**opt))


def test_registered_and_built_without_heat(setup):
    """Closure M plugs in through its declarations: registered, a valid option, and a model
    built with closure="M" (no heat solve given) gets the no-op heat solve (uses_heat = False)
    and the fused kernel's spring phase (M declares fused_form "springs"; the tether on:
    "springs_tethered")."""
    assert CLOSURES["M"] is MassSpring
    mesh, sup, c = setup
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m = HeatAnalogyModel(mesh, sup, c, ModelParameters(mass=1e-3, damping=1.0),
                             ModelOptions(closure="M"))
    assert isinstance(m.closure, MassSpring)
    assert isinstance(m.heat, NullHeatSolve)
    assert isinstance(m.stepper, FusedStepper)
    assert FusedStepper.unsupported(m) == ""
    assert m.closure.fused_form == "springs"
    assert _model(setup, K_c=300.0).closure.fused_form == "springs_tethered"


def test_spring_force_matches_edge_loop(setup):
    m = _model(setup, K_c=None)
    rng = np.random.default_rng(3)
    P = m.X + 1e-3 * rng.standard_normal(m.X.shape)
    g = m.closure.internal_force(P, np.zeros_like(P), m.T)
    ref = np.zeros_like(P)
    for i, j in m.mesh.edges:  # independent per-edge loop (test only)
        d = P[j] - P[i]
        L, L0 = np.linalg.norm(d), np.linalg.norm(m.X[j] - m.X[i])
        s = 30.0 * (L - L0) * d / L
        ref[i] -= s  # g_i = -sum_j k_s (L_ij - L0_ij) e_ij
        ref[j] += s
    assert_allclose(g, ref, rtol=1e-10, atol=1e-14)
    assert_allclose(g.sum(axis=0), 0.0, atol=1e-12)  # springs are reciprocal (unlike Eq. 18)


def test_tether_only_when_K_c_given(setup):
    m = _model(setup, K_c=40.0)
    P = m.X + np.array([0.0, 0.0, 1e-3])  # rigid translation: springs do nothing
    g = m.closure.internal_force(P, np.zeros_like(P), m.T)
    assert_allclose(g, m.kappa[:, None] * (P - m.X), atol=1e-12)
    m0 = _model(setup, K_c=None)
    g0 = m0.closure.internal_force(P, np.zeros_like(P), m0.T)
    assert_allclose(g0, 0.0, atol=1e-12)


def test_zero_load_zero_motion_and_no_heat(setup):
    m = _model(setup)
    tr = m.simulate(StepHold(0.0, 0.05))
    assert_allclose(tr.final_positions, m.X, atol=0.0)
    assert isinstance(m.heat, NullHeatSolve)
    assert_allclose(tr.temperature, 0.0, atol=0.0)


def test_equilibrium_force_balance_and_small_load_linearity(setup):
    m = _model(setup)
    tr1 = m.simulate(StepHold(0.01, 5.0))
    assert tr1.equilibrium
    assert tr1.status == "ok"
    bk = m.bookkeeping()
    assert_allclose(bk["sum_free_g"], [0.0, 0.0, -0.01], atol=1e-7)
    d1 = tr1.displacement[-1]
    d2 = m.simulate(StepHold(0.02, 5.0)).displacement[-1]
    assert d1 > 0
    assert_allclose(d2 / d1, 2.0, rtol=2e-2)  # linear at small load (geometric terms small)


def test_springs_stiffen_a_deep_dimple(setup):
    # normal to a flat top the springs act only to second order; a deep dimple engages them
    d_soft = _model(setup, K_c=5.0, k_s=1.0).simulate(StepHold(0.05, 20.0)).displacement[-1]
    d_stiff = _model(setup, K_c=5.0, k_s=100.0).simulate(StepHold(0.05, 20.0)).displacement[-1]
    assert d_stiff < 0.8 * d_soft
