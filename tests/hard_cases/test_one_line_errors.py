"""One clear line instead of a traceback: exit 2, nothing written (issue 15).

Input files that are not UTF-8 text or are far too large, grids and meshes too large to
expand or to hold in memory, malformed calibration records, bad names, coordinates and node
ids beyond what doubles and int64 hold, a disk that cannot be written, --out that cannot be a
folder, garbage result files given to `figures`, garbage golden tables, a corrupt cached FEM
reference.
"""

from __future__ import annotations

import errno
import json
import os
import time
import warnings

import numpy as np
import pytest

from experiments.cli import main
from experiments.sweep.sweep import load_sweep
from tests.conftest import TINY_SCENE
from tests.hard_cases.helpers import fake_run, one_line_error, sweep_file, tables, tree

ENCODINGS = {
    "binary": lambda text: os.urandom(64) + b"\x00" + text.encode(),
    "utf16": lambda text: text.encode("utf-16"),
    "utf16_no_bom": lambda text: text.encode("utf-16-le"),
    "latin1": lambda text: ("# caf\xe9\n" + text).encode("latin-1"),
}


@pytest.mark.parametrize("kind", ["scene", "sweep", "cases"])
@pytest.mark.parametrize("encoding", sorted(ENCODINGS))
def test_binary_or_utf16_input_file_exits_two_with_one_line(kind, encoding, tmp_path,
                                                            capsys):
    enc = ENCODINGS[encoding]
    (tmp_path / "tiny.toml").write_text(TINY_SCENE)
    if kind == "scene":
        bad = tmp_path / "bad.toml"
        bad.write_bytes(enc(TINY_SCENE))
        cmd = ["run", str(bad), "--out", str(tmp_path / "o"), "--no-progress"]
    elif kind == "sweep":
        bad = tmp_path / "sw.toml"
        bad.write_bytes(enc('scene = "tiny.toml"\n[grid]\n"model.damping" = [1.0]\n'))
        cmd = ["sweep", str(bad), "--out", str(tmp_path / "o"), "--no-progress"]
    else:
        g = tmp_path / "golden"
        g.mkdir()
        bad = g / "cases.toml"
        bad.write_bytes(enc(f'[[case]]\nname = "c"\nscene = "{tmp_path / "tiny.toml"}"\n'))
        cmd = ["check", "--golden", str(g)]
    before = tree(tmp_path)
    assert main(cmd) == 2
    line = one_line_error(capsys)
    assert str(bad) in line, line
    said = line.replace(str(bad), "")  # (the test's folder name holds "binary")
    assert "UTF" in said or "binary" in said, line
    assert tree(tmp_path) == before


def test_dev_zero_or_a_huge_file_as_a_scene_exits_two_without_reading_it_all(tmp_path,
                                                                             capsys):
    """/dev/zero was read until memory ran out; input files are read up to 4 MiB."""
    big = tmp_path / "big.toml"
    big.write_bytes(b"# " + b"x" * (5 * 2**20) + b"\n")
    for path in ("/dev/zero", str(big)):
        t0 = time.perf_counter()
        assert main(["run", path, "--out", str(tmp_path / "o"), "--no-progress"]) == 2
        assert time.perf_counter() - t0 < 10
        line = one_line_error(capsys)
        assert path in line, line
        assert "larger than 4 MiB" in line, line
    assert not (tmp_path / "o").exists()


def test_huge_or_special_surface_file_exits_two_without_reading_it(tmp_path, capsys):
    """A scene's geometry.file (read by meshio, not capped by the 4 MiB of text inputs) of
    600 MiB (a sparse file: no disk used) or /dev/zero is refused before meshio reads it."""
    from experiments.catalogue import SHIPPED_SCENES

    big = tmp_path / "big.stl"
    with open(big, "wb") as fh:
        fh.truncate(600 * 2**20)
    for target, said in ((big, "larger than the 512 MiB"), ("/dev/zero", "no such file")):
        scene = (SHIPPED_SCENES / "validation_kidney.toml").read_text().replace(
            "../meshes/kidney.stl", str(target))
        (tmp_path / "s.toml").write_text(scene)
        t0 = time.perf_counter()
        assert main(["run", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o"),
                     "--no-progress"]) == 2
        assert time.perf_counter() - t0 < 30
        line = one_line_error(capsys)
        assert "geometry.file" in line, line
        assert said in line, line
    assert not (tmp_path / "o").exists()


GRIDS = {
    "num_1e12": '"model.damping" = {start = 1.0, stop = 2.0, num = 1000000000000}',
    "step_1e-300": '"model.damping" = {start = 1.0, stop = 2.0, step = 1e-300}',
    "int_range_2_63": '"geometry.n_u" = {start = 0, stop = 9223372036854775807, step = 1}',
    "million_points": ('"model.damping" = {start = 1.0, stop = 2.0, num = 1000}\n'
                       '"model.conductivity" = {start = 0.1, stop = 1.0, num = 1000}'),
}


@pytest.mark.parametrize("grid", sorted(GRIDS))
def test_sweep_grid_too_large_to_expand_exits_two_stating_its_size(grid, tmp_path, capsys):
    """The point count is computed before anything is expanded; a grid above the cap
    (10,000 points; --max-points raises it) is refused in well under a second."""
    sw = sweep_file(tmp_path, GRIDS[grid])
    before = tree(tmp_path)
    t0 = time.perf_counter()
    assert main(["sweep", str(sw), "--out", str(tmp_path / "o"), "--no-progress"]) == 2
    assert time.perf_counter() - t0 < 5
    line = one_line_error(capsys)
    assert "grid points" in line, line
    assert "--max-points" in line, line
    assert tree(tmp_path) == before
    # the cap is a flag: a small grid above a lowered cap is refused, below it accepted
    small = sweep_file(tmp_path / "small", '"model.damping" = [1.0, 2.0, 3.0]')
    assert main(["sweep", str(small), "--max-points", "2", "--out", str(tmp_path / "o2"),
                 "--no-progress"]) == 2
    assert "3 grid points" in one_line_error(capsys)
    assert len(load_sweep(small, max_points=3).scenes) == 3


@pytest.mark.parametrize("case", ["surface_2000_level_6", "fem_level_4_p2_50_layers"])
def test_mesh_too_large_for_memory_exits_two_before_building(case, tmp_path, capsys):
    """n_u = n_v = 2000 at level 6 asked for 122 GiB; the memory is estimated from the keys
    before anything is built."""
    sets = {"surface_2000_level_6": ["geometry.n_u=2000", "geometry.n_v=2000",
                                     "geometry.level=6"],
            "fem_level_4_p2_50_layers": ["geometry.n_u=40", "geometry.n_v=40",
                                         "references.models=['linear']",
                                         "references.level=4", "references.order=2",
                                         "references.n_layers=50"]}[case]
    (tmp_path / "tiny.toml").write_text(TINY_SCENE)
    args = [a for kv in sets for a in ("--set", kv)]
    t0 = time.perf_counter()
    assert main(["run", str(tmp_path / "tiny.toml"), *args, "--out", str(tmp_path / "o"),
                 "--no-progress"]) == 2
    assert time.perf_counter() - t0 < 10
    line = one_line_error(capsys)
    assert "GiB of memory" in line, line
    assert "nodes" in line, line
    assert not (tmp_path / "o").exists()


RECORDS = {
    "truncated": b'{"name": "rec", "closure": "A", "param',
    "binary": b"\x89PNG\r\n\x1a\n\x00\x00",
    "list": b"[1, 2, 3]",
    "missing_parameters": b'{"name": "rec", "closure": "A"}',
    "bad_value": b'{"name": "rec", "closure": "A", "parameters": {"damping": "soft"}}',
    "nan_value": b'{"name": "rec", "closure": "A", "parameters": {"damping": NaN}}',
    "unknown_parameter": b'{"name": "rec", "closure": "A", "parameters": {"dampng": 1.0}}',
    "directory": None,
}


@pytest.mark.parametrize("case", sorted(RECORDS))
def test_malformed_calibration_record_exits_two_naming_it(case, tmp_path, monkeypatch,
                                                          capsys):
    monkeypatch.chdir(tmp_path)
    cal = tmp_path / "results" / "calibration"
    cal.mkdir(parents=True)
    rec = cal / "rec.json"
    if RECORDS[case] is None:
        rec.mkdir()
    else:
        rec.write_bytes(RECORDS[case])
    (tmp_path / "tiny.toml").write_text(TINY_SCENE)
    before = tree(tmp_path)
    assert main(["run", "tiny.toml", "--set", "model.calibration='rec'", "--no-progress"]) == 2
    line = one_line_error(capsys)
    assert "rec.json" in line, line
    assert tree(tmp_path) == before


@pytest.mark.parametrize("name", ["a\\u0000b", "a\\u0007b", "x" * 101, "y" * 300])
def test_nul_or_over_long_name_exits_two(name, tmp_path, capsys):
    p = tmp_path / "tiny.toml"
    p.write_text(TINY_SCENE.replace('name = "tiny"', f'name = "{name}"'))
    before = tree(tmp_path)
    assert main(["run", str(p), "--no-progress"]) == 2
    line = one_line_error(capsys)
    assert "scene name must" in line, line
    assert tree(tmp_path) == before


COORDINATES = {
    "contact_point": ('contact.kind="point"', "contact.point=[1e308, 0.0, 0.0]",
                      "contact.point[0]"),
    "plane_size": ("geometry.size=[1e308, 1e308]", None, "geometry.size[0]"),
    "region_box": ("model.conductivity_map=[{shape='box', lo=[-1e308, 0.0, 0.0], "
                   "hi=[1.0, 1.0, 1.0], factor=0.5}]", None, "lo[0]"),
    "support_id": ('supports.kind="nodes"', "supports.nodes=[100000000000000000000]",
                   "supports.nodes[0]"),
    "contact_id": ('contact.kind="node"', "contact.node=100000000000000000000",
                   "contact.node"),
}


@pytest.mark.parametrize("case", sorted(COORDINATES))
def test_coordinates_of_1e308_and_node_ids_of_1e20_exit_two_naming_the_key(case, tmp_path,
                                                                          capsys):
    """cKDTree's ValueError, numpy's overflow warning and int64's OverflowError became one
    line naming the key; heatsim itself names a mesh whose coordinates overflow."""
    first, second, key = COORDINATES[case]
    p = tmp_path / "tiny.toml"
    p.write_text(TINY_SCENE)
    args = ["--set", first] + (["--set", second] if second else [])
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no numpy RuntimeWarning on the way
        assert main(["run", str(p), *args, "--out", str(tmp_path / "o"), "--no-progress"]) == 2
    line = one_line_error(capsys)
    assert key in line, line
    assert not (tmp_path / "o").exists()


def test_huge_coordinates_are_a_named_mesh_error_in_heatsim():
    from heatsim.errors import MeshError
    from heatsim.geometry.shapes import plane_trimesh

    m = plane_trimesh(n_x=5, n_y=5)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(MeshError, match="coordinates too large"):
            type(m)(m.points * 1e307, m.faces)


def _fail_writes(monkeypatch, err):
    """Every atomic write of the store fails with ``err`` (after the temporary file exists,
    as a full disk does at the write or fsync)."""
    import experiments.atomic as atomic

    calls = []

    def fsync(fd):  # the first write (metadata.json) goes through, then the disk is full
        calls.append(fd)
        if len(calls) > 1:
            raise OSError(err, os.strerror(err))

    monkeypatch.setattr(atomic.os, "fsync", fsync)


@pytest.mark.parametrize("err", [errno.ENOSPC, errno.EROFS, errno.EACCES])
def test_read_only_or_full_disk_exits_two_naming_the_path_and_leaves_nothing_corrupt(
        err, tmp_path, monkeypatch, capsys):
    import experiments.sweep.driver as driver

    monkeypatch.setattr(driver, "run_scene", fake_run)
    sw = sweep_file(tmp_path, '"model.damping" = [1.0, 2.0]')
    out = tmp_path / "out"
    assert main(["sweep", str(sw), "--out", str(out), "--no-progress"]) == 0
    snapshot = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    sw.write_text(sw.read_text().replace("[1.0, 2.0]", "[1.0, 2.0, 3.0]"))  # one more run
    capsys.readouterr()
    with monkeypatch.context() as m:
        _fail_writes(m, err)
        assert main(["sweep", str(sw), "--out", str(out), "--no-progress"]) == 2
    line = one_line_error(capsys)
    assert str(out) in line, line
    assert os.strerror(err) in line, line
    assert not [p for p in out.rglob("*.tmp")]
    for p, data in snapshot.items():  # nothing stored before is damaged
        if p.name != "metadata.json":  # rewritten (whole) by the first write
            assert p.read_bytes() == data, p
    assert json.loads((out / "metadata.json").read_text())["sweep"] == "sw"
    assert main(["sweep", str(sw), "--out", str(out), "--no-progress"]) == 0
    runs, _ = tables(out)
    assert sorted(runs["model.damping"]) == [1.0, 2.0, 3.0]


OUTS = ("run", "sweep", "calibrate", "figures", "check", "bench", "reproduce")


@pytest.mark.parametrize("kind", ["plain_file", "dangling_symlink", "file_on_the_way"])
@pytest.mark.parametrize("command", OUTS)
def test_out_that_is_a_file_or_a_dangling_symlink_exits_two(command, kind, tmp_path, capsys):
    (tmp_path / "tiny.toml").write_text(TINY_SCENE)
    sw = sweep_file(tmp_path / "s")
    (tmp_path / "plain").write_text("a file")
    (tmp_path / "dangling").symlink_to(tmp_path / "nowhere")
    out = {"plain_file": tmp_path / "plain", "dangling_symlink": tmp_path / "dangling",
           "file_on_the_way": tmp_path / "plain" / "sub"}[kind]
    args = {"run": ["run", str(tmp_path / "tiny.toml"), "--no-progress"],
            "sweep": ["sweep", str(sw), "--no-progress"],
            "calibrate": ["calibrate", str(tmp_path / "tiny.toml"), "--quick"],
            "figures": ["figures", "--results", str(tmp_path / "none")],
            "check": ["check", "--case", "A_fig5_ramp_grid"],
            "bench": ["bench", "--quick", "--suite", "fem"],
            "reproduce": ["reproduce", "--quick", "--no-progress"]}[command]
    before = tree(tmp_path)
    assert main([*args, "--out", str(out)]) == 2
    line = one_line_error(capsys)
    assert "--out" in line, line
    assert str(out) in line, line
    assert tree(tmp_path) == before


GARBAGE = {
    "binary_runs": ("runs.csv", lambda: os.urandom(300)),
    "empty_runs": ("runs.csv", lambda: b""),
    "runs_without_run_id": ("runs.csv", lambda: b"a,b\n1,2\n"),
    "binary_curves": ("curves.csv", lambda: os.urandom(300)),
    "empty_curves": ("curves.csv", lambda: b""),
    "text_curves": ("curves.csv", lambda: b"run_id,model,time,force,displacement\nx,hca,a,b,c\n"),
}


@pytest.mark.parametrize("case", sorted(GARBAGE))
def test_garbage_or_empty_result_files_given_to_figures_are_named_not_a_traceback(
        case, tmp_path, capsys):
    """A bad runs.csv or curves.csv of fig5 is named among fig5's missing results; the other
    figures are drawn. `heatsim figures` (every figure) for one case, draw_all of fig5 and
    the heatmap for the others (the same reader and the same catch; a tenth of the time)."""
    from paper_figures import draw_all
    from tests.paper_figures.synthetic import make_synthetic_results

    results = make_synthetic_results(tmp_path / "results", n=8)
    name, content = GARBAGE[case]
    bad = results / "fig5" / name
    bad.write_bytes(content())
    if case == "binary_runs":
        assert main(["figures", "--results", str(results), "--out", str(tmp_path / "f")]) == 1
        text = capsys.readouterr().err
        assert "Traceback" not in text
    else:
        drawn = draw_all(results, tmp_path / "f", strict=False, only=["fig5", "heatmap"])
        assert "fig5" not in drawn
        text = str(drawn.missing)
    assert str(bad) in text, text
    assert "unreadable" in text, text
    assert (tmp_path / "f" / "heatmap.png").is_file()  # the other figures are drawn


@pytest.mark.parametrize("content", [b"\x00\x01\x02garbage", "q,v\n".encode("utf-16"),
                                     b'quantity,value,atol,rtol\n"unclosed,1,0,0\n', b""])
def test_garbage_golden_csv_exits_two_naming_it(content, tmp_path, capsys):
    from tests.hard_cases.test_regression_checks import CASE, _golden_copy

    d = _golden_copy(tmp_path)
    (d / f"{CASE}.csv").write_bytes(content)
    for cmd in (["check"], ["check", "--update"]):
        before = tree(tmp_path)
        assert main([*cmd, "--golden", str(d)]) == 2
        line = one_line_error(capsys)
        assert f"{CASE}.csv" in line, line
        assert tree(tmp_path) == before


PLATE_FEM = {"geometry": {"shape": "plane", "mesh": "triangle", "n_u": 5, "n_v": 5},
             "supports": {"kind": "border"}, "contact": {"kind": "centre"},
             "load": {"peak": 0.01}, "references": {"models": ["svk"], "svk_steps": 2,
                                                    "n_layers": 2}}


@pytest.mark.parametrize("how", ["truncated", "garbage", "wrong_shapes", "not_finite"])
def test_corrupt_cached_calibration_reference_is_moved_aside_and_solved_again(how, tmp_path,
                                                                              capsys):
    """A calibration's SVK target comes from the FEM cache: an entry that does not read back
    as a consistent result is reported, moved to <cache>/corrupt/ and solved again (a
    truncated file used to fail every run that read it, for good)."""
    from experiments.calibration.target import svk_reference
    from experiments.run.context import RunContext, active
    from experiments.scene.scene import load_scene

    scene = load_scene(PLATE_FEM)
    cache = tmp_path / "cache"
    with active(RunContext(tmp_path / "cal", cache)):
        first = svk_reference(scene)
        entry = next(cache.glob("*.npz"))
        if how == "truncated":
            entry.write_bytes(entry.read_bytes()[:100])
        elif how == "garbage":
            entry.write_bytes(os.urandom(500))
        else:
            with np.load(entry) as z:
                arrays = {k: z[k] for k in z.files}
            if how == "wrong_shapes":
                arrays["surface_displacement"] = arrays["surface_displacement"][:, :, :2]
            else:
                arrays["displacement"] = np.full_like(arrays["displacement"], np.nan)
            np.savez_compressed(entry, **arrays)
        capsys.readouterr()
        again = svk_reference(scene)
    err = capsys.readouterr().err
    assert f"FEM cache entry {entry} is unreadable" in err, err
    assert "moved to" in err, err
    np.testing.assert_allclose(again.field, first.field, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(again.displacement, first.displacement, rtol=1e-12)
    assert len(list((cache / "corrupt").iterdir())) == 1
    assert entry.is_file()  # written again
