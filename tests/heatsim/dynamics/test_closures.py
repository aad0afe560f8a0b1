"""Closures of docs/MODEL.md §4: registry, A tethered, T target displacement, E springs, W, S."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from heatsim.dynamics.closures import CLOSURES, Closure, register
from heatsim.errors import ParameterError
from heatsim.geometry.shapes import centre_node, plane_trimesh
from heatsim.model import HeatAnalogyModel
from heatsim.model.parameters import ModelOptions
from heatsim.model.protocols import StepHold
from tests.conftest import PARAMS


def plane(n=9):
    mesh = plane_trimesh(n_x=n, n_y=n, size=(0.1, 0.1))
    return mesh, mesh.boundary_nodes, centre_node(mesh)


def test_registry_and_plugin():
    assert {"L", "A", "T", "E", "W"} <= set(CLOSURES)

    @register("Z")
    class Zero(Closure):
        """A test closure: a stiff tether only."""

        def internal_force(self, P, V, T):
            return 50.0 * (P - self.ctx.X)

        def stiffness(self, P, T):
            return np.full(len(P), 50.0)

    try:
        mesh, sup, c = plane()
        mdl = HeatAnalogyModel(mesh, sup, c, PARAMS, ModelOptions(closure="Z"))
        tr = mdl.simulate(StepHold(0.05, 2.0))
        assert tr.equilibrium
        assert_allclose(tr.displacement[-1], 0.05 / 50.0, rtol=1e-5)
    finally:
        del CLOSURES["Z"]
    with pytest.raises(ParameterError, match="closure: allowed values"):
        ModelOptions(closure="Z")


def test_A_tether_stiffness_and_default_K_c():
    """A: kappa_i = K_c A_i / A_c with K_c = K_H by default."""
    mesh, sup, c = plane()
    mdl = HeatAnalogyModel(mesh, sup, c, PARAMS, ModelOptions(closure="A"))
    assert_allclose(mdl.kappa[c], mdl.K_H, rtol=1e-14)
    assert_allclose(mdl.kappa, mdl.K_H * mdl.areas / mdl.A_c, rtol=1e-14)
    mdl2 = HeatAnalogyModel(mesh, sup, c, PARAMS.with_values(K_c=7.0), ModelOptions(closure="A"))
    assert_allclose(mdl2.kappa[c], 7.0, rtol=1e-14)


def test_T_contact_kinematic_and_linear_in_F():
    """T: P_c = X_c + S_H F_hat; the static field is exactly linear in F."""
    mesh, sup, c = plane()
    u = []
    for F in (0.02, 0.04):
        mdl = HeatAnalogyModel(mesh, sup, c, PARAMS, ModelOptions(closure="T"))
        tr = mdl.simulate(StepHold(F, 5.0))
        assert tr.equilibrium
        assert_allclose(tr.displacement[-1], F / mdl.K_H, rtol=1e-12)
        u.append(tr.final_positions - mesh.points)
    assert_allclose(u[1], 2 * u[0], rtol=1e-5, atol=1e-7 * np.abs(u[1]).max())


@pytest.mark.parametrize(("energy_map", "direction"), [(False, "force"), (True, "normal")])
def test_T_equilibrium_is_target(energy_map, direction):
    """T: at equilibrium P_i = X_i + S_H theta_i d_i (theta^(1/2) with the energy map)."""
    mesh, sup, c = plane()
    opts = ModelOptions(closure="T", energy_map=energy_map, target_direction=direction)
    mdl = HeatAnalogyModel(mesh, sup, c, PARAMS, opts)
    F = 0.03
    tr = mdl.simulate(StepHold(F, 5.0))
    T = tr.temperature
    theta = (T - 0.0) / (T[c] - 0.0)
    if energy_map:
        theta = np.sqrt(theta)
    target = mesh.points + (F / mdl.K_H) * theta[:, None] * np.array([0, 0, -1.0])
    assert_allclose(tr.final_positions, target, atol=1e-5 * F / mdl.K_H)


def test_E_springs_restore_and_settle():
    """E: the edge springs carry an in-plane load; the static state balances F (§4 E)."""
    mesh, sup, c = plane()
    p = PARAMS.with_values(spring_stiffness=50.0)
    mdl = HeatAnalogyModel(mesh, sup, c, p, ModelOptions(closure="E", geometry="rest"))
    F = 0.002
    tr = mdl.simulate(StepHold(F, 20.0, direction=(1.0, 0.0, 0.0)))
    assert tr.status == "ok"
    assert tr.equilibrium
    assert 0 < tr.displacement[-1] < F / 50.0
    assert_allclose(tr.bookkeeping["sum_free_g"], [F, 0, 0], atol=1e-6 * F * 81)


def test_S_saturation_bounds_the_temperature():
    """S: T_sat caps T - T0, so the thermal forces (and the displacement) saturate."""
    mesh, sup, c = plane()
    out = {}
    T_sat = None
    for sat in (False, True):
        p = PARAMS.with_values(T_sat=T_sat or 1.0)
        mdl = HeatAnalogyModel(mesh, sup, c, p, ModelOptions(closure="A", saturation=sat,
                                                             geometry="rest"))
        mdl.simulate(StepHold(0.05, 5.0))
        gth = mdl.closure.thermal(mdl.P, mdl.T)
        out[sat] = np.abs(gth).max()
        T_sat = 0.2 * mdl.T.max()
    assert out[True] < 0.5 * out[False]
    with pytest.raises(ParameterError, match="saturation"):
        HeatAnalogyModel(mesh, sup, c, PARAMS, ModelOptions(closure="A", saturation=True))
    with pytest.raises(ParameterError, match="saturation"):
        ModelOptions(closure="L", saturation=True)


def test_W_source_is_power():
    """W: q_c = max(0, F . V_c)/A_c (zero at rest and when moving against F)."""
    mesh, sup, c = plane()
    mdl = HeatAnalogyModel(mesh, sup, c, PARAMS, ModelOptions(closure="W"))
    assert mdl.heat_kind == "implicit"
    F = np.array([0.0, 0.0, -0.1])
    V = np.zeros((mesh.n_nodes, 3))
    assert mdl.closure.source(F, 0.1, mdl.X, V) == 0.0
    V[c, 2] = -0.2
    assert_allclose(mdl.closure.source(F, 0.1, mdl.X, V), 0.02 / mdl.A_c, rtol=1e-14)
    V[c, 2] = 0.2
    assert mdl.closure.source(F, 0.1, mdl.X, V) == 0.0
    with pytest.raises(ParameterError, match="heat"):
        ModelOptions(closure="W", heat="steady")


def test_T_under_displacement_control_matches_force_control():
    """T driven by the contact displacement u gives the same field as the force K_H u."""
    from heatsim.model.protocols import DisplacementControl

    mesh, sup, c = plane()
    mdl = HeatAnalogyModel(mesh, sup, c, PARAMS, ModelOptions(closure="T"))
    u = 2e-4
    trd = mdl.simulate(DisplacementControl(rate=1e-3, peak=u, hold=5.0))
    trf = HeatAnalogyModel(mesh, sup, c, PARAMS, ModelOptions(closure="T")).simulate(
        StepHold(mdl.K_H * u, 5.0))
    assert trd.equilibrium
    assert trf.equilibrium
    scale = np.abs(trf.final_displacement).max()
    assert scale > 0
    assert_allclose(trd.final_displacement, trf.final_displacement, atol=1e-4 * scale)


def test_closures_get_a_frozen_context_not_the_model():
    """Every registered closure builds from the narrow ClosureContext alone."""
    import dataclasses

    from heatsim.dynamics.closures import make_closure

    mesh, sup, c = plane()
    mdl = HeatAnalogyModel(mesh, sup, c, PARAMS, ModelOptions(closure="A"))
    ctx = mdl.closure_context()
    with pytest.raises(dataclasses.FrozenInstanceError):
        ctx.K_H = 1.0
    T = np.linspace(0.0, 1.0, mesh.n_nodes)
    for name in CLOSURES:
        cl = make_closure(name, ctx)
        assert cl.ctx is ctx
        assert not hasattr(cl, "model")
        assert cl.stiffness(mdl.X, T).shape == (mesh.n_nodes,)
        assert cl.internal_force(mdl.X, np.zeros_like(mdl.X), T).shape == (mesh.n_nodes, 3)
