"""ailc schema: the shipped JSON Schemas are current, every shipped config names and passes its schema,
and the schema refuses what the loader refuses."""

from __future__ import annotations

import copy
import json
import subprocess
import sys
from pathlib import Path

import jsonschema
import pytest
import yaml
from conftest import CONFIGS, cli_output
from typer.testing import CliRunner

from ailc_cli.cli import app
from ailc_cli.config.loader import config_from_dict, resolve_references
from ailc_cli.controllers import CONTROLLERS
from ailc_cli.errors import AilcUserError
from ailc_cli.json_schema import FILE_TYPES, build_schema, schema_text
from ailc_cli.plants import PLANTS

SCHEMAS = CONFIGS / "schemas"
REGENERATE = "ailc schema --write configs/schemas"
SHIPPED = {
    "experiment": sorted(CONFIGS.glob("*.yaml")),
    "robot": sorted((CONFIGS / "robots").glob("*.yaml")),
    "sweep": sorted((CONFIGS / "sweeps").glob("*.yaml")) + sorted((CONFIGS / "compare").rglob("*.yaml")),
}


def _validator(file_type: str) -> jsonschema.protocols.Validator:
    schema = json.loads((SCHEMAS / f"{file_type}.schema.json").read_text())
    cls = jsonschema.validators.validator_for(schema)
    cls.check_schema(schema)
    return cls(schema)


@pytest.mark.parametrize("file_type", FILE_TYPES)
def test_shipped_schema_is_current(file_type):
    shipped = (SCHEMAS / f"{file_type}.schema.json").read_text(encoding="utf-8")
    assert shipped == schema_text(file_type, shipped_only=True), (
        f"configs/schemas/{file_type}.schema.json is stale: regenerate it with '{REGENERATE}'"
    )
    # what `ailc schema TYPE` prints is the shipped file, byte for byte (so `> FILE` regenerates it too); in its
    # own process, since this one may hold kinds that other tests registered
    ailc = Path(sys.executable).with_name("ailc")
    result = subprocess.run([str(ailc), "schema", file_type], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0 and result.stdout == shipped


def test_every_shipped_config_names_its_schema_on_its_first_line():
    assert all(SHIPPED.values())
    for file_type, files in SHIPPED.items():
        for path in files:
            first = path.read_text(encoding="utf-8").splitlines()[0]
            prefix = "# yaml-language-server: $schema="
            assert first.startswith(prefix), path
            target = (path.parent / first[len(prefix) :]).resolve()
            assert target == (SCHEMAS / f"{file_type}.schema.json").resolve(), path


@pytest.mark.parametrize("file_type", FILE_TYPES)
def test_every_shipped_file_passes_its_schema(file_type):
    v = _validator(file_type)
    for path in SHIPPED[file_type]:
        raw = yaml.safe_load(path.read_text(encoding="utf-8"))
        errors = [f"{'.'.join(map(str, e.absolute_path))}: {e.message}" for e in v.iter_errors(raw)]
        assert not errors, (path, errors[:3])
        if file_type == "experiment":  # the resolved form (plant: {from: ...} replaced by the robot's block)
            resolved = resolve_references(raw, path.parent, str(path))
            assert not list(v.iter_errors(resolved)), path
            config_from_dict(resolved, str(path))  # and the loader agrees


def _refs_with_siblings(node) -> list:
    if isinstance(node, dict):
        here = [sorted(node)] if "$ref" in node and len(node) > 1 else []
        return here + [x for v in node.values() for x in _refs_with_siblings(v)]
    if isinstance(node, list):
        return [x for v in node for x in _refs_with_siblings(v)]
    return []


@pytest.mark.parametrize("file_type", FILE_TYPES)
def test_schemas_are_draft_7_for_the_yaml_language_server(file_type):
    schema = json.loads((SCHEMAS / f"{file_type}.schema.json").read_text())
    assert schema["$schema"] == "http://json-schema.org/draft-07/schema#"
    assert jsonschema.validators.validator_for(schema) is jsonschema.Draft7Validator
    assert _refs_with_siblings(schema) == []  # draft 7 ignores a $ref's siblings
    text = json.dumps(schema)
    for newer in ("prefixItems", "unevaluatedProperties", "dependentRequired", "dependentSchemas", "$anchor"):
        assert f'"{newer}"' not in text, newer


def test_the_unions_list_every_shipped_kind_with_kind_as_const():
    schema = build_schema("experiment", shipped_only=True)
    defs = schema["$defs"]

    def kinds(prop):
        out = set()
        for branch in schema["properties"][prop]["anyOf"]:
            ref = branch.get("$ref") or (branch.get("allOf") or [{}])[0].get("$ref")
            if ref:
                out.add(defs[ref.rsplit("/", 1)[-1]]["properties"]["kind"]["const"])
        return out

    shipped = lambda reg: {n for n, k in reg.items() if k.config.__module__.startswith("ailc_cli.")}  # noqa: E731
    assert kinds("plant") == shipped(PLANTS) and len(kinds("plant")) >= 3
    assert kinds("controller") == shipped(CONTROLLERS)
    sim = defs["Simulation"]["properties"]
    assert sim["dt"]["default"] == 2.5e-5 and "RK4 step" in sim["dt"]["description"]


def _paper() -> dict:
    return yaml.safe_load((CONFIGS / "paper.yaml").read_text(encoding="utf-8"))


def _set(raw: dict, dotted: str, value) -> dict:
    raw = copy.deepcopy(raw)
    node = raw
    *head, last = dotted.split(".")
    for key in head:
        node = node.setdefault(key, {})
    node[last] = value
    return raw


@pytest.mark.parametrize(
    "dotted, value",
    [
        ("simulation.dt", -1.0),  # PositiveFloat
        ("simulation.iterations", 0),  # PositiveInt
        ("controller.adaptation.gamma1", 2.0),  # le=1
        ("controller.adaptation.betta1", 5.0),  # a typo: extra="forbid"
        ("controller.kind", "pid_of_my_dreams"),  # no such controller kind
        ("plant.kind", "scara"),  # no such plant kind
        ("plant.links", [{"a": 1.0}]),  # serial_dh's field in the default two-link block
        ("plant.m1", "heavy"),  # a string for a number
        ("initial_conditions.then", "shuffle"),  # not one of the Literal choices
    ],
)
def test_schema_refuses_what_the_loader_refuses(dotted, value):
    bad = _set(_paper(), dotted, value)
    v = _validator("experiment")
    assert list(v.iter_errors(bad)), dotted
    with pytest.raises((AilcUserError, ValueError)):
        config_from_dict(bad, "bad.yaml")


def test_a_serial_dh_block_must_name_its_kind():
    robot = yaml.safe_load((CONFIGS / "robots" / "puma560.yaml").read_text())
    v = _validator("robot")
    assert not list(v.iter_errors(robot))
    del robot["plant"]["kind"]
    assert list(v.iter_errors(robot))  # the loader would read it as two_link_planar, and fail


def test_schema_command_prints_each_type_and_refuses_others():
    runner = CliRunner()
    result = runner.invoke(app, ["schema"])
    assert result.exit_code == 0, cli_output(result)
    assert json.loads(result.stdout) == build_schema("experiment")
    for t in FILE_TYPES:
        result = runner.invoke(app, ["schema", t])
        assert result.exit_code == 0 and json.loads(result.stdout) == build_schema(t)
    result = runner.invoke(app, ["schema", "plant"])
    out = cli_output(result, collapse=True)
    assert result.exit_code == 2 and "experiment, sweep, robot" in out and "Traceback" not in out


def test_write_regenerates_the_shipped_files(tmp_path: Path):
    result = CliRunner().invoke(app, ["schema", "--write", str(tmp_path)])
    assert result.exit_code == 0, cli_output(result)
    for t in FILE_TYPES:
        assert (tmp_path / f"{t}.schema.json").read_text() == (SCHEMAS / f"{t}.schema.json").read_text()


@pytest.mark.parametrize("file_type", FILE_TYPES)
def test_every_field_has_a_description(file_type):
    """What an editor shows on hover: every property of every block says what it is."""
    schema = build_schema(file_type, shipped_only=True)
    models = {"(top)": schema, **schema.get("$defs", {})}
    missing = [f"{name}.{key}" for name, m in models.items() for key, p in m.get("properties", {}).items()]
    missing = [k for k in missing if "description" not in models[k.split(".")[0]]["properties"][k.split(".", 1)[1]]]
    assert not missing, missing
