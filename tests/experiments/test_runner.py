"""The real run function on quick scenes: builders, metrics, curves and fields."""

from __future__ import annotations

import numpy as np
import pytest

from experiments.cli import SHIPPED_SCENES, SHIPPED_SWEEPS
from experiments.run.build import build_contact, build_mesh, build_model, build_supports
from experiments.run.runner import execute_run, run_scene
from experiments.scene.scene import load_scene
from experiments.sweep.sweep import load_sweep


def test_fig5_scene_has_400_mass_points_and_seed_units():
    sc = load_scene(SHIPPED_SCENES / "fig5.toml")
    mesh = build_mesh(sc)
    assert mesh.n_nodes == 400
    assert sc["model.mass"] / sc["model.damping"] == pytest.approx(0.1, rel=1e-12)
    sw = load_sweep(SHIPPED_SWEEPS / "fig5.toml")
    assert [s.given["model.damping"] for s in sw.scenes[:8]] == [1, 2, 4, 5, 6, 7, 9, 10]
    qs = sw.scenes[8]  # the quasi-static run with the three FEM references (P2)
    assert qs["load.rate"] < 0.1 * sw.scenes[0]["load.rate"]
    assert qs["references.models"] == ["linear", "svk", "neo_hookean"]


def test_fig3_scene_is_the_papers_setting():
    sc = load_scene(SHIPPED_SCENES / "fig3_compressive.toml")
    assert build_mesh(sc).n_nodes == 400
    assert sc.given["model.conductivity"] == 0.4
    assert sc.given["model.damping"] == 10.0
    t = load_scene(SHIPPED_SCENES / "fig3_tensile.toml")
    assert t["load.direction"] == "tensile"
    assert sc["load.direction"] == "compressive"


def test_fig4_plane_low_conductivity_region():
    sc = load_scene(SHIPPED_SCENES / "fig4_plane.toml")
    model, mesh, supports, contact = build_model(sc)
    k = np.asarray(model.params.conductivity)
    assert k.shape == (mesh.n_nodes,)
    np.testing.assert_allclose(np.unique(k), [0.01 * k.max(), k.max()], rtol=1e-12)
    assert contact == build_contact(sc, mesh)
    assert contact not in set(supports.tolist())
    assert set(supports.tolist()) == set(np.asarray(mesh.boundary_nodes).tolist())


def test_every_shipped_scene_and_sweep_validates_and_builds():
    for p in sorted(SHIPPED_SCENES.glob("*.toml")):
        for quick in (False, True):
            sc = load_scene(p, quick=quick)
            mesh = build_mesh(sc)
            assert build_supports(sc, mesh).size > 0
    for p in sorted(SHIPPED_SWEEPS.glob("*.toml")):
        assert len(load_sweep(p).scenes) >= 2
        assert len(load_sweep(p, quick=True).scenes) >= 1


@pytest.mark.parametrize("quick", [False, True])
def test_reproduce_preflight_passes_on_an_empty_results_folder(quick, tmp_path):
    """What `heatsim reproduce` checks before it runs anything: every shipped study, against a
    results folder without calibration records (the calibration sweeps, run first, write them;
    a study whose own preflight ignored them failed reproduce at once)."""
    from experiments.reproduce import shipped_studies
    from experiments.run.context import RunContext, active
    from experiments.sweep.driver import pending_records, preflight_sweep

    studies = shipped_studies(quick)
    pending = pending_records(studies)
    assert pending  # the calibration sweeps are among them
    with active(RunContext.for_results(tmp_path / "results")):
        for sw in studies:
            preflight_sweep(sw, pending)
    assert not (tmp_path / "results").exists()  # checking writes nothing


def test_quick_validation_run_against_both_references():
    sc = load_scene(SHIPPED_SCENES / "validation_superquadric.toml", quick=True)
    res = run_scene(sc)
    r = res.row
    assert r["status"] == "ok", r["message"]
    # HCA contact displacement and the FEM's are of the same order (closure A, K_c = K_H)
    ratio = r["metric.hca.contact_displacement"] / r["metric.fem_linear.contact_displacement"]
    assert 0.3 < ratio < 5.0
    # SVK and linear agree closely at this small load (< 5 % of the contact displacement)
    assert abs(r["metric.fem_svk.contact_displacement"]
               / r["metric.fem_linear.contact_displacement"] - 1) < 0.05
    assert r["metric.fem_linear.nonlinearity"] < 1e-9 < r["metric.fem_svk.nonlinearity"]
    for kind in ("fem_linear", "fem_svk"):
        assert 0 < r[f"metric.{kind}.disp_rms"] <= r[f"metric.{kind}.disp_max"]
    c = res.curves
    hca = c[c["model"] == "hca"]
    assert hca["force"].iloc[-1] == pytest.approx(sc["load.peak"], rel=1e-9)
    assert (np.diff(hca["time"]) > 0).all()


def test_failed_run_is_a_row_not_an_exception():
    sc = load_scene(SHIPPED_SCENES / "fig5.toml", quick=True, overrides={"model.dt": 50.0})
    out = execute_run((run_scene, sc.to_dict()))
    assert out["row"]["status"] == "failed"
    assert "TimeStepError" in out["row"]["message"]
    assert out["row"]["run_id"] == sc.run_id


@pytest.mark.slow
def test_real_sweep_serial_pool_and_dask_are_identical(tmp_path):
    """The Fig. 5 quick sweep with the real model: 1 worker, 2 workers and Dask agree."""
    import pandas as pd

    distributed = pytest.importorskip("distributed")
    from experiments.sweep.driver import run_sweep

    p = tmp_path / "sw.toml"
    p.write_text(f'scene = "{SHIPPED_SCENES / "fig5.toml"}"\n[grid]\n'
                 '"model.damping" = [1, 5, 10]\n')
    sw = load_sweep(p, quick=True)
    run_sweep(sw, tmp_path / "serial", progress=False)
    run_sweep(sw, tmp_path / "pool", workers=2, progress=False)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  protocol="tcp", host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        run_sweep(sw, tmp_path / "dask", dask=cluster.scheduler_address, progress=False)

    def tables(name):
        runs = pd.read_csv(tmp_path / name / "runs.csv")
        runs = runs[[c for c in runs.columns if not c.startswith("time.")]]
        return runs, pd.read_csv(tmp_path / name / "curves.csv")

    ref_runs, ref_curves = tables("serial")
    assert len(ref_runs) == 3
    assert (ref_runs["status"] == "ok").all()
    for name in ("pool", "dask"):
        runs, curves = tables(name)
        pd.testing.assert_frame_equal(runs, ref_runs)
        pd.testing.assert_frame_equal(curves, ref_curves)
