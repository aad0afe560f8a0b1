"""Provenance of a results directory: the one metadata writer (``metadata.json``).

:func:`collect_metadata` records the git commit and dirty flag of the code, the versions of the
packages the results depend on, the Python and platform, the command line, the CPU count and
load average, and the date; for a sweep also its name, its kind (sweep, scene or
calibration), files, hash, axes and run ids. Every
results directory of the toolkit (sweeps, studies, benchmarks) gets its metadata from here.
"""

from __future__ import annotations

import datetime as _dt
import os
import platform
import subprocess
import sys
from importlib import metadata as _md
from pathlib import Path

from experiments.catalogue import REPO_ROOT

__all__ = ["PACKAGES", "git_state", "package_versions", "utc_now", "collect_metadata"]

#: distributions whose versions are recorded
PACKAGES = ("numpy", "scipy", "pandas", "scikit-fem", "meshio", "tqdm", "dask",
            "distributed", "numba", "pyamg", "heatsim")


def git_state(repo: str | os.PathLike | None = None) -> dict:
    """{"commit": sha or None, "dirty": bool or None} of the repository holding this code."""
    repo = Path(repo or REPO_ROOT)
    try:
        sha = subprocess.run(["git", "rev-parse", "HEAD"], cwd=repo, capture_output=True,
                             text=True, timeout=10, check=True).stdout.strip()
        st = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                            cwd=repo, capture_output=True, text=True, timeout=10,
                            check=True).stdout
        return {"commit": sha, "dirty": bool(st.strip())}
    except (OSError, subprocess.SubprocessError):
        return {"commit": None, "dirty": None}


def package_versions(packages=PACKAGES) -> dict:
    """{distribution: version or None}."""
    versions = {}
    for p in packages:
        try:
            versions[p] = _md.version(p)
        except _md.PackageNotFoundError:
            versions[p] = None
    return versions


def utc_now() -> str:
    """The current UTC time, ISO 8601 to the second."""
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")


def collect_metadata(sweep=None, command: list[str] | None = None,
                     extra: dict | None = None) -> dict:
    """Provenance of a results directory (metadata.json); ``sweep`` a
    :class:`experiments.sweep.sweep.Sweep` or None, ``command`` default ``sys.argv``."""
    meta = {
        "git": git_state(),
        "versions": package_versions(),
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "command": list(sys.argv if command is None else command),
        "cpu_count": os.cpu_count(),
        "load_average": list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
        "date": utc_now(),
    }
    if sweep is not None:
        meta.update({"sweep": sweep.name, "kind": sweep.kind, "sweep_file": sweep.source,
                     "base_scene": sweep.base,
                     "sweep_hash": sweep.hash, "quick": sweep.quick,
                     "axes": sweep.axes, "run_ids": sweep.run_ids})
    meta.update(extra or {})
    return meta
