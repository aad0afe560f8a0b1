"""Every name the packages exported before the renovation still imports from the top level.

The lists are the ``__all__`` of ``heatsim``, ``reference_fem`` and ``experiments`` at commit
0ba5af5 (the flat layout). Two names moved to the package that raises them and stay importable
from ``heatsim`` with a DeprecationWarning naming the new home.
"""

from __future__ import annotations

import importlib

import pytest

OLD_EXPORTS = {
    "heatsim": [
        "SurfaceMesh", "GridMesh", "heat_operator", "explicit_heat_bound", "make_heat_solve",
        "CLOSURES", "register", "ModelParameters", "ModelOptions", "ForceRamp", "StepHold",
        "DisplacementControl", "Trajectory", "HeatAnalogyModel", "FusedStepper",
        "HapticSession", "HapticInterface", "ActiveRegion", "HeatsimError", "MeshError",
        "ParameterError", "TimeStepError", "StabilityError", "SolverError", "SceneError",
        "MeshQualityWarning", "DriftWarning", "PointLoadWarning",
    ],
    "reference_fem": [
        "SolidMesh", "radial_solid", "extruded_plate", "solid_from_file", "to_skfem",
        "quality_report", "Material", "ElasticityAssembler", "svk_second_pk", "svk_first_pk",
        "svk_energy_density", "svk_uniaxial_stress", "svk_uniaxial_lateral_stretch",
        "svk_hydrostatic_stretch", "ContactPatch", "contact_patch", "ForceLoad",
        "DisplacementLoad", "PointLoad", "BoundaryConditions", "boundary_conditions",
        "vector_basis", "linear_stiffness", "rigid_body_modes", "solve_constrained",
        "solve_linear", "NewtonOptions", "newton_path", "limit_load_factor", "solve_svk",
        "FEMResult", "REFERENCE", "reference_solid",
    ],
    "experiments": [
        "Scene", "load_scene", "SCHEMA", "Field", "Sweep", "load_sweep", "RunResult",
        "run_scene", "execute_run", "run_sweep", "summary_table", "collect_metadata",
        "ResultStore", "field_errors", "curve_l2_error", "stiffness_ratio",
        "nonlinearity_index", "check_golden", "update_golden", "write_report", "reproduce",
    ],
}
MOVED = {"SceneError": "experiments.errors", "PointLoadWarning": "reference_fem.errors"}


@pytest.mark.parametrize(("package", "name"),
                         [(p, n) for p, names in OLD_EXPORTS.items() for n in names])
def test_old_export_still_imports_from_the_top_level(package, name):
    mod = importlib.import_module(package)
    if package == "heatsim" and name in MOVED:
        with pytest.warns(DeprecationWarning, match=MOVED[name]):
            obj = getattr(mod, name)
        assert obj is getattr(importlib.import_module(MOVED[name]), name)
    else:
        obj = getattr(mod, name)
    assert obj is not None


def test_an_unknown_name_is_an_attribute_error():
    import heatsim

    with pytest.raises(AttributeError, match="no attribute 'NotAName'"):
        heatsim.NotAName  # noqa: B018
