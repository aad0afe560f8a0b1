"""The smaller holes of issue 15: duplicate keys, -0.0, --quick caps, messages that named
the wrong thing, Ctrl-C during `figures`, `figures` from another directory, the umask, an
empty scene file, `heatsim --version`.
"""

from __future__ import annotations

import os
import re
import stat
import warnings
from pathlib import Path

import numpy as np
import pytest

from experiments.cli import main
from experiments.errors import SceneError
from experiments.scene.scene import load_scene
from experiments.sweep.driver import run_sweep
from experiments.sweep.sweep import load_sweep
from tests.conftest import TINY_SCENE
from tests.hard_cases.helpers import fake_run, one_line_error, sweep_file, tree

DUPLICATES = {
    "scene_dotted_and_table": ('"model.damping" = 4.0\n[model]\ndamping = 5.0\n', "scene"),
    "sweep_grid": ('"model.damping" = [1.0]\nmodel = {damping = [2.0]}\n', "grid"),
    "sweep_set": ('"model.damping" = [1.0]\n[set]\n"model.mass" = 1.0\nmodel = {mass = 2.0}\n',
                  "set"),
}


@pytest.mark.parametrize("case", sorted(DUPLICATES))
def test_duplicate_key_in_dotted_and_table_form_is_refused(case, tmp_path, capsys):
    text, where = DUPLICATES[case]
    if where == "scene":
        p = tmp_path / "dup.toml"
        p.write_text(text)
        cmd = ["run", str(p), "--out", str(tmp_path / "o"), "--no-progress"]
        key = "model.damping"
    else:
        p = sweep_file(tmp_path, text)
        cmd = ["sweep", str(p), "--out", str(tmp_path / "o"), "--no-progress"]
        key = "model.damping" if where == "grid" else "model.mass"
    before = tree(tmp_path)
    assert main(cmd) == 2
    line = one_line_error(capsys)
    assert f"{key} is given twice" in line, line
    assert tree(tmp_path) == before
    if where == "scene":  # and on the command line
        assert main(["run", str(_tiny(tmp_path)), "--set", "model.damping=2", "--set",
                     "model.damping=3", "--out", str(tmp_path / "o")]) == 2
        assert "--set model.damping is given twice" in one_line_error(capsys)


def test_negative_zero_and_zero_give_one_run_id():
    base = {"model": {"T0": 0.0}, "contact": {"kind": "point", "point": [0.0, 0.0, 0.0]},
            "load": {"hold": 0.0}}
    neg = {"model": {"T0": -0.0}, "contact": {"kind": "point", "point": [-0.0, 0.0, -0.0]},
           "load": {"hold": -0.0}}
    a, b = load_scene(base), load_scene(neg)
    assert a.run_id == b.run_id
    assert np.signbit(b["model.T0"]) == np.False_
    assert load_scene({"model": {"T0": 1e-3}}).run_id != a.run_id


def test_quick_caps_apply_after_validation(tmp_path, capsys):
    """geometry.level = 999999999999 was capped to 0 by --quick and accepted; it is checked
    first (a valid level above the cap is still capped)."""
    p = tmp_path / "tiny.toml"
    p.write_text(TINY_SCENE)
    assert main(["run", str(p), "--quick", "--set", "geometry.level=999999999999",
                 "--out", str(tmp_path / "o"), "--no-progress"]) == 2
    assert "geometry.level must be an integer in [0, 6]" in one_line_error(capsys)
    assert not (tmp_path / "o").exists()
    with pytest.raises(SceneError, match="references.order"):
        load_scene(p, quick=True, overrides={"references.order": 7})
    assert load_scene(p, quick=True, overrides={"geometry.level": 3})["geometry.level"] == 0


def test_subnormal_mass_is_named_as_the_mass(tmp_path, capsys):
    """A subnormal mass was reported as "gamma = 0"."""
    from heatsim import ModelParameters
    from heatsim.dynamics.integrate import stable_time_step
    from heatsim.errors import ParameterError

    with pytest.raises(ParameterError, match=r"^mass: allowed range \[2\.225e-308"):
        ModelParameters(mass=5e-324, damping=10.0)
    free = np.ones(1, bool)
    with pytest.raises(ParameterError, match=r"^mass: node 0 .*underflows") as exc:
        stable_time_step(np.array([2.3e-308]), np.array([1e20]), np.array([235.0]), free)
    assert "gamma = 0" not in str(exc.value)
    with pytest.raises(ParameterError, match="gamma = 0"):  # the true gamma = 0 case
        stable_time_step(np.array([1e-3]), np.array([0.0]), np.array([235.0]), free)
    p = tmp_path / "tiny.toml"
    p.write_text(TINY_SCENE)
    assert main(["run", str(p), "--set", "model.mass=1e-310", "--out", str(tmp_path / "o"),
                 "--no-progress"]) == 2
    line = one_line_error(capsys)
    assert "model.mass" in line
    assert "gamma" not in line


def test_huge_young_modulus_is_named_material_E(tmp_path, capsys):
    """material.E = 1e308 (in kgf/cm^2) was named `young`, with the value inf."""
    p = tmp_path / "tiny.toml"
    p.write_text(TINY_SCENE)
    assert main(["run", str(p), "--set", "material.E=1e308", "--set", 'units.force="kgf"',
                 "--out", str(tmp_path / "o"), "--no-progress"]) == 2
    line = one_line_error(capsys)
    assert "material.E = 1e+308" in line
    assert "young:" not in line  # (the test's folder name holds "young")
    assert "got inf" not in line
    # a value the scene accepts and the model refuses is named by its scene key too
    assert main(["run", str(p), "--set", "material.nu=-0.5", "--out", str(tmp_path / "o"),
                 "--no-progress"]) == 2
    assert "material.nu (ModelParameters.poisson)" in one_line_error(capsys)


def test_contact_point_at_1e308_is_named_without_a_numpy_warning(tmp_path, capfd):
    """contact.point at 1e308 printed numpy's overflow warning, then "node 0 is a support";
    the scene names the key, and heatsim's nearest node of a far point is found without
    overflow (the node on that side)."""
    from heatsim.geometry.shapes import plane_trimesh

    p = tmp_path / "tiny.toml"
    p.write_text(TINY_SCENE)
    assert main(["run", str(p), "--set", 'contact.kind="point"', "--set",
                 "contact.point=[1e308, 0.0, 0.0]", "--out", str(tmp_path / "o"),
                 "--no-progress"]) == 2
    err = capfd.readouterr().err
    assert "RuntimeWarning" not in err
    assert "contact.point[0] = 1e+308" in err
    assert "support" not in err
    m = plane_trimesh(n_x=7, n_y=7)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        far = m.nearest_node([1e308, 0.0, 0.0])
        assert m.points[far][0] == m.points[:, 0].max()
        assert m.nearest_node([-1e308, 0.0, 0.0]) != far
        assert m.nearest_node([0.049, 0.0, 0.0]) == int(np.argmin(
            np.linalg.norm(m.points - [0.049, 0.0, 0.0], axis=1)))


def test_ctrl_c_during_figures_does_not_say_rerun_to_resume(tmp_path, monkeypatch, capsys):
    import paper_figures

    def interrupted(*a, **kw):
        raise KeyboardInterrupt

    monkeypatch.setattr(paper_figures, "draw_all", interrupted)
    assert main(["figures", "--results", str(tmp_path), "--out", str(tmp_path / "f")]) == 130
    err = capsys.readouterr().err
    assert "resume" not in err
    assert "interrupted" in err
    assert "whole or not at all" in err


def test_figures_from_another_directory_read_and_write_relative_to_it(tmp_path, monkeypatch):
    """`heatsim figures` run elsewhere read ./results but wrote into the installed package's
    paper_figures/out; both defaults are relative to the current directory now."""
    import paper_figures
    from tests.paper_figures.synthetic import make_synthetic_results

    package_out = Path(paper_figures.__file__).resolve().parent / "out"
    before = tree(package_out) if package_out.exists() else None
    make_synthetic_results(tmp_path / "results", n=8)
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(paper_figures, "MODULES", ("heatmap",))
    assert main(["figures"]) == 0
    assert (tmp_path / "paper_figures" / "out" / "heatmap.png").is_file()
    assert (tree(package_out) if package_out.exists() else None) == before


@pytest.mark.parametrize("mask", [0o027, 0o002, 0o077])
def test_stored_files_honour_the_umask(mask, tmp_path):
    """Stored files were 0600 whatever the umask; each gets 0666 less the umask of the
    moment it is written (records, fields, tables, metadata, the lock file, figures)."""
    from paper_figures import draw_all
    from tests.paper_figures.synthetic import make_synthetic_results

    results = make_synthetic_results(tmp_path / "results", n=8)
    old = os.umask(mask)
    try:
        out = tmp_path / "out"
        run_sweep(load_sweep(sweep_file(tmp_path / "s")), out, run_fn=fake_run,
                  progress=False)
        draw_all(results, tmp_path / "figs", strict=False, only=["heatmap"])
    finally:
        os.umask(old)
    files = [p for p in out.rglob("*") if p.is_file()]
    files += [p for p in (tmp_path / "figs").iterdir()]
    assert len(files) >= 10
    for p in files:
        assert stat.S_IMODE(p.stat().st_mode) == 0o666 & ~mask, (p, oct(p.stat().st_mode))


def test_empty_scene_file_warns(tmp_path, capsys):
    from experiments.errors import SceneWarning

    p = tmp_path / "empty.toml"
    for text in ("", "# nothing here\n\n"):
        p.write_text(text)
        with pytest.warns(SceneWarning, match="empty"):
            load_scene(p)
    # the command prints it as one line before going on (here to a bad --set)
    assert main(["run", str(p), "--set", 'supports.kind="nodes"', "--out",
                 str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert any(re.match(r"heatsim: warning: .*empty\.toml: the scene file is empty", ln)
               for ln in err), err
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        load_scene(_tiny(tmp_path))  # a scene with keys: no warning


def _tiny(tmp_path: Path) -> Path:
    p = tmp_path / "tiny.toml"
    p.write_text(TINY_SCENE)
    return p


def test_version_flag_prints_the_version(capsys):
    from importlib.metadata import version

    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"heatsim {version('heatsim')}"
