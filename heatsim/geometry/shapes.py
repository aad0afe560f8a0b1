"""Shapes of the seed paper's scenes: the Barr superquadric, a flat plate, a sphere.

All builders return validated meshes in metres (docs/MODEL.md §7): the superquadric as the
20 x 20 rectangular net (400 nodes, no pole nodes; Eq. 9/10) or the 402-node triangle net
(Eq. 11/12), the Fig. 4 plane as grid or triangle net, and an icosphere for the
Laplace-Beltrami convergence tests. Support and contact selection helpers follow §7's load
cases.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from heatsim.errors import MeshError, ParameterError
from heatsim.geometry.grid import GridMesh
from heatsim.geometry.surface import SurfaceMesh

__all__ = [
    "Superquadric",
    "superquadric_grid",
    "superquadric_trimesh",
    "SUPERQUADRIC_SPLITS",
    "PLANE_SPLITS",
    "refinement_level",
    "resolution_for_nodes",
    "plane_grid",
    "plane_trimesh",
    "sphere_trimesh",
    "support_bottom",
    "top_node",
    "centre_node",
]


def _spow(x, p):
    """Signed power s(x, p) = sgn(x)|x|^p (docs/MODEL.md §7)."""
    return np.sign(x) * np.abs(x) ** p


@dataclass(frozen=True)
class Superquadric:
    """Barr superellipsoid with semi-axes ``a`` (m) and exponents ``eps = (eps1, eps2)``.

    Default [R] (docs/MODEL.md §7): a = (5, 5, 4) cm, eps1 = eps2 = 0.7, a rounded cushion.
    eps = 1 is an ellipsoid, eps < 1 a rounded box.
    """

    a: tuple[float, float, float] = (0.05, 0.05, 0.04)
    eps: tuple[float, float] = (0.7, 0.7)

    def __post_init__(self):
        a = tuple(float(x) for x in self.a)
        e = tuple(float(x) for x in self.eps)
        if len(a) != 3 or not all(math.isfinite(x) and x > 0 for x in a):
            raise ParameterError(f"Superquadric.a must be three positive lengths, got {self.a}")
        if len(e) != 2 or not all(math.isfinite(x) and 0.1 <= x <= 4.0 for x in e):
            raise ParameterError(
                f"Superquadric.eps must be two exponents in [0.1, 4], got {self.eps}"
            )
        object.__setattr__(self, "a", a)
        object.__setattr__(self, "eps", e)

    def point(self, eta, omega) -> np.ndarray:
        """Surface point at latitude eta in [-pi/2, pi/2], longitude omega; shape ``(..., 3)``."""
        e1, e2 = self.eps
        a1, a2, a3 = self.a
        ce = _spow(np.cos(eta), e1)
        return np.stack(
            [
                a1 * ce * _spow(np.cos(omega), e2),
                a2 * ce * _spow(np.sin(omega), e2),
                a3 * _spow(np.sin(eta), e1) * np.ones_like(omega),
            ],
            axis=-1,
        )

    def normal(self, eta, omega) -> np.ndarray:
        """Unit outward normal at (eta, omega) (docs/MODEL.md §7); shape ``(..., 3)``."""
        e1, e2 = self.eps
        a1, a2, a3 = self.a
        ce = _spow(np.cos(eta), 2 - e1)
        n = np.stack(
            [
                ce * _spow(np.cos(omega), 2 - e2) / a1,
                ce * _spow(np.sin(omega), 2 - e2) / a2,
                _spow(np.sin(eta), 2 - e1) / a3 * np.ones_like(omega),
            ],
            axis=-1,
        )
        return n / np.linalg.norm(n, axis=-1, keepdims=True)

    def inside_outside(self, x) -> np.ndarray:
        """Barr's function f(x): < 1 inside, 1 on the surface, > 1 outside; shape ``(...)``."""
        x = np.asarray(x, dtype=np.float64)
        e1, e2 = self.eps
        a1, a2, a3 = self.a
        xy = np.abs(x[..., 0] / a1) ** (2 / e2) + np.abs(x[..., 1] / a2) ** (2 / e2)
        return xy ** (e2 / e1) + np.abs(x[..., 2] / a3) ** (2 / e1)

    def project_radially(self, x) -> np.ndarray:
        """Move points along the ray from the centre onto the surface.

        Barr's f is homogeneous of degree 2/eps1, so x f(x)^(-eps1/2) lies on f = 1.
        """
        x = np.asarray(x, dtype=np.float64)
        f = self.inside_outside(x)
        return x * f[..., None] ** (-self.eps[0] / 2)


def _rings(shape: Superquadric, n_u: int, n_v: int) -> np.ndarray:
    """The n_u * n_v ring nodes, index j*n_u + i.

    omega_i = -pi + 2 pi i/n_u, eta_j = -pi/2 + (j+1/2) pi/n_v (docs/MODEL.md §7).
    """
    omega = -np.pi + 2 * np.pi * np.arange(n_u) / n_u
    eta = -np.pi / 2 + (np.arange(n_v) + 0.5) * np.pi / n_v
    W, H = np.meshgrid(omega, eta, indexing="xy")
    return shape.point(H, W).reshape(-1, 3)


def _check_resolution(n_u: int, n_v: int) -> None:
    if n_u < 4 or n_v < 2 or n_u % 2:
        raise ParameterError(
            f"superquadric net needs even n_u >= 4 and n_v >= 2, got n_u={n_u}, n_v={n_v}"
        )


def superquadric_grid(shape: Superquadric | None = None, n_u: int = 20, n_v: int = 20) -> GridMesh:
    """The rectangular net of docs/MODEL.md §7.

    n_u * n_v ring nodes, periodic in u, wrapped across the poles.
    """
    shape = shape or Superquadric()
    _check_resolution(n_u, n_v)
    return GridMesh(_rings(shape, n_u, n_v), (n_u, n_v), periodic_u=True, pole_wrap=True)


def _split_quads(q: np.ndarray, checker: np.ndarray | None, P: np.ndarray | None) -> np.ndarray:
    """Split quads (a, b, c, d) into two triangles by a checkerboard or by the shorter diagonal."""
    if checker is None:
        ac = np.linalg.norm(P[q[:, 0]] - P[q[:, 2]], axis=1)
        bd = np.linalg.norm(P[q[:, 1]] - P[q[:, 3]], axis=1)
        use_ac = ac <= bd
    else:
        use_ac = checker
    t1 = np.where(use_ac[:, None], q[:, [0, 1, 2]], q[:, [0, 1, 3]])
    t2 = np.where(use_ac[:, None], q[:, [0, 2, 3]], q[:, [1, 2, 3]])
    return np.concatenate([t1, t2])


def superquadric_trimesh(
    shape: Superquadric | None = None,
    n_u: int = 20,
    n_v: int = 20,
    split: str = "delaunay",
    level: int = 0,
) -> SurfaceMesh:
    """The triangle net of docs/MODEL.md §7: the ring nodes plus two pole nodes joined by fans.

    Nodes ``n-2`` (south pole) and ``n-1`` (north pole) follow the ``n_u * n_v`` ring nodes.
    ``split="delaunay"`` (default) is the checkerboard net made Delaunay by edge flips
    (``SurfaceMesh.delaunay_flipped``, after the refinements): every cotangent weight is >= 0
    at rest and the net keeps the checkerboard's mirror symmetries; ``"checkerboard"``
    alternates the quad diagonals (the paper-literal net, bias-free under F2, with 144 negative
    weights on the default cushion); ``"short"`` takes the shorter diagonal (Delaunay at rest
    but one orientation on symmetric cells: it breaks the mirror symmetry). ``level`` applies
    that many 1-to-4 subdivisions with radial projection onto the surface (about
    400 * 4**level nodes from the 20 x 20 base), which keeps the pole fans' angles instead of
    thinning them.
    """
    shape = shape or Superquadric()
    _check_resolution(n_u, n_v)
    if split not in SUPERQUADRIC_SPLITS:
        raise ParameterError(f"split must be one of {SUPERQUADRIC_SPLITS}, got {split!r}")
    if level < 0:
        raise ParameterError(f"level must be >= 0, got {level}")
    rings = _rings(shape, n_u, n_v)
    a3 = shape.a[2]
    P = np.vstack([rings, [[0.0, 0.0, -a3], [0.0, 0.0, a3]]])
    i, j = np.meshgrid(np.arange(n_u), np.arange(n_v - 1), indexing="xy")
    i, j = i.ravel(), j.ravel()
    i1 = (i + 1) % n_u
    q = np.stack([j * n_u + i, j * n_u + i1, (j + 1) * n_u + i1, (j + 1) * n_u + i], 1)
    checker = ((i + j) % 2 == 0) if split in ("checkerboard", "delaunay") else None
    tris = _split_quads(q, checker, P)
    s, nth = n_u * n_v, n_u * n_v + 1
    r = np.arange(n_u)
    top = (n_v - 1) * n_u
    south = np.stack([(r + 1) % n_u, r, np.full(n_u, s)], 1)
    north = np.stack([top + r, top + (r + 1) % n_u, np.full(n_u, nth)], 1)
    mesh = SurfaceMesh(P, np.concatenate([tris, south, north]))
    for _ in range(level):
        mesh = mesh.refined(project=shape.project_radially)
    if level:
        # keep the documented pole convention: poles are the last two nodes
        n = mesh.n_nodes
        perm = np.r_[np.arange(s), np.arange(s + 2, n), [s, nth]]
        inv = np.empty(n, np.int64)
        inv[perm] = np.arange(n)
        mesh = SurfaceMesh(mesh.points[perm], inv[mesh.faces])
    if split == "delaunay":
        mesh = mesh.delaunay_flipped()
    return mesh


#: quad splits of :func:`superquadric_trimesh` (the first is the default)
SUPERQUADRIC_SPLITS = ("delaunay", "checkerboard", "short")
#: quad splits of :func:`plane_trimesh` (right triangles: every split is Delaunay)
PLANE_SPLITS = ("checkerboard", "diagonal", "delaunay")


def refinement_level(level: int) -> tuple[int, int]:
    """Resolution ``(n_u, n_v)`` of a direct net with about 400 * 4**level nodes."""
    if level < 0:
        raise ParameterError(f"level must be >= 0, got {level}")
    return 20 * 2**level, 20 * 2**level


def resolution_for_nodes(n_nodes: int) -> dict:
    """Arguments for :func:`superquadric_trimesh` giving about ``n_nodes`` nodes.

    Returns ``dict(n_u=..., n_v=..., level=...)``: a base net of at most about 2,500 nodes
    with square-ish cells (n_u = 2 n_v) and enough subdivision levels (each ~x4).
    """
    if n_nodes < 20:
        raise ParameterError(f"n_nodes must be >= 20, got {n_nodes}")
    level = 0
    while n_nodes / 4**level > 2500:
        level += 1
    base = (n_nodes + 2 * (4**level - 1)) / 4**level  # n' = 4n - 6 per subdivision
    n_v = max(2, int(round(math.sqrt(base / 2))))
    n_u = 2 * n_v
    return {"n_u": n_u, "n_v": n_v, "level": level}


def _plane_points(n_x: int, n_y: int, size) -> np.ndarray:
    if n_x < 2 or n_y < 2:
        raise ParameterError(f"plane needs n_x, n_y >= 2, got {(n_x, n_y)}")
    lx, ly = (float(s) for s in size)
    if not (lx > 0 and ly > 0):
        raise ParameterError(f"plane size must be positive, got {size}")
    x = np.linspace(-lx / 2, lx / 2, n_x)
    y = np.linspace(-ly / 2, ly / 2, n_y)
    X, Y = np.meshgrid(x, y, indexing="xy")
    return np.stack([X.ravel(), Y.ravel(), np.zeros(X.size)], 1)


def plane_grid(n_x: int = 20, n_y: int = 20, size=(0.1, 0.1)) -> GridMesh:
    """The Fig. 4 plane as an open rectangular net in z = 0, centred at the origin.

    Node (i, j) has index j*n_x + i.
    """
    return GridMesh(_plane_points(n_x, n_y, size), (n_x, n_y))


def plane_trimesh(
    n_x: int = 20, n_y: int = 20, size=(0.1, 0.1), split: str = "checkerboard"
) -> SurfaceMesh:
    """The Fig. 4 plane as a triangle net on the same nodes as :func:`plane_grid`, normal +z.

    ``split="checkerboard"`` alternates diagonals (radially symmetric about the centre node
    when n_x, n_y are odd); ``"diagonal"`` uses one diagonal everywhere (the biased mesh of F2);
    ``"delaunay"`` is the checkerboard net (its right triangles are Delaunay already: every
    weight is >= 0, the diagonals' are 0).
    """
    if split not in PLANE_SPLITS:
        raise ParameterError(f"split must be one of {PLANE_SPLITS}, got {split!r}")
    P = _plane_points(n_x, n_y, size)
    i, j = np.meshgrid(np.arange(n_x - 1), np.arange(n_y - 1), indexing="xy")
    i, j = i.ravel(), j.ravel()
    q = np.stack([j * n_x + i, j * n_x + i + 1, (j + 1) * n_x + i + 1, (j + 1) * n_x + i], 1)
    checker = ((i + j) % 2 == 0) if split != "diagonal" else np.ones(i.size, bool)
    return SurfaceMesh(P, _split_quads(q, checker, None))


def sphere_trimesh(level: int = 2, radius: float = 1.0) -> SurfaceMesh:
    """Icosphere: the icosahedron subdivided ``level`` times, nodes projected onto the sphere."""
    if level < 0 or not radius > 0:
        raise ParameterError(
            f"sphere_trimesh needs level >= 0 and radius > 0, got {level}, {radius}"
        )
    t = (1 + math.sqrt(5)) / 2
    P = np.array(
        [
            [-1, t, 0],
            [1, t, 0],
            [-1, -t, 0],
            [1, -t, 0],
            [0, -1, t],
            [0, 1, t],
            [0, -1, -t],
            [0, 1, -t],
            [t, 0, -1],
            [t, 0, 1],
            [-t, 0, -1],
            [-t, 0, 1],
        ],
        dtype=float,
    )
    F = np.array(
        [
            [0, 11, 5],
            [0, 5, 1],
            [0, 1, 7],
            [0, 7, 10],
            [0, 10, 11],
            [1, 5, 9],
            [5, 11, 4],
            [11, 10, 2],
            [10, 7, 6],
            [7, 1, 8],
            [3, 9, 4],
            [3, 4, 2],
            [3, 2, 6],
            [3, 6, 8],
            [3, 8, 9],
            [4, 9, 5],
            [2, 4, 11],
            [6, 2, 10],
            [8, 6, 7],
            [9, 8, 1],
        ]
    )

    def proj(x):
        return radius * x / np.linalg.norm(x, axis=-1, keepdims=True)

    mesh = SurfaceMesh(proj(P), F)
    for _ in range(level):
        mesh = mesh.refined(project=proj)
    return mesh


def support_bottom(mesh, fraction: float = 0.3) -> np.ndarray:
    """Support nodes B of docs/MODEL.md §7: z <= zmin + fraction * (zmax - zmin) / 2.

    For a closed superquadric this is z <= -a3 + fraction * a3 (the bottom rings).
    """
    if not 0 < fraction < 2:
        raise ParameterError(f"support fraction must be in (0, 2), got {fraction}")
    z = mesh.points[:, 2]
    zmin, zmax = float(z.min()), float(z.max())
    if zmax - zmin <= 0:
        raise MeshError(
            "support_bottom needs a mesh with a vertical extent "
            "(a flat plane has none; use its border)"
        )
    return mesh.nodes_below(zmin + fraction * (zmax - zmin) / 2)


def top_node(mesh) -> int:
    """The highest node, ties broken by distance to the z-axis, then index (the contact of §7)."""
    P = mesh.points
    z = P[:, 2]
    cand = np.flatnonzero(z >= z.max() - 1e-12 * max(1.0, abs(z.max())))
    r = np.hypot(P[cand, 0], P[cand, 1])
    return int(cand[np.lexsort((cand, r))[0]])


def centre_node(mesh) -> int:
    """The node nearest the centre of the bounding box (the Fig. 4 plane's contact)."""
    P = mesh.points
    return mesh.nearest_node(0.5 * (P.min(axis=0) + P.max(axis=0)))
