"""Mesh study of the cushion indented to 30 % of its height (docs/FEM.md §3, issue 12).

:func:`indentation_study` runs the rigid-punch indentation (:func:`reference_fem.punch.
cushion_punch`) on several discretisations of the validation cushion and tabulates, per
configuration, the punch force at matched indentations (``fractions`` of the height), the
surface displacement at the 402 HCA nodes at full depth (every surface net of the study
keeps them first: level 1 is the 1-to-4 refinement projected on the superquadric), the
Newton iterations and the wall time. The differences are relative to the last (finest) row:
``force_<pct>_rel_to_finest`` = F / F_finest - 1, and ``rms_u_rel_to_finest`` the RMS of
the displacement difference at the HCA nodes (control-area weighted) over the RMS of the
finest field. A configuration is ``(mesher, level, order, options)`` with ``options`` the
keyword arguments of the mesher (:func:`reference_fem.meshing.build_solid`).
"""

from __future__ import annotations

import time

import numpy as np
import pandas as pd

from reference_fem.errors import SolverError
from reference_fem.meshing import build_solid
from reference_fem.newton import NewtonOptions
from reference_fem.punch import cushion_punch
from reference_fem.quality import quality_report

#: Newton options of the study: 2.5 % steps on fine meshes may need more iterations
STUDY_OPTIONS = NewtonOptions(max_step_iterations=80)

__all__ = ["STUDY_OPTIONS", "STUDY_CONFIGS", "LARGE_DEFORMATION_REFERENCE",
           "large_deformation_solid", "indentation_study", "study_surface"]

#: The large-deformation reference chosen by the study (docs/FEM.md §3): the HCA net itself,
#: 3 radial layers graded x2, P2, 12 equal steps to 30 % (25,239 DOFs). Its punch force is
#: within about 3 % of the other affordable meshes up to 10 % indentation, 6 % at 15 %,
#: 10 % at 20 % and 15-20 % at 30 % (the band of 2.19-2.87 N spanned by the study's meshes);
#: thinner top layers (5 layers graded x2) invert an element at the patch edge near 16 %.
LARGE_DEFORMATION_REFERENCE = {"mesher": "radial", "n_layers": 3, "grading": 2.0, "order": 2,
                               "n_steps": 12}


def large_deformation_solid(surface_mesh):
    """The solid of :data:`LARGE_DEFORMATION_REFERENCE` on a star-shaped net."""
    opts = {k: LARGE_DEFORMATION_REFERENCE[k] for k in ("n_layers", "grading")}
    return build_solid(surface_mesh, LARGE_DEFORMATION_REFERENCE["mesher"], **opts)

#: the study of docs/FEM.md (coarse to fine; the last row is the comparison base). TetGen
#: meshes of the same DOF count factorise 2.4x denser than the layered ones (35.7k DOFs:
#: nnz(L+U) 7.1e7 against 3.0e7, 104 s against 18 s per SuperLU factorisation), so the
#: refined TetGen rows were left out of the affordable study.
STUDY_CONFIGS = (
    ("tetgen", 0, 2, {}),
    ("radial", 0, 2, {"n_layers": 3, "grading": 2.0}),
    ("radial", 0, 2, {"n_layers": 4, "grading": 2.0}),
    ("radial", 0, 2, {"n_layers": 5, "grading": 2.0}),
    ("radial", 1, 2, {"n_layers": 2, "grading": 2.0}),
)


def study_surface(level: int):
    """The cushion net at refinement ``level`` (0 = the 402-node HCA net, nodes kept first)."""
    from heatsim.geometry.shapes import Superquadric, superquadric_trimesh

    s = superquadric_trimesh()
    proj = Superquadric().project_radially
    for _ in range(int(level)):
        s = s.refined(project=proj)
    return s


def indentation_study(configs=STUDY_CONFIGS, fraction: float = 0.3, n_steps: int = 12,
                      fractions=(0.05, 0.10, 0.20, 0.30), material_model="neo_hookean",
                      mode: str = "frictionless", material=None,
                      options: NewtonOptions = STUDY_OPTIONS,
                      log=None) -> pd.DataFrame:
    """Punch force and surface field per discretisation (module docstring).

    ``fractions`` must be reached by the equal steps (k * fraction / n_steps). Columns:
    mesher, level, order, options, n_surface, n_tets, n_dofs, max_tets_per_node,
    min_dihedral_deg, force_<pct> (N), iterations (total), max_iterations_step, seconds,
    stopped (the SolverError text, or ""), then the ``*_rel_to_finest`` columns. ``log``
    (a callable) receives each row as it is done.
    """
    s0 = study_surface(0)
    n0 = s0.n_nodes
    area = np.asarray(s0.control_areas())
    steps = [int(round(f / fraction * n_steps)) for f in fractions]
    rows, fields = [], []
    surfaces = {}
    for mesher, level, order, opts in configs:
        if level not in surfaces:
            surfaces[level] = study_surface(level)
        t0 = time.perf_counter()
        solid = build_solid(surfaces[level], mesher, **opts)
        q = quality_report(solid)
        row = {"mesher": mesher, "level": level, "order": order, "options": repr(opts),
               "n_surface": surfaces[level].n_nodes, "n_tets": solid.n_tets,
               "max_tets_per_node": q["max_tets_per_node"],
               "min_dihedral_deg": q["min_dihedral_deg"]}
        try:
            r = cushion_punch(fraction, mode, material_model, order, n_steps, solid=solid,
                              material=material, options=options, partial=True)
            row["n_dofs"] = r.n_dofs
            for f, k in zip(fractions, steps, strict=True):
                row[f"force_{round(100 * f)}"] = float(r.force[k]) if k < len(r.force) else np.nan
            row["iterations"] = int(r.newton_iterations.sum())
            row["max_iterations_step"] = int(r.newton_iterations.max())
            row["stopped"] = r.info["stopped"] or ""
            complete = len(r.force) == n_steps + 1
            fields.append(r.surface_displacement[-1][:n0] if complete else None)
        except SolverError as exc:  # nothing converged at all
            row["stopped"] = str(exc)
            fields.append(None)
        row["seconds"] = time.perf_counter() - t0
        rows.append(row)
        if log is not None:
            log(row)
    df = pd.DataFrame(rows)
    for f in fractions:
        col = f"force_{round(100 * f)}"
        if col in df:
            df[f"{col}_rel_to_finest"] = df[col] / df[col].iloc[-1] - 1.0
    ref = fields[-1]
    if ref is not None:
        norm = np.sqrt((area * (ref**2).sum(1)).sum() / area.sum())
        df["rms_u_rel_to_finest"] = [
            np.sqrt((area * ((u - ref) ** 2).sum(1)).sum() / area.sum()) / norm
            if u is not None else np.nan for u in fields]
    return df
