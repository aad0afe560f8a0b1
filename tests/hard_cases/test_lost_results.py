"""Nothing lost to a second process, a corrupt file or a signal (issue 15, "Lost or corrupted
results"): separate folders for a scene and a sweep of one name, one writer per results
folder, records that verify their fields file, flags refused before any work, SIGTERM handled
as Ctrl-C, figures written whole or not at all.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from experiments.cli import main
from experiments.sweep.driver import run_sweep
from experiments.sweep.sweep import load_sweep
from tests.conftest import TINY_SCENE
from tests.hard_cases.helpers import fake_run, one_line_error, sweep_file, tables, tree

REPO = str(Path(__file__).resolve().parents[2])


def test_a_scene_and_a_sweep_of_the_same_name_keep_separate_results(tmp_path, monkeypatch,
                                                                     capsys):
    """The sweep "tiny" writes results/tiny/, the scene "tiny" results/scenes/tiny/: running
    the scene after the sweep leaves the sweep's runs.csv whole (it was rewritten to one row);
    the report and the figure readers see both; a scene pointed at the sweep's folder with
    --out is refused (its runs.csv would be rewritten)."""
    from experiments.report import write_report
    from paper_figures.io import locate, result_dirs

    monkeypatch.chdir(tmp_path)
    (tmp_path / "tiny.toml").write_text(TINY_SCENE)
    (tmp_path / "sw.toml").write_text('name = "tiny"\nscene = "tiny.toml"\n[grid]\n'
                                      '"model.damping" = [1.0, 2.0, 4.0]\n')
    assert main(["sweep", "sw.toml", "--no-progress"]) == 0
    assert main(["run", "tiny.toml", "--no-progress"]) == 0
    sweep_runs = pd.read_csv(tmp_path / "results" / "tiny" / "runs.csv")
    scene_runs = pd.read_csv(tmp_path / "results" / "scenes" / "tiny" / "runs.csv")
    assert len(sweep_runs) == 3
    assert len(scene_runs) == 1
    assert sweep_runs["model.damping"].tolist() == [1.0, 2.0, 4.0] or \
        sorted(sweep_runs["model.damping"]) == [1.0, 2.0, 4.0]
    report = write_report(tmp_path / "results").read_text()
    assert "## tiny" in report
    assert "## scenes/tiny" in report
    assert locate(tmp_path / "results", "tiny") == tmp_path / "results" / "tiny"
    assert set(result_dirs(tmp_path / "results")) == {tmp_path / "results" / "tiny",
                                                      tmp_path / "results" / "scenes" / "tiny"}
    capsys.readouterr()
    before = tree(tmp_path / "results")
    assert main(["run", "tiny.toml", "--out", "results/tiny", "--no-progress"]) == 2
    assert "holds the results of the sweep 'tiny'" in one_line_error(capsys)
    assert tree(tmp_path / "results") == before


def test_every_shipped_scene_and_sweep_is_found_where_reproduce_writes_it(tmp_path):
    """The one lookup: reproduce writes each shipped sweep and single scene of the catalogue
    to experiments.paths.results_dir_of (scenes under results/scenes/), and the figures
    (paper_figures.resultset.locate, result_dirs, its twin: paper_figures imports no
    experiments) and the report find each there, for scenes and sweeps added later too."""
    from experiments.paths import RESERVED_NAMES, SCENES_DIR, results_dir_of
    from experiments.report import write_report
    from experiments.reproduce import shipped_studies
    from paper_figures import resultset

    assert resultset.SCENES_DIR == SCENES_DIR
    assert resultset._NOT_SETS <= RESERVED_NAMES
    root = tmp_path / "results"
    studies = shipped_studies(quick=True)
    assert {s.kind for s in studies} == {"sweep", "scene"}
    dirs = {}
    for sw in studies:
        d = results_dir_of(root, sw.name, sw.kind)
        assert d == (root / SCENES_DIR / sw.name if sw.kind == "scene" else root / sw.name)
        d.mkdir(parents=True)
        (d / "runs.csv").write_text("run_id,status\n0123456789abcdef,ok\n")
        dirs[sw.name] = d
    for name, d in dirs.items():
        assert resultset.locate(root, name) == d, name
    assert sorted(resultset.result_dirs(root)) == sorted(dirs.values())
    report = write_report(root).read_text()
    for sw in studies:
        if sw.kind == "scene":
            assert f"## {SCENES_DIR}/{sw.name}\n" in report, sw.name


_HOLDER = """
import sys, time
sys.path.insert(0, {repo!r})
from experiments.sweep.store import ResultStore
with ResultStore({out!r}).locked():
    print("locked", flush=True)
    time.sleep(60)
"""


def test_a_second_writer_on_a_results_folder_exits_two_naming_the_holder(tmp_path, capsys):
    """While another process writes results/sw (it holds the folder's flock), a second sweep
    into it exits 2 naming the holder's PID and touches nothing: the holder's temporary file
    stays (the second process used to delete it, so the first one died on a missing
    .curves.csv.*.tmp), metadata.json is not rewritten."""
    sw = sweep_file(tmp_path)
    out = tmp_path / "out"
    out.mkdir()
    (out / ".curves.csv.live.tmp").write_text("being written by the holder")
    (out / "metadata.json").write_text('{"sweep": "sw"}')
    holder = subprocess.Popen([sys.executable, "-c", _HOLDER.format(repo=REPO, out=str(out))],
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        before = tree(out)
        assert main(["sweep", str(sw), "--out", str(out), "--no-progress"]) == 2
        line = one_line_error(capsys)
        assert f"process {holder.pid}" in line, line
        assert tree(out) == before
    finally:
        holder.kill()
        holder.wait()
    # the lock goes with its process: once the holder is gone the folder can be written
    runs = run_sweep(load_sweep(sw), out, run_fn=fake_run, progress=False)
    assert len(runs) == 3


def _corrupt(out: Path, rid: str, how: str) -> None:
    rec, fld = out / "runs" / f"{rid}.json", out / "fields" / f"{rid}.npz"
    if how == "truncated_record":
        rec.write_bytes(rec.read_bytes()[:40])
    elif how == "empty_record":
        rec.write_bytes(b"")
    elif how == "not_json_record":
        rec.write_bytes(b"\x89PNG garbage \xff\xfe")
    elif how == "json_list_record":
        rec.write_text("[1, 2, 3]")
    elif how == "record_of_another_run":
        data = json.loads(rec.read_text())
        data["row"]["run_id"] = "ffffffffffffffff"
        rec.write_text(json.dumps(data))
    elif how == "garbage_fields":
        fld.write_bytes(os.urandom(200))
    elif how == "other_fields":  # a valid npz, but not the one the record was written with
        np.savez_compressed(fld, points=np.zeros((3, 3)))
    elif how == "deleted_fields":
        fld.unlink()


@pytest.mark.parametrize("how", ["truncated_record", "empty_record", "not_json_record",
                                 "json_list_record", "record_of_another_run",
                                 "garbage_fields", "other_fields", "deleted_fields"])
def test_corrupt_record_or_fields_file_is_reported_moved_aside_and_recomputed(how, tmp_path,
                                                                              capsys):
    sw = sweep_file(tmp_path)
    out, fresh = tmp_path / "out", tmp_path / "fresh"
    run_sweep(load_sweep(sw), out, run_fn=fake_run, progress=False)
    rid = sorted(p.stem for p in (out / "runs").glob("*.json"))[1]
    _corrupt(out, rid, how)
    capsys.readouterr()
    runs = run_sweep(load_sweep(sw), out, run_fn=fake_run, progress=False)  # no traceback
    err = capsys.readouterr().err
    assert rid in err, err
    assert "computed again" in err, err
    moved = sorted((out / "corrupt").iterdir())
    assert moved
    assert all(rid in p.name for p in moved)
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["counts"]["corrupt"] == 1
    assert meta["counts"]["ok"] == 1
    assert meta["counts"]["skipped"] == 2
    assert len(runs) == 3
    run_sweep(load_sweep(sw), fresh, run_fn=fake_run, progress=False)
    for a, b in zip(tables(out), tables(fresh), strict=True):
        pd.testing.assert_frame_equal(a, b)
    rec = json.loads((out / "runs" / f"{rid}.json").read_text())
    import hashlib

    assert rec["fields_sha256"] == hashlib.sha256(
        (out / "fields" / f"{rid}.npz").read_bytes()).hexdigest()


@pytest.mark.parametrize("value", ["inf", "1e300", "nan", "0", "-5", "3e6"])
def test_time_limit_that_is_not_finite_or_too_large_exits_two_before_any_work(
        value, tmp_path, capsys):
    """--time-limit inf (or 1e300) stored every run as failed (OverflowError from the
    timer), and the failures stuck until --retry-failed; it is refused up front."""
    sw = sweep_file(tmp_path)
    before = tree(tmp_path)
    assert main(["sweep", str(sw), "--time-limit", value, "--out", str(tmp_path / "o"),
                 "--no-progress"]) == 2
    assert "--time-limit" in one_line_error(capsys)
    assert tree(tmp_path) == before


@pytest.mark.parametrize("address", ["tcp://127.0.0.1:9", "garbage address", "tcp://host",
                                     "tcp://host:99999"])
def test_unreachable_or_malformed_dask_address_exits_two_before_any_write(
        address, tmp_path, monkeypatch, capsys):
    """An unreachable or malformed --dask address gave a traceback after 30 s, with
    metadata, runs/ and fields/ written; now: exit 2 within the connect timeout, nothing
    written."""
    from experiments.sweep import executors

    monkeypatch.setattr(executors, "DASK_CONNECT_TIMEOUT", 2.0)
    sw = sweep_file(tmp_path)
    before = tree(tmp_path)
    t0 = time.perf_counter()
    assert main(["sweep", str(sw), "--dask", address, "--out", str(tmp_path / "o"),
                 "--no-progress"]) == 2
    assert time.perf_counter() - t0 < 20
    assert "--dask" in one_line_error(capsys)
    assert tree(tmp_path) == before


@pytest.mark.parametrize("closure", ["Z", "L", "W"])
def test_calibrate_with_a_closure_it_cannot_fit_exits_two_before_any_work(
        closure, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "tiny.toml").write_text(TINY_SCENE)
    before = tree(tmp_path)
    assert main(["calibrate", "tiny.toml", "--closure", closure, "--quick",
                 "--no-progress"]) == 2
    line = one_line_error(capsys)
    assert "--closure" in line, line
    assert repr(closure) in line, line
    assert tree(tmp_path) == before


_SWEEP_SCRIPT = """
import sys
sys.path.insert(0, {repo!r})
import experiments.sweep.driver as driver
from experiments.cli import main
from tests.hard_cases.helpers import fake_run
driver.run_scene = fake_run
sys.exit(main(["sweep", {sweep!r}, "--workers", "2", "--out", {out!r}, "--no-progress"]))
"""


def _alive(proc) -> bool:
    import psutil

    try:
        return proc.status() != psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return False


def _signal_and_check_exit(proc, sig, status: int, children) -> None:
    """Send `sig` to `proc`; it exits with `status` after one stderr line saying to rerun,
    and none of `children` (its workers, the resource tracker) outlives it by 15 s."""
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == status, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "rerun to resume" in lines[0], err
    deadline = time.time() + 15
    while time.time() < deadline and any(_alive(c) for c in children):
        time.sleep(0.1)
    assert not [c.pid for c in children if _alive(c)]


@pytest.mark.slow
@pytest.mark.parametrize(("sig", "status"), [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_signal_on_a_pool_sweep_stops_the_workers_consolidates_and_exits(sig, status,
                                                                         tmp_path):
    """SIGTERM (or SIGINT) to the parent of `sweep --workers 2`: the parent exited 143
    silently while both workers and the resource tracker lived on; now it ends the workers,
    consolidates runs.csv from every stored record, writes metadata, prints one line and
    exits 128 + the signal; no child process survives."""
    import psutil

    sw = sweep_file(tmp_path, '"model.damping" = {start = 1.0, stop = 12.0, num = 12}')
    out = tmp_path / "out"
    # 12 runs of 3 s on 2 workers take >= 18 s, the signal comes after the first two: it
    # lands mid-sweep even at load 5 (with 1 s runs the sweep once ended before it, exit 0)
    env = dict(os.environ, FAKE_RUN_DELAY="3.0")
    proc = subprocess.Popen([sys.executable, "-c", _SWEEP_SCRIPT.format(
        repo=REPO, sweep=str(sw), out=str(out))], env=env, stderr=subprocess.PIPE, text=True)
    parent = psutil.Process(proc.pid)
    children = set()
    deadline = time.time() + 90
    while time.time() < deadline:
        children |= set(parent.children(recursive=True))
        if (out / "runs").is_dir() and len(list((out / "runs").glob("*.json"))) >= 2:
            break
        time.sleep(0.05)
    children |= set(parent.children(recursive=True))
    assert len(children) >= 2  # the two workers (and the resource tracker)
    _signal_and_check_exit(proc, sig, status, children)
    records = {p.stem for p in (out / "runs").glob("*.json")}
    runs = pd.read_csv(out / "runs.csv", dtype={"run_id": str})
    assert set(runs["run_id"]) == records
    assert 2 <= len(records) < 12
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["interrupted"]
    assert "finished" in meta
    runs = run_sweep(load_sweep(sw), out, run_fn=fake_run, progress=False)  # resumes
    assert len(runs) == 12


_REPRODUCE_SCRIPT = """
import sys
sys.path.insert(0, {repo!r})
import experiments.reproduce as reproduce
import experiments.sweep.driver as driver
from experiments.cli import main
from experiments.sweep.sweep import load_sweep
from tests.hard_cases.helpers import fake_run
driver.run_scene = fake_run
reproduce.shipped_studies = lambda quick=False: [load_sweep(p) for p in {sweeps!r}]
sys.exit(main(["reproduce", "--workers", "2", "--out", {out!r}, "--no-progress"]))
"""


@pytest.mark.slow
@pytest.mark.parametrize(("sig", "status"), [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_signal_on_reproduce_stops_the_shared_pool_and_consolidates_every_sweep(sig, status,
                                                                                tmp_path):
    """reproduce runs its sweeps at once, each in a thread, on one pool of 2 (the signal can
    only be handled in the main thread): SIGTERM or SIGINT ends both workers, every sweep
    that had started consolidates runs.csv from its stored records and writes metadata
    marked interrupted, no report is written, one line is printed, the exit is 128 + the
    signal; a rerun of each sweep resumes."""
    import psutil

    sweeps = [sweep_file(tmp_path / n, '"model.damping" = {start = 1.0, stop = 8.0, num = 8}',
                         name=n) for n in ("sa", "sb")]
    out = tmp_path / "out"
    env = dict(os.environ, FAKE_RUN_DELAY="2.0")  # 16 runs of 2 s on 2 workers: >= 16 s
    proc = subprocess.Popen([sys.executable, "-c", _REPRODUCE_SCRIPT.format(
        repo=REPO, sweeps=[str(p) for p in sweeps], out=str(out))], env=env,
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    parent = psutil.Process(proc.pid)
    children = set()

    def stored():
        return [p for n in ("sa", "sb") for p in (out / n / "runs").glob("*.json")]

    deadline = time.time() + 90
    while time.time() < deadline and len(stored()) < 3:
        children |= set(parent.children(recursive=True))
        time.sleep(0.05)
    children |= set(parent.children(recursive=True))
    assert len(children) >= 2  # the two workers (and the resource tracker)
    _signal_and_check_exit(proc, sig, status, children)
    assert 3 <= len(stored()) < 16
    assert not (out / "REPORT.md").exists()
    for n, sw in zip(("sa", "sb"), sweeps, strict=True):
        if not (out / n).exists():
            continue
        records = {p.stem for p in (out / n / "runs").glob("*.json")}
        if records:  # (runs.csv of no run is an empty file)
            runs = pd.read_csv(out / n / "runs.csv", dtype={"run_id": str})
            assert set(runs["run_id"]) == records, n
        else:
            assert (out / n / "runs.csv").read_text().strip() == "", n
        meta = json.loads((out / n / "metadata.json").read_text())
        assert meta.get("interrupted") == (len(records) < 8), (n, len(records))
        assert "finished" in meta, n
        assert meta["executor"] == "shared pool"
        assert len(run_sweep(load_sweep(sw), out / n, run_fn=fake_run, progress=False)) == 8


def _synthetic(tmp_path):
    from tests.paper_figures.synthetic import make_synthetic_results

    return make_synthetic_results(tmp_path / "results", n=8)


@pytest.mark.parametrize("stage", ["pdf", "sidecar", "second_move"])
def test_figure_is_written_whole_or_not_at_all(stage, tmp_path, monkeypatch):
    """SIGTERM during `figures` left a PNG without its PDF and JSON. A figure's files go to
    temporary files and are moved in with the sidecar last; an interruption at any stage
    leaves each figure whole (all three files) or absent, and no temporary file."""
    from paper_figures import draw_all, figure_index, style

    results, out = _synthetic(tmp_path), tmp_path / "figs"
    real_savefig, real_replace = style.plt.Figure.savefig, os.replace
    calls = {"replace": 0}

    def savefig(self, fname, *a, **kw):
        if stage == "pdf" and str(fname).endswith((".pdf", ".pdf.tmp")) or (
                stage == "pdf" and kw.get("format") == "pdf"):
            raise KeyboardInterrupt
        return real_savefig(self, fname, *a, **kw)

    def replace(src, dst):
        calls["replace"] += 1
        if stage == "second_move" and calls["replace"] == 2:
            raise KeyboardInterrupt
        return real_replace(src, dst)

    real_dumps = style.json.dumps

    def write_sidecar(obj, *a, **kw):  # the sidecar record holds "figure"
        if isinstance(obj, dict) and "figure" in obj:
            raise KeyboardInterrupt
        return real_dumps(obj, *a, **kw)

    monkeypatch.setattr(style.plt.Figure, "savefig", savefig)
    monkeypatch.setattr(os, "replace", replace)
    if stage == "sidecar":
        monkeypatch.setattr(style.json, "dumps", write_sidecar)
    with pytest.raises(KeyboardInterrupt):
        draw_all(results, out, strict=False, only=["heatmap"])
    names = sorted(p.name for p in out.iterdir())
    assert not [n for n in names if n.endswith(".tmp")], names
    for stem in {n.rsplit(".", 1)[0] for n in names}:  # all three files, or none
        parts = {f"{stem}.png", f"{stem}.pdf", f"{stem}.json"} & set(names)
        assert len(parts) in (0, 3), names
    assert figure_index(out) == []  # nothing counts as drawn
    monkeypatch.undo()
    draw_all(results, out, strict=False, only=["heatmap"])
    assert [i[0] for i in figure_index(out)] == ["heatmap"]


def test_one_bad_fields_file_does_not_stop_the_other_figures(tmp_path):
    """A garbage fields npz stopped every remaining figure with a traceback; now the figures
    that need it report it (naming the file) and the others are drawn."""
    from paper_figures import draw_all

    results = _synthetic(tmp_path)
    bad = sorted((results / "fig3" / "fields").glob("*.npz"))[0]
    bad.write_bytes(b"PK\x03\x04 not really a zip")
    drawn = draw_all(results, tmp_path / "figs", strict=False, only=["fig3", "fig5", "heatmap"])
    assert "fig3" not in drawn
    assert {"fig5", "heatmap"} <= set(drawn)
    text = str(drawn.missing)
    assert str(bad) in text
    assert "unreadable" in text
