"""The batched simulate path (the fused kernel run between the loop's check points) against the
step-by-step loop (``simulate(..., batched=False)``).

Tolerance: none. The batched path builds each step's force, target and source with the same
floating-point operations as the step-by-step loop (elementwise products, sums in step order,
numpy's dot row by row) and the kernel's speed guard and equilibrium test decide on the same
values, so states, curves, stopping steps and guard trips are required to be bit-identical.
The only numbers that differ are the drift samples (the kernel sums the speeds block by block,
numpy pairwise), which enter only through the ``drifting`` flag, compared for equality; and the
equilibrium test squares the residual in the kernel's order, which could move the exit by one
check only if the residual were within one rounding of the tolerance (not the case here).
"""

import warnings

import numpy as np
import pytest

from heatsim.errors import MeshQualityWarning, StabilityError
from heatsim.geometry.shapes import superquadric_trimesh, support_bottom, top_node
from heatsim.model import HeatAnalogyModel
from heatsim.model.parameters import ModelOptions, ModelParameters
from heatsim.model.protocols import DisplacementControl, ForceRamp, StepHold
from heatsim.model.simulate import simulate
from heatsim.realtime.fused import FusedStepper

pytestmark = pytest.mark.filterwarnings("ignore::heatsim.errors.MeshQualityWarning",
                                        "ignore::heatsim.errors.SnapThroughWarning",
                                        "ignore::heatsim.errors.DriftWarning")


@pytest.fixture(scope="module")
def scene():
    mesh = superquadric_trimesh(n_u=16, n_v=12)
    return mesh, support_bottom(mesh), top_node(mesh)


def _model(scene, **opts):
    mesh, sup, c = scene
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MeshQualityWarning)
        m = HeatAnalogyModel(mesh, sup, c, ModelParameters(), ModelOptions(**opts))
    assert isinstance(m.stepper, FusedStepper)
    return m


def _pair(scene, opts, protocol, **kw):
    a, b = _model(scene, **opts), _model(scene, **opts)
    ta = simulate(a, protocol, batched=True, **kw)
    tb = simulate(b, protocol, batched=False, **kw)
    return a, ta, b, tb


def _assert_same(a, ta, b, tb):
    for key in ("times", "force", "displacement", "temperature"):
        np.testing.assert_array_equal(getattr(ta, key), getattr(tb, key), err_msg=key)
    for key in ("n_steps", "dt", "equilibrium", "drifting", "status", "message"):
        assert getattr(ta, key) == getattr(tb, key), key
    assert list(ta.positions) == list(tb.positions)
    for t in ta.positions:
        np.testing.assert_array_equal(ta.positions[t], tb.positions[t], err_msg=f"P@{t}")
        np.testing.assert_array_equal(ta.temperatures[t], tb.temperatures[t], err_msg=f"T@{t}")
    for key in ("P", "V", "T", "g", "R", "reaction"):
        np.testing.assert_array_equal(getattr(a, key), getattr(b, key), err_msg=key)
    assert a.time == b.time
    assert ta.heat_stats == tb.heat_stats


CASES = {
    "A-relaxation-ramp-hold-unload": (dict(closure="A", heat="relaxation"),
                                      ForceRamp(rate=1.0, peak=0.2, hold=0.6, unload=True),
                                      dict(output_times=[0.05, 0.2, 0.21], record_every=1)),
    "A-steady-step-hold-equilibrium": (dict(closure="A", heat="steady"), StepHold(0.2, 20.0),
                                       dict(record_every=1)),
    "A-relaxation-step-hold-equilibrium": (dict(closure="A", heat="relaxation"),
                                           StepHold(0.1, 30.0), dict(output_times=[0.5])),
    "L-explicit-hold-drift": (dict(closure="L", heat="explicit", dt=0.01), StepHold(0.05, 0.3),
                              {}),
    "L-relaxation-ramp-oblique": (dict(closure="L", heat="relaxation", dt=2e-3),
                                  ForceRamp(rate=0.5, peak=0.05, hold=0.2,
                                            direction=(0.3, 0.2, -0.9)),
                                  dict(record_every=3, output_times=[0.07])),
    "A-relaxation-displacement": (dict(closure="A", heat="relaxation"),
                                  DisplacementControl(rate=2e-3, peak=1e-3, hold=0.5,
                                                      unload=True),
                                  dict(record_every=2, output_times=[0.3, 0.6])),
    "A-steady-fixed-dt-symplectic": (dict(closure="A", heat="steady", dt=5e-3,
                                          integrator="symplectic_euler"),
                                     ForceRamp(rate=0.4, peak=0.1, hold=1.0), {}),
}


@pytest.mark.parametrize("name", list(CASES))
def test_batched_equals_step_by_step(scene, name):
    opts, protocol, kw = CASES[name]
    a, ta, b, tb = _pair(scene, opts, protocol, **kw)
    assert ta.n_steps > 20
    _assert_same(a, ta, b, tb)
    # batched: far fewer kernel calls than steps
    assert a.stepper.stats["calls"] < ta.n_steps / 2
    assert b.stepper.stats["calls"] >= tb.n_steps


def test_the_exits_are_exercised(scene):
    """The cases above reach equilibrium, drift and output times (else they test less)."""
    _, ta, _, _ = _pair(scene, *CASES["A-steady-step-hold-equilibrium"][:2])
    assert ta.equilibrium
    assert ta.times[-1] == pytest.approx(20.0)
    _, tl, _, _ = _pair(scene, *CASES["L-explicit-hold-drift"][:2])
    assert tl.drifting


TRIPS = {
    # fixed dt 50x the bound: a node jumps an edge length at the first step
    "speed-first-step": (dict(closure="A", heat="steady", dt=0.93, enforce_dt=False),
                         StepHold(2.0, 5.0), "moves"),
    # 2.8x the bound: the speed guard trips inside a batch (step 29, between guard checks)
    "speed-mid-batch": (dict(closure="A", heat="steady", dt=0.0465, enforce_dt=False),
                        StepHold(0.2, 5.0), "moves"),
    # a tangential push folds the faces at the contact: the inversion guard (guard_every)
    "inverted-face": (dict(closure="A", heat="relaxation"), StepHold(5.0, 20.0,
                                                                      direction=(1, 0, 0)),
                      "inverted"),
    # 1.2x the bound, growth limit 10: the kinetic-energy guard
    "energy-growth": (dict(closure="A", heat="steady", dt=0.02478, enforce_dt=False,
                           energy_growth=10.0), StepHold(0.02, 50.0), "kinetic energy"),
}


@pytest.mark.parametrize("name", list(TRIPS))
def test_guards_trip_at_the_same_step_and_node(scene, name):
    opts, protocol, what = TRIPS[name]
    errs = []
    for batched in (True, False):
        with pytest.raises(StabilityError, match=what) as info:
            simulate(_model(scene, **opts), protocol, batched=batched)
        errs.append(info.value)
    assert (errs[0].step, errs[0].node, str(errs[0])) == (errs[1].step, errs[1].node,
                                                         str(errs[1]))
    a, ta, b, tb = _pair(scene, opts, protocol, on_instability="return")
    assert ta.status == "unstable"
    _assert_same(a, ta, b, tb)
    if name == "speed-mid-batch":
        assert errs[0].step % opts.get("guard_every", 16) != 0


@pytest.mark.parametrize("name", ["inverted-face", "energy-growth"])
def test_kernel_state_guards_numba_and_numpy(scene, name):
    """The state guards inside ``FusedStepper.drive`` (guard_every): the compiled kernel and its
    numpy twin stop after the same step with ``guard_failed``, on a multiple of guard_every,
    and the guard then raises what the step-by-step loop raises. Perturbation check: with the
    kernel's check off (guard_every=0) the batch runs to its end."""
    opts, protocol, what = TRIPS[name]
    every = opts.get("guard_every", 16)
    F = protocol.force * np.asarray(protocol.direction)
    runs = []
    for backend in ("numba", "numpy"):
        m = _model(scene, **opts)
        fs = FusedStepper(m, backend=backend)
        dt = opts.get("dt") or m.time_step_bound(protocol.force)[0]
        done = fs.drive(dt, np.tile(F, (3000, 1)), guard_every=every)
        assert fs.guard_failed, backend
        assert done < 3000, backend
        assert m.n_steps % every == 0, backend
        with pytest.raises(StabilityError, match=what):
            m.guard.check_state(m.n_steps, m.P, m.state.v2, dt)
        runs.append((done, m.P.copy()))
    assert runs[0][0] == runs[1][0]
    np.testing.assert_allclose(runs[0][1], runs[1][1], rtol=0, atol=1e-12 * np.abs(
        runs[1][1]).max())
    m = _model(scene, **opts)
    fs = FusedStepper(m)
    assert fs.drive(dt, np.tile(F, (runs[0][0] + 5, 1))) == runs[0][0] + 5
    assert not fs.guard_failed


def test_kernel_energy_reference_is_the_guards(scene):
    """After a batch with state checks the guard's reference energy is 1/2 sum m |V|^2 of the
    last checked step (the kernel sums block by block: equal to round-off)."""
    m = _model(scene, closure="A", heat="relaxation")
    fs = FusedStepper(m)
    F = np.array([0.0, 0.0, -0.1])
    dt = m.time_step_bound(0.1)[0]
    fs.drive(dt, np.tile(F, (48, 1)), guard_every=16)
    ek = 0.5 * float(np.dot(m.guard.masses, m.state.v2))
    assert m.n_steps == 48
    assert not fs.guard_failed
    assert m.guard.energy_prev == pytest.approx(ek, rel=1e-12)
    assert ek > 0


@pytest.mark.parametrize("batched", [True, False])
def test_output_time_at_a_hold_end_is_the_hold_state(scene, batched):
    """An output time at the nominal end of a hold that t (a sum of many steps) falls short of
    by more than 1e-12 relative is the hold's state, not the first step of the fast segment
    after it: the large-deformation readout once took calibrated T and M levels 1 mm past
    their displacement level (one step of the next ramp). Modelled here by an output time
    1e-9 relative past the hold's end before an unloading ramp that moves the contact 5 %
    of the peak per step."""
    m = _model(scene)
    peak, rate = 1e-3, 0.5
    prot = DisplacementControl(rate=rate, peak=peak, hold=0.05, unload=True)
    t_end = (peak / rate + 0.05) * (1.0 + 1e-9)
    tr = simulate(m, prot, output_times=[t_end], batched=batched)
    assert rate * tr.dt > 0.01 * peak  # one unloading step is visible
    P = tr.positions[float(t_end)]
    d = float((P[m.contact] - m.X[m.contact]) @ prot.direction)
    assert abs(d - peak) <= 1e-12 * peak
