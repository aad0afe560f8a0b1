"""Two shipped bodies that are not star-shaped, built in closed form (docs/MODEL.md §7).

- :func:`kidney_surface`: a bean. A prolate spheroid (half-length ``a``, radius ``b``) along x
  is meshed by rings of near-equilateral triangles (rings a meridian arc length ``h sqrt(3)/2``
  apart, ``round(2 pi rho / h)`` nodes each, consecutive rings zipped by angle, a pole at each
  tip), then bent about the z-axis by the conformal map of the xy-plane
  ``w = -i R (1 - exp(-i zeta / R))`` (``zeta = x + i y``; the centre line becomes an arc of
  radius ``R``, the local scale is ``exp(y / R)``), with z scaled by the same factor so that
  triangles keep their shape. The arc spans ``2 a / R`` radians (about 190 degrees for the
  defaults): the tips curl toward each other and no point sees the whole surface.
- :func:`torus_surface`: a torus (tube radius ``r`` about a circle of radius ``R`` in the
  xy-plane), genus 1, on a staggered (triangular) lattice in conformal coordinates: around the
  tube the angle v is mapped from a uniform t by ``v = 2 atan(sqrt((R+r)/(R-r))
  tan(t sqrt(R^2 - r^2) / (2 r)))``, so the metric is ``(R + r cos v)^2 (du^2 + dt^2)`` and the
  lattice's equilateral triangles stay equilateral up to the slowly varying scale.

Both are closed, outward oriented, Delaunay (``SurfaceMesh.delaunay_flipped()`` is applied and
every cotangent weight is >= 0) and deterministic. :func:`write_example_bodies` writes them as
binary STL files (float32), the files shipped under ``experiments/meshes/`` (a test checks
that the shipped files are exactly what this module writes).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from heatsim.errors import ParameterError
from heatsim.geometry.files import write_stl
from heatsim.geometry.surface import SurfaceMesh

__all__ = ["kidney_surface", "torus_surface", "EXAMPLE_BODIES", "write_example_bodies"]


def _zip_rings(ia: np.ndarray, aa: np.ndarray, ib: np.ndarray, ab: np.ndarray) -> list:
    """Triangles between two closed rings of node ids ``ia``, ``ib`` with increasing angles
    ``aa``, ``ab`` in [0, 2 pi): advance the ring whose next node comes first in angle."""
    na, nb = len(ia), len(ib)
    j0 = int(np.argmin(np.abs(np.angle(np.exp(1j * (ab - aa[0]))))))
    A = np.r_[aa, aa[0] + 2 * np.pi]
    B = np.r_[ab[j0:], ab[:j0] + 2 * np.pi]
    B = np.r_[B, B[0] + 2 * np.pi]
    B = B - 2 * np.pi * (B[0] - A[0] > np.pi)
    ib = np.r_[ib[j0:], ib[:j0]]
    tris, i, j = [], 0, 0
    while i < na or j < nb:
        if j >= nb or (i < na and A[i + 1] <= B[j + 1]):
            tris.append((ia[i % na], ia[(i + 1) % na], ib[j % nb]))
            i += 1
        else:
            tris.append((ia[i % na], ib[(j + 1) % nb], ib[j % nb]))
            j += 1
    return tris


def _spheroid_rings(a: float, b: float, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Points and faces of the spheroid x^2/a^2 + (y^2 + z^2)/b^2 = 1 by rings (module doc)."""
    tau = np.linspace(0.0, np.pi, 4001)
    xs, rs = -a * np.cos(tau), b * np.sin(tau)
    s = np.r_[0.0, np.cumsum(np.hypot(np.diff(xs), np.diff(rs)))]
    n_rings = max(2, int(round(s[-1] / (h * math.sqrt(3) / 2))))
    sk = np.linspace(0.0, s[-1], n_rings + 1)
    tk = np.interp(sk, s, tau)
    pts = [np.array([[-a, 0.0, 0.0]])]
    rings, angles, start = [], [], 1
    for k in range(1, n_rings):
        x, rho = -a * math.cos(tk[k]), b * math.sin(tk[k])
        n = max(5, int(round(2 * np.pi * rho / h)))
        ang = 2 * np.pi * (np.arange(n) + 0.5 * (k % 2)) / n
        pts.append(np.stack([np.full(n, x), rho * np.cos(ang), rho * np.sin(ang)], 1))
        rings.append(np.arange(start, start + n))
        angles.append(ang % (2 * np.pi))
        start += n
    pts.append(np.array([[a, 0.0, 0.0]]))
    P = np.concatenate(pts)
    south, north = 0, start
    tris = [(south, r[(i + 1) % len(r)], r[i]) for r in rings[:1] for i in range(len(r))]
    for k in range(len(rings) - 1):
        oa, ob = np.argsort(angles[k]), np.argsort(angles[k + 1])
        tris += _zip_rings(rings[k][oa], angles[k][oa], rings[k + 1][ob], angles[k + 1][ob])
    last = rings[-1]
    tris += [(north, last[i], last[(i + 1) % len(last)]) for i in range(len(last))]
    return P, np.asarray(tris, dtype=np.int64)


def _outward(P: np.ndarray, F: np.ndarray) -> np.ndarray:
    mesh = SurfaceMesh(P, F)
    return F if mesh.signed_volume() > 0 else F[:, ::-1].copy()


def kidney_surface(a: float = 0.055, b: float = 0.015, bend_radius: float = 0.029,
                   h: float = 0.0048) -> SurfaceMesh:
    """The bean of the module docstring (m): half-length ``a``, radius ``b``, centre-line arc
    radius ``bend_radius``, target edge length ``h``; about 500 nodes for the defaults."""
    for name, v in (("a", a), ("b", b), ("bend_radius", bend_radius), ("h", h)):
        if not (math.isfinite(v) and v > 0):
            raise ParameterError(f"kidney_surface: {name} must be > 0, got {v!r}")
    if not b < a:
        raise ParameterError(f"kidney_surface: b must be < a, got a={a}, b={b}")
    P, F = _spheroid_rings(a, b, h)
    zeta = P[:, 0] + 1j * P[:, 1]
    R = bend_radius
    w = -1j * R * (1.0 - np.exp(-1j * zeta / R))
    scale = np.exp(P[:, 1] / R)
    Q = np.stack([w.real, w.imag, P[:, 2] * scale], 1)
    Q -= 0.5 * (Q.min(axis=0) + Q.max(axis=0))  # centre the bounding box at the origin
    return SurfaceMesh(Q, _outward(Q, F)).delaunay_flipped()


def torus_surface(R: float = 0.04, r: float = 0.015, n_u: int = 36) -> SurfaceMesh:
    """The torus of the module docstring (m): ``n_u`` nodes around the big circle and the
    even number of rings around the tube that makes the triangles equilateral."""
    if not (math.isfinite(R) and math.isfinite(r) and 0 < r < R):
        raise ParameterError(f"torus_surface needs 0 < r < R, got R={R!r}, r={r!r}")
    if n_u < 6:
        raise ParameterError(f"torus_surface needs n_u >= 6, got {n_u}")
    c = math.sqrt(R * R - r * r)
    period_t = 2 * math.pi * r / c  # conformal period around the tube (u has 2 pi)
    n_v = max(4, 2 * int(round(period_t / (2 * math.pi / n_u) / (math.sqrt(3) / 2) / 2)))
    i, j = np.meshgrid(np.arange(n_u), np.arange(n_v), indexing="xy")
    u = 2 * np.pi * (i + 0.5 * (j % 2)) / n_u
    t = period_t * j / n_v - period_t / 2
    v = 2 * np.arctan(math.sqrt((R + r) / (R - r)) * np.tan(t * c / (2 * r)))
    P = np.stack([(R + r * np.cos(v)) * np.cos(u), (R + r * np.cos(v)) * np.sin(u),
                  r * np.sin(v)], -1).reshape(-1, 3)
    i, j = i.ravel(), j.ravel()
    node = j * n_u + i
    up = ((j + 1) % n_v) * n_u
    odd = (j % 2) == 1
    # staggered lattice: ring j+1 is shifted by +half a step when j is even
    a0 = np.where(odd, up + (i + 1) % n_u, up + i)
    a1 = np.where(odd, up + i, up + (i - 1) % n_u)
    t1 = np.stack([node, (j * n_u + (i + 1) % n_u), a0], 1)
    t2 = np.stack([node, a0, a1], 1)
    F = np.concatenate([t1, t2]).astype(np.int64)
    return SurfaceMesh(P, _outward(P, F)).delaunay_flipped()


#: file name -> builder of the shipped example bodies
EXAMPLE_BODIES = {"kidney.stl": kidney_surface, "torus.stl": torus_surface}


def write_example_bodies(folder: str | Path) -> dict:
    """Write the example bodies into ``folder`` as binary STL; {file name: bytes written}."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    out = {}
    for name, build in EXAMPLE_BODIES.items():
        mesh = build()
        out[name] = write_stl(folder / name, mesh.points, mesh.faces,
                              header=f"heatsim.geometry.bodies {name}")
    return out


if __name__ == "__main__":  # pragma: no cover - python -m heatsim.geometry.bodies FOLDER
    import sys

    for name, data in write_example_bodies(sys.argv[1] if len(sys.argv) > 1 else ".").items():
        print(f"{name}: {len(data)} bytes")
