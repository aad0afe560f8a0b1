"""A scene builds only what it asks for (real-time issue: "model only what a scene needs").

No FEM solid (nor even the reference_fem package) when no reference is requested; stored
positions only at the requested output times plus the final state; mesh geometry cached.
"""

import json
import subprocess
import sys
from pathlib import Path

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


def test_mesh_geometry_is_computed_once():
    from heatsim.geometry.shapes import superquadric_trimesh

    mesh = superquadric_trimesh()
    assert mesh.edges is mesh.edges
    assert mesh.incidence is mesh.incidence
    assert mesh.face_edges is mesh.face_edges
    assert mesh.neighbours is mesh.neighbours
