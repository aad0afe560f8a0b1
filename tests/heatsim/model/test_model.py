"""HeatAnalogyModel: protocols, parameters, haptic stepping, Trajectory export."""

import meshio
import numpy as np
import pytest
from numpy.testing import assert_allclose

from heatsim.errors import ParameterError
from heatsim.geometry.shapes import centre_node, plane_grid, plane_trimesh
from heatsim.model import HeatAnalogyModel
from heatsim.model.parameters import OPTION_TABLE, ModelOptions, ModelParameters
from heatsim.model.protocols import DisplacementControl, ForceRamp, StepHold
from tests.conftest import PARAMS


def model(closure="A", n=9, **opts):
    mesh = plane_trimesh(n_x=n, n_y=n, size=(0.1, 0.1))
    opts.setdefault("geometry", "rest")
    return HeatAnalogyModel(mesh, mesh.boundary_nodes, centre_node(mesh), PARAMS,
                            ModelOptions(closure=closure, **opts))


def test_protocol_shapes():
    r = ForceRamp(rate=2.0, peak=1.0, hold=0.5, unload=True)
    assert_allclose(r.duration, 1.5, rtol=1e-14)
    assert_allclose([r.magnitude(t) for t in (0.25, 0.6, 0.75, 1.25, 2.0)],
                    [0.5, 1.0, 1.0, 0.5, 0.0], rtol=1e-14)
    assert_allclose(r.at(0.25), [0, 0, -0.5], rtol=1e-14)
    t = StepHold(0.3, 1.0, direction=(0, 0, 2))
    assert_allclose(t.at(0.5), [0, 0, 0.3], rtol=1e-14)
    d = DisplacementControl(rate=0.01, peak=0.002)
    assert d.kind == "displacement"
    assert d.duration == pytest.approx(0.2)
    with pytest.raises(ParameterError, match="rate"):
        ForceRamp(rate=-1.0, peak=1.0)
    with pytest.raises(ParameterError, match="direction"):
        StepHold(1.0, 1.0, direction=(0, 0, 0))


def test_ramp_hold_unload_force_curve():
    """The recorded force follows the ramp, hold and unloading (Fig. 5 protocol)."""
    proto = ForceRamp(rate=0.5, peak=0.05, hold=0.5, unload=True)
    tr = model().simulate(proto)
    expected = np.array([proto.magnitude(t) for t in tr.times])
    # force at the start of each step is recorded at its end: one step of lag
    assert_allclose(tr.force, expected, atol=0.5 * tr.dt * 1.01 + 1e-12)
    assert tr.force.max() == pytest.approx(0.05, rel=1e-9)
    k = int(np.argmax(tr.displacement))
    assert tr.displacement[k] > 0.5 * 0.05 / 141  # loaded
    assert abs(tr.displacement[-1]) < 0.2 * tr.displacement[k]  # unloaded: comes back


def test_hold_ends_early_at_equilibrium():
    mdl = model()
    tr = mdl.simulate(StepHold(0.05, 100.0))
    assert tr.equilibrium
    assert tr.n_steps < 0.05 * 100.0 / tr.dt
    assert tr.times[-1] == pytest.approx(100.0)


@pytest.mark.parametrize("direction", [(0, 0, -1.0), (0, 0, 1.0)])
def test_compressive_and_tensile(direction):
    """The contact follows the load direction in compression and in tension."""
    tr = model().simulate(StepHold(0.05, 5.0, direction=direction))
    assert tr.equilibrium
    assert tr.displacement[-1] > 0  # along the load direction
    u = tr.final_positions[centre_node(plane_trimesh(n_x=9, n_y=9))] - tr.rest_points[40]
    assert np.sign(u[2]) == np.sign(direction[2])


def test_displacement_control_reports_reaction():
    """Haptic mode: the contact follows the path exactly, the reaction F_c is reported."""
    proto = DisplacementControl(rate=0.002, peak=0.0004, hold=2.0)
    mdl = model("A")
    tr = mdl.simulate(proto)
    assert_allclose(tr.displacement[-1], 0.0004, rtol=1e-12)
    assert tr.equilibrium
    # at rest the reaction is the internal force of the contact node, g_c . d
    assert_allclose(tr.force[-1], -mdl.g[mdl.contact, 2], rtol=1e-12)
    assert tr.force[-1] > 0
    # loading the same model by that force gives back the same displacement
    tr2 = model("A").simulate(StepHold(tr.force[-1], 10.0))
    assert_allclose(tr2.displacement[-1], 0.0004, rtol=1e-4)


def test_kinematic_contact_reports_the_force_that_places_it():
    """Closure T under displacement control: its contact node carries no internal force at its
    own target, so m a + gamma V + g_c is zero; the reaction is the force K_H u that places the
    contact (docs/MODEL.md §8.17), and loading T by that force gives the same displacement."""
    proto = DisplacementControl(rate=0.002, peak=0.0004, hold=0.5)
    mdl = model("T")
    tr = mdl.simulate(proto)
    assert_allclose(tr.displacement[-1], 0.0004, rtol=1e-12)
    assert_allclose(tr.force[-1], mdl.K_H * 0.0004, rtol=1e-12)
    tr2 = model("T").simulate(StepHold(tr.force[-1], 0.5))
    assert_allclose(tr2.displacement[-1], 0.0004, rtol=1e-9)


def test_haptic_step_api():
    mdl = model("A")
    for _ in range(200):
        F = mdl.step(force=[0.0, 0.0, -0.05])
    assert_allclose(F, [0, 0, -0.05])
    assert mdl.positions[mdl.contact, 2] < 0
    mdl.reset()
    probe = mdl.X[mdl.contact] + np.array([0, 0, -1e-4])
    for _ in range(200):
        R = mdl.step(probe=probe)
    assert_allclose(mdl.positions[mdl.contact], probe, rtol=0, atol=1e-15)
    assert R[2] < 0  # the reaction resists: the body pushes back up (-g_c . d > 0)
    with pytest.raises(ParameterError, match="exactly one"):
        mdl.step()


def test_literal_closure_runs_to_t_end():
    tr = model("L", geometry="current", heat_options={"weights": "clamped"}).simulate(
        ForceRamp(rate=0.5, peak=0.02))
    assert tr.status == "ok"
    assert tr.times[-1] == pytest.approx(0.04)


def test_symplectic_and_grid_mesh():
    mesh = plane_grid(n_x=9, n_y=9, size=(0.1, 0.1))
    c = mesh.nearest_node([0, 0, 0])
    mdl = HeatAnalogyModel(mesh, mesh.boundary_nodes, c, PARAMS,
                           ModelOptions(integrator="symplectic_euler", geometry="rest"))
    tr = mdl.simulate(StepHold(0.05, 5.0))
    assert tr.equilibrium
    assert tr.displacement[-1] > 0
    ref = model().simulate(StepHold(0.05, 5.0))
    assert tr.displacement[-1] == pytest.approx(ref.displacement[-1], rel=0.3)


def test_parameter_and_option_errors():
    with pytest.raises(ParameterError, match=r"integrator: allowed values .*got 'rk4'"):
        ModelOptions(integrator="rk4")
    with pytest.raises(ParameterError, match=r"damping: allowed range \[0, inf\); got -1"):
        ModelParameters(damping=-1.0)
    with pytest.raises(ParameterError, match=r"mass\[2\]"):
        ModelParameters(mass=[1.0, 1.0, 0.0])
    for allowed, section, _ in OPTION_TABLE.values():
        assert section.startswith("§")
        assert len(allowed) >= 2
    mesh = plane_trimesh(n_x=5, n_y=5)
    sup = mesh.boundary_nodes
    with pytest.raises(ParameterError, match="contact: node 0 is a support"):
        HeatAnalogyModel(mesh, sup, 0, PARAMS)
    with pytest.raises(ParameterError, match="supports: empty"):
        HeatAnalogyModel(mesh, [], 12, PARAMS)
    with pytest.raises(ParameterError, match=r"mass: expected a scalar or shape \(25,\)"):
        HeatAnalogyModel(mesh, sup, 12, PARAMS.with_values(mass=np.ones(3)))
    with pytest.raises(ParameterError, match="T0"):
        HeatAnalogyModel(mesh, sup, 12, PARAMS.with_values(T0=1.0),
                         ModelOptions(anisotropy="literal"))


def test_per_node_mass_and_areal_density():
    mesh = plane_trimesh(n_x=5, n_y=5)
    p = PARAMS.with_values(areal_density=2.0)
    mdl = HeatAnalogyModel(mesh, mesh.boundary_nodes, 12, p)
    assert_allclose(mdl.masses, 2.0 * mesh.control_areas(), rtol=1e-14)
    m = np.linspace(1e-3, 2e-3, 25)
    mdl = HeatAnalogyModel(mesh, mesh.boundary_nodes, 12, PARAMS.with_values(mass=m))
    assert_allclose(mdl.masses, m, rtol=0)


def test_vtu_and_xdmf_export_round_trip(tmp_path):
    tr = model().simulate(StepHold(0.05, 1.0), output_times=[0.01, 0.1])
    assert set(tr.positions) >= {0.01, 0.1}
    path = tr.to_vtu(tmp_path / "out" / "final.vtu")
    back = meshio.read(path)
    assert_allclose(back.points, tr.rest_points, rtol=0)
    assert_allclose(back.point_data["displacement"], tr.final_displacement, rtol=1e-15)
    assert_allclose(back.point_data["temperature"], tr.temperature, rtol=1e-15)
    xpath = tr.to_xdmf(tmp_path / "series.xdmf")
    with meshio.xdmf.TimeSeriesReader(str(xpath)) as r:
        r.read_points_cells()
        times = [r.read_data(k)[0] for k in range(r.num_steps)]
    assert_allclose(sorted(times), sorted(tr.positions), rtol=1e-12)


@pytest.mark.parametrize("closure", ["A", "L", "E"])
def test_numba_and_numpy_backends_give_the_same_run(closure):
    """The fused numba kernels and the numpy reference path agree over a whole run."""
    runs = []
    for backend in ("numba", "numpy"):
        mdl = model(closure, backend=backend, geometry="current",
                    heat_options={"weights": "clamped"})
        runs.append(mdl.simulate(ForceRamp(rate=1.0, peak=0.02)))
    a, b = runs
    assert a.n_steps == b.n_steps
    scale = np.abs(a.final_displacement).max()
    assert scale > 0
    assert_allclose(a.final_positions, b.final_positions, rtol=1e-12, atol=1e-12 * scale)
    assert_allclose(a.displacement, b.displacement, rtol=1e-10, atol=1e-12 * scale)


@pytest.mark.parametrize(("heat", "heat_options"),
                         [("relaxation", {"sweeps": 5}), ("explicit", {}), ("implicit", {})])
def test_transient_heat_solves_with_their_options(heat, heat_options):
    """Every heat solve runs; kind options do not leak into the steady probe of the dt bound."""
    tr = model("A", heat=heat, heat_options=heat_options).simulate(StepHold(0.05, 0.05))
    assert tr.status == "ok"
    assert tr.displacement[-1] > 0


def test_state_is_data_read_only_on_the_model():
    """ModelState holds what changes; the model's P, V, T, ... read it and cannot be assigned."""
    from heatsim.model import ModelState

    mdl = model()
    st0 = mdl.state
    assert isinstance(st0, ModelState)
    assert mdl.P is st0.P
    assert mdl.positions is st0.P
    assert mdl.T is st0.T
    assert mdl.g is st0.g
    with pytest.raises(AttributeError):
        mdl.P = mdl.X
    mdl.step(force=[0.0, 0.0, -0.01], dt=1e-4)
    assert mdl.n_steps == mdl.state.n_steps == 1
    assert_allclose(mdl.time, 1e-4, rtol=1e-15)
    snap = mdl.state.copy()
    mdl.step(force=[0.0, 0.0, -0.01], dt=1e-4)
    assert snap.n_steps == 1
    assert np.abs(snap.P - mdl.P).max() > 0
    mdl.reset()
    assert mdl.state is not st0
    assert mdl.n_steps == 0
    assert mdl.time == 0.0
    assert_allclose(mdl.P, mdl.X, rtol=0, atol=0)
    rest = ModelState.at_rest(mdl.X, 2.0)
    assert_allclose(rest.T, 2.0, rtol=0)
    assert not rest.V.any()
    assert not rest.reaction.any()
    assert rest.n_steps == 0
