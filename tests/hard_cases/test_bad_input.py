"""Bad input: every bad scene or sweep file gives exit status 2, one line naming the problem,
and writes nothing; the Python API raises the toolkit's exception types with the same names.

Already covered elsewhere (docs/HARD_CASES.md): an unknown key with "did you mean" and the
file, a TOML syntax error naming the line, a missing sweep file, a bad sweep grid point, a
contact on a support, --workers 0 (tests/experiments/test_cli.py); wrong types, ranges, syntax with
column (tests/experiments/test_schema.py). The cases below add NaN/inf, zero and negative
values, booleans for numbers, mesh-level failures, sweep-file keys and base scenes.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from experiments.cli import main
from experiments.errors import SceneError
from experiments.scene.scene import load_scene
from heatsim.errors import HeatsimError, MeshError, ParameterError
from heatsim.model.parameters import ModelOptions, ModelParameters
from tests.conftest import TINY_SCENE

SQ = (TINY_SCENE.replace('shape = "plane"', 'shape = "superquadric"')
      .replace("size = [0.1, 0.1]", "eps = [4.0, 4.0]")
      .replace("n_u = 7\nn_v = 7", "n_u = 20\nn_v = 20")
      .replace('[supports]\nkind = "border"', '[supports]\nkind = "bottom"')
      .replace('kind = "centre"', 'kind = "top"'))

SCENE_CASES = {  # name -> (scene text, regex the one line must match)
    "nan": (TINY_SCENE.replace("damping = 1.0", "damping = nan"),
            r"model\.damping must be a finite number in \[0, inf\), got nan"),
    "inf": (TINY_SCENE.replace("peak = 0.02", "peak = inf"),
            r"load\.peak must be a finite number in \(0, inf\), got inf"),
    "zero_mass": (TINY_SCENE.replace("mass = 0.001", "mass = 0.0"),
                  r"model\.mass must be a finite number in \(0, inf\) .*got 0\.0"),
    "negative_peak": (TINY_SCENE.replace("peak = 0.02", "peak = -0.02"),
                      r"load\.peak must be .*\(0, inf\), got -0\.02"),
    "string_for_number": (TINY_SCENE.replace("mass = 0.001", 'mass = "heavy"'),
                          r"model\.mass must be .*got 'heavy'"),
    "bool_for_number": (TINY_SCENE.replace("damping = 1.0", "damping = true"),
                        r"model\.damping must be a finite number .*got True"),
    "float_for_integer": (TINY_SCENE.replace("n_u = 7", "n_u = 7.5"),
                          r"geometry\.n_u must be an integer in \[3, 2000\], got 7\.5"),
    "syntax_line_column": (TINY_SCENE.replace("peak = 0.02", "peak = = 0.02"),
                           r"invalid TOML: .*\(at line 15, column 8\)"),
    "unknown_top_level_key": ("colour = 'red'\n" + TINY_SCENE, r"unknown key 'colour'"),
    "empty_support_list": (TINY_SCENE.replace('kind = "border"', 'kind = "nodes"\nnodes = []'),
                           r"supports\.nodes must list at least one node"),
    "support_out_of_range": (TINY_SCENE.replace('kind = "border"',
                                                'kind = "nodes"\nnodes = [0, 1, 999]'),
                             r"supports\.nodes must be in \[0, 49\), got node 999"),
    "mesh_fails_validation": (SQ, r"face \d+ \[\d+, \d+, \d+\] is a sliver: smallest angle"),
    "odd_superquadric_net": (SQ.replace("n_u = 20", "n_u = 7"),
                             r"superquadric net needs even n_u >= 4 .*got n_u=7"),
}


def _one_line(capsys) -> str:
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("heatsim: error: ")
    return lines[0]


@pytest.mark.parametrize("case", sorted(SCENE_CASES))
def test_bad_scene_file_exits_two_with_one_line_and_writes_nothing(case, tmp_path, capsys):
    text, pattern = SCENE_CASES[case]
    p = tmp_path / "bad.toml"
    p.write_text(text)
    out = tmp_path / "out"
    assert main(["run", str(p), "--out", str(out), "--no-progress"]) == 2
    line = _one_line(capsys)
    assert re.search(pattern, line), line
    assert not out.exists()
    assert sorted(q.name for q in tmp_path.iterdir()) == ["bad.toml"]


SWEEP_CASES = {
    "missing_base_scene": ('scene = "nope.toml"\n[grid]\n"model.damping" = [1.0]\n',
                           r"scene: base scene file not found: .*nope\.toml"),
    "unknown_sweep_key": ('scene = "tiny.toml"\ngrd = 1\n[grid]\n"model.damping" = [1.0]\n',
                          r"unknown sweep key 'grd' \(did you mean 'grid'\?\)"),
    "nan_grid_value": ('scene = "tiny.toml"\n[grid]\n"model.damping" = [1.0, nan]\n',
                       r"grid point \(model\.damping=nan\): .*must be a finite number"),
    "zero_conductivity": ('scene = "tiny.toml"\n[grid]\n"model.conductivity" = [0.0, 1.0]\n',
                          r"model\.conductivity=0\.0.*\(0, inf\), got 0\.0"),
    "wrong_axis_type": ('scene = "tiny.toml"\n[grid]\n"model.damping" = "x"\n',
                        r"grid\.model\.damping must be a list or a range table"),
    "empty_axis": ('scene = "tiny.toml"\n[grid]\n"model.damping" = []\n',
                   r"grid\.model\.damping must not be empty"),
    "syntax_line_column": ('scene = "tiny.toml"\n[grid\n"model.damping" = [1.0]\n',
                           r"invalid TOML: .*\(at line 2, column 6\)"),
    "contact_node_out_of_range": ('scene = "tiny.toml"\n[set]\n"contact.kind" = "node"\n'
                                  '[grid]\n"contact.node" = [24, 500]\n',
                                  r"contact\.node must be in \[0, 49\), got 500"),
}


@pytest.mark.parametrize("case", sorted(SWEEP_CASES))
def test_bad_sweep_file_exits_two_with_one_line_and_writes_nothing(case, tmp_path, capsys):
    text, pattern = SWEEP_CASES[case]
    (tmp_path / "tiny.toml").write_text(TINY_SCENE)
    p = tmp_path / "sw.toml"
    p.write_text(text)
    out = tmp_path / "out"
    assert main(["sweep", str(p), "--out", str(out), "--no-progress"]) == 2
    line = _one_line(capsys)
    assert re.search(pattern, line), line
    assert sorted(q.name for q in tmp_path.iterdir()) == ["sw.toml", "tiny.toml"]


def test_missing_scene_file_exits_two(tmp_path, capsys):
    assert main(["run", str(tmp_path / "nope.toml"), "--out", str(tmp_path / "o")]) == 2
    assert "nope.toml" in _one_line(capsys)
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(("overrides", "match"), [
    ({"model.damping": math.nan}, r"model\.damping must be a finite number"),
    ({"model.conductivity": -0.4}, r"model\.conductivity must be .*got -0\.4"),
    ({"model.dt": 0.0}, r"model\.dt must be .*got 0\.0"),
    ({"model.closur": "A"}, r"unknown key 'model\.closur' \(did you mean 'model\.closure'\?\)"),
])
def test_python_api_scene_errors_are_scene_errors(tiny_scene, overrides, match):
    with pytest.raises(SceneError, match=match) as ei:
        load_scene(tiny_scene, overrides=overrides)
    assert isinstance(ei.value, ParameterError)
    assert isinstance(ei.value, HeatsimError)
    load_scene(tiny_scene)  # the unperturbed scene is valid


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"damping": math.nan}, r"damping: allowed range \[0, inf\); got nan"),
    ({"mass": [1.0, math.inf]}, r"mass\[1\]: allowed range \(0, inf\); got inf"),
    ({"capacity": 0.0}, r"capacity: allowed range \(0, inf\); got 0\.0"),
    ({"poisson": 0.5}, r"poisson: allowed range \[0, 0\.5\); got 0\.5"),
    ({"T0": math.nan}, r"T0: allowed range .*got nan"),
    ({"K_c": -1.0}, r"K_c: allowed range \(0, inf\); got -1\.0"),
])
def test_python_api_model_parameters_name_key_range_and_value(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        ModelParameters(**kwargs)


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"dt": math.nan}, r"dt: allowed range \(0, inf\) or None; got nan"),
    ({"dt": -1e-3}, r"dt: allowed range \(0, inf\) or None; got -0\.001"),
    ({"closure": "Z"}, r"closure: allowed values .*got 'Z'"),
    ({"safety": 1.5}, r"safety"),
])
def test_python_api_model_options_name_key_and_value(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        ModelOptions(**kwargs)


def test_python_api_nan_point_is_a_mesh_error_naming_the_node():
    from heatsim.geometry.mesh import SurfaceMesh
    from heatsim.geometry.shapes import plane_trimesh

    m = plane_trimesh(4, 4)
    P = m.points.copy()
    P[7, 1] = np.nan
    with pytest.raises(MeshError, match=r"node 7 has a non-finite coordinate"):
        SurfaceMesh(P, m.faces)


_CUBE_P = "\n".join(f"v {x} {y} {z}" for x in (0, 1) for y in (0, 1) for z in (0, 1))
FILE_CASES = {  # name -> (file name, file text, regex the one line must match)
    "quad_cells": ("q.obj", _CUBE_P + "\nf 1 2 4 3\nf 5 6 8\n",
                   r"q\.obj: has 1 quad cell\(s\); only triangles are read"),
    "open_surface": ("open.obj", _CUBE_P + "\nf 1 2 4\nf 1 4 3\n",
                     r"open\.obj: the surface is open: 4 border edge\(s\), the first \(\d+, \d+\)"),
    "not_a_mesh": ("junk.stl", "this is not an STL file\n", r"junk\.stl: cannot read as STL"),
    "missing_file": ("absent.stl", None, r"geometry\.file = 'absent\.stl': no such file"),
    "non_manifold": ("fin.obj", _CUBE_P + "\nf 1 2 4\nf 1 4 3\nf 1 5 2\nf 1 2 6\n",
                     r"fin\.obj: edge \d+ \(0, 1\) is non-manifold: shared by 3 faces"),
}


@pytest.mark.parametrize("case", sorted(FILE_CASES))
def test_bad_surface_file_exits_two_with_one_line_and_writes_nothing(case, tmp_path, capsys):
    from experiments.catalogue import SHIPPED_SCENES

    name, text, pattern = FILE_CASES[case]
    if text is not None:
        (tmp_path / name).write_text(text)
    scene = (SHIPPED_SCENES / "validation_kidney.toml").read_text().replace(
        "../meshes/kidney.stl", name)
    p = tmp_path / "bad.toml"
    p.write_text(scene)
    before = sorted(q.name for q in tmp_path.iterdir())
    out = tmp_path / "out"
    assert main(["run", str(p), "--out", str(out), "--no-progress"]) == 2
    line = _one_line(capsys)
    assert re.search(pattern, line), line
    assert not out.exists()
    assert sorted(q.name for q in tmp_path.iterdir()) == before
