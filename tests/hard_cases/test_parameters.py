"""Hard parameters (docs/MODEL.md §5, §6): a result within tolerance, or a named error.

Already covered elsewhere (docs/HARD_CASES.md): contact on a support and empty supports
(tests/heatsim/model/test_model.py::test_parameter_and_option_errors,
tests/experiments/test_cli.py::test_contact_on_a_support_is_bad_input), 1.1 x and 2 x the
time-step bound
(tests/heatsim/dynamics/test_integrate.py::test_requested_dt_above_bound_is_refused, ::
test_twice_the_bound_trips_the_runtime_guard), k < 1e-6 k_max in the heat solve
(tests/heatsim/heat/test_operators.py::test_bad_inputs_raise_named_errors).
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from numpy.testing import assert_allclose

from heatsim.errors import ParameterError, StabilityError, TimeStepError
from heatsim.model import HeatAnalogyModel
from heatsim.model.parameters import ModelOptions
from heatsim.model.protocols import StepHold
from tests.conftest import PARAMS


def _model(plate, params=PARAMS, **opts):
    mesh, sup, c = plate
    opts.setdefault("geometry", "rest")
    return HeatAnalogyModel(mesh, sup, c, params, ModelOptions(**opts))


def _pinned_and_finite(tr, plate):
    mesh, sup, _ = plate
    assert np.isfinite(tr.final_positions).all()
    assert np.isfinite(tr.temperature).all()
    assert_allclose(tr.final_positions[sup], mesh.points[sup], rtol=0, atol=0)


@pytest.mark.parametrize("anisotropy", ["conservative", "literal"])
def test_conductivity_contrast_of_1e6_runs_and_below_is_refused(plate, anisotropy):
    """k_c = 1e-6 k_max at the contact (the §6 limit): a finite, pinned result whose contact
    displacement stays below an edge length; 0.99e-6 is refused naming the node."""
    mesh, _, c = plate
    k = np.full(mesh.n_nodes, 0.4)
    k[c] = 0.4e-6
    mdl = _model(plate, PARAMS.with_values(conductivity=k.copy()), anisotropy=anisotropy)
    tr = mdl.simulate(StepHold(0.02, 0.2))
    assert tr.status == "ok", tr.message
    _pinned_and_finite(tr, plate)
    assert 0.0 < tr.displacement[-1] < mdl.L_bar
    k[c] = 0.99 * 0.4e-6
    with pytest.raises(ParameterError, match=rf"conductivity\[{c}\]: allowed range \[1e-6 k_max"):
        PARAMS.with_values(conductivity=k)


def test_zero_damping_with_forward_euler_is_refused_naming_the_node(plate):
    mdl = _model(plate, PARAMS.with_values(damping=0.0))
    with pytest.raises(ParameterError, match=r"damping: node \d+ has m=0.001, gamma=0, K=.*"
                       r"unstable for every dt with gamma = 0"):
        mdl.simulate(StepHold(0.02, 0.05))


def test_zero_damping_with_symplectic_euler_finishes(plate):
    mdl = _model(plate, PARAMS.with_values(damping=0.0), integrator="symplectic_euler",
                 max_steps=20_000)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)  # no divide-by-zero on the way
        tr = mdl.simulate(StepHold(0.02, 0.02), on_instability="return")
    assert tr.dt > 0.0
    assert tr.status in ("ok", "unstable")
    assert tr.status == "unstable" or tr.times[-1] == pytest.approx(0.02, rel=1e-9)
    _pinned_and_finite(tr, plate)


def test_tiny_damping_stops_at_max_steps_with_a_named_status(plate):
    """gamma = 1e-9: the bound theta gamma / K is ~1e-12 s; the run stops at max_steps with
    status 'truncated', a message naming max_steps and the time reached, a finite state."""
    mdl = _model(plate, PARAMS.with_values(damping=1e-9), max_steps=500)
    tr = mdl.simulate(StepHold(0.02, 0.1))
    assert tr.status == "truncated"
    assert tr.n_steps == 500
    assert "max_steps=500" in tr.message
    assert "of 0.1 s" in tr.message
    assert 0 < tr.dt < 1e-10
    _pinned_and_finite(tr, plate)


def test_huge_mass_ratio_picks_the_light_node_and_stays_finite(plate):
    """Masses 1e-3 and 1e3 kg alternating (ratio 1e6): the automatic step is set by a light
    node, the run is stable and pinned."""
    mesh, _, c = plate
    m = np.full(mesh.n_nodes, 1e-3)
    m[::2] = 1e3
    mdl = _model(plate, PARAMS.with_values(mass=m))
    dt, node, which = mdl.time_step_bound(0.02)
    # forward Euler, underdamped: theta gamma / K does not depend on m, so the heavy nodes
    # do not shorten the step (the same bound as with uniform light masses)
    dt_light = _model(plate).time_step_bound(0.02)[0]
    assert which == "mechanics"
    assert dt == pytest.approx(dt_light, rel=1e-12)
    tr = mdl.simulate(StepHold(0.02, 0.2))
    assert tr.status == "ok"
    _pinned_and_finite(tr, plate)
    assert tr.displacement[-1] > 0


def test_parameters_do_not_freeze_the_callers_arrays():
    k = np.full(49, 0.4)
    p = PARAMS.with_values(conductivity=k, mass=np.full(49, 1e-3))
    assert not p.conductivity.flags.writeable  # the parameters' own copy is frozen
    k[0] = 0.5  # the caller's array stays writable ...
    assert p.conductivity[0] == 0.4  # ... and the parameters kept their own copy


def _snap_force(mdl) -> float:
    """|F| above which mode A snaps through (§4 A): 0.76 K_c Lbar."""
    return 0.76 * mdl.K_c * mdl.L_bar


def test_force_beyond_snap_through_is_a_named_stability_error(plate):
    """2 x the §4 A estimate: the contact passes its neighbours, a face inverts; the error
    names the face, its nodes and the step (.step, .node set); 0.1 x the estimate is fine."""
    mdl = _model(plate)
    F = 2.0 * _snap_force(mdl)
    with pytest.raises(StabilityError, match=r"face \d+ \(nodes \[\d+, \d+, \d+\]\) inverted "
                       r"at step \d+ \(n_t . n_t0 < 0") as ei:
        mdl.simulate(StepHold(F, 0.5))
    assert ei.value.step > 0
    assert ei.value.node is not None
    tr = _model(plate).simulate(StepHold(0.1 * _snap_force(mdl), 0.5))
    assert tr.status == "ok"


def test_force_near_snap_through_warns_first(plate):
    mdl = _model(plate)
    with pytest.warns(UserWarning, match="snap"):
        mdl.simulate(StepHold(2.0 * _snap_force(mdl), 0.5), on_instability="return")


def test_time_step_exactly_at_the_bound_is_accepted_and_just_above_refused(plate):
    F = 0.02
    dt, node, _ = _model(plate).time_step_bound(F)
    tr = _model(plate, dt=dt).simulate(StepHold(F, 0.05))
    assert tr.status == "ok"
    assert tr.dt == dt
    with pytest.raises(TimeStepError, match=rf"exceeds the forward_euler stability bound .* "
                       rf"at node {node}: m=.*gamma=.*K="):
        _model(plate, dt=dt * (1 + 1e-9)).simulate(StepHold(F, 0.05))
