"""FEM references on scikit-fem: linear elasticity and St Venant-Kirchhoff (docs/FEM.md).

Build a solid whose boundary nodes are a heatsim SurfaceMesh's nodes (``radial_solid``,
``extruded_plate``, ``solid_from_file``), choose supports and a contact patch by surface node
ids, and solve with ``solve_linear`` or ``solve_svk``; both return a ``FEMResult`` whose
surface displacements are in the SurfaceMesh's node order. ``reference_solid`` and
``REFERENCE`` give the discretisation chosen by the convergence study (docs/FEM.md §4);
``reference_fem.bench.run_fem_bench`` and ``reference_fem.convergence`` hold the benchmark
and the studies. The peers a practitioner would pick instead: ``CondensedLinear`` (the
precomputed surface compliance, "condensed_linear") and co-rotational FEM
(``solve_corotational``, the stateful ``Corotational``; "fem_corotational").
"""

from reference_fem.condensed import CondensedLinear
from reference_fem.convergence import REFERENCE, reference_solid
from reference_fem.corotational import CorotationalAssembler, polar_rotation
from reference_fem.corotational_model import Corotational
from reference_fem.corotational_solve import (
    CorotationalOptions,
    corotational_path,
    implicit_step,
    solve_corotational,
)
from reference_fem.errors import PointLoadWarning, SolverError
from reference_fem.linear import linear_stiffness, rigid_body_modes, solve_constrained, solve_linear
from reference_fem.loads import (
    BoundaryConditions,
    ContactPatch,
    DisplacementLoad,
    ForceLoad,
    PointLoad,
    boundary_conditions,
    contact_patch,
    vector_basis,
)
from reference_fem.materials import (
    ElasticityAssembler,
    Material,
    svk_energy_density,
    svk_first_pk,
    svk_hydrostatic_stretch,
    svk_second_pk,
    svk_uniaxial_lateral_stretch,
    svk_uniaxial_stress,
)
from reference_fem.quality import quality_report
from reference_fem.result import FEMResult
from reference_fem.solid import SolidMesh, extruded_plate, radial_solid, solid_from_file, to_skfem
from reference_fem.svk import NewtonOptions, limit_load_factor, newton_path, solve_svk

__all__ = [
    "SolidMesh",
    "radial_solid",
    "extruded_plate",
    "solid_from_file",
    "to_skfem",
    "quality_report",
    "Material",
    "ElasticityAssembler",
    "svk_second_pk",
    "svk_first_pk",
    "svk_energy_density",
    "svk_uniaxial_stress",
    "svk_uniaxial_lateral_stretch",
    "svk_hydrostatic_stretch",
    "ContactPatch",
    "contact_patch",
    "ForceLoad",
    "DisplacementLoad",
    "PointLoad",
    "BoundaryConditions",
    "boundary_conditions",
    "vector_basis",
    "linear_stiffness",
    "rigid_body_modes",
    "solve_constrained",
    "solve_linear",
    "NewtonOptions",
    "newton_path",
    "limit_load_factor",
    "solve_svk",
    "FEMResult",
    "REFERENCE",
    "reference_solid",
    "SolverError",
    "PointLoadWarning",
    "CondensedLinear",
    "CorotationalAssembler",
    "polar_rotation",
    "CorotationalOptions",
    "corotational_path",
    "implicit_step",
    "solve_corotational",
    "Corotational",
]
