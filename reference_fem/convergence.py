"""Convergence: a manufactured solution's observed rates, and the superquadric mesh study.

:func:`manufactured_errors` solves linear elasticity on the unit cube for the smooth field
u* = c sin(pi x) sin(pi y) sin(pi z) with its body force b = -div sigma(u*), and returns the
L2 and H1-seminorm errors with the observed rates (docs/FEM.md §4; expected 2 / 1 for P1,
3 / 2 for P2).

:func:`superquadric_study` tabulates the contact stiffness and the surface displacement of
the default superquadric (docs/MODEL.md §7) under a fixed patch load for refinements of the
radial layers, of the element order and of the surface net. The experiments compare with
HCA node by node, so their FEM surface is the HCA net (level 0); the study measures how far
that reference is from the refined ones. The chosen reference is :data:`REFERENCE`
(docs/FEM.md §4 gives the table and the reasoning).
"""

from __future__ import annotations

import time

import numpy as np
import pandas as pd
import skfem
from skfem.helpers import dot

from reference_fem.linear import linear_stiffness, solve_constrained, solve_linear
from reference_fem.loads import ContactPatch, ForceLoad, contact_patch, node_set_dofs, vector_basis
from reference_fem.materials import Material
from reference_fem.quality import signed_volumes
from reference_fem.solid import SolidMesh, radial_solid, to_skfem

__all__ = ["REFERENCE", "reference_solid", "manufactured_errors", "superquadric_study"]

#: The reference discretisation of the experiments (chosen by :func:`superquadric_study`):
#: the HCA surface net itself, ``n_layers`` radial node layers, P2 tetrahedra.
REFERENCE = {"n_layers": 3, "grading": 2.0, "order": 2}

_C = np.array([1.0, -0.5, 0.25])  # amplitude directions of the manufactured field (m)


def reference_solid(surface_mesh) -> SolidMesh:
    """The reference solid of the experiments on a star-shaped surface net (:data:`REFERENCE`)."""
    return radial_solid(surface_mesh, n_layers=REFERENCE["n_layers"], grading=REFERENCE["grading"])


def unit_cube(n: int) -> SolidMesh:
    """Unit cube, ``n`` cells per side, 6 positively oriented tets per cell (no surface)."""
    m = skfem.MeshTet.init_tensor(*(np.linspace(0.0, 1.0, n + 1),) * 3)
    t = m.t.T.copy()
    neg = signed_volumes(m.p.T, t) < 0
    t[neg] = t[neg][:, [1, 0, 2, 3]]
    return SolidMesh(to_skfem(m.p.T, t), np.zeros(0, dtype=np.int64), None, None, "file")


def _exact(x):
    s = np.sin(np.pi * x)
    phi = s[0] * s[1] * s[2]
    return _C[:, None, None] * phi


def _exact_grad(x):
    s, c = np.sin(np.pi * x), np.cos(np.pi * x)
    dphi = np.pi * np.stack([c[0] * s[1] * s[2], s[0] * c[1] * s[2], s[0] * s[1] * c[2]])
    return _C[:, None, None, None] * dphi[None]


def _body_force(x, material):
    """b = -(mu lap u + (lam + mu) grad div u) for u = c phi (N/m^3)."""
    lam, mu = material.lame
    s, c = np.sin(np.pi * x), np.cos(np.pi * x)
    phi = s[0] * s[1] * s[2]
    H = np.empty((3, 3) + phi.shape)  # Hessian of phi
    for i in range(3):
        for j in range(3):
            if i == j:
                H[i, j] = -np.pi**2 * phi
            else:
                k = 3 - i - j
                H[i, j] = np.pi**2 * c[i] * c[j] * s[k]
    lap = -3 * np.pi**2 * phi
    grad_div = np.einsum("j,ij...->i...", _C, H)
    return -(mu * _C[:, None, None] * lap + (lam + mu) * grad_div)


def manufactured_errors(order: int, cells=(2, 4, 8), material=None) -> pd.DataFrame:
    """L2 and H1-seminorm errors and observed rates on unit cubes with ``cells`` per side.

    ``material`` defaults to E = 1, nu = 0.3 (the field is dimensionless).
    """
    material = Material(1.0, 0.3) if material is None else material
    rows = []
    for n in cells:
        solid = unit_cube(n)
        basis = vector_basis(solid, order)
        fine = skfem.Basis(solid.mesh, basis.elem, intorder=2 * order + 2)

        @skfem.LinearForm
        def load(v, w):
            return dot(_body_force(w.x, material), v)

        K = linear_stiffness(basis, material)
        b = load.assemble(fine)
        dofs = node_set_dofs(basis, solid.mesh.boundary_nodes()).ravel()
        u, _ = solve_constrained(K, b, dofs, np.zeros(dofs.size), "direct", basis)

        @skfem.Functional
        def l2(w):
            return ((w["uh"] - _exact(w.x)) ** 2).sum(axis=0)

        @skfem.Functional
        def h1(w):
            return ((w["uh"].grad - _exact_grad(w.x)) ** 2).sum(axis=(0, 1))

        uh = fine.interpolate(u)
        rows.append({"order": order, "cells": n, "h": 1.0 / n, "n_dofs": basis.N,
                     "error_l2": float(np.sqrt(l2.assemble(fine, uh=uh))),
                     "error_h1": float(np.sqrt(h1.assemble(fine, uh=uh)))})
    df = pd.DataFrame(rows)
    for e in ("l2", "h1"):
        df[f"rate_{e}"] = -np.log(df[f"error_{e}"]).diff() / np.log(df["h"]).diff() * -1
    return df


def superquadric_study(
    configs=None, force: float = 0.1, material=None, radius: float | None = None
) -> pd.DataFrame:
    """Contact stiffness and surface displacement of the default superquadric, linear FEM.

    ``configs``: iterable of ``(surface_level, n_layers, order[, grading])``; default a
    layer sweep at level 0 for P1 and P2 plus level 1. ``material`` defaults to E = 5 kPa,
    nu = 0.45. The load is ``force`` (N) downward on the top pole's
    patch of fixed ``radius`` (default: the level-0 default patch's extent), supports are the
    bottom 30 % (docs/MODEL.md §7). Columns: level, n_surface, n_layers, order, n_tets, n_dofs,
    contact_stiffness (N/m), top_displacement (m), rms_surface_displacement (m, control-area
    weighted), seconds, and the relative differences to the last (finest) row.
    """
    from heatsim.geometry.shapes import superquadric_trimesh, support_bottom, top_node

    material = Material(5.0e3, 0.45) if material is None else material

    if configs is None:
        configs = [(0, 2, 1), (0, 3, 1), (0, 4, 1), (0, 6, 1), (0, 2, 2), (0, 3, 2), (0, 4, 2),
                   (1, 6, 1), (1, 4, 2)]
    surfaces = {}
    rows = []
    for cfg in configs:
        level, n_layers, order = cfg[:3]
        grading = cfg[3] if len(cfg) > 3 else 1.0
        if level not in surfaces:
            surfaces[level] = superquadric_trimesh(level=level, split="checkerboard")
        s = surfaces[level]
        top = top_node(s)
        if radius is None:
            base = surfaces.get(0) or superquadric_trimesh(level=0, split="checkerboard")
            p0 = contact_patch(base, top_node(base))
            offsets = base.points[p0.nodes] - base.points[p0.node]
            radius = float(np.linalg.norm(offsets, axis=1).max())
        patch: ContactPatch = contact_patch(s, top, radius=radius)
        t0 = time.perf_counter()
        solid = radial_solid(s, n_layers=n_layers, grading=grading)
        r = solve_linear(solid, material, support_bottom(s), patch, ForceLoad((0.0, 0.0, -force)),
                         order=order)
        A = s.control_areas()
        U = r.surface_displacement[-1]
        rows.append({
            "level": level, "n_surface": s.n_nodes, "n_layers": n_layers, "grading": grading,
            "order": order,
            "n_tets": solid.n_tets, "n_dofs": r.n_dofs, "patch_area": patch.area,
            "contact_stiffness": r.contact_stiffness,
            "top_displacement": float(r.displacement[-1]),
            "rms_surface_displacement": float(np.sqrt((A * (U**2).sum(1)).sum() / A.sum())),
            "seconds": time.perf_counter() - t0,
        })
    df = pd.DataFrame(rows)
    for col in ("contact_stiffness", "rms_surface_displacement"):
        df[f"{col}_rel_to_finest"] = df[col] / df[col].iloc[-1] - 1.0
    return df
