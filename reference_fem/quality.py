"""Tetrahedron quality: signed volumes, dihedral angles, aspect ratios (docs/FEM.md §3).

``check_positive_volumes`` is the guard every constructor passes through: an inverted or
zero-volume tetrahedron is a MeshError naming the element, its vertices and its volume.
"""

from __future__ import annotations

import numpy as np

from reference_fem.errors import MeshError

__all__ = [
    "signed_volumes",
    "check_positive_volumes",
    "dihedral_angles",
    "aspect_ratios",
    "quality_report",
]

#: Relative volume below which a tetrahedron counts as flat: vol < ZERO_VOLUME * Lbar^3.
ZERO_VOLUME = 1e-12

# the six edges of a tet and, for each, the two faces (by opposite vertex) sharing it
_EDGES = np.array([[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]])
_EDGE_FACES = np.array([[2, 3], [1, 3], [1, 2], [0, 3], [0, 2], [0, 1]])
_FACES = np.array([[1, 2, 3], [0, 3, 2], [0, 1, 3], [0, 2, 1]])  # face k opposite vertex k


def signed_volumes(points: np.ndarray, tets: np.ndarray) -> np.ndarray:
    """Signed volumes ``(m,)`` (m^3) of tets ``(m, 4)`` on points ``(n, 3)``; > 0 positive."""
    p = points[tets]
    e1, e2, e3 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0], p[:, 3] - p[:, 0]
    return np.einsum("ij,ij->i", e1, np.cross(e2, e3)) / 6.0


def check_positive_volumes(points: np.ndarray, tets: np.ndarray) -> None:
    """Raise MeshError naming the first inverted or flat tetrahedron."""
    if len(tets) == 0:
        raise MeshError("the solid mesh has no tetrahedra")
    if tets.min() < 0 or tets.max() >= len(points):
        bad = int(np.flatnonzero((tets < 0).any(1) | (tets >= len(points)).any(1))[0])
        raise MeshError(f"tetrahedron {bad} has a vertex index out of range: {tets[bad].tolist()}")
    vol = signed_volumes(points, tets)
    p = points[tets]
    lbar = np.linalg.norm(p[:, _EDGES[:, 1]] - p[:, _EDGES[:, 0]], axis=2).mean()
    tol = ZERO_VOLUME * lbar**3
    bad = np.flatnonzero(~(vol > tol))
    if bad.size:
        e = int(bad[0])
        kind = "zero-volume" if abs(vol[e]) <= tol else "inverted"
        raise MeshError(
            f"tetrahedron {e} is {kind}: vertices {tets[e].tolist()}, signed volume "
            f"{vol[e]:.3e} m^3 ({bad.size} bad tetrahedra in all)"
        )


def dihedral_angles(points: np.ndarray, tets: np.ndarray) -> np.ndarray:
    """Interior dihedral angles ``(m, 6)`` in degrees, one per tet edge."""
    p = points[tets]  # (m, 4, 3)
    f = p[:, _FACES]  # (m, 4, 3, 3)
    n = np.cross(f[:, :, 1] - f[:, :, 0], f[:, :, 2] - f[:, :, 0])
    n /= np.linalg.norm(n, axis=2, keepdims=True)
    n1, n2 = n[:, _EDGE_FACES[:, 0]], n[:, _EDGE_FACES[:, 1]]
    cos = -np.einsum("mei,mei->me", n1, n2)
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def aspect_ratios(points: np.ndarray, tets: np.ndarray) -> np.ndarray:
    """Aspect ratio ``(m,)``: longest edge over (2 sqrt(6) inradius); 1 for a regular tet."""
    p = points[tets]
    f = p[:, _FACES]
    area = 0.5 * np.linalg.norm(np.cross(f[:, :, 1] - f[:, :, 0], f[:, :, 2] - f[:, :, 0]), axis=2)
    vol = np.abs(signed_volumes(points, tets))
    inradius = 3.0 * vol / area.sum(axis=1)
    lmax = np.linalg.norm(p[:, _EDGES[:, 1]] - p[:, _EDGES[:, 0]], axis=2).max(axis=1)
    return lmax / (2.0 * np.sqrt(6.0) * inradius)


def quality_report(solid) -> dict:
    """Quality of a SolidMesh: counts, min/max dihedral angle (deg), min volume, aspect ratio,
    and the node valence (docs/FEM.md §3).

    Keys: n_nodes, n_tets, min_dihedral_deg, max_dihedral_deg, min_volume (m^3),
    total_volume (m^3), max_aspect_ratio, median_aspect_ratio, worst_element (largest aspect
    ratio), n_dihedral_below_5deg (tets with an angle < 5 deg), p01_min_dihedral_deg (1st
    percentile of the per-tet smallest angle), max_tets_per_node and node_max_tets (the
    radial solid's core puts every core tet on its centre node). Raises MeshError naming the
    element when any tetrahedron is inverted or flat.
    """
    points, tets = solid.points, solid.tets
    check_positive_volumes(points, tets)
    vol = signed_volumes(points, tets)
    dih = dihedral_angles(points, tets)
    ar = aspect_ratios(points, tets)
    valence = np.bincount(tets.ravel(), minlength=len(points))
    return {
        "n_nodes": int(points.shape[0]),
        "n_tets": int(tets.shape[0]),
        "min_dihedral_deg": float(dih.min()),
        "max_dihedral_deg": float(dih.max()),
        "min_volume": float(vol.min()),
        "total_volume": float(vol.sum()),
        "max_aspect_ratio": float(ar.max()),
        "median_aspect_ratio": float(np.median(ar)),
        "worst_element": int(np.argmax(ar)),
        "n_dihedral_below_5deg": int((dih.min(axis=1) < 5.0).sum()),
        "p01_min_dihedral_deg": float(np.percentile(dih.min(axis=1), 1)),
        "max_tets_per_node": int(valence.max()),
        "node_max_tets": int(np.argmax(valence)),
    }
