"""Scenes on surface files (docs/SCENES.md geometry.shape = 'file', supports.kind = 'box',
references.mesher): the shipped non-star-shaped bodies run HCA and linear FEM on a TetGen
solid and report errors; the radial filler is refused on them by name; paths resolve against
the scene file."""

from __future__ import annotations

import shutil

import numpy as np
import pandas as pd
import pytest

from experiments.catalogue import SHIPPED_SCENES
from experiments.cli import main
from experiments.errors import SceneError
from experiments.run.build import build_mesh, build_supports, mesher, preflight
from experiments.scene.scene import load_scene

KIDNEY = SHIPPED_SCENES / "validation_kidney.toml"
TORUS = SHIPPED_SCENES / "validation_torus.toml"


def test_heatsim_run_on_the_kidney_stl_reports_hca_against_fem(tmp_path):
    out = tmp_path / "out"
    code = main(["run", str(KIDNEY), "--quick", "--out", str(out), "--no-progress",
                 "--set", "references.models=[\"linear\"]"])
    assert code == 0
    row = pd.read_csv(out / "runs.csv").iloc[0]
    assert row["status"] == "ok"
    assert row["status.fem_linear"] == "ok"
    assert row["metric.hca.n_nodes"] == 426
    assert 0.0 < row["metric.fem_linear.disp_rms"] < 1.0
    assert row["metric.fem_linear.contact_displacement"] > 0  # along the load direction
    assert row["metric.fem_linear.mesh_n_nodes"] > 426  # TetGen added interior nodes
    assert row["metric.fem_linear.mesh_min_dihedral_deg"] > 0.5


def test_torus_box_supports_are_the_bottom_strip():
    scene = load_scene(TORUS)
    mesh = build_mesh(scene)
    B = build_supports(scene, mesh)
    z = mesh.points[B, 2]
    assert B.size > 30
    assert z.max() <= -0.0105
    assert mesher(scene) == "tetgen"
    assert np.unique(np.round(np.degrees(np.arctan2(*mesh.points[B, :2].T[::-1])))).size > 30


def test_radial_filler_on_a_non_star_shaped_body_is_refused_by_name():
    scene = load_scene(KIDNEY, overrides={"references.mesher": "radial"})
    with pytest.raises(SceneError, match=r"references\.mesher = 'radial' needs a body that is "
                                         r"star-shaped about its centroid .* face\(s\) turn "
                                         r"away .*use references\.mesher = 'tetgen'"):
        preflight(scene)


def test_auto_mesher_is_radial_for_built_in_shapes_and_tetgen_for_files():
    assert mesher(load_scene({"geometry": {"shape": "superquadric"}})) == "radial"
    assert mesher(load_scene({"geometry": {"shape": "plane"}})) == "plate"
    assert mesher(load_scene(KIDNEY, overrides={"references.mesher": "auto"})) == "tetgen"


def test_geometry_file_is_relative_to_the_scene_file(tmp_path):
    (tmp_path / "sub").mkdir()
    shutil.copy(SHIPPED_SCENES.parent / "meshes" / "torus.stl", tmp_path / "sub" / "t.stl")
    text = TORUS.read_text().replace('file = "../meshes/torus.stl"', 'file = "sub/t.stl"')
    (tmp_path / "s.toml").write_text(text)
    assert build_mesh(load_scene(tmp_path / "s.toml")).n_nodes == 576
    with pytest.raises(SceneError, match=r"geometry\.file must name a surface file"):
        build_mesh(load_scene(tmp_path / "s.toml", overrides={"geometry.file": ""}))


def test_empty_or_inverted_box_is_bad_input():
    with pytest.raises(SceneError, match=r"supports\.box holds no node"):
        preflight(load_scene(TORUS, overrides={"supports.box.lo": [1.0, 1.0, 1.0],
                                               "supports.box.hi": [2.0, 2.0, 2.0]}))
    with pytest.raises(SceneError, match=r"supports\.box\.lo must be <= supports\.box\.hi .*"
                                         r"component 2"):
        preflight(load_scene(TORUS, overrides={"supports.box.lo": [-1.0, -1.0, 0.0],
                                               "supports.box.hi": [1.0, 1.0, -1.0]}))
