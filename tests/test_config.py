"""Config loading: every bad key, type or value is a ConfigError naming it; the hash is stable."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from crl2rt.config import condition_names, load_config, schema_rows
from crl2rt.errors import ConfigError


def test_six_conditions_ship_with_their_frequencies_and_loads():
    assert condition_names() == ["load1-20hz", "load1-40hz", "load1-60hz",
                                 "load2-20hz", "load2-40hz", "load2-60hz"]
    c = load_config(condition="load2-40hz").condition
    assert (c.frequency_hz, c.yaw_mechanism) == (40.0, True)


def test_for_controller_names_the_controller_in_the_loop_and_in_the_hash(cfg):
    assert cfg.edge.controller == "pid" and cfg.for_controller("pid") is cfg
    apid = cfg.for_controller("apid")
    assert apid.edge.controller == "apid" and apid.hash() != cfg.hash()
    with pytest.raises(ConfigError, match=r"edge\.controller"):
        cfg.for_controller("lqr")


def test_unknown_key_names_the_key_and_lists_valid_ones():
    with pytest.raises(ConfigError) as err:
        load_config(overrides={"sim.integrater": "fast"})
    assert "sim.integrater" in str(err.value) and "integrator" in str(err.value)


def test_wrong_type_names_key_and_value():
    with pytest.raises(ConfigError, match=r"sim.substeps.*'many'.*integer"):
        load_config(overrides={"sim.substeps": "many"})


def test_out_of_range_value_says_what_is_valid():
    with pytest.raises(ConfigError, match=r"plant.inertia.J_WYY.*-1.0.*> 0"):
        load_config(overrides={"plant.inertia.J_WYY": -1.0})


def test_bad_choice_lists_valid_choices():
    with pytest.raises(ConfigError, match=r"radau"):
        load_config(overrides={"sim.integrator": "euler"})


def test_unknown_condition_lists_valid_conditions():
    with pytest.raises(ConfigError, match="load1-20hz"):
        load_config(condition="load3-10hz")


def test_missing_key_is_an_error(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text("seed: 0\n")
    with pytest.raises(ConfigError, match="is missing"):
        load_config(path)


def test_non_positive_definite_mass_matrix_is_refused():
    with pytest.raises(ConfigError, match="positive definite"):
        load_config(overrides={"plant.inertia.J_WYZ": 1e-6})


def test_guard_audits_too_short_or_too_frequent_are_refused():
    with pytest.raises(ConfigError, match=r"edge\.guard_audit_steps.*100.*>= guard_window_steps"):
        load_config(overrides={"edge.guard_audit_steps": 100})
    with pytest.raises(ConfigError, match=r"edge\.guard_audit_every_steps.*3000.*4000"):
        load_config(overrides={"edge.guard_audit_every_steps": 3000})
    load_config(overrides={"edge.guard_audit_every_steps": 0, "edge.guard_audit_steps": 0})


def test_bool_is_not_accepted_as_number():
    with pytest.raises(ConfigError, match="expected a number"):
        load_config(overrides={"plant.motor.const_motor": True})


def test_an_exponent_without_a_dot_is_a_number_and_other_strings_are_not():
    # YAML 1.1 (PyYAML) reads 6e-6 as the string "6e-6": `--set learner.actor_lr=6e-6` and a
    # config file with `actor_lr: 6e-6` must still mean the number
    cfg = load_config(overrides={"learner.actor_lr": yaml.safe_load("6e-6")})
    assert cfg.learner.actor_lr == 6e-6
    for bad in ("6e", "e-6", "six", "1e-6x"):
        with pytest.raises(ConfigError, match="expected a number"):
            load_config(overrides={"learner.actor_lr": bad})


def test_hash_is_stable_and_changes_with_any_value():
    a, b = load_config(), load_config()
    assert a.hash() == b.hash() and len(a.hash()) == 16
    assert a.replace(**{"seed": 1}).hash() != a.hash()


def test_config_is_frozen(cfg):
    with pytest.raises(AttributeError):
        cfg.sim.dt = 1.0


def test_every_parameter_has_a_source():
    rows = schema_rows()
    assert rows and all(source for _, _, source in rows)


def test_a_yaml_syntax_error_names_the_file_line_and_column(tmp_path):
    path = tmp_path / "broken.yaml"
    path.write_text("seed: 0\nsim:\n  dt: [0.0005\n  substeps: 4\n")
    with pytest.raises(ConfigError) as err:
        load_config(path)
    text = str(err.value)
    assert str(path) in text and "line 4, column 11" in text and "<unicode string>" not in text


def test_a_condition_name_given_as_a_path_says_how_to_ask_for_the_condition():
    with pytest.raises(ConfigError, match=r"no such config file; did you mean condition='load2-40hz'"):
        load_config("load2-40hz")


def test_condition_and_overrides_are_keyword_only():
    with pytest.raises(TypeError):
        load_config(None, "load2-40hz")  # type: ignore[misc]


def test_schema_never_imports_the_loader():
    """No cycle: schema and loader both build through validate; schema has no import of loader."""
    import ast

    from crl2rt.config import schema

    tree = ast.parse(Path(schema.__file__).read_text())
    imported = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
    imported |= {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    assert "crl2rt.config.loader" not in imported and "crl2rt.config.validate" in imported
