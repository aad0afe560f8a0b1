"""Compiled runtime guard: the inverted-face check of docs/MODEL.md §6 (the single copy).

A face f = (a, b, c) is inverted when its normal ``n_t = (P_b - P_a) x (P_c - P_a)`` turns
against its rest normal: ``n_t . n_t0 < 0``. Used by ``heatsim.dynamics.guards.StabilityGuard``
and ``heatsim.realtime.haptic.HapticSession``.
"""

from __future__ import annotations

import numpy as np

from heatsim._compiled._jit import HAVE_NUMBA, jit

__all__ = ["first_inverted_face", "first_inverted_face_numpy", "inverted_face", "face_normals"]


@jit
def first_inverted_face(P, faces, n0):  # pragma: no cover - compiled
    """Index of the first face with ``n_t . n_t0 < 0``, or -1; one pass over the faces.

    P ``(n, 3)``; faces ``(m, 3)`` int64; n0 ``(m, 3)`` rest face normals (unnormalised).
    """
    for f in range(faces.shape[0]):
        a = faces[f, 0]
        b = faces[f, 1]
        c = faces[f, 2]
        ux = P[b, 0] - P[a, 0]
        uy = P[b, 1] - P[a, 1]
        uz = P[b, 2] - P[a, 2]
        vx = P[c, 0] - P[a, 0]
        vy = P[c, 1] - P[a, 1]
        vz = P[c, 2] - P[a, 2]
        nx = uy * vz - uz * vy
        ny = uz * vx - ux * vz
        nz = ux * vy - uy * vx
        if nx * n0[f, 0] + ny * n0[f, 1] + nz * n0[f, 2] < 0.0:
            return f
    return -1


def face_normals(P, faces) -> np.ndarray:
    """Unnormalised face normals ``(P_b - P_a) x (P_c - P_a)`` ``(m, 3)``."""
    a = P[faces[:, 1]] - P[faces[:, 0]]
    b = P[faces[:, 2]] - P[faces[:, 0]]
    return np.stack([a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1],
                     a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2],
                     a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]], axis=1)


def first_inverted_face_numpy(P, faces, n0) -> int:
    """Numpy twin of :func:`first_inverted_face`."""
    bad = np.flatnonzero(np.einsum("ij,ij->i", face_normals(P, faces), n0) < 0)
    return int(bad[0]) if bad.size else -1


def inverted_face(P, faces, n0, backend: str = "numba") -> int:
    """The first inverted face (n_t . n_t0 < 0, docs/MODEL.md §6) or -1, by the compiled kernel
    (``backend="numba"``) or its numpy twin (``"numpy"``). faces ``(m, 3)`` int64."""
    if backend == "numba" and HAVE_NUMBA:
        return int(first_inverted_face(P, faces, n0))
    return first_inverted_face_numpy(P, faces, n0)
