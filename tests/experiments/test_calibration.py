"""Calibration of closure parameters (experiments.calibration), on model-made synthetic data,
and the calibration study run as a sweep. Every path is absolute (no dependence on the cwd)."""

import json
import math
import warnings
from types import SimpleNamespace

import numpy as np
import pytest
from numpy.testing import assert_allclose

from experiments.calibration import command as CMD
from experiments.calibration import records as R
from experiments.calibration import study as CS
from experiments.calibration.case_model import CaseModel
from experiments.calibration.fit import calibrate, case_errors, case_residuals
from experiments.calibration.staircase import Staircase, kinematic_ramp, quasi_static_response
from experiments.calibration.target import Reference, load_levels, reference_from_fem
from experiments.catalogue import SHIPPED_SCENES
from experiments.errors import SceneError
from experiments.scene.scene import load_scene
from heatsim.errors import ParameterError

DOWN = np.array([0.0, 0.0, -1.0])
SCENE = SHIPPED_SCENES / "validation_superquadric.toml"


@pytest.fixture(scope="module")
def base():
    return load_scene(SCENE, overrides={"geometry.n_u": 10, "geometry.n_v": 10})


def _synthetic(cm, values, forces=(0.05, 0.1), scale=1.0, direction=DOWN, name="synthetic"):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        d, U, tr = quasi_static_response(cm.model(values), forces, direction)
    assert tr.status == "ok"
    assert tr.equilibrium
    return Reference(name, np.asarray(forces), scale * d, scale * U, direction)


def _fit(cl, cm, ref, n=30):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return calibrate(cl, [(cm, ref)], max_evaluations=n)


def test_recovers_T_displacement_scale_and_follows_perturbed_data(base):
    cm = CaseModel(base, "T")
    ref = _synthetic(cm, {"young": 8000.0})
    rec = _fit("T", cm, ref)
    assert_allclose(rec["parameters"]["young"], 8000.0, rtol=1e-4)
    assert rec["cost"] < 1e-12
    # T is exactly linear in 1/E: data scaled by 1.1 must give E / 1.1, not 8000
    rec2 = _fit("T", cm, _synthetic(cm, {"young": 8000.0}, scale=1.1))
    assert_allclose(rec2["parameters"]["young"], 8000.0 / 1.1, rtol=1e-4)


def test_recovers_two_parameters_of_A(base):
    cm = CaseModel(base, "A")
    rec = _fit("A", cm, _synthetic(cm, {"K_c": 60.0, "young": 3000.0}))
    assert_allclose(rec["parameters"]["K_c"], 60.0, rtol=1e-3)
    assert_allclose(rec["parameters"]["young"], 3000.0, rtol=1e-3)
    assert rec["residuals"]["synthetic"]["field_rms"] < 1e-5


def test_held_out_errors_are_reported_not_fitted(base):
    cm = CaseModel(base, "T")
    fit = _synthetic(cm, {"young": 8000.0}, forces=(0.05,))
    held = Reference("held", np.array([0.05]), 1.5 * fit.displacement, 1.5 * fit.field, DOWN)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rec = calibrate("T", [(cm, fit)], [(cm, held)], max_evaluations=20)
    assert rec["fit_cases"] == ["synthetic"]
    assert rec["held_out_cases"] == ["held"]
    assert_allclose(rec["held_out_errors"]["held"]["contact"], (1 - 1.5) / 1.5, rtol=1e-3)


def test_residual_norms_are_the_relative_rms_errors():
    rng = np.random.default_rng(0)
    ref = Reference("r", np.array([1.0, 2.0, 3.0]), np.array([0.1, 0.2, 0.4]),
                    rng.standard_normal((50, 3)), DOWN)
    d = ref.displacement * 1.1
    U = ref.field + 0.01 * rng.standard_normal((50, 3))
    r = case_residuals(d, U, ref)
    e = case_errors(d, U, ref)
    assert_allclose(np.linalg.norm(r[:3]), e["curve_rms"], rtol=1e-12)
    assert_allclose(np.linalg.norm(r[3:]), e["field_rms"], rtol=1e-12)


def test_reference_from_fem_result_and_load_levels():
    n_steps, n = 4, 6
    s = np.linspace(0, 1, n_steps + 1)
    U = s[:, None, None] * np.ones((1, n + 2, 3))
    res = SimpleNamespace(force=-0.2 * s, displacement=0.01 * s, surface_displacement=U,
                          model="fem_svk", n_dofs=9, n_tets=3, wall_time=1.0, order=1)
    ref = reference_from_fem("c", res, n, DOWN, levels=[2, 4])
    assert_allclose(ref.forces, [0.1, 0.2])
    assert_allclose(ref.displacement, [0.005, 0.01])
    assert ref.field.shape == (n, 3)
    assert ref.scale == pytest.approx(0.01)
    assert load_levels(8) == [2, 4, 6, 8]
    assert load_levels(10) == [4, 6, 8, 10]
    assert load_levels(4) == [1, 2, 3, 4]
    assert load_levels(1) == [1]
    assert load_levels(8, "final") == [-1]


def test_store_roundtrip_and_apply(tmp_path, base):
    rec = {"name": "x-A", "closure": "A", "parameters": {"K_c": 70.0, "young": 4000.0}}
    path = R.save_calibration(rec, tmp_path)
    assert path == tmp_path / "x-A.json"
    back = R.load_calibration("x-A", tmp_path)
    assert back == rec
    assert R.load_calibration(str(path)) == rec
    p = R.calibrated_parameters(CaseModel(base, "A").params, back)
    assert p.K_c == 70.0
    assert p.young == 4000.0
    with pytest.raises(SceneError, match="not found"):
        R.load_calibration("missing", tmp_path)


def test_bad_input():
    with pytest.raises(ParameterError, match="forces"):
        Staircase((0.1, -1.0), 1.0)
    with pytest.raises(ParameterError, match="direction"):
        Staircase((0.1,), 1.0, (0.0, 0.0, 0.0))
    with pytest.raises(ParameterError, match="calibratable"):
        calibrate("L", [(None, None)])
    assert math.isclose(Staircase((0.1, 0.2), 2.0).duration, 4.0)


def test_staircase_ramps_and_kinematic_ramp(base):
    st = Staircase((0.1, 0.3), 1.0, DOWN, ramp=0.5)
    assert [s.kind for s in st.segments] == ["ramp", "hold", "ramp", "hold"]
    assert_allclose(st.level_ends, [1.5, 3.0])
    assert st.segments[2].start == 0.1
    assert st.segments[2].end == 0.3
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        mT = CaseModel(base, "T").model()
        mA = CaseModel(base, "A").model()
    assert kinematic_ramp(mA, (0.2,)) == 0.0  # force-driven contact: no ramp needed
    jump = 0.2 / mT.K_H
    n = math.ceil(jump / (0.5 * mT.L_min))
    assert kinematic_ramp(mT, (0.2,)) == (0.0 if n <= 1 else pytest.approx(
        n * mT.time_step_bound(0.2)[0]))


@pytest.mark.parametrize("sweeps", [3, 20])
def test_relaxation_sweeps_reach_the_heat_solve_and_equal_an_explicit_one(base, sweeps):
    """The model filters kind-specific heat options for its steady probe solve itself: the
    relaxation solve it builds gets the sweeps, and its staircase equals that of a model given
    the same heat solve built by hand (what calibration did before)."""
    from heatsim.heat.solves import make_heat_solve
    from heatsim.model import HeatAnalogyModel

    changes = {"heat": "relaxation", "heat_options": {"weights": "cotan", "sweeps": sweeps}}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        cm = CaseModel(base, "A", changes)
        m = cm.model()
        o, p = cm.options, cm.params
        hand = make_heat_solve("relaxation", cm.mesh, p.conductivity, p.capacity, cm.supports,
                               T0=p.T0, anisotropy="isotropic", geometry="current",
                               weights="cotan", sweeps=3)
        m_hand = HeatAnalogyModel(cm.mesh, cm.supports, cm.contact, p,
                                  o.with_values(heat_options={"weights": "cotan"}),
                                  heat_solve=hand)
        d, U, _ = quasi_static_response(m, (0.05,), DOWN, hold=0.5)
        d_hand, U_hand, _ = quasi_static_response(m_hand, (0.05,), DOWN, hold=0.5)
    assert m.heat.sweeps == sweeps
    if sweeps == 3:
        assert np.array_equal(d, d_hand)
        assert np.array_equal(U, U_hand)
    else:  # the comparison can fail: 20 sweeps are not 3
        assert not np.array_equal(U, U_hand)


def _fake_target(sc, levels="last_four"):
    """The 'SVK' target of a case scene made by closure T itself with E = 8000 Pa."""
    cm = CaseModel(sc, "T")
    d_hat = np.array([0.0, 0.0, -1.0 if sc["load.direction"] == "compressive" else 1.0])
    forces = (sc["load.peak"],)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        d, U, _ = quasi_static_response(cm.model({"young": 8000.0}), forces, d_hat)
    return Reference(sc.name, np.asarray(forces), d, U, d_hat)


def test_calibrate_command_runs_a_calibration_sweep(tmp_path, monkeypatch):
    """The command: scene file -> a sweep of calibration runs -> the finishing step writes the
    record JSON; a second call resumes (nothing is fitted again)."""
    scene = tmp_path / "s.toml"
    text = SCENE.read_text()
    scene.write_text(text.replace("n_u = 20", "n_u = 10").replace("n_v = 20", "n_v = 10"))
    calls = []

    def target(sc, kind="svk", levels="last_four"):
        calls.append(sc.name)
        return _fake_target(sc, levels)

    monkeypatch.setattr(CS, "fem_target", target)
    out = tmp_path / "cal"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        recs = CMD.calibrate_command(scene, quick=True, out=out, closures=["T"],
                                     progress=False)
    n = "validation_superquadric"  # the scene's own name key
    rec = R.load_calibration(f"{n}-T", out)
    assert rec == recs[0]
    assert_allclose(rec["parameters"]["young"], 8000.0, rtol=1e-3)
    assert rec["fit_cases"] == [f"{n}-small", f"{n}-large"]
    assert rec["held_out_cases"] == [f"{n}-other_direction"]
    assert rec["held_out_errors"][f"{n}-other_direction"]["field_rms"] < 1e-4
    assert rec["scene"] == str(scene)
    runs_dir = out / n
    assert (runs_dir / "runs.csv").exists()
    meta = json.loads((runs_dir / "metadata.json").read_text())
    assert meta["study"]["calibration"]["records"] == [str(out / f"{n}-T.json")]
    assert {"git", "versions", "command"} <= set(meta)
    n_calls = len(calls)
    (out / f"{n}-T.json").unlink()
    assert CMD.calibrate_command(scene, quick=True, out=out, closures=["T"],
                                 progress=False) == recs
    assert len(calls) == n_calls  # resumed from the stored run: no target solved again


def test_calibration_scene_validation(base):
    """Bad cases and closures are bad input, found before anything runs."""
    given = dict(base.given, **{"study.kind": "calibration"})
    with pytest.raises(SceneError, match="study.fit"):
        CS.preflight(load_scene(given))
    fit = [{"name": "a", "set": {"load.peak": 0.05}}]
    with pytest.raises(SceneError, match="model.closure"):
        CS.preflight(load_scene(dict(given, **{"study.fit": fit, "model.closure": "L"})))
    with pytest.raises(SceneError, match="unknown key 'load.peek'"):
        load_scene(dict(given, **{"study.fit": [{"name": "a", "set": {"load.peek": 1}}]}))
    with pytest.raises(SceneError, match="not used before"):
        load_scene(dict(given, **{"study.fit": fit + fit}))
    with pytest.raises(SceneError, match="cannot be set by a case"):
        load_scene(dict(given, **{"study.fit": [{"name": "a", "set": {"study.kind": "x"}}]}))
    bad = [{"name": "a", "set": {"load.peak": -1.0}}]
    with pytest.raises(SceneError, match="load case 'a'"):
        CS.preflight(load_scene(dict(given, **{"study.fit": bad})))
    ok = load_scene(dict(given, **{"study.fit": fit}))
    CS.preflight(ok)
    assert CS.provides(ok) == {f"{ok.name}-A": "A"}
