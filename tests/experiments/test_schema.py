"""Scene validation: unknown keys with suggestions, types, ranges, NaN, units, presets."""

from __future__ import annotations

import math

import pytest

from experiments.errors import SceneError
from experiments.scene.scene import load_scene
from experiments.scene.schema import SCHEMA, schema_markdown
from experiments.scene.units import KGF
from heatsim.errors import ParameterError


def _err(data) -> str:
    with pytest.raises(SceneError) as ei:
        load_scene(data)
    return str(ei.value)


def test_scene_error_is_a_parameter_error():
    assert issubclass(SceneError, ParameterError)


def test_unknown_key_names_it_and_suggests_the_closest():
    msg = _err({"model": {"dampng": 4.0}})
    assert "model.dampng" in msg
    assert "did you mean 'model.damping'" in msg


def test_unknown_section_suggests_the_closest():
    msg = _err({"modle": {"damping": 4.0}})
    assert "modle" in msg
    assert "did you mean 'model'" in msg


def test_wrong_type_names_key_and_allowed():
    msg = _err({"model": {"damping": "ten"}})
    assert "model.damping" in msg
    assert "[0, inf)" in msg
    assert "'ten'" in msg
    msg = _err({"geometry": {"n_u": 20.5}})
    assert "geometry.n_u" in msg
    assert "integer" in msg
    msg = _err({"load": {"unload": 1}})
    assert "load.unload" in msg
    assert "true or false" in msg


@pytest.mark.parametrize(("data", "key", "rng"), [
    ({"model": {"mass": -1.0}}, "model.mass", "(0, inf)"),
    ({"material": {"nu": 0.5}}, "material.nu", "(-1, 0.5)"),
    ({"material": {"nu": -1.0}}, "material.nu", "(-1, 0.5)"),
    ({"supports": {"fraction": 1.5}}, "supports.fraction", "(0, 1)"),
    ({"model": {"conductivity": math.nan}}, "model.conductivity", "(0, inf)"),
    ({"material": {"E": math.inf}}, "material.E", "(0, inf)"),
    ({"geometry": {"a": [0.05, 0.05]}}, "geometry.a", "length 3"),
])
def test_out_of_range_names_key_range_and_value(data, key, rng):
    msg = _err(data)
    assert key in msg
    assert rng in msg


def test_nu_inside_range_is_accepted():
    assert load_scene({"material": {"nu": 0.49}})["material.nu"] == 0.49
    assert load_scene({"material": {"nu": -0.9}})["material.nu"] == -0.9


def test_zero_damping_with_forward_euler_is_rejected_but_ok_with_symplectic():
    msg = _err({"model": {"damping": 0.0}})
    assert "model.damping" in msg
    assert "forward_euler" in msg
    assert "§5" in msg
    sc = load_scene({"model": {"damping": 0.0, "integrator": "symplectic_euler"}})
    assert sc["model.damping"] == 0.0


def test_bad_choice_suggests_a_value():
    msg = _err({"model": {"heat": "stedy"}})
    assert "model.heat" in msg
    assert "'steady'" in msg


def test_toml_syntax_error_names_file_line_and_column(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text("[model]\ndamping = = 3\n")
    with pytest.raises(SceneError) as ei:
        load_scene(p)
    msg = str(ei.value)
    assert str(p) in msg
    assert "line 2" in msg
    assert "column" in msg


def test_bad_quick_table_is_an_error_even_without_quick():
    msg = _err({"quick": {"load": {"hold": -1.0}}})
    assert "load.hold" in msg
    assert "[quick]" in msg


def test_seed_preset_and_cm_kgf_conversion():
    sc = load_scene({"units": {"preset": "seed"}, "geometry": {"a": [5, 5, 4]},
                     "load": {"peak": 1.1, "rate": 0.1}, "material": {"E": 2.0}})
    assert sc["model.mass"] == pytest.approx(KGF / 0.01, rel=1e-12)  # 1 kgf s^2/cm
    assert sc["model.damping"] == pytest.approx(10 * KGF / 0.01, rel=1e-12)
    assert sc["model.conductivity"] == pytest.approx(0.4e-4, rel=1e-12)
    assert sc["geometry.a"] == pytest.approx([0.05, 0.05, 0.04], rel=1e-12)
    assert sc["load.peak"] == pytest.approx(1.1 * KGF, rel=1e-12)
    assert sc["material.E"] == pytest.approx(2.0 * KGF / 1e-4, rel=1e-12)
    # damping time scale m / gamma is the same in both unit systems
    assert sc["model.mass"] / sc["model.damping"] == pytest.approx(0.1, rel=1e-12)


def test_displacement_control_converts_peak_as_a_length():
    sc = load_scene({"units": {"length": "cm"}, "load": {"control": "displacement",
                                                         "peak": 0.5, "rate": 1.0}})
    assert sc["load.peak"] == pytest.approx(0.005, rel=1e-12)


def test_defaults_are_si_and_not_rescaled_by_units():
    sc = load_scene({"units": {"length": "cm"}})
    assert sc["geometry.a"] == SCHEMA["geometry.a"].default


def test_plane_defaults_and_cross_checks():
    sc = load_scene({"geometry": {"shape": "plane"}})
    assert sc["supports.kind"] == "border"
    assert sc["contact.kind"] == "centre"
    assert "supports.kind" in _err({"geometry": {"shape": "plane"},
                                    "supports": {"kind": "bottom"}})
    assert "model.T0" in _err({"model": {"anisotropy": "literal", "T0": 1.0}})
    assert "model.saturation" in _err({"model": {"saturation": True, "closure": "L"}})


def test_conductivity_map_validation_and_conversion():
    sc = load_scene({"units": {"length": "cm"}, "model": {"conductivity_map": [
        {"shape": "box", "lo": [0, 0, 0], "hi": [1, 2, 3], "factor": 0.01}]}})
    reg = sc["model.conductivity_map"][0]
    assert reg["hi"] == pytest.approx([0.01, 0.02, 0.03], rel=1e-12)
    assert reg["factor"] == 0.01
    msg = _err({"model": {"conductivity_map": [{"shape": "box", "lo": [0, 0, 0],
                                                "hi": [1, 1, 1], "factr": 0.1}]}})
    assert "factr" in msg
    assert "did you mean 'factor'" in msg


def test_dotted_quoted_keys_equal_nested_tables():
    a = load_scene({"model": {"damping": 3.0}})
    b = load_scene({"model.damping": 3.0})
    assert a.run_id == b.run_id


def test_run_id_is_stable_and_sensitive():
    a = load_scene({"model": {"damping": 3.0}})
    assert a.run_id == load_scene({"model": {"damping": 3.0}}).run_id
    assert a.run_id == load_scene({"model": {"damping": 3}}).run_id  # int == float value
    assert a.run_id != load_scene({"model": {"damping": 3.0000001}}).run_id
    assert a.run_id == load_scene({"model": {"damping": 3.0}, "description": "x"}).run_id
    assert len(a.run_id) == 16
    assert int(a.run_id, 16) >= 0


def test_quick_coarsens_and_changes_the_run_id():
    full = load_scene({"geometry": {"n_u": 20}, "quick": {"load": {"hold": 0.5}}})
    quick = load_scene({"geometry": {"n_u": 20}, "quick": {"load": {"hold": 0.5}}}, quick=True)
    assert quick["geometry.n_u"] == 10
    assert quick["load.hold"] == 0.5
    assert full["load.hold"] == 0.0
    assert full.run_id != quick.run_id


def test_schema_doc_is_up_to_date():
    from pathlib import Path

    doc = (Path(__file__).resolve().parents[2] / "docs" / "SCENES.md").read_text()
    assert schema_markdown() in doc, "docs/SCENES.md is stale: regenerate the key table"


def test_study_kinds_are_the_studies():
    """Every value of study.kind has a Study, and every Study a value."""
    from experiments.studies.kinds import STUDIES

    assert set(SCHEMA["study.kind"].choices) == set(STUDIES)
    assert all(s.kind == k and callable(s.run) for k, s in STUDIES.items())


def test_new_keys_at_their_default_keep_the_run_id():
    """study.* and model.relaxation_sweeps leave the run id alone at their defaults, and change
    it when set."""
    from experiments.scene.scene import load_scene

    base = {"geometry": {"shape": "plane"}}
    a = load_scene(base)
    assert load_scene({**base, "study": {"kind": "scene"}}).run_id == a.run_id
    assert load_scene({**base, "study": {"kind": "pareto"}}).run_id != a.run_id
    relax = {**base, "model": {"heat": "relaxation"}}
    assert load_scene({**relax, "model": {"heat": "relaxation", "relaxation_sweeps": 5}}
                      ).run_id != load_scene(relax).run_id
    with pytest.raises(SceneError, match="relaxation_sweeps needs model.heat"):
        load_scene({**base, "model": {"relaxation_sweeps": 5}})
