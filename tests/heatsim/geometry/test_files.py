"""Surfaces from files (heatsim.geometry.files, repair, remesh; docs/MODEL.md §6, §7): every
format through meshio, the scale, each defect named with the file, the explicit repairs, and
the optional remeshing."""

from __future__ import annotations

import builtins

import meshio
import numpy as np
import pytest
from numpy.testing import assert_allclose

from heatsim.errors import MeshError, ParameterError
from heatsim.geometry import shapes
from heatsim.geometry.files import read_surface, write_stl
from heatsim.geometry.repair import orient_faces, star_violations


def _cushion():
    return shapes.superquadric_trimesh(n_u=10, n_v=8)


def _write(path, P, F, cells="triangle"):
    meshio.write(path, meshio.Mesh(np.asarray(P), [(cells, np.asarray(F))]))
    return path


@pytest.mark.parametrize("suffix", [".stl", ".obj", ".ply", ".vtk", ".vtu"])
def test_every_format_reads_back_the_surface(tmp_path, suffix):
    m = _cushion()
    p = _write(tmp_path / f"body{suffix}", m.points, m.faces)
    r = read_surface(p)
    assert (r.n_nodes, r.n_faces) == (m.n_nodes, m.n_faces)
    tol = 1e-7 * 0.05 if suffix == ".stl" else 1e-12  # binary STL is float32
    assert abs(r.signed_volume() - m.signed_volume()) < 1e-5 * m.signed_volume()
    # the same points, in the file's order
    d = np.linalg.norm(r.points[:, None, :] - m.points[None, :, :], axis=2).min(axis=1)
    assert d.max() < tol + 1e-12


def test_scale_converts_the_file_units_to_metres(tmp_path):
    m = _cushion()
    p = _write(tmp_path / "mm.obj", m.points * 1000.0, m.faces)  # a file in millimetres
    r = read_surface(p, scale=1e-3)
    assert_allclose(r.points, m.points, rtol=1e-12, atol=1e-15)
    with pytest.raises(ParameterError, match="scale must be a finite number > 0"):
        read_surface(p, scale=0.0)


def test_other_cells_are_named(tmp_path):
    P = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    p = tmp_path / "quads.vtu"
    meshio.write(p, meshio.Mesh(P, [("quad", np.array([[0, 1, 2, 3]])),
                                    ("triangle", np.array([[0, 1, 2]]))]))
    with pytest.raises(MeshError, match=r"quads\.vtu: has 1 quad cell\(s\); only triangles"):
        read_surface(p)


def test_open_surface_is_refused_naming_the_border(tmp_path):
    m = _cushion()
    north = m.n_nodes - 1
    keep = ~(m.faces == north).any(axis=1)  # remove the north pole's fan: a hole
    P, F = m.points[:-1], m.faces[keep]
    p = _write(tmp_path / "open.ply", P, F)
    with pytest.raises(MeshError, match=r"open\.ply: the surface is open: 10 border edge\(s\), "
                                        r"the first \(\d+, \d+\)"):
        read_surface(p)
    assert not read_surface(p, closed=False).is_closed  # an open net is fine when asked


def test_non_manifold_edge_is_named(tmp_path):
    m = _cushion()
    i, j = m.edges[0]
    P = np.vstack([m.points, [[0.0, 0.0, 0.2]]])
    F = np.vstack([m.faces, [[i, j, len(m.points)]]])  # a third face on edge (i, j)
    p = _write(tmp_path / "fin.obj", P, F)
    with pytest.raises(MeshError, match=rf"fin\.obj: edge \d+ \({i}, {j}\) is non-manifold: "
                                        r"shared by 3 faces"):
        read_surface(p)


def test_inconsistent_orientation_is_named_and_repaired(tmp_path):
    m = _cushion()
    F = m.faces.copy()
    F[5] = F[5, ::-1]
    p = _write(tmp_path / "flip.obj", m.points, F)
    with pytest.raises(MeshError, match=r"flip\.obj: inconsistent orientation across edge .* "
                                        r"\(repair 'orient' would fix it\)"):
        read_surface(p)
    r = read_surface(p, repair=["orient"])
    assert np.array_equal(r.faces, m.faces)


def test_inward_body_is_refused_and_orient_turns_it_outward(tmp_path):
    m = _cushion()
    p = _write(tmp_path / "inward.obj", m.points, m.faces[:, ::-1])
    with pytest.raises(MeshError, match=r"inward\.obj: the faces are oriented inward \(signed "
                                        r"volume -\S+ m\^3 < 0\); reverse them"):
        read_surface(p)
    r = read_surface(p, repair=("orient",))
    assert r.signed_volume() == pytest.approx(m.signed_volume(), rel=1e-12)


def test_orient_refuses_a_moebius_strip():
    n = 12
    t = 2 * np.pi * np.arange(n) / n
    P = np.concatenate([np.stack([np.cos(t) * (1 + s * np.cos(t / 2)),
                                  np.sin(t) * (1 + s * np.cos(t / 2)), s * np.sin(t / 2)], 1)
                        for s in (-0.3, 0.3)])
    i = np.arange(n)
    a = i
    up_a, up_b = n + i, np.where(i + 1 < n, n + i + 1, 0)  # the twist: the seam swaps sides
    lo_b = np.where(i + 1 < n, (i + 1) % n, n)
    F = np.concatenate([np.stack([a, lo_b, up_a], 1), np.stack([up_a, lo_b, up_b], 1)])
    with pytest.raises(MeshError, match="not orientable"):
        orient_faces(P, F)


def test_duplicate_vertices_are_named_and_merged(tmp_path):
    m = _cushion()
    # every face its own three corners, shifted by 1e-12 m: a soup of near duplicates
    P = m.points[m.faces.ravel()] + 1e-12 * (np.arange(3 * m.n_faces)[:, None] % 3)
    F = np.arange(3 * m.n_faces).reshape(-1, 3)
    p = _write(tmp_path / "soup.obj", P, F)
    with pytest.raises(MeshError, match=r"soup\.obj: nodes \d+ and \d+ are coincident .*"
                                        r"\(repair 'merge_duplicates' would fix it\)"):
        read_surface(p)
    r = read_surface(p, repair=["merge_duplicates"])
    assert (r.n_nodes, r.n_faces) == (m.n_nodes, m.n_faces)
    assert r.signed_volume() == pytest.approx(m.signed_volume(), rel=1e-6)  # OBJ text digits
    with pytest.raises(MeshError, match="coincident"):  # a tolerance below the gap: unmerged
        read_surface(p, repair=["merge_duplicates"], merge_tol=1e-16)


def test_degenerate_face_is_named(tmp_path):
    P = np.array([[0, 0, 0], [1, 0, 0], [0.5, 0, 0], [0, 1, 0]], float)
    p = _write(tmp_path / "flat.obj", P, np.array([[0, 1, 2], [1, 0, 3]]))
    with pytest.raises(MeshError, match=r"flat\.obj: face 0 \[0, 1, 2\] is degenerate"):
        read_surface(p, closed=False)


def test_missing_and_unknown_files_are_named(tmp_path):
    with pytest.raises(MeshError, match=r"nope\.stl: surface file not found"):
        read_surface(tmp_path / "nope.stl")
    with pytest.raises(MeshError, match=r"body\.off: unknown surface format '\.off'"):
        read_surface(tmp_path / "body.off")
    (tmp_path / "junk.stl").write_text("not an stl\n")
    with pytest.raises(MeshError, match=r"junk\.stl: cannot read as STL"):
        read_surface(tmp_path / "junk.stl")


def test_write_stl_is_deterministic_and_reads_back(tmp_path):
    m = _cushion()
    a = write_stl(tmp_path / "a.stl", m.points, m.faces)
    b = write_stl(tmp_path / "b.stl", m.points, m.faces)
    assert a == b
    assert len(a) == 84 + 50 * m.n_faces
    r = read_surface(tmp_path / "a.stl")
    assert r.n_faces == m.n_faces
    assert r.signed_volume() > 0


def test_star_violations_tell_star_shaped_bodies():
    c, bad = star_violations(shapes.superquadric_trimesh())
    assert bad.size == 0
    assert np.abs(c).max() < 1e-12
    _, bad = star_violations(shapes.superquadric_trimesh(), centre=(0.049, 0.0, 0.0))
    assert bad.size == 0  # convex: star-shaped about every inner point
    _, bad = star_violations(shapes.superquadric_trimesh(), centre=(0.06, 0.0, 0.0))
    assert bad.size > 0  # from outside, the near faces turn away


def test_remesh_reaches_the_target_edge_length(tmp_path):
    pytest.importorskip("gpytoolbox")
    m = shapes.superquadric_trimesh()
    p = _write(tmp_path / "c.obj", m.points, m.faces)
    r = read_surface(p, remesh=0.006)
    L = r.edge_lengths()
    assert abs(np.median(L) / 0.006 - 1) < 0.15
    assert r.is_closed
    assert abs(r.signed_volume() / m.signed_volume() - 1) < 0.02
    assert np.degrees(r.angles()).min() > 20.0
    r2 = read_surface(p, remesh=0.006)
    assert np.array_equal(r.points, r2.points)  # deterministic


def test_remesh_without_gpytoolbox_is_a_clear_error(tmp_path, monkeypatch):
    m = _cushion()
    p = _write(tmp_path / "c.obj", m.points, m.faces)
    real = builtins.__import__

    def no_gpy(name, *a, **k):
        if name == "gpytoolbox":
            raise ImportError("no gpytoolbox")
        return real(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", no_gpy)
    with pytest.raises(ParameterError, match=r"remesh needs the optional package gpytoolbox "
                                             r"\(pip install 'heatsim\[remesh\]'"):
        read_surface(p, remesh=0.01)


def test_collapsed_face_is_named_and_removed_by_merge(tmp_path):
    """An STL facet with two equal corners: meshio merges them into one node, so the face
    repeats a node; merge_duplicates removes the collapsed face."""
    m = _cushion()
    F = np.vstack([m.faces, [[0, 0, 1]]])
    p = tmp_path / "collapsed.stl"
    write_stl(p, m.points, F[:-1])
    data = bytearray(p.read_bytes())
    extra = write_stl(tmp_path / "one.stl", m.points, F[-1:])[84:]
    data[80:84] = np.uint32(len(F)).tobytes()
    p.write_bytes(bytes(data) + extra)
    with pytest.raises(MeshError, match=r"collapsed\.stl: face \d+ repeats a node.*"
                                        r"\(repair 'merge_duplicates' would fix it\)"):
        read_surface(p)
    assert read_surface(p, repair=["merge_duplicates"]).n_faces == m.n_faces
