"""Interior tetrahedral meshers that keep a closed surface net's nodes first (docs/FEM.md §3).

- :func:`tetgen_solid`: TetGen (PyPI ``tetgen``, MIT wrapper of the TetGen library, which is
  AGPL-3.0) tetrahedralises the closed triangle net with the switches ``p`` (a piecewise
  linear complex), ``Y`` (no Steiner point on the boundary: the surface triangulation is kept
  as it is), ``q<ratio>[/<dihedral>]`` (radius-edge ratio and minimum dihedral angle bounds),
  ``a<volume>`` (maximum tetrahedron volume, the target size) and ``Q`` (quiet). TetGen
  writes the input points first, so FEM nodes 0..n-1 are the surface nodes in the
  SurfaceMesh's order; this is checked (MeshError otherwise), as is that the boundary facets
  of the solid are exactly the surface faces.
- :func:`reference_fem.solid.radial_solid`: radial layers for star-shaped nets.

:func:`build_solid` picks one by name (``mesher="tetgen" | "radial"``) with the same call
style: ``build_solid(surface, mesher, **options)``.
"""

from __future__ import annotations

import contextlib
import os
import sys

import numpy as np

from reference_fem.errors import MeshError, ParameterError
from reference_fem.solid import SolidMesh, radial_solid, solid_from_arrays

__all__ = ["tetgen_solid", "build_solid", "MESHERS"]


@contextlib.contextmanager
def _quiet_stdout():
    """Silence C-level stdout (the TetGen extension prints despite ``Q``)."""
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):  # no real file descriptor (captured)
        fd = 1
    sys.stdout.flush()
    saved = os.dup(fd)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), fd)
            yield
    finally:
        sys.stdout.flush()
        try:  # flush the C stdio buffer while it still points at /dev/null
            import ctypes

            ctypes.CDLL(None).fflush(None)
        except (OSError, AttributeError):  # pragma: no cover - no libc symbol table
            pass
        os.dup2(saved, fd)
        os.close(saved)


def tetgen_switches(max_volume: float | None = None, min_ratio: float = 1.5,
                    min_dihedral: float | None = None) -> str:
    """The TetGen switch string of :func:`tetgen_solid` (module docstring)."""
    if not (np.isfinite(min_ratio) and min_ratio >= 1.0):
        raise ParameterError(f"min_ratio must be >= 1 (TetGen radius-edge bound), got {min_ratio}")
    q = f"q{min_ratio:g}"
    if min_dihedral is not None:
        if not (0 <= min_dihedral < 70.5):
            raise ParameterError(f"min_dihedral must be in [0, 70.5) degrees, got {min_dihedral}")
        q += f"/{min_dihedral:g}"
    sw = "pY" + q
    if max_volume is not None:
        if not (np.isfinite(max_volume) and max_volume > 0):
            raise ParameterError(f"max_volume must be > 0 m^3, got {max_volume}")
        sw += f"a{max_volume:.6g}"
    return sw + "Q"


def tetgen_solid(surface_mesh, max_volume: float | None = None, min_ratio: float = 1.5,
                 min_dihedral: float | None = None) -> SolidMesh:
    """Fill a closed surface net with TetGen, keeping the net as the solid's boundary.

    Parameters
    ----------
    surface_mesh : SurfaceMesh
        Closed, manifold triangle net (m).
    max_volume : float or None
        Largest tetrahedron volume (m^3): the interior target size (None: quality only).
    min_ratio : float
        Radius-edge ratio bound of the quality refinement (TetGen's ``q``; >= 1, 1.5 here).
    min_dihedral : float or None
        Minimum dihedral angle bound (degrees) of the quality refinement.

    Returns
    -------
    SolidMesh of kind ``"tetgen"`` with ``surface_to_fem`` the identity on 0..n-1.
    """
    try:
        import tetgen
    except ImportError as exc:  # pragma: no cover - a declared dependency
        raise MeshError("tetgen_solid needs the 'tetgen' package (pip install tetgen)") from exc
    X = np.ascontiguousarray(surface_mesh.points, dtype=np.float64)
    faces = np.ascontiguousarray(surface_mesh.faces, dtype=np.int32)
    if not getattr(surface_mesh, "is_closed", True):
        raise MeshError("tetgen_solid needs a closed surface net (it has boundary edges)")
    switches = tetgen_switches(max_volume, min_ratio, min_dihedral)
    try:
        with _quiet_stdout():
            nodes, elems, *_ = tetgen.TetGen(X, faces).tetrahedralize(switches=switches)
    except RuntimeError as exc:
        raise MeshError(f"TetGen failed on the surface net ({switches}): {exc}") from exc
    nodes = np.asarray(nodes, dtype=np.float64)
    elems = np.asarray(elems, dtype=np.int64)
    n = len(X)
    if len(nodes) < n or not np.array_equal(nodes[:n], X):
        raise MeshError("TetGen moved or reordered the surface nodes (expected them first)")
    solid = solid_from_arrays(nodes, elems, surface=surface_mesh, kind="tetgen")
    m = solid.mesh
    bf = np.sort(m.facets[:, m.boundary_facets()].T, axis=1)
    want = np.sort(np.asarray(surface_mesh.faces), axis=1)
    if len(bf) != len(want) or not np.array_equal(np.unique(bf, axis=0), np.unique(want, axis=0)):
        raise MeshError("the solid's boundary facets are not the surface faces (TetGen split "
                        "the boundary)")
    return solid


#: mesher name -> constructor ``f(surface_mesh, **options) -> SolidMesh``
MESHERS = {"radial": radial_solid, "tetgen": tetgen_solid}


def build_solid(surface_mesh, mesher: str = "radial", **options) -> SolidMesh:
    """The solid of ``surface_mesh`` by the named mesher (``"radial"`` or ``"tetgen"``)."""
    if mesher not in MESHERS:
        raise ParameterError(f"mesher must be one of {sorted(MESHERS)}, got {mesher!r}")
    return MESHERS[mesher](surface_mesh, **options)
