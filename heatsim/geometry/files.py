"""Surface nets from files: STL, OBJ, PLY, VTK and VTU through meshio (docs/MODEL.md §6, §7).

:func:`read_surface` reads the triangles of a file, scales them to metres, applies the repairs
asked for by name (``heatsim.geometry.repair``), optionally remeshes to a target edge length
(``heatsim.geometry.remesh``), and returns a validated :class:`SurfaceMesh`. Every error is a
MeshError whose message starts with the file's path and names the item:

- a file that does not exist, an unknown suffix, a file meshio cannot parse;
- cells other than triangles (quads, lines, tetrahedra, ...): named with their count;
- duplicate (coincident) nodes, degenerate or sliver faces, non-manifold edges, inconsistent
  orientation (``SurfaceMesh`` validation, with the repair that would fix it);
- with ``closed=True`` (a body): border edges (how many, the first one) and an inward
  orientation (signed volume < 0).

Points that no triangle uses are dropped (they are not part of the surface). Node order: the
file's order (meshio merges the exactly repeated corners of an STL file in their order of
first appearance).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from heatsim.errors import MeshError, ParameterError
from heatsim.geometry.repair import (
    DEFAULT_MERGE_TOL,
    check_closed_body,
    compact,
    repair_soup,
)
from heatsim.geometry.surface import SurfaceMesh

__all__ = ["SURFACE_FORMATS", "read_surface", "read_triangles", "write_stl"]

#: file suffix -> meshio format name
SURFACE_FORMATS = {".stl": "stl", ".obj": "obj", ".ply": "ply", ".vtk": "vtk", ".vtu": "vtu"}

#: SurfaceMesh messages -> the repair that removes the defect
_HINTS = (("coincident", "merge_duplicates"), ("inconsistent orientation", "orient"),
          ("is duplicated", "merge_duplicates"), ("repeats a node", "merge_duplicates"))


def read_triangles(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray]:
    """``(points (n, 3), faces (m, 3))`` of a surface file, in the file's units; MeshError
    naming the file for a missing file, an unknown format, a parse error or non-triangle cells."""
    import meshio

    path = Path(path)
    fmt = SURFACE_FORMATS.get(path.suffix.lower())
    if fmt is None:
        raise MeshError(f"{path}: unknown surface format {path.suffix!r}; expected one of "
                        f"{', '.join(SURFACE_FORMATS)}")
    if not path.is_file():
        raise MeshError(f"{path}: surface file not found")
    try:
        with np.errstate(over="ignore"):  # meshio's STL sniffing reads text as a count
            m = meshio.read(path, file_format=fmt)
    except Exception as exc:  # meshio raises many kinds (ReadError, ValueError, KeyError)
        text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise MeshError(f"{path}: cannot read as {fmt.upper()}: {text}") from exc
    tris, other = [], {}
    for block in m.cells:
        if block.type == "triangle":
            tris.append(np.asarray(block.data, dtype=np.int64))
        else:
            other[block.type] = other.get(block.type, 0) + len(block.data)
    if other:
        named = ", ".join(f"{n} {t}" for t, n in sorted(other.items()))
        raise MeshError(f"{path}: has {named} cell(s); only triangles are read (triangulate "
                        "the surface and remove the other cells)")
    if not tris:
        raise MeshError(f"{path}: has no triangles")
    P = np.asarray(m.points, dtype=np.float64)
    if P.ndim != 2 or P.shape[1] not in (2, 3):
        raise MeshError(f"{path}: points have shape {P.shape}, expected (n, 3)")
    if P.shape[1] == 2:
        P = np.c_[P, np.zeros(len(P))]
    return P, np.concatenate(tris)


def read_surface(path: str | os.PathLike, scale: float = 1.0, repair=(),
                 merge_tol: float = DEFAULT_MERGE_TOL, closed: bool = True,
                 remesh: float | None = None) -> SurfaceMesh:
    """A validated SurfaceMesh (m) from a surface file.

    Parameters
    ----------
    path : STL, OBJ, PLY, VTK or VTU file (triangles only)
    scale : factor from the file's units to metres (> 0)
    repair : names from ``heatsim.geometry.repair.REPAIRS`` ("merge_duplicates", "orient")
    merge_tol : merge distance of "merge_duplicates" as a fraction of the bounding-box diagonal
    closed : require a closed, outward-oriented body (True for an FEM solid)
    remesh : target edge length (m) of an isotropic remeshing (``heatsim.geometry.remesh``,
        needs the optional ``gpytoolbox``), None to keep the file's triangles

    Raises
    ------
    MeshError naming the file and the item (module docstring); ParameterError for a bad
    ``scale``, ``repair`` or ``remesh``.
    """
    scale = float(scale)
    if not (np.isfinite(scale) and scale > 0):
        raise ParameterError(f"scale must be a finite number > 0, got {scale!r}")
    where = f"{Path(path)}: "
    P, F = read_triangles(path)
    P = P * scale
    bad = np.flatnonzero(~np.isfinite(P).all(axis=1))
    if bad.size:
        raise MeshError(f"{where}node {bad[0]} has a non-finite coordinate {P[bad[0]].tolist()}")
    out = np.flatnonzero((F < 0).any(axis=1) | (F >= len(P)).any(axis=1))
    if out.size:
        raise MeshError(f"{where}face {out[0]} has a node index out of range [0, {len(P)}): "
                        f"{F[out[0]].tolist()}")
    P, F = compact(P, F)
    P, F, _ = repair_soup(P, F, tuple(repair), merge_tol)
    mesh = _validated(P, F, where, repair)
    if remesh is not None:
        from heatsim.geometry.remesh import remesh_isotropic

        mesh = remesh_isotropic(mesh, remesh, where=where)
    if closed:
        check_closed_body(mesh, where)
    return mesh


def _validated(P, F, where: str, repair) -> SurfaceMesh:
    try:
        return SurfaceMesh(P, F)
    except MeshError as exc:
        msg = str(exc)
        for pattern, fix in _HINTS:
            if pattern in msg and fix not in repair:
                msg += f" (repair {fix!r} would fix it)"
                break
        raise MeshError(where + msg) from exc


def write_stl(path: str | os.PathLike, points, faces, header: str = "heatsim") -> bytes:
    """Write a binary STL (float32, the facet normal from the corners) and return its bytes.

    Deterministic: the same arrays always give the same bytes (no time stamp in the header).
    """
    P = np.asarray(points, dtype=np.float64)
    F = np.asarray(faces, dtype=np.int64)
    tri = P[F].astype(np.float32)
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]).astype(np.float64)
    nn = np.linalg.norm(n, axis=1, keepdims=True)
    n = np.divide(n, nn, out=np.zeros_like(n), where=nn > 0)  # a degenerate facet: 0
    rec = np.zeros(len(F), dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")])
    rec["n"] = n.astype(np.float32)
    rec["v"] = tri
    head = header.encode("ascii")[:80].ljust(80, b" ")
    data = head + np.uint32(len(F)).tobytes() + rec.tobytes()
    Path(path).write_bytes(data)
    return data
