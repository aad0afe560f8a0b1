"""reference_fem carries no model along: importing it and every module it uses loads, of
heatsim, only the lazy top-level package, ``heatsim.errors`` and ``heatsim.geometry``.

The static rule (reference_fem's own import lines) is rule c of tests/test_architecture.py;
this checks what is actually loaded, transitively, including the function-level imports of
``heatsim.geometry`` (solid_from_file, the benchmark and convergence meshes).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def test_reference_fem_loads_only_geometry_and_errors_of_heatsim():
    code = (
        "import importlib, pkgutil, sys\n"
        "import reference_fem\n"
        "mods = [m.name for m in pkgutil.iter_modules(reference_fem.__path__, 'reference_fem.')]\n"
        "for m in mods:\n"
        "    importlib.import_module(m)\n"
        "import heatsim.geometry.mesh, heatsim.geometry.shapes  # used inside functions\n"
        "print(len(mods))\n"
        "print(' '.join(sorted(m for m in sys.modules if m.split('.')[0] == 'heatsim')))\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=REPO, timeout=120)
    assert proc.returncode == 0, proc.stderr
    n, loaded = proc.stdout.strip().splitlines()
    assert int(n) >= 10  # every module of reference_fem was imported
    loaded = loaded.split()
    assert {"heatsim.errors", "heatsim.geometry.mesh"} <= set(loaded)
    extra = [m for m in loaded if m not in ("heatsim", "heatsim.errors", "heatsim.geometry")
             and not m.startswith("heatsim.geometry.")]
    assert not extra, f"reference_fem loads {extra}"
