"""Indentation by a rigid punch under displacement control (docs/FEM.md §4, issue 12).

The punch is the contact patch (:func:`reference_fem.loads.contact_patch`) pushed a depth d
along -z: its nodes are prescribed either in the axial component only (``"frictionless"``:
they slide freely sideways, ``DisplacementLoad(components="direction")``) or fully
(``"bonded"``: ``components="full"``). The force is the reaction on the patch DOFs. Under
displacement control a force maximum (the SVK softening under the punch) is passed: the
path goes on while the tangent of the free DOFs stays regular; when it does not (the
material itself is past SVK's compressive limit stretch 1/sqrt(3)), Newton stops with a
SolverError naming the load step and the smallest principal stretch reached, and
``punch_curve(..., partial=True)`` returns the converged part of the curve instead.

:func:`cushion_punch` poses the validation cushion (the 402-node superquadric net,
a = (5, 5, 4) cm, eps = (0.7, 0.7), bottom rings supported, the top pole's default patch)
on a given solid (default :func:`reference_fem.convergence.reference_solid`).
"""

from __future__ import annotations

import time

import numpy as np

from reference_fem.errors import ParameterError, SolverError
from reference_fem.loads import DisplacementLoad, boundary_conditions, vector_basis
from reference_fem.newton import DEFAULT_OPTIONS, NewtonOptions, newton_path
from reference_fem.nonlinear import path_result

__all__ = ["PUNCH_MODES", "punch_curve", "cushion_punch", "force_peak"]

#: punch mode -> DisplacementLoad components
PUNCH_MODES = {"frictionless": "direction", "bonded": "full"}


def force_peak(force: np.ndarray) -> int | None:
    """Index of the force maximum when the force falls after it (a load maximum), else None."""
    f = np.asarray(force, dtype=np.float64)
    k = int(np.argmax(f))
    return k if k < len(f) - 1 and f[-1] < f[k] else None


def punch_curve(solid, material, supports, patch, depth: float, mode: str = "frictionless",
                material_model="neo_hookean", order: int = 2, n_steps: int = 30,
                options: NewtonOptions = DEFAULT_OPTIONS, partial: bool = False):
    """Force against indentation of a rigid punch pushed ``depth`` (m, > 0) along -z.

    ``mode``: ``"frictionless"`` or ``"bonded"`` (module docstring); ``n_steps`` equal
    displacement steps. Returns a FEMResult (model ``"fem_<law>"``) whose ``force`` is the
    patch reaction along -z (N) and ``displacement`` the indentation (m); ``info`` adds
    ``force_peak`` (step index of a load maximum, or None), ``mode``, ``depth`` and, with
    ``partial=True`` after a failure, ``stopped`` (the SolverError text) with the curve cut
    at the last converged step. Without ``partial`` the SolverError propagates.
    """
    from reference_fem.assembler import ElasticityAssembler
    from reference_fem.laws import get_law

    if mode not in PUNCH_MODES:
        raise ParameterError(f"punch mode must be one of {sorted(PUNCH_MODES)}, got {mode!r}")
    if not (np.isfinite(depth) and depth > 0):
        raise ParameterError(f"punch depth must be > 0 m, got {depth}")
    if int(n_steps) < 1:
        raise ParameterError(f"n_steps must be >= 1, got {n_steps}")
    t0 = time.perf_counter()
    law = get_law(material_model, material)
    basis = vector_basis(solid, order)
    bc = boundary_conditions(solid, basis, supports, patch,
                             DisplacementLoad((0.0, 0.0, -float(depth)), PUNCH_MODES[mode]))
    asm = ElasticityAssembler(basis, law)
    s = np.linspace(0.0, 1.0, int(n_steps) + 1)
    stopped = None
    try:
        path = newton_path(asm, bc, s[1:], basis, options)
    except SolverError as exc:
        if not partial or not getattr(exc, "partial", None) or not exc.partial["u"]:
            raise
        path, stopped = exc.partial, str(exc)
        s = s[: len(path["u"]) + 1]
    res = path_result(solid, basis, bc, path, s, f"fem_{law.name}", order, options,
                      time.perf_counter() - t0)
    res.info.update({"force_peak": force_peak(res.force), "mode": mode, "depth": float(depth),
                     "stopped": stopped})
    return res


def cushion_punch(fraction: float = 0.3, mode: str = "frictionless",
                  material_model="neo_hookean", order: int = 2, n_steps: int = 30,
                  solid=None, material=None, options: NewtonOptions = DEFAULT_OPTIONS,
                  partial: bool = False, radius: float | None = None):
    """The validation cushion indented to ``fraction`` of its height (module docstring).

    ``material`` defaults to E = 5 kPa, nu = 0.45; ``solid`` to the reference solid of the
    402-node net (any solid whose surface keeps those nodes first works: a refined net's
    patch is chosen by ``radius``, default the level-0 default patch's extent).
    """
    from heatsim.geometry.shapes import superquadric_trimesh, support_bottom, top_node
    from reference_fem.convergence import reference_solid
    from reference_fem.loads import contact_patch
    from reference_fem.materials import Material

    material = Material(5.0e3, 0.45) if material is None else material
    base = superquadric_trimesh()
    solid = reference_solid(base) if solid is None else solid
    surf = solid.surface
    height = float(np.ptp(np.asarray(base.points)[:, 2]))
    if radius is None and len(surf.points) != len(base.points):
        p0 = contact_patch(base, top_node(base))
        radius = float(np.linalg.norm(base.points[p0.nodes] - base.points[p0.node], axis=1).max())
    patch = contact_patch(surf, top_node(surf), radius=radius)
    return punch_curve(solid, material, support_bottom(surf), patch, fraction * height, mode,
                       material_model, order, n_steps, options, partial)
