"""The fused whole-step kernel (heatsim.realtime.fused) against the model's own step, both backends.

Each case runs the same steps through ``model.step`` (the reference) and through
``FusedStepper`` (numba and numpy twins) and requires the displacements, velocities and
temperatures to agree within 1e-12 relative (max-norm, relative to the reference's max).
"""

import warnings

import numpy as np
import pytest
from numpy.testing import assert_allclose

from heatsim.errors import MeshQualityWarning, ParameterError
from heatsim.geometry.shapes import plane_grid, superquadric_trimesh, support_bottom, top_node
from heatsim.model import HeatAnalogyModel
from heatsim.model.parameters import ModelOptions, ModelParameters
from heatsim.realtime.fused import FusedStepper, inverted_face

RTOL = 1e-12
F = np.array([0.0, 0.0, -2e-3])


def _rel(a, b):
    return float(np.abs(a - b).max() / max(np.abs(b).max(), 1e-300))


@pytest.fixture(scope="module")
def sq():
    mesh = superquadric_trimesh(n_u=16, n_v=12)
    return mesh, support_bottom(mesh), top_node(mesh)


def _pair(mesh, sup, c, params=None, **opts):
    params = params or ModelParameters()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MeshQualityWarning)
        # the reference steps with the model's numpy backend: model.step stays independent of
        # heatsim.realtime.fused even if the model dispatches its numba backend to FusedStepper
        ref = HeatAnalogyModel(mesh, sup, c, params, ModelOptions(backend="numpy", **opts))
        new = HeatAnalogyModel(mesh, sup, c, params, ModelOptions(**opts))
    return ref, new


def _dt(model):
    if model.heat_kind == "explicit":
        return 2.5 * model.heat.explicit_bound()  # three heat sub-steps per step
    return 2e-3


def _assert_same_state(ref, new):
    assert_allclose(0.0, _rel(new.P - new.X, ref.P - ref.X), atol=RTOL)
    assert_allclose(0.0, _rel(new.V, ref.V), atol=RTOL)
    assert_allclose(0.0, _rel(new.T - new.params.T0, ref.T - ref.params.T0), atol=RTOL)
    assert_allclose(0.0, _rel(new.g, ref.g), atol=RTOL)


CASES = [
    dict(closure="A", heat="relaxation"),
    dict(closure="L", heat="relaxation"),
    dict(closure="A", heat="relaxation", heat_options=dict(method="gauss_seidel", sweeps=2,
                                                           omega=1.3)),
    dict(closure="A", heat="relaxation", heat_options=dict(sweeps=3)),
    dict(closure="A", heat="explicit"),
    dict(closure="L", heat="explicit"),
    dict(closure="A", heat="steady"),
    dict(closure="L", heat="steady"),
    dict(closure="A", heat="relaxation", integrator="symplectic_euler"),
]


@pytest.mark.parametrize("backend", ["numba", "numpy"])
@pytest.mark.parametrize("opts", CASES, ids=lambda o: "-".join(str(v) for v in o.values()))
def test_fused_matches_model_step(sq, opts, backend):
    mesh, sup, c = sq
    opts = dict(opts)
    ho = dict(opts.pop("heat_options", {}))
    # small: the run crosses several re-assemblies (explicit: every step, its default 0)
    ho.setdefault("refresh_tol", 0.0 if opts["heat"] == "explicit" else 2e-4)
    ref, new = _pair(mesh, sup, c, heat_options=ho, **opts)
    fs = FusedStepper(new, backend=backend)
    dt = _dt(ref)
    for _ in range(40):
        ref.step(F, dt=dt)
    fs.advance(F, dt, n_steps=15)
    fs.advance(F, dt, n_steps=25)
    assert new.n_steps == ref.n_steps == 40
    assert new.heat.stats["assemblies"] == ref.heat.stats["assemblies"] > 1
    for key in ("steps", "factorisations", "sweeps", "substeps"):  # record_steps counts
        assert new.heat.stats[key] == ref.heat.stats[key], key
    assert np.abs(ref.P - ref.X).max() > 0
    _assert_same_state(ref, new)


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_fused_literal_anisotropy_and_T0(sq, backend):
    """Literal lap(kT) with per-node k (T0 = 0), and conservative with T0 != 0."""
    mesh, sup, c = sq
    k = 0.2 + 0.4 * (mesh.points[:, 0] > 0)
    for anis, T0 in (("literal", 0.0), ("conservative", 5.0)):
        params = ModelParameters(conductivity=k, T0=T0)
        ref, new = _pair(mesh, sup, c, params, closure="A", heat="relaxation",
                         anisotropy=anis, heat_options=dict(refresh_tol=0.01))
        fs = FusedStepper(new, backend=backend)
        for _ in range(30):
            ref.step(F, dt=2e-3)
        fs.advance(F, 2e-3, n_steps=30)
        _assert_same_state(ref, new)


def _probe_steps(ref, new, fs, dt=1e-3, n=30):
    """n displacement-controlled steps pushing the contact 1e-5 m further down each step:
    ``ref`` by model.step(probe=...), ``new`` through ``fs.advance`` with the force K_H u of
    model.step's convention; returns the last reactions (reference, fused) and u."""
    X_c = new.X[new.contact]
    for k in range(n):
        probe = X_c + np.array([0.0, 0.0, -1e-5 * (k + 1)])
        r_ref = ref.step(probe=probe, dt=dt)
        r_new = fs.advance(new.K_H * (probe - X_c), dt, target=probe,
                           target_velocity=(probe - new.P[new.contact]) / dt)
    return r_ref, r_new, probe - X_c


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_fused_displacement_control_matches_probe_step(sq, backend):
    """Kinematic contact (model.step(probe=...)): same state and the same reaction force."""
    mesh, sup, c = sq
    ref, new = _pair(mesh, sup, c, closure="A", heat="relaxation",
                     heat_options=dict(refresh_tol=0.01))
    r_ref, r_new, _ = _probe_steps(ref, new, FusedStepper(new, backend=backend))
    assert_allclose(r_new, r_ref, rtol=RTOL, atol=RTOL * np.abs(r_ref).max())
    _assert_same_state(ref, new)


@pytest.mark.parametrize("backend", ["numba", "numpy"])
@pytest.mark.parametrize("K_c", [None, 300.0], ids=["springs", "springs_tethered"])
def test_fused_springs_match_model_step(sq, backend, K_c):
    """Closure M (edge springs, no heat; with or without the tether) in the kernel's spring
    phase against the reference stepper. Positions, velocities and T within 1e-12 relative;
    g within 1e-12 k_s Lbar absolute: a spring force is k_s (L - L0) from positions, so a
    one-ulp difference of L (about 1e-16 L) is k_s 1e-16 L of force, which at these small
    strains is not small relative to g itself."""
    mesh, sup, c = sq
    k_s = 30.0
    params = ModelParameters(mass=1e-3, damping=1.0, spring_stiffness=k_s, K_c=K_c)
    ref, new = _pair(mesh, sup, c, params, closure="M")
    fs = FusedStepper(new, backend=backend)
    for _ in range(40):
        ref.step(F, dt=1e-4)
    fs.advance(F, 1e-4, n_steps=15)
    fs.advance(F, 1e-4, n_steps=25)
    assert new.n_steps == ref.n_steps == 40
    assert new.heat.stats["steps"] == ref.heat.stats["steps"] == 40
    assert np.abs(ref.P - ref.X).max() > 1e-6
    assert_allclose(0.0, _rel(new.P - new.X, ref.P - ref.X), atol=RTOL)
    assert_allclose(0.0, _rel(new.V, ref.V), atol=RTOL)
    assert_allclose(new.T, ref.T, rtol=0, atol=0)
    assert_allclose(new.g, ref.g, rtol=0, atol=RTOL * k_s * new.L_bar)


TARGET_CASES = [dict(heat="steady"), dict(heat="relaxation"), dict(heat="explicit"),
                dict(heat="steady", target_direction="normal", energy_map=True)]


@pytest.mark.parametrize("backend", ["numba", "numpy"])
@pytest.mark.parametrize("opts", TARGET_CASES, ids=lambda o: "-".join(str(v) for v in o.values()))
def test_fused_target_matches_model_step(sq, opts, backend):
    """Closure T (kinematic contact placed at X_c + S_H F_hat, heat on the rest geometry,
    g = kappa (P - P*)) under a force ramp: single steps, several steps of one force, and a
    batch of rows give the reference stepper's state and its reaction (the applied force)."""
    mesh, sup, c = sq
    ref, new = _pair(mesh, sup, c, ModelParameters(mass=1e-3, damping=1.0), closure="T",
                     **opts)
    assert isinstance(new.stepper, FusedStepper)
    fs = FusedStepper(new, backend=backend)
    dt = _dt(ref) if opts["heat"] == "explicit" else 1e-4
    loads = [F * (1 + k / 40) for k in range(30)] + [F * 1.75] * 10
    for load in loads:
        ref.step(load, dt=dt)
    for load in loads[:10]:
        fs.advance(load, dt)
    fs.drive(dt, np.array(loads[10:30]))
    fs.advance(loads[30], dt, n_steps=10)
    assert new.n_steps == ref.n_steps == 40
    assert new.heat.stats["assemblies"] == ref.heat.stats["assemblies"] == 1  # rest geometry
    assert np.abs(ref.P - ref.X).max() > 1e-5
    assert_allclose(new.P[c], ref.P[c], rtol=RTOL)
    assert_allclose(new.reaction, loads[-1], rtol=0)
    _assert_same_state(ref, new)


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_fused_target_displacement_control(sq, backend):
    """Closure T displacement-controlled (model.step(probe=...)): same state, and the
    reaction is the force K_H u that places the contact (docs/MODEL.md §8.17)."""
    mesh, sup, c = sq
    ref, new = _pair(mesh, sup, c, closure="T", heat="steady")
    r_ref, r_new, u = _probe_steps(ref, new, FusedStepper(new, backend=backend))
    assert_allclose(r_new, new.K_H * u, rtol=0)
    assert_allclose(r_new, r_ref, rtol=RTOL, atol=RTOL * np.abs(r_ref).max())
    _assert_same_state(ref, new)


def test_fused_grid_mesh():
    """A rectangular net (Eq. 9) through the same kernel."""
    mesh = plane_grid(n_x=9, n_y=9)
    sup = mesh.boundary_nodes
    c = mesh.nearest_node([0.0, 0.0, 0.0])
    ref, new = _pair(mesh, sup, c, closure="A", heat="relaxation")
    fs = FusedStepper(new)
    for _ in range(20):
        ref.step(F, dt=2e-3)
    fs.advance(F, 2e-3, n_steps=20)
    _assert_same_state(ref, new)


def test_unsupported_configuration_is_named(sq):
    mesh, sup, c = sq
    _, m = _pair(mesh, sup, c, closure="E")
    assert "closure" in FusedStepper.unsupported(m)
    with pytest.raises(ParameterError, match="closure 'E'"):
        FusedStepper(m)
    _, m = _pair(mesh, sup, c, ModelParameters(T_sat=2.0), closure="T")  # saturated targets
    assert FusedStepper.unsupported(m) == "saturation S not fused"
    _, m = _pair(mesh, sup, c, closure="A", heat="implicit")  # declares no fused form
    assert FusedStepper.unsupported(m).startswith("heat 'implicit' not fused")
    assert m.stepper is not None
    assert not isinstance(m.stepper, FusedStepper)

    class DuckHeat:  # the HeatSolve members, but not a heatsim HeatSolve: never fused
        T = np.zeros(mesh.n_nodes)
        stats = {"steps": 0}

        def reset(self, T=None):
            pass

        def advance(self, P, q, dt):
            return self.T

        def explicit_bound(self, P=None):
            return np.inf

    m = HeatAnalogyModel(mesh, sup, c, ModelParameters(), ModelOptions(closure="A"),
                         heat_solve=DuckHeat())
    assert "heat 'DuckHeat' not fused" in FusedStepper.unsupported(m)
    m.step(F, dt=1e-3)  # the reference stepper takes it
    assert m.n_steps == 1
    assert m.heat.stats is DuckHeat.stats


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_inverted_face_kernel(sq, backend):
    mesh, _, _ = sq
    f = np.ascontiguousarray(mesh.faces, dtype=np.int64)
    P = mesh.points.copy()
    n0 = np.cross(P[f[:, 1]] - P[f[:, 0]], P[f[:, 2]] - P[f[:, 0]])
    assert inverted_face(P, f, n0, backend) == -1
    # push one node through the opposite side of the body: its faces flip
    node = int(f[7, 0])
    P[node] = -1.5 * P[node]
    got = inverted_face(P, f, n0, backend)
    ref = inverted_face(P, f, n0, "numpy")
    assert got == ref >= 0


# ------------------------------------------------------------------------ drive (batches)
def test_drive_equals_single_steps(sq):
    """A batch with a force per step: the same bits as the steps one call at a time, and the
    log holds each step's force and contact position."""
    mesh, sup, c = sq
    _, a = _pair(mesh, sup, c, closure="A", heat="relaxation",
                 heat_options=dict(refresh_tol=2e-4))
    _, b = _pair(mesh, sup, c, closure="A", heat="relaxation",
                 heat_options=dict(refresh_tol=2e-4))
    fa, fb = FusedStepper(a), FusedStepper(b)
    forces = F * np.linspace(0.5, 3.0, 40)[:, None]
    contact = []
    for f in forces:
        fa.advance(f, 2e-3)
        contact.append(a.P[c].copy())
    assert fb.drive(2e-3, forces) == 40
    assert 0 < fb.stats["refreshes"] < fb.stats["calls"] < 20  # batches across re-assemblies
    for key in ("P", "V", "T", "g", "R", "reaction"):
        np.testing.assert_array_equal(getattr(b, key), getattr(a, key), err_msg=key)
    assert b.time == a.time
    assert b.n_steps == a.n_steps == 40
    np.testing.assert_array_equal(fb.log_contact[:40], np.array(contact))
    np.testing.assert_array_equal(fb.log_force[:40], forces)


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_drive_displacement_control_logs_the_reactions(sq, backend):
    mesh, sup, c = sq
    _, a = _pair(mesh, sup, c, closure="L", heat="relaxation")
    _, b = _pair(mesh, sup, c, closure="L", heat="relaxation")
    fa, fb = FusedStepper(a, backend=backend), FusedStepper(b, backend=backend)
    X_c = mesh.points[c]
    targets = X_c + np.outer(np.arange(1, 26), [0.0, 0.0, -2e-5])
    vel = np.diff(np.vstack([X_c, targets]), axis=0) / 1e-3
    reactions = [fa.advance(b.K_H * (p - X_c), 1e-3, target=p, target_velocity=v)
                 for p, v in zip(targets, vel, strict=True)]
    fb.drive(1e-3, b.K_H * (targets - X_c), targets, vel)
    np.testing.assert_array_equal(fb.log_force[:25], np.array(reactions))
    np.testing.assert_array_equal(fb.log_contact[:25], targets)
    np.testing.assert_array_equal(b.P, a.P)


def test_drive_stops_at_the_first_equilibrium_check(sq):
    """The kernel's §4 test every `every` steps stops where the Python test first passes."""
    from heatsim.dynamics.integrate import equilibrium_reached

    mesh, sup, c = sq
    _, a = _pair(mesh, sup, c, closure="A", heat="steady")
    _, b = _pair(mesh, sup, c, closure="A", heat="steady")
    fa, fb = FusedStepper(a), FusedStepper(b)
    f_tol, v_tol = 1e-6 * float(np.linalg.norm(F)), 1e-8 * a.L_bar
    first = None
    for step in range(1, 3001):
        fa.advance(F, 2e-3)
        if step % 10 == 0 and equilibrium_reached(a.R, a.V, 2e-3, a.mech_free,
                                                  float(np.linalg.norm(F)), a.L_bar):
            first = step
            break
    assert first is not None
    assert first > 100
    done = fb.drive(2e-3, np.tile(F, (3000, 1)), equilibrium=(10, f_tol, v_tol))
    assert fb.reached
    assert done == first
    np.testing.assert_array_equal(b.P, a.P)
    fb.drive(2e-3, np.tile(F, (5, 1)))
    assert not fb.reached
