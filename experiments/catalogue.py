"""The shipped catalogue: where the repository keeps its scenes, sweeps and golden cases.

Scenes and sweeps are data (TOML) under ``experiments/scenes`` and ``experiments/sweeps``;
``heatsim reproduce`` runs every one of them. This module only names the folders.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["REPO_ROOT", "EXPERIMENTS_DIR", "SHIPPED_SCENES", "SHIPPED_SWEEPS", "GOLDEN_DIR",
           "FIGURES_DIR", "shipped_scenes", "shipped_sweeps"]

#: the folder holding this package (the repository root in a checkout)
EXPERIMENTS_DIR = Path(__file__).resolve().parent
REPO_ROOT = EXPERIMENTS_DIR.parent
SHIPPED_SCENES = EXPERIMENTS_DIR / "scenes"
SHIPPED_SWEEPS = EXPERIMENTS_DIR / "sweeps"
#: the committed regression references of ``heatsim check``
GOLDEN_DIR = REPO_ROOT / "results" / "golden"
#: default output folder of ``heatsim figures`` and ``heatsim reproduce``: relative to the
#: current directory, as the default results folder ``results`` is (never the installed
#: package's folder)
FIGURES_DIR = Path("paper_figures") / "out"


def shipped_scenes() -> list[Path]:
    """Every shipped scene file, sorted by name."""
    return sorted(SHIPPED_SCENES.glob("*.toml"))


def shipped_sweeps() -> list[Path]:
    """Every shipped sweep file, sorted by name."""
    return sorted(SHIPPED_SWEEPS.glob("*.toml"))
