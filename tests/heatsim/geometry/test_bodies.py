"""The shipped example bodies (heatsim.geometry.bodies; docs/MODEL.md §7): the files under
experiments/meshes are exactly what the generator writes, the bodies are closed, outward,
Delaunay, of the stated genus, and not star-shaped about any point."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import linprog

from heatsim.geometry.bodies import (
    EXAMPLE_BODIES,
    kidney_surface,
    torus_surface,
    write_example_bodies,
)
from heatsim.geometry.files import read_surface

MESHES = Path(__file__).resolve().parents[3] / "experiments" / "meshes"


def test_shipped_files_are_what_the_generator_writes(tmp_path):
    written = write_example_bodies(tmp_path)
    assert sorted(written) == sorted(EXAMPLE_BODIES)
    for name, data in written.items():
        assert (MESHES / name).read_bytes() == data, f"{name} drifted: rerun " \
            "python -m heatsim.geometry.bodies experiments/meshes"


def _kernel_margin(mesh) -> float:
    """max over points c of min over faces of the distance from c to the face's plane on its
    inner side: > 0 iff the body is star-shaped about some point (an LP)."""
    P, F = mesh.points, mesh.faces
    n = np.cross(P[F[:, 1]] - P[F[:, 0]], P[F[:, 2]] - P[F[:, 0]])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    b = np.einsum("ij,ij->i", n, P[F[:, 0]])
    res = linprog(c=[0, 0, 0, -1], A_ub=np.c_[n, np.ones(len(n))], b_ub=b,
                  bounds=[(None, None)] * 3 + [(None, 1.0)])
    assert res.status == 0
    return float(res.x[3])


@pytest.mark.parametrize(("build", "chi", "nodes"), [(kidney_surface, 2, 426),
                                                     (torus_surface, 0, 576)])
def test_bodies_are_closed_delaunay_and_not_star_shaped(build, chi, nodes):
    m = build()
    assert m.n_nodes == nodes
    assert m.is_closed
    assert m.signed_volume() > 0
    assert m.n_nodes - m.n_edges + m.n_faces == chi  # genus 0 (kidney), 1 (torus)
    assert m.edge_weights().min() >= -1e-12  # Delaunay: no negative cotangent weight
    assert np.degrees(m.angles()).min() > 30.0
    assert _kernel_margin(m) < -1e-3  # no point sees the whole surface (by > 1 mm)


def test_the_kidney_would_be_star_shaped_unbent():
    """The LP of the test above is not always negative: the straight spheroid passes."""
    assert _kernel_margin(kidney_surface(bend_radius=10.0)) > 0.01


def test_shipped_files_read_back_as_the_bodies():
    for name, build in EXAMPLE_BODIES.items():
        m, r = build(), read_surface(MESHES / name)
        assert (r.n_nodes, r.n_faces) == (m.n_nodes, m.n_faces)
        assert r.signed_volume() == pytest.approx(m.signed_volume(), rel=1e-6)
