"""Isotropic remeshing to a target edge length (optional; docs/MODEL.md §7 "Surfaces from files").

:func:`remesh_isotropic` calls ``gpytoolbox.remesh_botsch`` (Botsch & Kobbelt 2004: edge
splits, collapses, flips to valence 6 and tangential relaxation, projected back onto the input
surface; gpytoolbox is MIT licensed). It is deterministic (the same input gives the same
output) and takes about 0.05 s for a 400-node net. gpytoolbox is an optional extra
(``pip install heatsim[remesh]``: it pulls scikit-image and scs, about 150 MB), so a missing
package is a clear ParameterError naming the extra.

Candidates tried and not taken: pymeshlab (isotropic explicit remeshing; a 106 MB wheel,
GPL-3), pyacvd (clustering; needs pyvista and VTK, about 600 MB).
"""

from __future__ import annotations

import numpy as np

from heatsim.errors import MeshError, ParameterError
from heatsim.geometry.surface import SurfaceMesh

__all__ = ["remesh_isotropic", "REMESH_ITERATIONS"]

#: remeshing passes (split, collapse, flip, relax) of remesh_botsch
REMESH_ITERATIONS = 10


def remesh_isotropic(mesh: SurfaceMesh, target: float, iterations: int = REMESH_ITERATIONS,
                     where: str = "") -> SurfaceMesh:
    """The surface remeshed to edges of about ``target`` (m), validated again.

    Raises ParameterError for a target that is not a positive length or when gpytoolbox is
    not installed; MeshError (prefixed by ``where``) if the result is not a valid net.
    """
    target = float(target)
    if not (np.isfinite(target) and target > 0):
        raise ParameterError(f"remesh: the target edge length must be > 0 m, got {target!r}")
    lbar = mesh.mean_edge_length()
    if target < 1e-3 * lbar:
        raise ParameterError(f"remesh: target edge length {target:.3g} m is below 1e-3 of "
                             f"the mean edge length {lbar:.3g} m")
    try:
        import gpytoolbox
    except ImportError as exc:
        raise ParameterError("remesh needs the optional package gpytoolbox "
                             "(pip install 'heatsim[remesh]' or pip install gpytoolbox)") from exc
    V = np.ascontiguousarray(mesh.points, dtype=np.float64)
    F = np.ascontiguousarray(mesh.faces, dtype=np.int32)
    V2, F2 = gpytoolbox.remesh_botsch(V.copy(), F.copy(), i=int(iterations), h=target,
                                      project=True)
    try:
        return SurfaceMesh(np.asarray(V2, dtype=np.float64), np.asarray(F2, dtype=np.int64))
    except MeshError as exc:
        raise MeshError(f"{where}the remeshed surface is not valid: {exc}") from exc
