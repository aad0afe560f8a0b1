"""FEM references on scikit-fem: linear, St Venant-Kirchhoff and neo-Hookean (docs/FEM.md).

Build a solid whose boundary nodes are a heatsim SurfaceMesh's nodes (``radial_solid``,
``tetgen_solid``, ``extruded_plate``, ``solid_from_file``, ``solid_from_arrays``), choose
supports (``Support`` for components and prescribed displacements) and a contact patch by
surface node ids, and solve with ``solve_linear``, ``solve_svk``, ``solve_neo_hookean`` or
``solve_nonlinear(material_model=...)``; each returns a ``FEMResult`` whose surface
displacements are in the SurfaceMesh's node order (and ``displacement_at`` any point).
``punch_curve`` is the rigid-punch indentation under displacement control;
``large_deformation.indentation_study`` the mesh study at 30 % compression.
``reference_solid`` and
``REFERENCE`` give the discretisation chosen by the convergence study (docs/FEM.md §4);
``reference_fem.bench.run_fem_bench`` and ``reference_fem.convergence`` hold the benchmark
and the studies. The peers a practitioner would pick instead: ``CondensedLinear`` (the
precomputed surface compliance, "condensed_linear") and co-rotational FEM
(``solve_corotational``, the stateful ``Corotational``; "fem_corotational").
"""

from reference_fem.assembler import ElasticityAssembler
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
from reference_fem.laws import (
    LAWS,
    ConstitutiveLaw,
    LinearLaw,
    NeoHookean,
    SaintVenantKirchhoff,
    TangentTerms,
    get_law,
    register_law,
)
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
    Material,
    neo_hookean_hydrostatic_stretch,
    neo_hookean_uniaxial_lateral_stretch,
    neo_hookean_uniaxial_stress,
    svk_energy_density,
    svk_first_pk,
    svk_hydrostatic_stretch,
    svk_second_pk,
    svk_uniaxial_lateral_stretch,
    svk_uniaxial_stress,
)
from reference_fem.meshing import MESHERS, build_solid, tetgen_solid
from reference_fem.newton import NewtonOptions, limit_load_factor, newton_path
from reference_fem.nonlinear import solve_neo_hookean, solve_nonlinear
from reference_fem.punch import PUNCH_MODES, cushion_punch, punch_curve
from reference_fem.quality import quality_report
from reference_fem.result import FEMResult
from reference_fem.solid import (
    SolidMesh,
    extruded_plate,
    radial_solid,
    solid_from_arrays,
    solid_from_file,
    to_skfem,
)
from reference_fem.supports import BodyForce, Pressure, Support, SurfaceTraction
from reference_fem.svk import solve_svk

__all__ = [
    "SolidMesh",
    "radial_solid",
    "extruded_plate",
    "solid_from_file",
    "solid_from_arrays",
    "tetgen_solid",
    "build_solid",
    "MESHERS",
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
    "neo_hookean_hydrostatic_stretch",
    "neo_hookean_uniaxial_lateral_stretch",
    "neo_hookean_uniaxial_stress",
    "ConstitutiveLaw",
    "TangentTerms",
    "LinearLaw",
    "SaintVenantKirchhoff",
    "NeoHookean",
    "LAWS",
    "register_law",
    "get_law",
    "ContactPatch",
    "contact_patch",
    "ForceLoad",
    "DisplacementLoad",
    "PointLoad",
    "Support",
    "SurfaceTraction",
    "Pressure",
    "BodyForce",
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
    "solve_nonlinear",
    "solve_neo_hookean",
    "punch_curve",
    "cushion_punch",
    "PUNCH_MODES",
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
