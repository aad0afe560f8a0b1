"""Calibration of closure parameters (experiments.calibration.calibration), on model-made synthetic data."""

import math
import warnings
from types import SimpleNamespace

import numpy as np
import pytest
from numpy.testing import assert_allclose

from experiments.calibration import calibration as C
from experiments.errors import SceneError
from experiments.scene.scene import load_scene
from heatsim.errors import ParameterError

DOWN = np.array([0.0, 0.0, -1.0])


@pytest.fixture(scope="module")
def base():
    return load_scene("experiments/scenes/validation_superquadric.toml",
                      overrides={"geometry.n_u": 10, "geometry.n_v": 10})


def _synthetic(cm, values, forces=(0.05, 0.1), scale=1.0):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        d, U, tr = C.quasi_static_response(cm.model(values), forces, DOWN)
    assert tr.status == "ok"
    assert tr.equilibrium
    return C.Reference("synthetic", np.asarray(forces), scale * d, scale * U, DOWN)


def _fit(cl, cm, ref, n=30):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return C.calibrate(cl, [(cm, ref)], max_evaluations=n)


def test_recovers_T_displacement_scale_and_follows_perturbed_data(base):
    cm = C.CaseModel(base, "T")
    ref = _synthetic(cm, {"young": 8000.0})
    rec = _fit("T", cm, ref)
    assert_allclose(rec["parameters"]["young"], 8000.0, rtol=1e-4)
    assert rec["cost"] < 1e-12
    # T is exactly linear in 1/E: data scaled by 1.1 must give E / 1.1, not 8000
    rec2 = _fit("T", cm, _synthetic(cm, {"young": 8000.0}, scale=1.1))
    assert_allclose(rec2["parameters"]["young"], 8000.0 / 1.1, rtol=1e-4)


def test_recovers_two_parameters_of_A(base):
    cm = C.CaseModel(base, "A")
    rec = _fit("A", cm, _synthetic(cm, {"K_c": 60.0, "young": 3000.0}))
    assert_allclose(rec["parameters"]["K_c"], 60.0, rtol=1e-3)
    assert_allclose(rec["parameters"]["young"], 3000.0, rtol=1e-3)
    assert rec["residuals"]["synthetic"]["field_rms"] < 1e-5


def test_held_out_errors_are_reported_not_fitted(base):
    cm = C.CaseModel(base, "T")
    fit = _synthetic(cm, {"young": 8000.0}, forces=(0.05,))
    held = C.Reference("held", np.array([0.05]), 1.5 * fit.displacement, 1.5 * fit.field, DOWN)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rec = C.calibrate("T", [(cm, fit)], [(cm, held)], max_evaluations=20)
    assert rec["fit_cases"] == ["synthetic"]
    assert rec["held_out_cases"] == ["held"]
    assert_allclose(rec["held_out_errors"]["held"]["contact"], (1 - 1.5) / 1.5, rtol=1e-3)


def test_residual_norms_are_the_relative_rms_errors():
    rng = np.random.default_rng(0)
    ref = C.Reference("r", np.array([1.0, 2.0, 3.0]), np.array([0.1, 0.2, 0.4]),
                      rng.standard_normal((50, 3)), DOWN)
    d = ref.displacement * 1.1
    U = ref.field + 0.01 * rng.standard_normal((50, 3))
    r = C.case_residuals(d, U, ref)
    e = C.case_errors(d, U, ref)
    assert_allclose(np.linalg.norm(r[:3]), e["curve_rms"], rtol=1e-12)
    assert_allclose(np.linalg.norm(r[3:]), e["field_rms"], rtol=1e-12)


def test_reference_from_fem_result():
    n_steps, n = 4, 6
    s = np.linspace(0, 1, n_steps + 1)
    U = s[:, None, None] * np.ones((1, n + 2, 3))
    res = SimpleNamespace(force=-0.2 * s, displacement=0.01 * s, surface_displacement=U,
                          model="fem_svk", n_dofs=9, n_tets=3, wall_time=1.0, order=1)
    ref = C.reference_from_fem("c", res, n, DOWN, levels=[2, 4])
    assert_allclose(ref.forces, [0.1, 0.2])
    assert_allclose(ref.displacement, [0.005, 0.01])
    assert ref.field.shape == (n, 3)
    assert ref.scale == pytest.approx(0.01)


def test_store_roundtrip_and_apply(tmp_path, base):
    rec = {"name": "x-A", "closure": "A", "parameters": {"K_c": 70.0, "young": 4000.0}}
    path = C.save_calibration(rec, tmp_path)
    assert path == tmp_path / "x-A.json"
    back = C.load_calibration("x-A", tmp_path)
    assert back == rec
    assert C.load_calibration(str(path)) == rec
    p = C.calibrated_parameters(C.CaseModel(base, "A").params, back)
    assert p.K_c == 70.0
    assert p.young == 4000.0
    with pytest.raises(SceneError, match="not found"):
        C.load_calibration("missing", tmp_path)


def test_bad_input():
    with pytest.raises(ParameterError, match="forces"):
        C.Staircase((0.1, -1.0), 1.0)
    with pytest.raises(ParameterError, match="calibratable"):
        C.calibrate("L", [(None, None)])
    assert math.isclose(C.Staircase((0.1, 0.2), 2.0).duration, 4.0)


def test_staircase_ramps_and_kinematic_ramp(base):
    st = C.Staircase((0.1, 0.3), 1.0, DOWN, ramp=0.5)
    assert [s.kind for s in st.segments] == ["ramp", "hold", "ramp", "hold"]
    assert_allclose(st.level_ends, [1.5, 3.0])
    assert st.segments[2].start == 0.1
    assert st.segments[2].end == 0.3
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        mT = C.CaseModel(base, "T").model()
        mA = C.CaseModel(base, "A").model()
    assert C.kinematic_ramp(mA, (0.2,)) == 0.0  # force-driven contact: no ramp needed
    jump = 0.2 / mT.K_H
    n = math.ceil(jump / (0.5 * mT.L_min))
    assert C.kinematic_ramp(mT, (0.2,)) == (0.0 if n <= 1 else pytest.approx(
        n * mT.time_step_bound(0.2)[0]))


def test_relaxation_sweeps_reach_the_heat_solve(base):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        cm = C.CaseModel(base, "A", {"heat": "relaxation", "heat_options": {"sweeps": 3}})
        m = cm.model()
    assert m.heat.sweeps == 3
    assert "sweeps" not in m.options.heat_options


def test_calibrate_command_wiring_with_synthetic_references(tmp_path, monkeypatch):
    """The command: scene file -> fit/held-out cases -> JSON; references made by T itself."""
    scene = tmp_path / "s.toml"
    text = open("experiments/scenes/validation_superquadric.toml").read()
    scene.write_text(text.replace("n_u = 20", "n_u = 10").replace("n_v = 20", "n_v = 10"))

    def fake_reference(sc, kind="svk", cache_dir=None, levels=None):
        cm = C.CaseModel(sc, "T")
        d_hat = np.array([0.0, 0.0, -1.0 if sc["load.direction"] == "compressive" else 1.0])
        forces = (sc["load.peak"],)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            d, U, _ = C.quasi_static_response(cm.model({"young": 8000.0}), forces, d_hat)
        return C.Reference(sc.name, np.asarray(forces), d, U, d_hat)

    monkeypatch.setattr(C, "svk_reference", fake_reference)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        recs = C.calibrate_command(scene, quick=True, out=tmp_path / "cal", closures=["T"],
                                   progress=False)
    n = "validation_superquadric"  # the scene's own name key
    rec = C.load_calibration(f"{n}-T", tmp_path / "cal")
    assert rec == recs[0]
    assert_allclose(rec["parameters"]["young"], 8000.0, rtol=1e-3)
    assert rec["fit_cases"] == [f"{n}-small", f"{n}-large"]
    assert rec["held_out_cases"] == [f"{n}-other_direction"]
    assert rec["held_out_errors"][f"{n}-other_direction"]["field_rms"] < 1e-4
