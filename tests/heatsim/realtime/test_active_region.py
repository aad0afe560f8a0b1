"""Active region (heatsim.realtime.active_region) against the full model under a local load."""

import warnings

import numpy as np
import pytest

from heatsim.errors import MeshQualityWarning, ParameterError
from heatsim.geometry.shapes import superquadric_trimesh, support_bottom, top_node
from heatsim.model import HeatAnalogyModel
from heatsim.model.parameters import ModelOptions, ModelParameters
from heatsim.realtime.active_region import ActiveRegion, ring_expand
from heatsim.realtime.fused import FusedStepper

#: stated error bound for tol = 1e-4 (relative to the full model's max displacement / force)
TOL = 1e-4
ERR = 1e-8


@pytest.fixture(scope="module")
def mesh():
    return superquadric_trimesh(n_u=96, n_v=48)


def _model(mesh, heat="relaxation", closure="A", **ho):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MeshQualityWarning)
        return HeatAnalogyModel(mesh, support_bottom(mesh), top_node(mesh), ModelParameters(),
                                ModelOptions(closure=closure, heat=heat,
                                             heat_options=dict(refresh_tol=0.05, **ho)))


def _press(stepper, model, n=80, dt=1e-3):
    """Displacement-controlled press to 0.3 L_min along the inward normal; contact forces."""
    c = model.contact
    X = model.X[c]
    nrm = model.rest_normals[c]
    F = []
    for k in range(n):
        p = X - 0.3 * model.L_min * min(1.0, (k + 1) / (0.5 * n)) * nrm
        F.append(stepper.advance(model.K_H * (p - X), dt, target=p,
                                 target_velocity=(p - model.P[c]) / dt))
    return np.array(F)


def _errors(mesh, tol, halo=6, closure="A", heat="relaxation", **ho):
    full, act = _model(mesh, heat, closure, **ho), _model(mesh, heat, closure, **ho)
    # explicit heat: three heat sub-steps per step (the front crosses three rings a step)
    dt = 2.5 * full.heat.explicit_bound() if heat == "explicit" else 1e-3
    Ff = _press(FusedStepper(full), full, dt=dt)
    ar = ActiveRegion(act, tol=tol, halo=halo)
    Fa = _press(ar, act, dt=dt)
    e_F = np.abs(Fa - Ff).max() / np.abs(Ff).max()
    e_P = np.abs(act.P - full.P).max() / np.abs(full.P - full.X).max()
    return e_F, e_P, ar


@pytest.mark.parametrize("closure", ["A", "L"])
def test_active_region_matches_full_model(mesh, closure):
    e_F, e_P, ar = _errors(mesh, tol=TOL, closure=closure)
    assert e_F < ERR
    assert e_P < ERR
    assert 0 < ar.n_active < mesh.n_nodes  # it stayed local
    assert ar.stats["growths"] >= 1


def test_active_region_explicit_heat(mesh):
    e_F, e_P, ar = _errors(mesh, tol=TOL, heat="explicit")
    assert e_F < ERR
    assert e_P < ERR
    assert ar.n_active < mesh.n_nodes


def test_frozen_region_without_growth_is_detected(mesh):
    """The same comparison fails when the region may not grow (tol huge): the test has teeth."""
    e_F, e_P, ar = _errors(mesh, tol=1e6, halo=2)
    assert ar.stats["growths"] == 0
    assert max(e_F, e_P) > 100 * ERR


def test_region_only_grows_and_contains_every_moving_node(mesh):
    m = _model(mesh)
    ar = ActiveRegion(m, tol=TOL)
    sizes = []
    c = m.contact
    for k in range(60):
        p = m.X[c] - 0.2 * m.L_min * min(1.0, (k + 1) / 30) * m.rest_normals[c]
        ar.advance(m.K_H * (p - m.X[c]), 1e-3, target=p, target_velocity=(p - m.P[c]) / 1e-3)
        sizes.append(ar.n_active)
        moved = np.flatnonzero(np.any(m.P != m.X, axis=1) | np.any(m.V != 0, axis=1))
        assert ar.region[moved].all()
        assert np.all(m.T[~ar.region] == m.params.T0)
    assert np.all(np.diff(sizes) >= 0)


def test_ring_expand_counts_rings(mesh):
    ip, ix = (np.asarray(a) for a in mesh.neighbours)
    c = top_node(mesh)
    mask = np.zeros(mesh.n_nodes, dtype=bool)
    mask[c] = True
    mask, front = ring_expand(ip, ix, mask, np.array([c]), 1)
    assert set(np.flatnonzero(mask)) == {c, *ix[ip[c]:ip[c + 1]].tolist()}
    assert set(front.tolist()) == set(ix[ip[c]:ip[c + 1]].tolist())


def test_steady_heat_is_rejected(mesh):
    with pytest.raises(ParameterError, match="steady"):
        ActiveRegion(_model(mesh, heat="steady"))
