"""The public seam of the heat solves (heatsim.heat.base): operator view, refresh, field, unit
response, step counts, sub-steps, options, declarations and the SolverError of a singular system."""

import dataclasses

import numpy as np
import pytest
from numpy.testing import assert_allclose

from heatsim.errors import ParameterError, SolverError, TimeStepError
from heatsim.geometry import shapes
from heatsim.heat import HeatSolve, split_heat_options
from heatsim.heat.base import FUSED_HEAT_FORMS, AssembledHeatSolve
from heatsim.heat.null import NullHeatSolve
from heatsim.heat.solves import COMMON_OPTIONS, KIND_OPTIONS, make_heat_solve

K_COND, CAP, T0 = 0.4, 2.0, 0.25


@pytest.fixture(scope="module")
def plane():
    t = shapes.plane_trimesh(9, 9, size=(1.0, 1.0))
    return t, shapes.centre_node(t)


def _solve(kind, mesh, **kw):
    return make_heat_solve(kind, mesh, K_COND, CAP, mesh.boundary_nodes, T0=T0, **kw)


def _moved(mesh, c, dz):
    P = mesh.points.copy()
    P[c, 2] += dz
    return P


def test_operator_view_is_frozen_and_follows_refresh(plane):
    t, c = plane
    s = _solve("relaxation", t, refresh_tol=0.01)
    op = s.operator
    assert op.version == s.version == 0
    assert op is s.operator  # cached per version
    with pytest.raises(dataclasses.FrozenInstanceError):
        op.version = 3
    assert op.K.shape == (t.n_nodes, t.n_nodes)
    assert_allclose(op.K.data[op.diag_slot], op.K.diagonal(), rtol=0)
    assert not op.free[t.boundary_nodes].any()
    assert op.free.sum() == t.n_nodes - len(t.boundary_nodes)
    assert_allclose(op.capacity, CAP * op.areas, rtol=1e-15)
    assert_allclose(op.refresh_distance2, (0.01 * t.mean_edge_length()) ** 2, rtol=1e-12)
    assert not s.refresh(_moved(t, c, 1e-4 * t.mean_edge_length()))  # below the tolerance
    assert s.operator is op
    P = _moved(t, c, 0.05 * t.mean_edge_length())
    assert s.refresh(P)
    new = s.operator
    assert new.version == s.version == 1
    assert new is not op
    assert_allclose(new.P_ref, P, rtol=0)
    assert _solve("steady", t, geometry="rest").operator.refresh_distance2 == np.inf


def test_theta_and_set_theta(plane):
    t, c = plane
    s = _solve("relaxation", t)
    q = np.zeros(t.n_nodes)
    q[c] = 2.0
    T = s.advance(None, q, None)
    assert_allclose(s.theta, T - T0, rtol=0, atol=1e-15)
    theta = np.linspace(0.0, 1.0, t.n_nodes) * s.operator.free
    s.set_theta(theta)
    assert s.theta is theta
    assert_allclose(s.T, T0 + theta, rtol=0)


def test_unit_response_is_the_point_source_field(plane):
    t, c = plane
    s = _solve("steady", t)
    q = np.zeros(t.n_nodes)
    q[c] = 3.0
    T = s.advance(None, q, None)
    before = dict(s.stats)
    u = s.unit_response(c)
    assert_allclose(3.0 * u, T - T0, rtol=1e-14, atol=0)
    assert s.stats["steps"] == before["steps"]  # not a step
    assert s.stats["unit_solves"] == before["unit_solves"]  # reused for the same version
    assert_allclose(s.T, T, rtol=0)  # the field is untouched


@pytest.mark.parametrize(("kind", "opts", "key", "per_step"), [
    ("relaxation", dict(sweeps=3), "sweeps", 3),
    ("explicit", dict(), "substeps", 4),
    ("steady", dict(), "reuses", 1),
])
def test_record_steps_counts_like_advance(plane, kind, opts, key, per_step):
    t, _ = plane
    s = _solve(kind, t, **opts)
    before = dict(s.stats)
    s.record_steps(5, n_sub=4)
    assert s.stats["steps"] == before["steps"] + 5
    assert s.stats[key] == before[key] + 5 * per_step


def test_substeps_for_matches_advance_and_raises(plane):
    t, _ = plane
    s = _solve("explicit", t)
    h = s.safety * s.explicit_bound()
    assert s.substeps_for(0.5 * h) == 1
    assert s.substeps_for(3.5 * h) == 4
    n0 = s.stats["substeps"]
    s.advance(None, 0.0, 3.5 * h)
    assert s.stats["substeps"] - n0 == 4
    with pytest.raises(TimeStepError, match="explicit heat bound"):
        _solve("explicit", t, on_large_dt="raise").substeps_for(2.0 * h)


def test_singular_factorisation_raises_solver_error(plane):
    t, c = plane
    s = _solve("steady", t)
    s.operator.K.data[:] = 0.0  # a degenerate operator: K_II = 0 is exactly singular
    q = np.zeros(t.n_nodes)
    q[c] = 1.0
    with pytest.raises(SolverError, match="steady heat solve: K_II .* cannot be factorised"):
        s.advance(None, q, None)


def test_split_heat_options():
    common, own = split_heat_options("relaxation", {"sweeps": 2, "refresh_tol": 0.1,
                                                    "weights": "clamped"})
    assert common == {"refresh_tol": 0.1, "weights": "clamped"}
    assert own == {"sweeps": 2}
    assert split_heat_options("steady", {}) == ({}, {})
    with pytest.raises(ParameterError, match="sweeps: not an option of the 'steady' heat solve"):
        split_heat_options("steady", {"sweeps": 2})
    with pytest.raises(ParameterError, match="kind"):
        split_heat_options("crank_nicolson", {})
    assert set(KIND_OPTIONS) == {"steady", "implicit", "explicit", "relaxation"}
    assert "refresh_tol" in COMMON_OPTIONS


@pytest.mark.parametrize(("kind", "opts", "form"), [
    ("steady", {}, "steady"), ("implicit", {}, None), ("explicit", {}, "explicit"),
    ("relaxation", {}, "jacobi"), ("relaxation", {"method": "gauss_seidel"}, "gauss_seidel"),
])
def test_fused_form_is_declared(plane, kind, opts, form):
    t, _ = plane
    s = _solve(kind, t, **opts)
    assert isinstance(s, AssembledHeatSolve)
    assert s.fused_form == form
    assert form is None or form in FUSED_HEAT_FORMS


def test_null_heat_solve_implements_the_protocol():
    s = NullHeatSolve(4, T0=1.5)
    assert isinstance(s, HeatSolve)
    assert s.fused_form == "none"
    assert s.fused_form in FUSED_HEAT_FORMS
    assert_allclose(s.advance(None, np.ones(4), 0.1), 1.5, rtol=0)
    assert s.stats["steps"] == 1
    s.record_steps(3)  # steps taken by the fused kernel
    assert s.stats["steps"] == 4
    s.reset()
    assert s.stats["steps"] == 0
    assert s.explicit_bound() == np.inf
