"""paper_figures: every figure names what is missing from its result files, selects its runs
by their parameters, runs as a script, and never loads a solver; a figure module that cannot
be imported is an error naming it, never "missing results".

What each figure shows is checked in ``test_figure_content.py``; the import rules of the
package in ``tests/test_architecture.py``. The result files are synthetic
(:mod:`tests.paper_figures.synthetic`).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from tests.paper_figures.synthetic import (
    draft_quality,
    make_synthetic_results,
    plane_net,
    superquadric_net,
)

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    # coarse nets keep the 3-D drawing fast; the real figures use the 400-node nets
    return make_synthetic_results(tmp_path_factory.mktemp("results"), n=8)


@pytest.fixture(scope="module", autouse=True)
def _draft_quality():
    with draft_quality():
        yield


def test_missing_results_names_each_missing_file_and_draws_the_rest(results, tmp_path):
    import shutil

    from paper_figures import MissingResults, draw_all

    broken = tmp_path / "results"
    shutil.copytree(results, broken)
    (broken / "fig5" / "curves.csv").unlink()
    rid = "f3t"
    (broken / "fig3" / "fields" / f"{rid}.npz").unlink()
    with pytest.raises(MissingResults) as info:
        draw_all(broken, tmp_path / "out", only=("fig3", "fig5", "heatmap"))
    exc = info.value
    assert set(exc.missing) == {"fig3", "fig5"}
    assert any(str(broken / "fig3" / "fields" / f"{rid}.npz") in m for m in exc.missing["fig3"])
    assert any("fig5" in m and "curves.csv" in m for m in exc.missing["fig5"])
    assert str(broken / "fig3" / "fields" / f"{rid}.npz") in str(exc)
    # the figures that have their results were drawn all the same
    assert set(exc.written) == {"heatmap"}
    assert (tmp_path / "out" / "heatmap.png").is_file()
    assert not (tmp_path / "out" / "fig5.png").exists()


def test_missing_run_is_named_with_its_parameter(results, tmp_path):
    import shutil

    from paper_figures import MissingResults, fig5

    broken = tmp_path / "results"
    shutil.copytree(results, broken)
    runs = pd.read_csv(broken / "fig5" / "runs.csv")
    runs = runs[runs["run_id"] != "f5g04"]
    runs.to_csv(broken / "fig5" / "runs.csv", index=False)
    with pytest.raises(MissingResults) as info:
        fig5.draw(broken, tmp_path)
    (msg,) = info.value.missing["fig5"]
    assert "runs.csv" in msg
    assert "damping = 4" in msg
    assert "kgf s/cm" in msg


def test_empty_results_dir_lists_every_figure(tmp_path):
    from paper_figures import CORE_MODULES, MODULES, MissingResults, draw_all

    assert MODULES == (*CORE_MODULES, "pareto", "invalidation")  # every module, none optional
    with pytest.raises(MissingResults) as info:
        draw_all(tmp_path, tmp_path / "out")
    assert set(info.value.missing) == set(MODULES)
    assert all("no such file" in m for fig in CORE_MODULES for m in info.value.missing[fig])
    assert str(tmp_path / "pareto" / "summary.csv") in info.value.missing["pareto"][0]
    assert "invalidation_summary.csv" in info.value.missing["invalidation"][0]


def test_fig5_selects_paper_dampings_in_scene_units(results):
    from paper_figures.fig5 import PAPER_DAMPINGS, split_quasi_static
    from paper_figures.io import ResultSet, scene_value

    runs = ResultSet(results / "fig5").runs
    ramp, qs = split_quasi_static(runs)
    assert list(qs["run_id"]) == ["f5qs"]
    g = sorted(scene_value(r, "damping", "damping") for _, r in ramp.iterrows())
    np.testing.assert_allclose(g, PAPER_DAMPINGS, rtol=1e-12)


def test_geodesic_distance_on_a_flat_grid_is_the_edge_path_length():
    from paper_figures.profiles import geodesic_distance

    pts, faces = plane_net(n=5, size=4.0)  # spacing 1
    d = geodesic_distance(pts, faces, 0)
    assert d[0] == 0.0
    np.testing.assert_allclose(d[4], 4.0, rtol=1e-12)  # along the bottom row
    # the diagonal of one cell is an edge only in half the cells (checkerboard)
    assert np.sqrt(2) - 1e-12 <= d[6] <= 2.0 + 1e-12


def test_select_runs_by_suffix_and_tolerance():
    from paper_figures.io import find_column, select_runs

    runs = pd.DataFrame({"run_id": ["a", "b", "c"], "model.damping": [1.0, 2.0 + 1e-13, 4.0],
                         "load.direction": ["compressive", "tensile", "tensile"],
                         "status": ["ok", "ok", "unstable"]})
    assert find_column(runs, "damping") == "model.damping"
    assert list(select_runs(runs, damping=2.0)["run_id"]) == ["b"]
    assert list(select_runs(runs, load__direction="tensile")["run_id"]) == ["b"]
    assert list(select_runs(runs, status=None, direction="tensile")["run_id"]) == ["b", "c"]
    assert select_runs(runs, no_such_key=1).empty
    with pytest.raises(KeyError, match="no column"):
        find_column(runs, "conductivity")


def test_cli_entry_point_writes_files(results, tmp_path, capsys):
    from paper_figures import main

    assert main(["--results", str(results), "--out", str(tmp_path)], only=["heatmap"]) == 0
    assert (tmp_path / "heatmap.pdf").is_file()
    assert "heatmap.png" in capsys.readouterr().out
    assert main(["--results", str(tmp_path / "none"), "--out", str(tmp_path)],
                only=["fig5"]) == 2
    assert "missing results" in capsys.readouterr().err


def test_module_runs_as_a_script(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "paper_figures.fig5", "--results",
                           str(tmp_path / "none"), "--out", str(tmp_path)],
                          capture_output=True, text=True, cwd=REPO, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert "missing results" in proc.stderr
    assert "fig5" in proc.stderr


SOLVERS = ("heatsim", "reference_fem", "experiments")


def test_paper_figures_imports_no_solver_module():
    """Importing every figure module loads no module of a solver package (the static rule is
    tests/test_architecture.py's rule d; this checks what is actually loaded)."""
    code = ("import sys, importlib, paper_figures\n"
            "for m in paper_figures.MODULES:\n"
            "    importlib.import_module('paper_figures.' + m)\n"
            "bad = sorted(m for m in sys.modules if m.split('.')[0] in "
            + repr(SOLVERS) + ")\n"
            "print(len(paper_figures.MODULES), ','.join(bad))\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=REPO, timeout=120)
    assert proc.returncode == 0, proc.stderr
    n, _, bad = proc.stdout.strip().partition(" ")
    assert n == "8"
    assert bad == "", f"paper_figures imported {bad}"


def test_a_figure_module_that_cannot_import_is_an_error_naming_it(tmp_path):
    """matplotlib missing is not "figures are missing": draw_all raises the ImportError, and
    its message names the figure module (the results here are missing too, on purpose)."""
    code = ("import sys\n"
            "sys.modules['matplotlib'] = None  # as if matplotlib were not installed\n"
            "from paper_figures import draw_all, MissingResults\n"
            "try:\n"
            f"    draw_all({str(tmp_path)!r}, {str(tmp_path / 'out')!r}, strict=False)\n"
            "except MissingResults as exc:\n"
            "    print('MissingResults', exc)\n"
            "    raise SystemExit(3)\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=REPO, timeout=120)
    assert proc.returncode == 1, (proc.returncode, proc.stdout, proc.stderr)
    last = proc.stderr.strip().splitlines()[-1]
    assert last.startswith("ModuleNotFoundError: figure module paper_figures.fig3 cannot be "
                           "imported: "), last
    assert "matplotlib" in last


def test_an_unknown_figure_module_is_an_error_naming_it(results, tmp_path):
    from paper_figures import draw_all

    with pytest.raises(ModuleNotFoundError, match=r"figure module paper_figures\.fig9 cannot "
                       r"be imported: No module named 'paper_figures\.fig9'"):
        draw_all(results, tmp_path, strict=False, only=("heatmap", "fig9"))


def test_cap_holes_closes_pole_rings_of_a_grid_net_consistently():
    from paper_figures.style import cap_holes

    pts, faces = superquadric_net(12, 10)
    n_ring = 12 * 10
    grid_faces = faces[~np.isin(faces, [n_ring, n_ring + 1]).any(axis=1)]  # no pole nodes
    capped = cap_holes(grid_faces)
    assert len(capped) == len(grid_faces) + 2 * (12 - 2)
    he = np.concatenate([capped[:, [0, 1]], capped[:, [1, 2]], capped[:, [2, 0]]])
    directed = set(map(tuple, he.tolist()))
    assert len(directed) == len(he)  # no half-edge twice: consistent orientation
    assert all((b, a) in directed for a, b in directed)  # closed
    assert capped.max() < n_ring  # no node added
    plane_pts, plane_faces = plane_net(5)
    assert len(cap_holes(plane_faces)) == len(plane_faces) + 16 - 2  # border loop of 16 nodes
