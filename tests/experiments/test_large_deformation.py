"""Large deformation in experiments: neo-Hookean references in scenes, the rigid punch, one
FEM path read at many levels, SVK reported past its limit, the quasi-static staircases, the
per-state metrics, and the large-deformation study end to end (quick scenes, P1)."""

from __future__ import annotations

import threading
import time

import numpy as np
import pandas as pd
import pytest

from experiments.cli import SHIPPED_SCENES, SHIPPED_SWEEPS
from experiments.errors import SceneError
from experiments.run import metrics as M
from experiments.scene.scene import load_scene

LD_SCENE = SHIPPED_SCENES / "indentation_superquadric.toml"


def _validation(**over):
    """The quick validation cushion (10 x 10 net, P1, 2 layers) with ``over``."""
    base = {"references.mass_spring": False, "load.hold": 0.05}
    return load_scene(SHIPPED_SCENES / "validation_superquadric.toml", quick=True,
                      overrides={**base, **over})


def _problem(scene):
    from experiments.run.build import build_contact, build_mesh
    from experiments.run.references import fem_problem

    mesh = build_mesh(scene)
    return fem_problem(scene, mesh, build_contact(scene, mesh)), mesh


# -- scene keys --------------------------------------------------------------------------------
def test_new_reference_keys_keep_the_run_id_at_their_defaults_and_validate():
    a = _validation()
    for key, value in (("references.punch", "bonded"), ("references.load_factors", []),
                       ("references.peak", "auto"), ("references.newton_budget", 40)):
        assert _validation(**{key: value}).run_id == a.run_id, key
    assert _validation(**{"references.punch": "frictionless"}).run_id != a.run_id
    with pytest.raises(SceneError, match="references.punch"):
        _validation(**{"references.punch": "glued"})
    with pytest.raises(SceneError, match="references.models"):
        _validation(**{"references.models": ["mooney"]})
    assert _validation(**{"references.models": ["neo_hookean"]})["references.models"] == [
        "neo_hookean"]


def test_load_path_keys_are_checked_before_anything_runs():
    from experiments.run.references import check_path_keys

    ok = _validation(**{"load.peak": 0.1, "references.peak": 0.2,
                        "references.load_factors": [0.25, 0.5, 1.0]})
    check_path_keys(ok)
    bad = {"references.load_factors": [0.5, 0.25, 1.0]}
    with pytest.raises(SceneError, match="load_factors must increase and end at 1"):
        check_path_keys(_validation(**bad))
    with pytest.raises(SceneError, match="end at 1"):
        check_path_keys(_validation(**{"references.load_factors": [0.5, 0.9]}))
    with pytest.raises(SceneError, match="not a state of the FEM load path"):
        check_path_keys(_validation(**{"load.peak": 0.1, "references.peak": 0.3,
                                       "references.load_factors": [0.5, 1.0]}))
    with pytest.raises(SceneError, match="at least load.peak"):
        check_path_keys(_validation(**{"load.peak": 0.1, "references.peak": 0.05}))


# -- the rigid punch and the neo-Hookean reference in a scene ----------------------------------
@pytest.mark.parametrize("mode", ["frictionless", "bonded"])
def test_punch_mode_poses_reference_fems_punch(mode):
    """references.punch reaches reference_fem's punch: the scene's neo-Hookean reference is
    reference_fem.punch_curve of the same solid, patch and depth, to round-off."""
    from experiments.run.references import solve
    from reference_fem.punch import punch_curve

    sc = _validation(**{"load.control": "displacement", "load.peak": 0.004,
                        "references.punch": mode, "references.svk_steps": 2})
    problem, _ = _problem(sc)
    res = solve(problem, "neo_hookean", cache=False)
    ref = punch_curve(problem.solid, problem.material, problem.supports, problem.patch,
                      0.004, mode, "neo_hookean", order=1, n_steps=2)
    assert res.model == "fem_neo_hookean"
    np.testing.assert_allclose(res.force, ref.force, rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(res.surface_displacement, ref.surface_displacement,
                               rtol=1e-10, atol=1e-14)


def test_frictionless_and_bonded_punches_differ_and_bonded_is_the_old_default():
    from experiments.run import fem_cache

    kw = {"load.control": "displacement", "load.peak": 0.004}
    fr, _ = _problem(_validation(**kw, **{"references.punch": "frictionless"}))
    bo, _ = _problem(_validation(**kw, **{"references.punch": "bonded"}))
    old, _ = _problem(_validation(**kw))
    assert fr.load.components == "direction"
    assert bo.load.components == "full"
    assert fem_cache.problem_key("linear", bo) == fem_cache.problem_key("linear", old)
    assert fem_cache.problem_key("linear", fr) != fem_cache.problem_key("linear", bo)


def test_neo_hookean_scene_run_tends_to_linear_at_small_load():
    """A scene run with all three references at 0.05 mm (0.06 % of the height): each is ok,
    with its curve; the nonlinear punch forces differ from the linear one by an amount
    proportional to the depth (first order: x 10 depth, x 10 difference), below 0.2 %
    here. The FEM tests pin the closed forms; this pins that the scene reaches them."""
    from experiments.run.references import solve
    from experiments.run.runner import execute_run, run_scene

    kw = {"load.control": "displacement", "references.punch": "frictionless",
          "references.svk_steps": 2}
    sc = _validation(**kw, **{"load.peak": 5e-5, "load.rate": 5e-4,
                              "references.models": ["linear", "svk", "neo_hookean"]})
    res = execute_run((run_scene, sc.to_dict()))
    row, curves = res["row"], pd.DataFrame(res["curves"])
    assert row["status"] == "ok"
    assert all(row[f"status.fem_{k}"] == "ok" for k in ("linear", "svk", "neo_hookean"))
    assert {"fem_linear", "fem_svk", "fem_neo_hookean"} <= set(curves["model"])
    assert "fem_neo_hookean_displacement" in res["fields"]
    gap = {}
    for peak in (5e-5, 5e-6):
        problem, _ = _problem(_validation(**kw, **{"load.peak": peak}))
        f = {k: solve(problem, k, cache=False).force[-1] for k in ("linear", "svk",
                                                                     "neo_hookean")}
        gap[peak] = {k: f[k] / f["linear"] - 1 for k in ("svk", "neo_hookean")}
    curve = curves[curves["model"] == "fem_neo_hookean"]["force"].iloc[-1]
    lin = curves[curves["model"] == "fem_linear"]["force"].iloc[-1]
    assert curve / lin - 1 == pytest.approx(gap[5e-5]["neo_hookean"], rel=1e-9)
    for law in ("svk", "neo_hookean"):
        assert 0 < abs(gap[5e-5][law]) < 2e-3
        assert gap[5e-5][law] / gap[5e-6][law] == pytest.approx(10.0, rel=0.01)


def test_svk_past_its_limit_is_reported_and_the_hca_row_kept():
    """The punch to 30 % of the height: SVK stops at its compressive limit; the run is ok,
    status.fem_svk failed with the limit stretch named, and its converged states stay a
    curve; neo-Hookean reaches the peak."""
    from experiments.run.runner import execute_run, run_scene

    sc = _validation(**{"load.control": "displacement", "load.peak": 0.024,
                        "load.rate": 0.05, "references.models": ["svk", "neo_hookean"],
                        "references.punch": "frictionless", "references.svk_steps": 6,
                        "references.newton_budget": 12})
    res = execute_run((run_scene, sc.to_dict()))
    row, curves = res["row"], pd.DataFrame(res["curves"])
    assert row["status"] in ("ok", "unstable")  # the HCA row, whatever SVK does
    assert row["status.fem_svk"] == "failed"
    assert row["status.fem_neo_hookean"] == "ok"
    assert "SVK Newton cannot go on" in row["message"]
    assert "1/sqrt(3) = 0.5774" in row["message"]
    svk = curves[curves["model"] == "fem_svk"]
    assert 2 <= len(svk) < 7
    assert 0 < row["metric.fem_svk.reached_displacement"] < 0.024
    assert float(curves[curves["model"] == "fem_neo_hookean"]["displacement"].iloc[-1]) == (
        pytest.approx(0.024, rel=1e-12))
    assert "metric.fem_svk.disp_rms" not in row


# -- one path, many readers ------------------------------------------------------------------
def test_a_state_of_a_longer_path_is_the_solve_to_that_state(tmp_path):
    """A scene whose load.peak is a state of a longer shared path (references.peak) reads
    that state from the cached path: the same numbers as the path's state, and within the
    Newton tolerance of a solve to that peak on its own (hyperelastic: path-independent)."""
    from experiments.run.context import RunContext, active
    from experiments.run.references import run_reference

    factors = [0.25, 0.5, 0.75, 1.0]
    kw = {"load.control": "displacement", "references.punch": "frictionless",
          "references.load_factors": factors}
    long = _validation(**kw, **{"load.peak": 0.008})
    short = _validation(**kw, **{"load.peak": 0.004, "references.peak": 0.008})
    alone = _validation(**{"load.control": "displacement", "load.peak": 0.004,
                           "references.punch": "frictionless",
                           "references.load_factors": [0.5, 1.0]})
    from experiments.run.build import build_contact

    ctx = RunContext(tmp_path / "cal", tmp_path / "cache")
    with active(ctx):
        _, mesh = _problem(long)
        contact = build_contact(long, mesh)
        r_long, _, _ = run_reference(long, "neo_hookean", mesh, contact)
        n_files = len(list((tmp_path / "cache").glob("*.npz")))
        r_short, _, u_short = run_reference(short, "neo_hookean", mesh, contact)
        assert len(list((tmp_path / "cache").glob("*.npz"))) == n_files == 1  # a cache hit
    r_alone, _, u_alone = run_reference(alone, "neo_hookean", mesh, contact)
    assert len(r_short.force) == 3  # states 0, 0.25, 0.5 of the long path
    np.testing.assert_array_equal(r_short.force, r_long.force[:3])
    np.testing.assert_array_equal(u_short, r_long.surface_displacement[2][: mesh.n_nodes])
    assert r_short.force[-1] == pytest.approx(r_alone.force[-1], rel=1e-6)
    np.testing.assert_allclose(u_short, u_alone, rtol=0, atol=1e-6 * 0.004)
    assert r_short.force[-1] != pytest.approx(r_long.force[-1], rel=0.1)


def test_linear_path_at_load_factors_is_the_solution_scaled():
    from experiments.run.references import solve

    sc = _validation(**{"references.load_factors": [0.1, 0.4, 1.0]})
    problem, _ = _problem(sc)
    res = solve(problem, "linear", cache=False)
    np.testing.assert_array_equal(res.load_factors, [0.0, 0.1, 0.4, 1.0])
    np.testing.assert_allclose(res.force, res.load_factors * res.force[-1], rtol=1e-15)
    np.testing.assert_allclose(res.surface_displacement[2], 0.4 * res.surface_displacement[-1],
                               rtol=1e-14, atol=0)
    plain = solve(_problem(_validation())[0], "linear", cache=False)
    np.testing.assert_array_equal(plain.surface_displacement[-1], res.surface_displacement[-1])


def test_processes_posing_one_problem_wait_for_one_solve(tmp_path, monkeypatch):
    """The cache lock: two threads (separate lock-file descriptions, as two processes) that
    ask for one problem solve it once; the second reads the first's entry."""
    from experiments.run import references as R
    from experiments.run.context import RunContext, active

    problem, _ = _problem(_validation())
    calls = []
    orig = R._solve_now

    def slow(p, kind):
        calls.append(kind)
        time.sleep(0.3)
        return orig(p, kind)

    monkeypatch.setattr(R, "_solve_now", slow)
    out = []
    with active(RunContext(tmp_path / "cal", tmp_path / "cache")):
        threads = [threading.Thread(target=lambda: out.append(R.solve(problem, "linear")))
                   for _ in range(2)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    assert calls == ["linear"]
    assert len(out) == 2
    np.testing.assert_array_equal(out[0].force, out[1].force)


# -- metrics along a path ----------------------------------------------------------------------
def _states(d, f, n=5):
    d = np.asarray(d, float)
    shape = np.linspace(0.0, 1.0, n)[:, None] * np.array([0.0, 0.0, -1.0])
    return {"displacement": d, "force": np.asarray(f, float),
            "field": d[:, None, None] * shape[None]}


def test_level_errors_are_exact_on_constructed_paths():
    d = np.array([1.0, 2.0, 3.0, 4.0]) * 1e-3
    ref = _states(d, 100.0 * d)
    same = M.level_errors(ref, ref)
    for e in ("field_rms", "force_error", "displacement_error"):
        np.testing.assert_allclose(same[e], 0.0, atol=1e-14)
    # twice as stiff, sampled at other displacements: +100 % force, -50 % displacement
    d2 = np.array([0.5, 1.5, 2.5, 3.5, 4.5]) * 1e-3
    stiff = M.level_errors(_states(d2, 200.0 * d2), ref)
    np.testing.assert_allclose(stiff["force_error"], 1.0, rtol=1e-12)
    np.testing.assert_allclose(stiff["displacement_error"], -0.5, rtol=1e-12)
    np.testing.assert_allclose(stiff["field_rms"], 0.0, atol=1e-14)  # same shape, same d
    # half as stiff: -50 % force; its largest force 0.225 N covers the reference's first two
    soft = M.level_errors(_states(d2, 50.0 * d2), ref)
    np.testing.assert_allclose(soft["force_error"], -0.5, rtol=1e-12)
    np.testing.assert_allclose(soft["displacement_error"][:2], 1.0, rtol=1e-12)
    assert np.isnan(soft["displacement_error"][2:]).all()
    # a field 10 % larger everywhere, same curve: field RMS = 0.1 x RMS(shape)
    big = dict(ref, field=1.1 * ref["field"])
    rms_shape = np.sqrt(np.mean(np.linspace(0, 1, 5) ** 2))
    np.testing.assert_allclose(M.level_errors(big, ref)["field_rms"], 0.1 * rms_shape,
                               rtol=1e-12)
    # states the model did not reach are NaN, never extrapolated
    short = _states(np.r_[d[:2], np.nan, np.nan], np.r_[100.0 * d[:2], np.nan, np.nan])
    short["field"][2:] = np.nan
    e = M.level_errors(short, ref)
    assert np.isfinite(e["force_error"][:2]).all()
    assert np.isnan(e["force_error"][2:]).all()
    assert np.isnan(e["field_rms"][2:]).all()


def test_states_at_interpolates_linearly_and_secant_ratio():
    d = np.array([1.0, 3.0])
    U = np.stack([np.full((2, 3), 1.0), np.full((2, 3), 5.0)])
    out = M.states_at(d, U, [0.5, 2.0, 3.0, 4.0])
    np.testing.assert_allclose(out[0], 0.5)
    np.testing.assert_allclose(out[1], 3.0)
    np.testing.assert_allclose(out[2], 5.0)
    assert np.isnan(out[3]).all()
    x = np.linspace(0.01, 0.3, 7)
    assert M.secant_ratio(x, 4.0 * x) == pytest.approx(1.0, rel=1e-14)
    assert M.secant_ratio(x, x ** 2) == pytest.approx(x[-1] / x[0], rel=1e-12)
    assert M.secant_ratio(x, np.sqrt(x)) < 1
    assert np.isnan(M.secant_ratio([0.1, np.nan], [1.0, np.nan]))


# -- the staircases ----------------------------------------------------------------------------
def _mass_spring(tiny_scene):
    from experiments.calibration.case_model import CaseModel

    sc = load_scene(tiny_scene, overrides={"model.closure": "M"})
    return CaseModel(sc).model()


def test_displacement_staircase_reaches_its_levels_and_matches_force_control(tiny_scene):
    """Mass-spring M (elastic, one equilibrium per load): driven to contact displacements d_k,
    its reactions F_k; driven by the forces F_k, it goes back to d_k (the §4 tolerance)."""
    from experiments.calibration.staircase import level_states

    model = _mass_spring(tiny_scene)
    levels = np.array([0.5, 1.0, 2.0]) * 1e-3
    down = np.array([0.0, 0.0, -1.0])
    disp = level_states(model, levels, "displacement", down, hold=2.0)
    assert disp.reached.all()
    assert disp.trajectory.status == "ok"
    np.testing.assert_allclose(disp.displacement, levels, rtol=1e-12)
    assert np.all(np.diff(disp.force) > 0)
    force = level_states(_mass_spring(tiny_scene), disp.force, "force", down, hold=2.0)
    np.testing.assert_allclose(force.displacement, levels, rtol=2e-3)
    np.testing.assert_allclose(force.field[-1], disp.field[-1], atol=2e-3 * levels[-1])


def test_displacement_staircase_input_checks():
    from experiments.calibration.staircase import DisplacementStaircase
    from heatsim.errors import ParameterError

    s = DisplacementStaircase((1e-3, 2e-3), hold=0.5, ramp=0.1)
    np.testing.assert_allclose(s.level_ends, [0.6, 1.2])
    assert s.kind == "displacement"
    assert [g.kind for g in s.segments] == ["ramp", "hold"] * 2
    for bad in ((2e-3, 1e-3), (), (-1e-3,)):
        with pytest.raises(ParameterError, match="displacements"):
            DisplacementStaircase(bad, hold=0.5)
    with pytest.raises(ParameterError, match="ramp"):
        DisplacementStaircase((1e-3,), hold=0.5, ramp=0.0)


# -- the study ---------------------------------------------------------------------------------
def test_study_preflight_names_the_missing_pieces():
    from experiments.studies.large_deformation.run import preflight

    sc = load_scene(LD_SCENE, quick=True)
    preflight(sc)
    for over, msg in (({"references.load_factors": []}, "load_factors must list"),
                      ({"references.models": []}, "must name at least one"),
                      ({"study.control": "force", "references.models": ["linear"]},
                       "must be one of references.models")):
        with pytest.raises(SceneError, match=msg):
            preflight(load_scene(LD_SCENE, quick=True, overrides=over))


@pytest.fixture(scope="module")
def quick_study(tmp_path_factory):
    """The shipped calibration and large-deformation sweeps under --quick, as reproduce runs
    them (calibration first)."""
    from experiments.run.context import RunContext
    from experiments.sweep.driver import pending_records, preflight_sweep, run_sweep
    from experiments.sweep.sweep import load_sweep

    out = tmp_path_factory.mktemp("results")
    ctx = RunContext.for_results(out)
    cal = load_sweep(SHIPPED_SWEEPS / "large_deformation_calibration.toml", quick=True)
    ld = load_sweep(SHIPPED_SWEEPS / "large_deformation.toml", quick=True)
    preflight_sweep(cal)
    preflight_sweep(ld, pending_records([cal]))
    run_sweep(cal, out / cal.name, progress=False, context=ctx)
    runs = run_sweep(ld, out / ld.name, progress=False, context=ctx)
    return out, runs, ld


def test_study_shares_one_fem_solve_per_law_and_direction(quick_study):
    out, runs, ld = quick_study
    assert len(runs) == len(ld.scenes) == 12
    assert set(runs["status"]) <= {"ok", "unstable"}
    # 3 laws x 2 directions, the compressive neo-Hookean one shared with the calibration
    assert len(list((out / "fem_cache").glob("*.npz"))) == 6
    for direction, g in runs.groupby("load.direction"):
        for law in ("linear", "neo_hookean"):
            vals = g[f"metric.fem_{law}.secant_ratio"]
            assert vals.nunique() == 1, (direction, law)
    lin = runs["metric.fem_linear.secant_ratio"]
    np.testing.assert_allclose(lin, 1.0, rtol=1e-12)


def test_study_tables(quick_study):
    from experiments.studies.large_deformation.tables import report_section

    out, runs, ld = quick_study
    root = out / ld.name
    lv = pd.read_csv(root / "levels.csv")
    n_states = 4
    hca_rows = lv[~lv["model"].str.startswith("fem_")]
    assert len(hca_rows) == len(runs) * 3 * n_states
    fem = lv[lv["model"].str.startswith("fem_")]
    assert len(fem) == 2 * 3 * 2 * n_states  # 2 directions, 3 models x 2 other references
    # a reference against itself is not a row, and the linear-vs-neo-Hookean rows are the
    # metric of the two stored paths
    assert not (fem["model"] == fem["reference"]).any()
    nl = pd.read_csv(root / "nonlinearity.csv")
    assert {"secant_ratio", "nh_ratio_same_compression", "behaviour"} <= set(nl.columns)
    lin = nl[nl["model"] == "fem_linear"]
    assert (lin["behaviour"] == "linear").all()
    ans = pd.read_csv(root / "answer.csv")
    assert set(ans["reference"]) == {"fem_svk", "fem_neo_hookean"}
    assert {"hca_nearer_field", "hca_nearer_force", "linear_fem_field_rms"} <= set(ans.columns)
    # the contact error is the control's: displacement at matched force under force control
    for control, measure in (("force", "displacement_error"), ("displacement", "force_error")):
        a = ans[ans["control"] == control].iloc[0]
        assert a["contact_measure"] == measure
        lin = lv[(lv["model"] == "fem_linear") & (lv["reference"] == a["reference"])
                 & (lv["direction"] == a["direction"]) & (lv["state"] == a["state"])]
        assert a["linear_fem_force_error"] == pytest.approx(abs(lin[measure].iloc[0]),
                                                            rel=1e-12)
    cal = pd.read_csv(root / "calibration.csv")
    assert set(cal["role"]) == {"fit", "held_out"}
    assert "neo-Hookean" in cal["reference"].iloc[0]
    text = report_section(root)
    assert text.startswith("## Large deformation")
    assert "against neo-Hookean" in text
    assert "Calibration across compression" in text


def test_study_run_compares_each_state(quick_study):
    """The per-state errors in the fields file are level_errors of the stored states."""
    from experiments.sweep.store import ResultStore

    out, runs, ld = quick_study
    store = ResultStore(out / ld.name)
    row = runs[(runs["model.closure"] == "M") & (runs["study.control"] == "displacement")
               & (runs["load.direction"] == "compressive")].iloc[0]
    f = store.load_fields(row["run_id"])
    np.testing.assert_allclose(f["hca_displacement"], f["ref_neo_hookean_displacement"],
                               rtol=1e-12)  # displacement control: the same states
    hca = {"displacement": f["hca_displacement"], "force": f["hca_force"],
           "field": f["hca_fields"]}
    ref = {"displacement": f["ref_neo_hookean_displacement"],
           "force": f["ref_neo_hookean_force"], "field": f["ref_neo_hookean_fields"]}
    e = M.level_errors(hca, ref)
    np.testing.assert_array_equal(e["force_error"], f["err_neo_hookean_force_error"])
    np.testing.assert_allclose(f["compression"][-1], 0.3, rtol=1e-9)
    assert row["metric.hca.secant_ratio"] == pytest.approx(
        M.secant_ratio(f["hca_displacement"], f["hca_force"]), rel=1e-12)
