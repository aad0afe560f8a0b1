"""Shared helpers of the results-safety hard cases (issue 15): a snapshot of a folder tree, the
one-line error check, fake run functions and small sweep files.

The fake runs are module-level functions so that spawned pool workers can unpickle them.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np
import pandas as pd

from experiments.run.result import RunResult

BASE = 'name = "base"\n[model]\ndamping = 5.0\nconductivity = 0.4\n'


def tree(root: Path) -> dict:
    """{relative path: (size, mtime_ns)} of every file and folder under ``root`` (symbolic
    links as links): compared before and after a command, it shows that nothing was written."""
    root = Path(root)
    out = {}
    for dirpath, dirnames, filenames in os.walk(root):
        for n in dirnames + filenames:
            p = Path(dirpath) / n
            st = p.lstat()
            out[str(p.relative_to(root))] = (st.st_size if not p.is_dir() else 0,
                                             st.st_mtime_ns if not p.is_dir() else 0)
    return out


def one_line_error(capsys) -> str:
    """The single stderr line of a command that exited 2 (no traceback, no second line)."""
    err = capsys.readouterr().err
    lines = [ln for ln in err.strip().splitlines() if not ln.startswith("heatsim: warning:")]
    assert len(lines) == 1, err
    assert lines[0].startswith("heatsim: error: "), err
    assert "Traceback" not in err
    return lines[0]


def fake_run(scene) -> RunResult:
    """Deterministic, instant stand-in for a run (fields and curves depend on the damping);
    sleeps FAKE_RUN_DELAY seconds."""
    g = scene["model.damping"]
    time.sleep(float(os.environ.get("FAKE_RUN_DELAY", "0")))
    t = np.linspace(0.0, 1.0, 5)
    curves = pd.DataFrame({"model": "hca", "time": t, "force": g * t, "displacement": t / g})
    return RunResult({"metric.x": g / 3.0}, curves, {"points": np.full((3, 3), g)})


def sweep_file(folder: Path, grid: str = '"model.damping" = [1.0, 2.0, 3.0]',
               name: str = "sw") -> Path:
    """A sweep over the BASE scene in ``folder`` (base.toml, sw.toml)."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "base.toml").write_text(BASE)
    p = folder / "sw.toml"
    p.write_text(f'name = "{name}"\nscene = "base.toml"\n[grid]\n{grid}\n')
    return p


def tables(out: Path) -> tuple[pd.DataFrame, pd.DataFrame]:
    """runs.csv without timings, and curves.csv (for comparing two sweeps' results)."""
    runs = pd.read_csv(out / "runs.csv")
    runs = runs.drop(columns=[c for c in runs.columns if c.startswith("time.")])
    return runs, pd.read_csv(out / "curves.csv")
