"""Shared constants and fixtures of the whole test suite (import the constants as
``from tests.conftest import PARAMS``; pytest provides the fixtures by name)."""

from __future__ import annotations

from pathlib import Path

import pytest

from heatsim.geometry.shapes import centre_node, plane_trimesh
from heatsim.model.parameters import ModelParameters
from reference_fem.materials import Material

#: A small, quickly settling parameter set (SI): m / gamma = 2 ms.
PARAMS = ModelParameters(mass=1e-3, damping=0.5, conductivity=0.4)

#: The FEM test material (SI): E = 5 kPa, nu = 0.45 (soft tissue, the validation scenes' nu).
MAT = Material(E=5.0e3, nu=0.45)

#: A tiny plate scene (7 x 7 triangle net, closure A, step load, no FEM): a real run in < 1 s.
TINY_SCENE = """\
name = "tiny"
[geometry]
shape = "plane"
mesh = "triangle"
size = [0.1, 0.1]
n_u = 7
n_v = 7
[supports]
kind = "border"
[contact]
kind = "centre"
[load]
control = "force"
protocol = "step"
peak = 0.02
hold = 0.05
[model]
closure = "A"
heat = "steady"
geometry = "rest"
mass = 0.001
damping = 1.0
snapshots = 0
"""


@pytest.fixture(scope="module")
def plate():
    """(mesh, supports, contact) of a 7 x 7 plane triangle net, border supported."""
    mesh = plane_trimesh(n_x=7, n_y=7, size=(0.1, 0.1))
    return mesh, mesh.boundary_nodes, centre_node(mesh)


@pytest.fixture
def tiny_scene(tmp_path) -> Path:
    """A valid tiny scene file in tmp_path."""
    p = tmp_path / "tiny.toml"
    p.write_text(TINY_SCENE)
    return p


#: a fast golden case (grid net, no FEM) for the tests of `heatsim check` itself
GOLDEN_CASE = "A_fig5_ramp_grid"


def golden_copy(tmp_path: Path, case_name: str = GOLDEN_CASE) -> Path:
    """A copy of results/golden holding one case (its scene path made absolute)."""
    import shutil

    from experiments.studies.golden import GOLDEN_DIR, load_cases

    d = tmp_path / "golden"
    d.mkdir()
    case = next(c for c in load_cases(GOLDEN_DIR) if c.name == case_name)
    (d / "cases.toml").write_text(f'[[case]]\nname = "{case_name}"\nscene = "{case.scene}"\n')
    shutil.copy(GOLDEN_DIR / f"{case_name}.csv", d / f"{case_name}.csv")
    return d
