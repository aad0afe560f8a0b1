"""A scene builds only what it asks for (real-time issue: "model only what a scene needs").

No FEM solid (nor even the reference_fem package) when no reference is requested; stored
positions only at the requested output times plus the final state; one FEM solve for runs
that pose the same FEM problem (the content-hash FEM cache).
"""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import TINY_SCENE

SCENE = Path(__file__).resolve().parents[2] / "experiments" / "scenes" / "fig3_compressive.toml"

PROBE = """
import json, sys
from experiments.scene.scene import load_scene
from experiments.run.runner import run_scene
scene = load_scene(sys.argv[1], quick=True)
res = run_scene(scene)
print(json.dumps({
    "status": res.row["status"],
    "fem_loaded": sorted(m for m in sys.modules if m.startswith("reference_fem")),
    "n_models": sorted(set(res.curves["model"])) if len(res.curves) else [],
}))
"""


def test_a_scene_without_references_never_imports_the_fem():
    out = subprocess.run(
        [sys.executable, "-c", PROBE, str(SCENE)],
        capture_output=True,
        text=True,
        check=True,
        timeout=300,
    )
    info = json.loads(out.stdout.strip().splitlines()[-1])
    assert info["status"] == "ok"
    assert info["fem_loaded"] == []
    assert info["n_models"] == ["hca"]


def test_trajectory_stores_only_the_requested_outputs():
    from heatsim import HeatAnalogyModel, ModelOptions, ModelParameters, StepHold
    from heatsim.geometry.shapes import superquadric_trimesh, support_bottom, top_node

    mesh = superquadric_trimesh(n_u=10, n_v=8)
    model = HeatAnalogyModel(
        mesh,
        support_bottom(mesh),
        top_node(mesh),
        ModelParameters(mass=1e-3, damping=1.0, young=1e4),
        ModelOptions(closure="A", heat_options={"weights": "clamped"}),
    )
    traj = model.simulate(StepHold(force=0.01, hold=0.2), output_times=[0.05])
    assert traj.n_steps > 10
    assert len(traj.positions) == 2  # t = 0.05 and the final state, not one per step
    assert min(traj.positions) == 0.05


def _fem_scene(tmp_path, **over):
    from experiments.scene.scene import load_scene

    (tmp_path / "tiny.toml").write_text(TINY_SCENE)
    base = {"references.models": ["linear"], "references.n_layers": 1}
    return load_scene(tmp_path / "tiny.toml", overrides={**base, **over})


@pytest.mark.parametrize("cached", [True, False])
def test_runs_posing_the_same_fem_problem_share_one_solve(tmp_path, monkeypatch, cached):
    """Two closures on one scene pose one FEM problem: with the run context's FEM cache it is
    solved once and both runs get the same reference; another load is a new problem. Without
    a cache every run solves."""
    import reference_fem.linear
    from experiments.run.context import RunContext
    from experiments.run.runner import execute_run, run_scene

    calls = []
    orig = reference_fem.linear.solve_linear

    def counting(*a, **k):
        calls.append(1)
        return orig(*a, **k)

    monkeypatch.setattr(reference_fem.linear, "solve_linear", counting)
    ctx = RunContext(tmp_path / "cal", tmp_path / "fem_cache" if cached else None)
    a = _fem_scene(tmp_path, **{"model.closure": "A"})
    t = _fem_scene(tmp_path, **{"model.closure": "T"})
    other = _fem_scene(tmp_path, **{"load.peak": 0.03})
    rows = [execute_run((run_scene, s.to_dict(), None, ctx))["row"] for s in (a, t, other)]
    assert [r["status"] for r in rows] == ["ok"] * 3
    assert a.run_id != t.run_id
    assert len(calls) == (2 if cached else 3)
    key = "metric.fem_linear.contact_displacement"
    assert rows[0][key] == rows[1][key]
    assert rows[2][key] != rows[0][key]
    if cached:
        assert len(list((tmp_path / "fem_cache").glob("*.npz"))) == 2
    # the cached reference is the solve itself: the same row as a run without a cache
    fresh = execute_run((run_scene, t.to_dict()))["row"]
    assert fresh[key] == rows[1][key]
    assert fresh["metric.fem_linear.disp_rms"] == rows[1]["metric.fem_linear.disp_rms"]


def test_fem_cache_key_follows_the_problem_and_a_bad_file_is_a_miss(tmp_path):
    from experiments.run import fem_cache
    from experiments.run.build import build_contact, build_mesh
    from experiments.run.references import fem_problem, solve

    def problem(**over):
        sc = _fem_scene(tmp_path, **over)
        mesh = build_mesh(sc)
        return fem_problem(sc, mesh, build_contact(sc, mesh))

    p = problem()
    key = fem_cache.problem_key("linear", p)
    assert key == fem_cache.problem_key("linear", problem(**{"model.damping": 3.0}))
    # a plate has at least 2 layers: 1 and 2 are the same solid, the same problem
    assert key == fem_cache.problem_key("linear", problem(**{"references.n_layers": 2}))
    for over in ({"load.peak": 0.03}, {"material.E": 6000.0}, {"references.order": 2},
                 {"references.n_layers": 3}, {"load.direction": "tensile"}):
        assert fem_cache.problem_key("linear", problem(**over)) != key, over
    assert fem_cache.problem_key("svk", p) != key
    res = solve(p, "linear", cache=False)
    fem_cache.save_solve(tmp_path, key, res)
    back = fem_cache.load_solve(tmp_path, key)
    assert np.array_equal(back.surface_displacement, res.surface_displacement)
    assert back.wall_time == res.wall_time
    (tmp_path / f"{key}.npz").write_bytes(b"not a zip file")
    assert fem_cache.load_solve(tmp_path, key) is None


_CACHED = """
import os, sys, time
import numpy as np
sys.path.insert(0, {repo!r})
from experiments.run import fem_cache
from reference_fem.result import FEMResult

def solve():
    with open({log!r}, "a") as fh:
        fh.write(f"{{os.getpid()}}\\n")
    time.sleep({delay!r})
    n = 3
    return FEMResult(force=np.linspace(0.0, 1.0, n), displacement=np.linspace(0.0, 2e-3, n),
                     surface_displacement=np.full((n, 4, 3), 1e-4),
                     newton_iterations=np.ones(n - 1),
                     wall_time=0.5, model="fem_linear", load_factors=np.linspace(0.0, 1.0, n),
                     contact_reaction=np.zeros((n, 3)), support_reaction=np.zeros((n, 3)),
                     step_wall_times=np.full(n - 1, 0.1), order=1, n_dofs=12, n_tets=1)

res = fem_cache.cached({cache!r}, "0123456789abcdef0123456789abcdef", solve)
print(res.force.tolist(), res.displacement[-1])
"""


def _cached_proc(tmp_path, delay):
    return subprocess.Popen([sys.executable, "-c", _CACHED.format(
        repo=str(Path(__file__).resolve().parents[2]), log=str(tmp_path / "solves.log"),
        delay=delay, cache=str(tmp_path / "fem_cache"))], stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True)


def _solves(tmp_path) -> list[str]:
    log = tmp_path / "solves.log"
    return log.read_text().split() if log.exists() else []


def _wait_for_solves(tmp_path, n, timeout=60.0):
    import time

    deadline = time.monotonic() + timeout
    while len(_solves(tmp_path)) < n:
        assert time.monotonic() < deadline, "the first process never started its solve"
        time.sleep(0.05)


def test_two_processes_posing_one_fem_problem_at_once_solve_it_once(tmp_path):
    """A shared reproduce pool often has two workers posing the same FEM problem at the same
    time. The second starts while the first is solving (its solve logged): it waits on the
    key's lock and then reads the first one's entry: one solve, the same result in both."""
    first = _cached_proc(tmp_path, 2.0)
    _wait_for_solves(tmp_path, 1)
    second = _cached_proc(tmp_path, 2.0)
    outs = [p.communicate(timeout=120) for p in (first, second)]
    assert [p.returncode for p in (first, second)] == [0, 0], outs
    assert len(_solves(tmp_path)) == 1, outs
    assert outs[0][0] == outs[1][0]
    assert outs[0][0].startswith("[0.0, 0.5, 1.0]")
    assert len(list((tmp_path / "fem_cache").glob("*.npz"))) == 1
    assert (tmp_path / "fem_cache" / "locks").is_dir()  # lock files stay in the cache folder


def test_a_killed_solver_does_not_block_the_next(tmp_path):
    """The holder of a key's lock killed mid-solve (SIGKILL: no clean-up runs): the kernel
    drops its flock, so the next process gets the lock, solves (nothing was cached) and ends."""
    first = _cached_proc(tmp_path, 600.0)
    _wait_for_solves(tmp_path, 1)
    first.kill()
    first.communicate(timeout=30)
    second = _cached_proc(tmp_path, 0.0)
    out, err = second.communicate(timeout=60)
    assert second.returncode == 0, err
    assert len(_solves(tmp_path)) == 2
    assert out.startswith("[0.0, 0.5, 1.0]")
