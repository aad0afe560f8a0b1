"""The FEM peers through the scene interface (experiments.run.peers): condensed linear FEM
("condensed_linear") and co-rotational FEM ("corotational" -> curves.csv "fem_corotational")
as ``references.models`` entries, on the quick cushion (P1, 2 uniform layers: cheap)."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from experiments.catalogue import SHIPPED_SCENES
from experiments.run.build import build_contact, build_mesh
from experiments.run.fem_cache import problem_key
from experiments.run.peers import reference_name, solve_peer
from experiments.run.references import fem_problem, solve
from experiments.run.runner import execute_run, run_scene
from experiments.scene.scene import load_scene

_BASE = {"references.order": 1, "references.grading": 1.0, "references.mass_spring": False}


def _scene(**over):
    return load_scene(SHIPPED_SCENES / "validation_superquadric.toml", quick=True,
                      overrides={**_BASE, **over})


@pytest.fixture(scope="module", params=["force", "displacement"])
def linear_and_condensed(request):
    over = {"references.models": ["linear", "condensed_linear"], "load.control": request.param}
    if request.param == "displacement":
        over.update({"load.peak": 5e-4, "load.rate": 5e-3})
    sc = _scene(**over)
    return sc, execute_run((run_scene, sc.to_dict()))


def test_curve_names():
    assert [reference_name(k) for k in ("linear", "svk", "neo_hookean", "condensed_linear",
                                         "corotational")] == [
        "fem_linear", "fem_svk", "fem_neo_hookean", "condensed_linear", "fem_corotational"]


def test_condensed_equals_the_full_linear_solve_through_the_scene(linear_and_condensed):
    """Every metric, the stored curve and the stored field of condensed_linear equal the
    full linear solve's to round-off (force control: a uniform traction on the patch;
    displacement control: the patch prescribed)."""
    sc, out = linear_and_condensed
    row = out["row"]
    assert row["status"] == "ok", row["message"]
    assert row["status.condensed_linear"] == "ok", row["message"]
    for m in ("contact_displacement", "disp_rms", "disp_max", "curve_l2", "stiffness_ratio"):
        assert_allclose(row[f"metric.condensed_linear.{m}"], row[f"metric.fem_linear.{m}"],
                        rtol=1e-10, atol=0)
    u_lin = out["fields"]["fem_linear_displacement"]
    u_con = out["fields"]["condensed_linear_displacement"]
    assert np.abs(u_con - u_lin).max() <= 1e-10 * np.abs(u_lin).max()
    curves = out["curves"]
    models = [r["model"] for r in curves] if isinstance(curves, list) else list(curves["model"])
    assert "condensed_linear" in models
    c = [r for r in _records(curves) if r["model"] == "condensed_linear"]
    lin = [r for r in _records(curves) if r["model"] == "fem_linear"]
    assert_allclose([r["force"] for r in c], [r["force"] for r in lin], rtol=1e-10, atol=1e-15)
    assert_allclose([r["displacement"] for r in c], [r["displacement"] for r in lin],
                    rtol=1e-10, atol=1e-16)
    # the precompute cost is recorded
    assert row["time.condensed_linear.precompute"] > 0
    assert row["metric.condensed_linear.memory_bytes"] > 1e5


def _records(curves):
    if isinstance(curves, list):
        return curves
    if isinstance(curves, dict):
        keys = list(curves)
        return [dict(zip(keys, vals, strict=True)) for vals in zip(*curves.values(),
                                                                    strict=True)]
    return curves.to_dict("records")


def _surface_difference(peak: float) -> float:
    sc = _scene(**{"load.peak": peak, "load.rate": 10 * peak})
    mesh = build_mesh(sc)
    problem = fem_problem(sc, mesh, build_contact(sc, mesh))
    lin = solve(problem, "linear", cache=False).surface_displacement[-1]
    cr = solve_peer(problem, "corotational").surface_displacement[-1]
    return float(np.linalg.norm(cr - lin) / np.linalg.norm(lin))


def test_corotational_tends_to_linear_at_small_load_through_the_scene():
    """The co-rotational reference of a scene equals linear FEM at a small load, and the
    difference is second order (it doubles with the load): it is wired to the co-rotational
    solve, not to linear FEM."""
    d1, d2 = _surface_difference(1e-4), _surface_difference(2e-4)
    assert d1 < 1e-4
    assert 1.8 < d2 / d1 < 2.2


def _rotated(problem, Q, shift):
    """The problem rotated by Q and translated: solid, surface, patch (same ids), load."""
    from dataclasses import replace

    from heatsim.geometry.surface import SurfaceMesh
    from reference_fem.loads import ForceLoad
    from reference_fem.solid import solid_from_arrays

    s = problem.solid
    P = np.asarray(s.points) @ Q.T + shift
    n = len(problem.surface.points)
    surf = SurfaceMesh(P[:n], np.asarray(problem.surface.faces))
    solid = replace(solid_from_arrays(P, np.asarray(s.tets), surface=surf), kind=s.kind)
    load = ForceLoad(tuple(Q @ np.asarray(problem.load.force)))
    return replace(problem, solid=solid, surface=surf, load=load)


def test_corotational_is_invariant_under_a_rigid_rotation_through_the_runner():
    """The whole problem rotated by Q (solid, supports and patch by id, load): the peer's
    surface field is the rotated field, to 1e-8 of its largest value; linear FEM at this
    load (0.2 N) is not the co-rotational answer (the check is not trivial)."""
    sc = _scene(**{"load.peak": 0.2})
    mesh = build_mesh(sc)
    problem = fem_problem(sc, mesh, build_contact(sc, mesh))
    a, b = 0.7, -0.4
    Rz = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    Rx = np.array([[1, 0, 0], [0, np.cos(b), -np.sin(b)], [0, np.sin(b), np.cos(b)]])
    Q = Rz @ Rx
    U = solve_peer(problem, "corotational").surface_displacement[-1]
    Ur = solve_peer(_rotated(problem, Q, np.array([0.01, -0.02, 0.03])),
                    "corotational").surface_displacement[-1]
    assert np.abs(Ur - U @ Q.T).max() <= 1e-8 * np.abs(U).max()
    lin = solve(problem, "linear", cache=False).surface_displacement[-1]
    assert np.abs(lin - U).max() > 1e-3 * np.abs(U).max()


def test_corotational_reference_columns_and_curve():
    """A scene with the co-rotational reference stores its curve (references.corotational_steps
    + 1 points) and its metrics, factorisations included."""
    sc = _scene(**{"references.models": ["corotational"], "references.corotational_steps": 3})
    out = execute_run((run_scene, sc.to_dict()))
    row = out["row"]
    assert row["status.fem_corotational"] == "ok", row["message"]
    assert row["metric.fem_corotational.factorisations"] >= 3
    c = [r for r in _records(out["curves"]) if r["model"] == "fem_corotational"]
    assert len(c) == 4
    assert_allclose(c[-1]["displacement"], row["metric.fem_corotational.contact_displacement"])
    assert out["fields"]["fem_corotational_displacement"].shape == (build_mesh(sc).n_nodes, 3)


def test_cache_keys_of_the_peers():
    """The cache keeps the peers apart from linear FEM, and the co-rotational steps apart."""
    from dataclasses import replace

    sc = _scene()
    mesh = build_mesh(sc)
    p = fem_problem(sc, mesh, build_contact(sc, mesh))
    keys = {k: problem_key(k, p) for k in ("linear", "condensed_linear", "corotational")}
    assert len(set(keys.values())) == 3
    assert problem_key("corotational", replace(p, corotational_steps=7)) != keys["corotational"]
    assert problem_key("linear", replace(p, corotational_steps=7)) == keys["linear"]
