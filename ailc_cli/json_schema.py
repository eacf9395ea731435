"""JSON Schemas of the three config file types, for editors (``ailc schema``).

An experiment config (``configs/*.yaml``), a robot file (``configs/robots/*.yaml``,
one ``plant:`` block) and a sweep file (``configs/sweeps/*.yaml``). Each is
pydantic's ``model_json_schema`` of the model that validates the file (with
the fields' descriptions and defaults), except that the ``plant`` and
``controller`` blocks, validated at load time by the registry of kinds
(:func:`ailc_cli.plants.plant_kind`, :func:`ailc_cli.controllers.controller_kind`),
become an ``anyOf`` over the registered kinds' models, each with
``kind`` as a ``const`` (the discriminator an editor completes on). A plant
may also be the reference form ``plant: {from: robots/FILE.yaml, ...}``
(:func:`ailc_cli.config.loader.resolve_references`).

The shipped schemas (``configs/schemas/<type>.schema.json``) hold the
kinds shipped with ailc; :func:`write_schemas` regenerates them
(``ailc schema --write configs/schemas``).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from pydantic import BaseModel
from pydantic.json_schema import models_json_schema

from .config.schema import ExperimentConfig
from .errors import AilcUserError
from .registry import CONTROLLERS, PLANTS, Registry
from .sweep.spec import SweepSpec

FILE_TYPES = ("experiment", "sweep", "robot")
#: Draft 7: what the YAML language server (and VS Code's JSON service) implement; pydantic's ``$defs`` are
#: reached by JSON pointer, and no ``$ref`` has siblings (draft 7 ignores them: they go in an ``allOf``).
DRAFT = "http://json-schema.org/draft-07/schema#"

#: The reference form of a plant block (keys beside ``from`` override the robot file's).
PLANT_REFERENCE: dict[str, Any] = {
    "title": "PlantReference",
    "type": "object",
    "description": "plant: {from: robots/FILE.yaml}: the plant block of a robot file, relative to this "
    "config's folder; other keys beside 'from' override the file's",
    "properties": {"from": {"type": "string", "description": "robot file, e.g. robots/puma560.yaml"}},
    "required": ["from"],
    "additionalProperties": True,
}


class SchemaError(AilcUserError):
    """An unknown file type for ``ailc schema``."""


def _kinds(registry: Registry[Any], shipped_only: bool) -> list[type[BaseModel]]:
    return [
        k.config for _, k in sorted(registry.items()) if not shipped_only or k.config.__module__.startswith("ailc_cli.")
    ]


def _branches(models: list[type[BaseModel]], ref: dict[type[BaseModel], Any], default: str) -> list[dict[str, Any]]:
    """One ``$ref`` per kind; a kind other than the loader's default must name its ``kind``."""
    out = []
    for m in models:
        kind = m.model_fields["kind"].default
        out.append(dict(ref[m]) if kind == default else {"allOf": [dict(ref[m])], "required": ["kind"]})
    return out


def _union(refs: list[dict[str, Any]], description: str, extra: Sequence[dict[str, Any]] = ()) -> dict[str, Any]:
    return {"anyOf": [*refs, *extra], "description": description}


def _drop_unreferenced(schema: dict[str, Any]) -> None:
    """Remove ``$defs`` entries no longer referenced (the replaced base blocks)."""
    defs = schema.get("$defs", {})
    while True:
        text = json.dumps({k: v for k, v in schema.items() if k != "$defs"}) + json.dumps(defs)
        unused = [name for name in defs if f'"#/$defs/{name}"' not in text]
        if not unused:
            return
        for name in unused:
            del defs[name]


def build_schema(file_type: str = "experiment", *, shipped_only: bool = False) -> dict[str, Any]:
    """The JSON Schema (draft 7, see :data:`DRAFT`) of a config file type.

    Parameters
    ----------
    file_type : {"experiment", "sweep", "robot"}
    shipped_only : bool
        Only the kinds shipped with ailc (what ``configs/schemas/`` holds),
        not kinds registered by plug-ins, a notebook or a test.

    Raises
    ------
    SchemaError
        For another ``file_type``.
    """
    if file_type not in FILE_TYPES:
        raise SchemaError(
            f"Unknown config file type '{file_type}'. Fix: pass one of {', '.join(FILE_TYPES)} "
            "(ailc schema experiment is the default)."
        )
    if file_type == "sweep":
        sweep = SweepSpec.model_json_schema()
        sweep["title"] = "ailc sweep file"
        return {"$schema": DRAFT, **_lone_refs(sweep)}
    plants = _kinds(PLANTS, shipped_only)
    controllers = _kinds(CONTROLLERS, shipped_only) if file_type == "experiment" else []
    models: list[type[BaseModel]] = [ExperimentConfig, *plants, *controllers]
    keys, top = models_json_schema([(m, "validation") for m in models], ref_template="#/$defs/{model}")
    defs = top.get("$defs", {})
    ref = {m: keys[(m, "validation")] for m in models}
    plant = _union(
        _branches(plants, ref, "two_link_planar"),
        "the arm: the block of a plant kind (plant.kind, default two_link_planar), or {from: robots/FILE.yaml}",
        [PLANT_REFERENCE],
    )
    if file_type == "robot":
        experiment = defs.pop(ref[ExperimentConfig]["$ref"].rsplit("/", 1)[-1])
        schema: dict[str, Any] = {
            "title": "ailc robot file",
            "type": "object",
            "description": "One plant block, used by experiment configs as plant: {from: robots/FILE.yaml}, and "
            "the plugins that define its kind if it is one of your own (relative to the robot file).",
            "properties": {
                "plant": {**plant, "anyOf": _branches(plants, ref, "two_link_planar")},
                "plugins": experiment["properties"]["plugins"],
            },
            "required": ["plant"],
            "additionalProperties": False,
            "$defs": defs,
        }
    else:
        name = ref[ExperimentConfig]["$ref"].rsplit("/", 1)[-1]
        schema = defs.pop(name)
        schema["title"] = "ailc experiment config"
        props = schema["properties"]
        props["plant"] = plant
        props["controller"] = _union(
            _branches(controllers, ref, "ailc_ffnn"),
            "the controller: the block of a controller kind (controller.kind, default ailc_ffnn)",
        )
        schema["$defs"] = defs
    _drop_unreferenced(schema)
    _describe_kinds(schema)
    return {"$schema": DRAFT, **_lone_refs(schema)}


def _describe_kinds(schema: dict[str, Any]) -> None:
    """A description for every kind model's ``kind`` field (the name an editor completes), where it has none."""
    for model in schema.get("$defs", {}).values():
        kind = model.get("properties", {}).get("kind")
        if kind is not None and "description" not in kind and "const" in kind:
            kind["description"] = f"the kind of this block: {kind['const']}"


def _lone_refs(node: Any) -> Any:
    """Every ``$ref`` with siblings (a field's description, default) as ``allOf: [{$ref}]`` beside them."""
    if isinstance(node, dict):
        out = {k: _lone_refs(v) for k, v in node.items()}
        if "$ref" in out and len(out) > 1:
            ref = out.pop("$ref")
            out["allOf"] = [{"$ref": ref}, *out.get("allOf", [])]
        return out
    if isinstance(node, list):
        return [_lone_refs(v) for v in node]
    return node


def schema_text(file_type: str = "experiment", *, shipped_only: bool = False) -> str:
    """:func:`build_schema` as the JSON text that is shipped (sorted keys, 2-space indent, final newline)."""
    return json.dumps(build_schema(file_type, shipped_only=shipped_only), indent=2, sort_keys=True) + "\n"


def write_schemas(folder: str | Path) -> list[Path]:
    """Write ``<type>.schema.json`` of every file type (shipped kinds only) into ``folder``."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for t in FILE_TYPES:
        p = folder / f"{t}.schema.json"
        p.write_text(schema_text(t, shipped_only=True), encoding="utf-8")
        paths.append(p)
    return paths
