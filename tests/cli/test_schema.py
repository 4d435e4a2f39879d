"""``sosccm schema``: the JSON Schema of a system file, generated from the validator.

The schema must accept what the validator accepts (every shipped example,
and the fully written-out form ``SystemSpec.to_dict`` gives), refuse an
unknown key at every level as the validator does, and be exactly what is
published in ``docs/system-file.schema.json``.
"""

from __future__ import annotations

import copy
import json
from pathlib import Path

import pytest

from sosccm.cli import main
from sosccm.cli.schema import STATE, VALUES, domain_keys, system_file_schema
from sosccm.systemfile import (
    SECTION_KEYS,
    SystemFileError,
    load_system_file,
    load_yaml_text,
    parse_system_dict,
)

jsonschema = pytest.importorskip(
    "jsonschema", reason="jsonschema (a dependency of nbformat, in the dev extra) is not installed"
)

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = sorted((ROOT / "examples" / "systems").glob("*.yaml"))
PUBLISHED = ROOT / "docs" / "system-file.schema.json"


@pytest.fixture(scope="module")
def validator():
    schema = system_file_schema()
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


def _errors(validator, data) -> list[str]:
    return [f"{list(e.absolute_path)}: {e.message}" for e in validator.iter_errors(data)]


def test_examples_exist():
    assert len(EXAMPLES) >= 6


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.name)
def test_every_example_is_accepted(path, validator):
    data = load_yaml_text(path.read_text(), str(path))
    assert _errors(validator, data) == []
    # ... and its validated form with every default written out.
    assert _errors(validator, load_system_file(path).to_dict()) == []


def _ccm3() -> dict:
    return load_yaml_text((ROOT / "examples" / "systems" / "ccm3.yaml").read_text())


@pytest.mark.parametrize(
    "where",
    [(), ("metric",), ("solver",), ("simulation",), ("domain", "box"), ("metric", "lambda")],
)
def test_an_unknown_key_is_refused_by_both(where, validator):
    data = _ccm3()
    node = data
    for key in where:
        if key == "lambda":
            node["lambda"] = {"maximize": True, "upper": 2.0}
        node = node[key]
    # A state name is a key of domain.box: there an unknown key is a non-state.
    node["colour" if where != ("domain", "box") else "x9"] = 1
    if where != ("domain", "box"):
        assert any("colour" in e for e in _errors(validator, data)), where
    with pytest.raises(SystemFileError, match="unknown (key|Clarabel setting)"):
        parse_system_dict(copy.deepcopy(data))


def test_wrong_types_and_choices_are_refused(validator):
    for key, value in [
        (("metric", "degree"), "two"),
        (("metric", "objective"), "fastest"),
        (("metric", "form"), "rhoo"),
        (("solver", "name"), "osqp"),
        (("solver", "max_iter"), 0),  # Clarabel's allow-list: an integer >= 1
        (("solver", "max_iters"), 10),  # an SCS setting under Clarabel
        (("states",), "x1"),
        (("domain",), {"box": {"x1": [0, 1]}, "ball": {"radius": 1}}),
    ]:
        data = _ccm3()
        node = data
        for k in key[:-1]:
            node = node[k]
        node[key[-1]] = value
        assert _errors(validator, data), key
        with pytest.raises(SystemFileError):
            parse_system_dict(data)


def test_solver_settings_follow_the_named_solver(validator):
    data = _ccm3()
    data["solver"] = {"name": "scs", "max_iters": 2000, "memory_budget": "2 GiB"}
    assert _errors(validator, data) == []
    data["solver"] = {"max_iter": 50}  # no name: Clarabel
    assert _errors(validator, data) == []


def test_every_validator_key_has_a_type_and_no_type_is_stray():
    tables = {**SECTION_KEYS, **domain_keys()}
    keys = {f"{p}.{k}" if p else k for p, (req, opt) in tables.items() for k in (*req, *opt)}
    keys |= {p for p in tables if p}
    assert keys == set(VALUES)
    assert domain_keys()["domain.box"] == ((STATE,), ())
    assert domain_keys()["domain.ball"] == (("radius",), ("center",))


def test_the_published_schema_is_the_generated_one():
    assert json.loads(PUBLISHED.read_text()) == system_file_schema(), (
        "regenerate: sosccm schema > docs/system-file.schema.json"
    )


def test_the_command_prints_the_schema(capsys):
    assert main(["schema"]) == 0
    assert json.loads(capsys.readouterr().out) == system_file_schema()


def test_the_command_has_help(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["schema", "--help"])
    assert exc.value.code == 0 and "JSON Schema" in capsys.readouterr().out
