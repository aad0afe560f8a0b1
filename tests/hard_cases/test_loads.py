"""Hard loads: large compressive and tensile loads, the SVK compression limit, loads faster
than the explicit step (docs/MODEL.md §4 A/T, §5; docs/FEM.md §2 pitfalls).

Already covered elsewhere (docs/HARD_CASES.md): SVK dead pressure beyond K/sqrt(3) is a
SolverError naming the limit point (tests/reference_fem/test_patch.py::
test_dead_pressure_beyond_the_svk_limit_is_a_limit_point), the uniaxial SVK bar at 0.7 and 1.3
stretch (::test_uniaxial_svk_bar_free_lateral_faces), compressive and tensile smoke runs
(tests/heatsim/model/test_model.py::test_compressive_and_tensile).
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from numpy.testing import assert_allclose

from heatsim.errors import DriftWarning, StabilityError
from heatsim.model import HeatAnalogyModel
from heatsim.model.parameters import ModelOptions
from heatsim.model.protocols import DisplacementControl, ForceRamp, StepHold
from reference_fem import Material, svk_uniaxial_lateral_stretch, svk_uniaxial_stress
from tests.conftest import PARAMS

UP, DOWN = (0.0, 0.0, 1.0), (0.0, 0.0, -1.0)


def _model(plate, **opts):
    mesh, sup, c = plate
    opts.setdefault("geometry", "rest")
    return HeatAnalogyModel(mesh, sup, c, PARAMS, ModelOptions(**opts))


@pytest.mark.parametrize("direction", [DOWN, UP], ids=["compressive", "tensile"])
@pytest.mark.parametrize("closure", ["A", "T"])
def test_large_load_half_the_snap_through_force(plate, closure, direction):
    """|F| = 0.5 x 0.76 K_c Lbar: the contact moves 0.38 edge lengths, u_c = |F| / K_H to 1e-6
    (A: static tether balance; T: exactly S_H), supports pinned, every value finite."""
    mesh, sup, c = plate
    mdl = _model(plate, closure=closure)
    F = 0.5 * 0.76 * mdl.K_c * mdl.L_bar
    tr = mdl.simulate(StepHold(F, 0.3, direction=direction))
    assert tr.status == "ok", tr.message
    assert_allclose(tr.displacement[-1], F / mdl.K_H, rtol=1e-6)
    assert_allclose(tr.displacement[-1] / mdl.L_bar, 0.38, rtol=1e-6)
    assert np.isfinite(tr.final_positions).all()
    assert_allclose(tr.final_positions[sup], mesh.points[sup], rtol=0, atol=0)
    moved = tr.final_positions[c] - mesh.points[c]
    assert np.sign(moved[2]) == np.sign(direction[2])  # along the load, both ways


def test_closure_T_step_far_beyond_an_edge_is_a_named_jump_error(plate):
    """T places the contact kinematically at S_H: a step load with S_H > L_min trips the jump
    guard at step 1, naming the node, the distance and the edge length."""
    mdl = _model(plate, closure="T")
    F = 3.0 * 0.76 * mdl.K_c * mdl.L_bar
    with pytest.raises(StabilityError, match=rf"node {plate[2]} moves [0-9.e-]+ m in one step at "
                       r"step 1, more than the edge length") as ei:
        mdl.simulate(StepHold(F, 0.3))
    assert ei.value.step == 1
    assert ei.value.node == plate[2]


def test_svk_uniaxial_compression_limit_point_formula():
    """docs/FEM.md §2: P11 = (E/2) l (l^2 - 1) peaks at l = 1/sqrt(3), |P| = E/(3 sqrt 3), and
    softens to 0 as l -> 0; in tension the lateral stretch vanishes at sqrt(1 + 1/nu)."""
    mat = Material(E=5.0e3, nu=0.45)
    lam = np.linspace(1e-4, 1.0, 200_001)
    P = svk_uniaxial_stress(lam, mat)
    k = int(np.argmin(P))
    assert_allclose(lam[k], 1 / np.sqrt(3), atol=1e-5)
    assert_allclose(-P[k], mat.E / (3 * np.sqrt(3)), rtol=1e-9)
    assert abs(P[0]) < 1e-3 * abs(P[k])  # softens to zero: no resistance to inversion
    assert_allclose(svk_uniaxial_lateral_stretch(np.sqrt(1 + 1 / 0.45), mat), 0.0, atol=1e-7)


def test_force_ramp_faster_than_one_step(plate):
    """A ramp that lasts 1 % of the automatic step: one (shortened) step, then the hold at the
    peak; the run is stable and the force curve reaches the peak."""
    mdl = _model(plate)
    dt = mdl.time_step_bound(0.02)[0]
    tr = mdl.simulate(ForceRamp(rate=0.02 / (0.01 * dt), peak=0.02, hold=0.3))
    assert tr.status == "ok"
    assert tr.dt == pytest.approx(dt, rel=1e-12)
    assert_allclose(tr.times[1], 0.01 * dt, rtol=1e-9)  # the ramp step is cut to the segment
    assert_allclose(tr.force[-1], 0.02, rtol=1e-12)
    assert_allclose(tr.displacement[-1], 0.02 / mdl.K_H, rtol=1e-3)


def test_displacement_control_far_faster_than_the_step(plate):
    """2 mm at 1000 m/s (2 microseconds, << dt): the contact reaches the peak in one step,
    the reaction is finite and the hold settles; the supports stay pinned."""
    mesh, sup, c = plate
    mdl = _model(plate)
    tr = mdl.simulate(DisplacementControl(rate=1e3, peak=2e-3, hold=0.3))
    assert tr.status == "ok"
    assert_allclose(tr.displacement[-1], 2e-3, rtol=1e-12)
    assert np.isfinite(tr.force).all()
    assert tr.force[-1] > 0
    assert_allclose(tr.final_positions[sup], mesh.points[sup], rtol=0, atol=0)


def test_short_hold_of_a_settling_closure_A_is_not_drift(plate):
    """A 0.05 s hold (26 steps) of closure A: the speed decays geometrically; no DriftWarning
    (regression: fixed in heatsim's simulate loop, drift of a restoring closure judged only over
    holds >= 50 gamma/K)."""
    mdl = _model(plate)
    with warnings.catch_warnings():
        warnings.simplefilter("error", DriftWarning)
        tr = mdl.simulate(StepHold(0.02, 0.05))
    assert not tr.drifting
