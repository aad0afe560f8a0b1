"""Nothing is written outside its folder (issue 15, "Writes outside their folder").

A scene, sweep, calibration record or golden case name is a plain file-name component: a
name that would leave its folder ("../../x", an absolute path, ".", "..", "a/b") is bad input
(exit 2, one line naming the name, nothing written anywhere, an existing folder it points at
untouched), however it is given: in the scene file, through --set, in a scene's [quick] table,
as a sweep's name. Every path the toolkit writes is resolved and checked to lie inside its
root (experiments.paths.inside), so a symbolic link cannot lead a write elsewhere either.
"""

from __future__ import annotations

import json

import pytest

from experiments.cli import main
from tests.conftest import TINY_SCENE
from tests.hard_cases.helpers import one_line_error, tree

BAD_NAMES = {"parent": "../../x", "absolute": "ABS", "dot": ".", "dotdot": "..",
             "subfolder": "a/b"}


def _victim(tmp_path):
    """An existing folder a bad name could point at, with a table, metadata and a live
    writer's temporary file (the three things the bug overwrote or deleted)."""
    v = tmp_path / "x"
    v.mkdir()
    (v / "runs.csv").write_text("run_id,status\nkeep,ok\n")
    (v / "metadata.json").write_text('{"keep": true}')
    (v / ".runs.csv.abc.tmp").write_text("in flight")
    return v


@pytest.mark.parametrize("how", ["file", "set", "quick", "sweep"])
@pytest.mark.parametrize("which", sorted(BAD_NAMES))
def test_scene_or_sweep_name_that_leaves_its_folder_exits_two_and_writes_nothing(
        how, which, tmp_path, monkeypatch, capsys):
    work = tmp_path / "work"  # results/../../x is the victim tmp_path/x
    work.mkdir()
    victim = _victim(tmp_path)
    name = str(victim) if BAD_NAMES[which] == "ABS" else BAD_NAMES[which]
    scene = TINY_SCENE
    args = []
    if how == "file":
        scene = scene.replace('name = "tiny"', f"name = {json.dumps(name)}")
    elif how == "set":
        args = ["--set", f"name={json.dumps(name)}"]
    elif how == "quick":
        scene += f"\n[quick]\nname = {json.dumps(name)}\n"
        args = ["--quick"]
    (work / "tiny.toml").write_text(scene)
    if how == "sweep":
        (work / "sw.toml").write_text(f'name = {json.dumps(name)}\nscene = "tiny.toml"\n'
                                      '[grid]\n"model.damping" = [1.0, 2.0]\n')
        cmd = ["sweep", "sw.toml"]
    else:
        cmd = ["run", "tiny.toml"]
    monkeypatch.chdir(work)
    before = tree(tmp_path)
    assert main([*cmd, *args, "--no-progress"]) == 2
    line = one_line_error(capsys)
    assert "name" in line, line
    assert (repr(name) in line or name in line), line
    assert tree(tmp_path) == before  # nothing written, the victim untouched


def test_calibrate_record_name_outside_its_folder_exits_two(tmp_path, monkeypatch, capsys):
    """`heatsim calibrate` names its records <scene>-<closure>.json and its runs folder after
    the scene: a scene name or a study.record that leaves --out is refused before any work,
    and the record writer itself checks the name."""
    from experiments.calibration.records import save_calibration
    from experiments.errors import SceneError
    from experiments.scene.scene import load_scene

    monkeypatch.chdir(tmp_path)
    victim = _victim(tmp_path)
    (tmp_path / "evil.toml").write_text(TINY_SCENE.replace('name = "tiny"', 'name = "../x"'))
    before = tree(tmp_path)
    assert main(["calibrate", "evil.toml", "--quick", "--out", "cal", "--no-progress"]) == 2
    assert "name" in one_line_error(capsys)
    assert tree(tmp_path) == before
    with pytest.raises(SceneError, match="calibration record name"):
        save_calibration({"name": "../x/evil", "closure": "A", "parameters": {}},
                         tmp_path / "cal")
    with pytest.raises(SceneError, match="study.record"):
        load_scene({"study": {"kind": "calibration", "record": "../../evil"}})
    assert tree(tmp_path) == before
    assert sorted(p.name for p in victim.iterdir()) == [".runs.csv.abc.tmp", "metadata.json",
                                                        "runs.csv"]


def test_golden_case_name_outside_the_golden_folder_exits_two(tmp_path, capsys):
    """`heatsim check --update` writes <golden>/<case>.csv: a case name that leaves the
    golden folder is refused before any case runs."""
    g = tmp_path / "golden"
    g.mkdir()
    scene = tmp_path / "tiny.toml"
    scene.write_text(TINY_SCENE)
    (tmp_path / "abs").mkdir()
    for bad in ("../evil", str(tmp_path / "abs" / "evil"), "..", "a\\b"):
        (g / "cases.toml").write_text(f'[[case]]\nname = {json.dumps(bad)}\n'
                                      f'scene = {json.dumps(str(scene))}\n')
        before = tree(tmp_path)
        assert main(["check", "--update", "--golden", str(g)]) == 2
        assert "name" in one_line_error(capsys)
        assert tree(tmp_path) == before


def test_every_written_path_is_resolved_inside_its_root(tmp_path):
    """The one helper (experiments.paths.inside) refuses a path that resolves outside its
    root, a symbolic link included; the store, the calibration records, the FEM cache and the
    figures build their paths with it (paper_figures with its twin), so a results folder whose
    runs/ is a link to elsewhere is refused and nothing lands there."""
    import pandas as pd

    from experiments.errors import StorageError
    from experiments.paths import inside
    from experiments.run import fem_cache
    from experiments.sweep.store import ResultStore
    from heatsim.errors import HeatsimError
    from paper_figures import style

    root = tmp_path / "results" / "sw"
    root.mkdir(parents=True)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    assert inside(root, "runs", "a.json") == root / "runs" / "a.json"
    for parts in (("..", "x"), ("/etc/passwd",), ("runs", "..", "..", "y")):
        with pytest.raises(StorageError, match="outside its folder"):
            inside(root, *parts)
    (root / "runs").symlink_to(elsewhere)
    store = ResultStore(root)
    with pytest.raises(StorageError, match="outside its folder"):
        store.write_record("0123456789abcdef", {"run_id": "0123456789abcdef"},
                           pd.DataFrame(columns=["model", "time", "force", "displacement"]))
    with pytest.raises(HeatsimError, match="FEM cache key"):
        fem_cache.save_solve(tmp_path / "cache", "../escaped", None)
    (tmp_path / "figs").mkdir()
    (tmp_path / "figs" / "link.png").symlink_to(elsewhere / "stolen.png")
    with pytest.raises(ValueError, match="outside its folder"):
        style._inside(tmp_path / "figs", "link.png")
    assert list(elsewhere.iterdir()) == []
