"""Integrators (Eq. 22, symplectic Euler), automatic time step and guards (docs/MODEL.md §5)."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from heatsim.dynamics.guards import DriftDetector, StabilityGuard
from heatsim.dynamics.integrate import (
    check_time_step,
    equilibrium_reached,
    forward_euler_step,
    fused_step,
    node_time_step_bounds,
    stable_time_step,
    symplectic_euler_step,
)
from heatsim.errors import ParameterError, StabilityError, TimeStepError
from heatsim.geometry.shapes import centre_node, plane_trimesh
from heatsim.model import HeatAnalogyModel
from heatsim.model.parameters import ModelOptions, ModelParameters
from heatsim.model.protocols import StepHold


def test_worked_example_seed_units():
    """§5: m = 1, gamma = 10, K = 1 (overdamped): dt < 0.202; with theta = 0.9."""
    raw = node_time_step_bounds(1.0, 10.0, 1.0, "forward_euler", safety=1.0)
    assert_allclose(raw, 10 - np.sqrt(96), rtol=1e-12)
    assert_allclose(node_time_step_bounds(1.0, 10.0, 1.0), 0.9 * (10 - np.sqrt(96)), rtol=1e-12)


def test_bounds_underdamped_symplectic_and_zero_stiffness():
    m, g, K = 1.0, 1.0, 100.0  # underdamped: gamma^2 < 4 m K
    assert_allclose(node_time_step_bounds(m, g, K, safety=1.0), g / K, rtol=1e-12)
    sym = node_time_step_bounds(m, g, K, "symplectic_euler", safety=1.0)
    assert_allclose(sym, min(2 * m / g, (np.sqrt(g**2 + 4 * m * K) - g) / K), rtol=1e-12)
    assert_allclose(node_time_step_bounds(2.0, 4.0, 0.0, safety=1.0), 2 * 2.0 / 4.0, rtol=1e-12)
    assert node_time_step_bounds(1.0, 0.0, 1.0) == 0.0


@pytest.mark.parametrize("integrator", ["forward_euler", "symplectic_euler"])
def test_bound_is_the_stability_edge(integrator):
    """A damped oscillator is stable just below the raw bound and unstable just above."""
    for m, g, K in ((1.0, 10.0, 1.0), (1.0, 1.0, 100.0), (1e-3, 0.5, 300.0)):
        b = float(node_time_step_bounds(m, g, K, integrator, safety=1.0))
        growth = []
        for dt in (0.97 * b, 1.1 * b):
            P, V, acc = np.ones((1, 3)), np.zeros((1, 3)), np.empty((1, 3))
            fn = forward_euler_step if integrator == "forward_euler" else symplectic_euler_step
            with np.errstate(all="ignore"):
                for _ in range(5000):
                    fn(P, V, -K * P, 1.0 / m, g, dt, acc)
            growth.append(np.abs(P).max())
        assert growth[0] < 1.0
        assert not growth[1] <= 1.0  # grows (or overflows to inf/nan)


def test_forward_euler_is_eq22():
    """Eq. 22: P^{n+1} = P^n + dt V^n; V^{n+1} = V^n + dt (F - g - gamma V^n)/m."""
    rng = np.random.default_rng(1)
    P, V, R = rng.random((4, 3)), rng.random((4, 3)), rng.random((4, 3))
    m, g, dt = 2.0, 0.7, 0.01
    P1 = P + dt * V
    V1 = V + dt * (R - g * V) / m
    acc = np.empty_like(P)
    forward_euler_step(P, V, R, 1 / m, g, dt, acc)
    assert_allclose(P, P1, rtol=1e-15)
    assert_allclose(V, V1, rtol=1e-15)


@pytest.mark.parametrize("symplectic", [False, True])
def test_fused_step_numba_matches_numpy(symplectic):
    rng = np.random.default_rng(2)
    n = 50
    X = rng.random((n, 3))
    P0, V0, g = X + 0.01 * rng.random((n, 3)), rng.random((n, 3)), rng.random((n, 3))
    inv_m, gam = 1 / rng.uniform(1, 2, n), rng.uniform(0.1, 1, n)
    pinned = np.zeros(n, bool)
    pinned[:5] = True
    F = np.array([0.1, -0.2, 0.3])
    out = []
    for backend in ("numba", "numpy"):
        P, V = P0.copy(), V0.copy()
        R, v2 = np.empty((n, 3)), np.empty(n)
        imax = fused_step(P, V, g, F, 7, inv_m, gam, 1e-3, pinned, X, symplectic, R, v2, backend)
        out.append((P, V, R, v2, imax))
    for a, b in zip(out[0][:4], out[1][:4], strict=True):
        assert_allclose(a, b, rtol=1e-12, atol=1e-15)
    assert out[0][4] == out[1][4]
    assert_allclose(out[0][0][:5], X[:5], rtol=0)
    assert np.all(out[0][1][:5] == 0)


def test_check_time_step_message_names_node_m_gamma_K():
    m = np.array([1.0, 1.0, 0.5])
    K = np.array([1.0, 1.0, 400.0])
    free = np.array([True, True, True])
    b = float(node_time_step_bounds(0.5, 10.0, 400.0))
    with pytest.raises(TimeStepError, match=r"node 2: m=0\.5 kg, gamma=10 N s/m, K=400 N/m"):
        check_time_step(1.1 * b, m, 10.0, K, free)
    check_time_step(0.99 * b, m, 10.0, K, free)
    with pytest.raises(ParameterError, match="gamma"):
        stable_time_step(m, 0.0, K, free)


def test_stable_time_step_speed_limit():
    V = np.zeros((3, 3))
    V[1, 0] = 10.0
    dt, node, which = stable_time_step(1.0, 10.0, 1.0, np.ones(3, bool), V=V, L_min=0.1)
    assert which == "speed"
    assert node == 1
    assert_allclose(dt, 0.1 * 0.1 / 10.0, rtol=1e-12)


def test_equilibrium_and_drift_detector():
    R = np.zeros((3, 3))
    R[0, 0] = 1e-7
    V = np.zeros((3, 3))
    free = np.ones(3, bool)
    assert equilibrium_reached(R, V, 1.0, free, F_mag=1.0, L_bar=1.0)
    R[0, 0] = 2e-6
    assert not equilibrium_reached(R, V, 1.0, free, F_mag=1.0, L_bar=1.0)
    R[0, 0] = 0
    V[2, 1] = 2e-8
    assert not equilibrium_reached(R, V, 1.0, free, F_mag=1.0, L_bar=1.0)
    d = DriftDetector(windows=4, ratio=0.5)
    for s in np.exp(-np.arange(400) / 20.0):
        d.add(s)
    assert not d.drifting
    d.reset()
    for s in 1.0 + 0.01 * np.sin(np.arange(400)):
        d.add(s)
    assert d.drifting


def test_guard_nan_and_jump():
    X = np.zeros((3, 3))
    g = StabilityGuard(X, None, L_min=0.1, masses=1.0)
    V = np.zeros((3, 3))
    V[2, 0] = 11.0
    with pytest.raises(StabilityError) as e:
        g.check_motion(5, V, 0.01)
    assert e.value.step == 5
    assert e.value.node == 2
    V[2, 0] = np.nan
    with pytest.raises(StabilityError) as e:
        g.check_motion(6, V, 0.01)
    assert e.value.node == 2


def _small_model(**opts):
    mesh = plane_trimesh(n_x=7, n_y=7, size=(0.1, 0.1))
    p = ModelParameters(mass=1e-3, damping=0.5, conductivity=0.4)
    return HeatAnalogyModel(mesh, mesh.boundary_nodes, centre_node(mesh), p,
                            ModelOptions(closure="A", geometry="rest", **opts))


def test_requested_dt_above_bound_is_refused():
    """§5: a requested step at 1.1 times the bound is refused, naming node, m, gamma, K."""
    F = 0.05
    dt, node, _ = _small_model().time_step_bound(F)
    with pytest.raises(TimeStepError, match=rf"node {node}: m=.*gamma=.*K=.*"):
        _small_model(dt=1.1 * dt).simulate(StepHold(F, 0.1))
    tr = _small_model(dt=0.9 * dt).simulate(StepHold(F, 0.1))
    assert tr.status == "ok"


def test_twice_the_bound_trips_the_runtime_guard():
    """§5: forcing dt = 2x the (unsafe) bound trips a StabilityError with step and node."""
    F = 0.05
    m0 = _small_model()
    dt, node, _ = m0.time_step_bound(F)
    raw = dt / m0.options.safety
    with pytest.raises(StabilityError) as e:
        _small_model(dt=2 * raw, enforce_dt=False).simulate(StepHold(F, 200 * raw))
    assert e.value.step is not None
    assert e.value.step > 0
    assert e.value.node is not None
    tr = _small_model(dt=2 * raw, enforce_dt=False).simulate(StepHold(F, 200 * raw),
                                                                on_instability="return")
    assert tr.status == "unstable"
    assert "step" in tr.message


def test_explicit_stepping_bounded_over_1e5_steps():
    """§5: forward Euler at the automatic dt stays bounded over 10^5 steps (small mesh)."""
    F = 0.05
    mdl = _small_model(equilibrium_force_tol=1e-300, equilibrium_motion_tol=1e-300)
    dt, _, _ = mdl.time_step_bound(F)
    tr = mdl.simulate(StepHold(F, 1.0e5 * dt * 1.0000001), record_every=1000)
    assert tr.n_steps >= 100_000
    u = np.abs(tr.final_positions - mdl.X).max()
    assert np.all(np.isfinite(tr.final_positions))
    assert 0 < u < 3 * F / mdl.K_H
    assert np.abs(tr.displacement[-10:] - tr.displacement[-1]).max() < 1e-9 * F / mdl.K_H


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_guard_inverted_face_numba_and_numpy(backend):
    """§6: a face whose normal turns against its rest normal trips the guard (both paths)."""
    mesh = plane_trimesh(n_x=5, n_y=5, size=(0.1, 0.1))
    P = mesh.points.copy()
    P[12, 0] += 0.06  # push the centre node past its neighbours: faces fold over
    g = StabilityGuard(mesh.points, mesh.faces, L_min=1.0, masses=1.0, backend=backend)
    assert g.first_inverted(mesh.points) == -1
    face = g.first_inverted(P)
    assert face >= 0
    assert 12 in mesh.faces[face]
    with pytest.raises(StabilityError, match="inverted") as e:
        g.check_state(3, P, np.zeros(25))
    assert e.value.step == 3
