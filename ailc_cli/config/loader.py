"""Load a config from YAML, apply ``--set`` overrides, validate once.

The only place where untrusted input becomes an :class:`ExperimentConfig`.
Every failure is a :class:`~ailc_cli.errors.ConfigError` whose message names
the dotted field and the fix.
"""

from __future__ import annotations

import copy
import hashlib
import json
from collections.abc import Iterable
from contextlib import suppress
from pathlib import Path
from typing import Any

import yaml
from pydantic import ValidationError

from ..errors import ConfigError, ConfigIssue, shortened
from .diagnostics import Checked, Diagnostics, checked_diagnosis, code_fingerprint, diagnose, resolve
from .messages import issues_from_validation
from .plugins import hash_records, resolved_entries, with_rooted_plugins
from .safe_yaml import check_size, load_yaml
from .schema import DEFAULT_KINDS, ExperimentConfig, Table
from .tables import table_digest


def read_yaml(path: str | Path) -> dict[str, Any]:
    """Read a YAML mapping from ``path``; errors name the line."""
    path = Path(path)
    try:
        kind = "folder" if path.is_dir() else "file" if path.is_file() else None
    except OSError as exc:  # is_dir raises on a path too long to look up (ENAMETOOLONG)
        raise ConfigError(
            ConfigIssue("", f"cannot look up '{shortened(path)}' ({exc.strerror or exc}).", "check the path."),
            None,
        ) from None
    if kind == "folder":
        raise ConfigError(
            ConfigIssue(
                "", f"'{path}' is a directory, not a config file.", "name a YAML file, e.g. configs/paper.yaml."
            ),
            None,
        )
    if kind is None:
        raise ConfigError(ConfigIssue("", f"no such file '{path}'.", "check the path."), None)
    try:
        check_size(path)  # before reading: a 60 MB file of comments would be parsed for 19 s
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(
            ConfigIssue("", f"cannot read '{path}' as text ({exc}).", "name a UTF-8 YAML file."), None
        ) from None
    data = load_yaml(text, str(path))
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(
            ConfigIssue(
                "",
                f"the top level must be a mapping, not {type(data).__name__}.",
                "start the file with keys such as 'name:', 'controller:'.",
            ),
            str(path),
        )
    return data


def parse_override(text: str) -> tuple[list[str], Any]:
    """Split ``a.b.c=value`` into its key path and a YAML-parsed value."""
    if "=" not in text:
        raise ConfigError(
            ConfigIssue(
                "--set", f"'{text}' is not of the form path.to.key=value.", "write e.g. --set controller.lam=5."
            )
        )
    key, raw = text.split("=", 1)
    parts = [p for p in key.strip().split(".") if p]
    if not parts:
        raise ConfigError(ConfigIssue("--set", f"'{text}' has an empty key.", "name a key before '='."))
    try:
        value = load_yaml(raw, "--set") if raw.strip() else None
    except ConfigError as exc:
        issue = exc.issues[0]
        if issue.message.startswith("malformed YAML"):
            problem = issue.message.removeprefix("malformed YAML").lstrip(" :").rstrip(".")
            raise ConfigError(
                ConfigIssue(
                    key,
                    f"the value '{shortened(raw, 100)}' is not valid YAML ({problem}).",
                    "quote it or fix its brackets.",
                )
            ) from None
        raise ConfigError(ConfigIssue(key, issue.message, issue.fix)) from None
    return parts, value


def set_dotted(data: dict[str, Any], parts: list[str], value: Any) -> None:
    """Set ``data[parts[0]][parts[1]]... = value``, creating mappings on the way.

    A part that meets a list names an element by its position from 0
    (``controller.gains.Kp.1`` is the second element of ``Kp``,
    ``plant.links.2.m`` the mass of the third link): the list must be in
    the data already (written in the config, or by an earlier ``set``),
    and the element is replaced in place, the rest of the list kept
    (issue 22).
    """
    node: Any = data
    for depth, part in enumerate(parts[:-1]):
        if isinstance(node, list):
            child = node[_position(node, parts, depth)]
        else:
            child = node.get(part)
            if child is None:
                if parts[depth + 1].isdigit():
                    raise ConfigError(
                        ConfigIssue(
                            ".".join(parts[: depth + 1]),
                            f"is not written in the config, so it has no element {parts[depth + 1]} to set.",
                            "write the whole list first (in the config, or in set:), then sweep one element.",
                        )
                    )
                child = node[part] = {}
            elif child == "auto" and part == "boundary_layer":
                child = node[part] = {"width": "auto"}  # the section's short form
        if not isinstance(child, dict | list):
            raise ConfigError(
                ConfigIssue(
                    ".".join(parts[: depth + 1]),
                    f"is a value ({child!r}), not a section, so it has no key '{parts[depth + 1]}'.",
                    "set the value itself.",
                )
            )
        node = child
    if isinstance(node, list):
        node[_position(node, parts, len(parts) - 1)] = value
    else:
        node[parts[-1]] = value


def _position(items: list[Any], parts: list[str], depth: int) -> int:
    """The list position ``parts[depth]`` names in ``items`` (from 0), or a :class:`ConfigError`."""
    where, part = ".".join(parts[:depth]), parts[depth]
    if not part.isdigit():
        raise ConfigError(
            ConfigIssue(
                where,
                f"is a list, so '{part}' names none of its elements.",
                f"name one by its position from 0, e.g. {where}.0.",
            )
        )
    if int(part) >= len(items):
        raise ConfigError(
            ConfigIssue(
                where,
                f"is a list of {len(items)} elements (positions 0 to {len(items) - 1}), so it has no element {part}.",
                f"name a position from 0 to {len(items) - 1}.",
            )
        )
    return int(part)


def apply_overrides(data: dict[str, Any], overrides: Iterable[str]) -> dict[str, Any]:
    """Return a copy of ``data`` with every ``path=value`` override applied (as :func:`apply_values`)."""
    data = copy.deepcopy(data)
    values: dict[str, Any] = {}
    for text in overrides:
        parts, value = parse_override(text)
        values.pop(".".join(parts), None)  # a key given twice: the last one, in its place
        values[".".join(parts)] = value
    apply_values(data, values)
    return data


def apply_values(data: dict[str, Any], values: dict[str, Any]) -> None:
    """Set dotted ``values`` into config ``data`` in place: ``--set``, a sweep's ``set``, grid values, variants.

    A block's ``kind`` first: a kind other than the block's replaces the
    whole block (its keys belong to the other kind: ``--set
    controller.kind=pd`` keeps none of the paper controller's); then a robot
    file (``plant.from``), which replaces the plant block too (the file's
    values, not the config's); then the rest, in their order.
    """
    for key, value in sorted(values.items(), key=lambda kv: _BLOCK_ORDER.get(kv[0].split(".", 1)[-1], 2)):
        parts = key.split(".")
        if len(parts) == 2 and parts[1] == "kind" and parts[0] in DEFAULT_KINDS:
            block = data.get(parts[0])
            current = block.get("kind", DEFAULT_KINDS[parts[0]]) if isinstance(block, dict) else None
            if current != value:
                data[parts[0]] = {}
        if key == "plant.from":
            data["plant"] = {}
        set_dotted(data, parts, value)


#: Keys applied before the others in :func:`apply_values` (by their part after the block's name).
_BLOCK_ORDER = {"kind": 0, "from": 1}


def config_from_dict(data: dict[str, Any], source: str | None = None) -> ExperimentConfig:
    """Validate plain data into an :class:`ExperimentConfig` (no design checks).

    Its ``plugins`` are loaded first (their code runs: they register the
    kinds the blocks name; :mod:`.plugins`).
    """
    if data.get("plugins"):
        data = {**data, "plugins": resolved_entries(data["plugins"])}
    try:
        return ExperimentConfig.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(issues_from_validation(exc), source) from None


def load_config(
    path: str | Path | None = None,
    overrides: Iterable[str] = (),
    *,
    data: dict[str, Any] | None = None,
    check: bool = True,
) -> ExperimentConfig:
    """Load, override and validate an experiment config.

    Parameters
    ----------
    path : str or Path, optional
        A YAML file. Omit it to start from ``data`` (or from the defaults).
    overrides : iterable of str
        ``path.to.key=value`` strings; values are parsed as YAML.
    data : dict, optional
        Plain config data used instead of (or, with ``path``, never) a file.
    check : bool
        Also run the design checks of :func:`~ailc_cli.config.diagnostics.diagnose`
        and raise if any fails (default).

    Returns
    -------
    ExperimentConfig
        The validated config, with ``observer.Ko: auto`` resolved to numbers.

    Raises
    ------
    ConfigError
        With one entry per offending field.
    """
    source = str(path) if path is not None else None
    raw = read_yaml(path) if path is not None else dict(data or {})
    raw = apply_overrides(raw, overrides)
    raw = resolve_references(raw, Path(path).parent if path is not None else Path.cwd(), source)
    return _validated(raw, source, check)[0]


def _validated(
    raw: dict[str, Any], source: str | None, check: bool
) -> tuple[ExperimentConfig, ExperimentConfig, Diagnostics | None]:
    """:func:`load_config`'s checks of resolved data: (the resolved config, the one diagnosed, its diagnosis)."""
    cfg = config_from_dict(raw, source)
    diag = None
    if check:
        diag = diagnose(cfg)
        if diag.errors:
            raise ConfigError(diag.errors, source)
    return resolve(cfg), cfg, diag


def load_checked(data: dict[str, Any]) -> tuple[ExperimentConfig, Checked | None]:
    """``load_config(data=data)``, with the diagnosis it made (issue 22: a sweep point's, for its worker).

    The checks are :func:`load_config`'s, in the same order, with the same
    errors; ``data`` is not copied (pass data of your own: a sweep point's
    copy of its base with its values applied), and is not changed.

    Returns
    -------
    cfg : ExperimentConfig
        The validated, resolved config (as :func:`load_config` returns it).
    checked : Checked or None
        Its values and their diagnosis, for
        :func:`~ailc_cli.config.diagnostics.already_checked`; ``None`` when
        resolving changed the config (``observer.Ko: auto``): the diagnosis is
        of the config before, so the run checks the resolved one itself.

    Raises
    ------
    ConfigError
        As :func:`load_config`.
    """
    raw = resolve_references(data, Path.cwd(), None)
    cfg, diagnosed, diag = _validated(raw, None, True)
    assert diag is not None
    return cfg, (Checked(cfg.model_dump_json(), diag, code_fingerprint()) if cfg is diagnosed else None)


def resolve_references(raw: dict[str, Any], base: Path, source: str | None = None) -> dict[str, Any]:
    """Replace ``plant: {from: FILE, ...}`` by the ``plant:`` block of FILE (relative to ``base``).

    A ``reference: {kind: table, path: FILE}`` is made absolute, relative to ``base`` too, and so are
    the files of ``plugins:`` (with their SHA-256; a robot file's own plugins, relative to it, join them).

    Keys given beside ``from`` override the file's, e.g.
    ``plant: {from: robots/puma560.yaml, friction: {viscous: 0.5}}``.

    A plant's ``path`` (the ``urdf`` kind's file, issue 19) is relative to the
    file it is written in: the robot file when written there, ``base`` when
    inline or beside ``from``; it is made absolute.
    """
    ref = raw.get("reference")
    if isinstance(ref, dict) and ref.get("kind") == "table" and isinstance(ref.get("path"), str):
        # a table reference's file is relative to the config's folder, like a robot file
        if not Path(ref["path"]).is_absolute():
            raw = dict(raw)
            raw["reference"] = {**ref, "path": str((base / ref["path"]).resolve())}
    raw = with_rooted_plugins(raw, base)
    plant = raw.get("plant")
    if isinstance(plant, dict) and _relative_path(plant):  # inline, or beside from: the config's folder
        raw = dict(raw)
        plant = raw["plant"] = {**plant, "path": str((base / plant["path"]).resolve())}
    if not (isinstance(plant, dict) and "from" in plant):
        return raw
    ref = plant["from"]
    if not isinstance(ref, str) or not ref:
        raise ConfigError(
            ConfigIssue(
                "plant.from", f"must be a file name, not {ref!r}.", "write e.g. plant: {from: robots/puma560.yaml}."
            ),
            source,
        )
    target = (base / ref) if not Path(ref).is_absolute() else Path(ref)
    try:
        robot = read_yaml(target)
    except ConfigError as exc:
        raise ConfigError(
            ConfigIssue(
                "plant.from",
                f"cannot read the robot file '{shortened(target)}': {exc.issues[0].message}",
                "give a path relative to this config's folder, e.g. robots/puma560.yaml.",
            ),
            source,
        ) from None
    block = robot.get("plant")
    if not isinstance(block, dict) or set(robot) - {"plant", "plugins"}:
        raise ConfigError(
            ConfigIssue(
                "plant.from",
                f"'{target}' must hold exactly one 'plant:' mapping (and, if it needs them, 'plugins:').",
                "write the robot file as plant: {kind: ..., ...}.",
            ),
            source,
        )
    merged = copy.deepcopy(block)
    if _relative_path(merged):  # written in the robot file: relative to the robot file's folder
        merged["path"] = str((target.parent / merged["path"]).resolve())
    for key, value in plant.items():
        if key != "from":
            merged[key] = value
    out = with_rooted_plugins(dict(raw), base, robot, target.parent)
    out["plant"] = merged
    return out


def _relative_path(plant: dict[str, Any]) -> bool:
    """A plant block naming a file by ``path`` (the ``urdf`` kind's) relative to the file it is written in."""
    path = plant.get("path")
    return isinstance(path, str) and bool(path) and not Path(path).is_absolute()


def check_runnable(cfg: ExperimentConfig, dt: float | None = None) -> ExperimentConfig:
    """Validate ``cfg`` (at step ``dt``) for the compiled loop: what YAML gets, whatever the config's origin.

    Re-validates every field (a config mutated in Python or built with
    ``check=False`` gets the same checks as a file), runs the design checks of
    :func:`~ailc_cli.config.diagnostics.diagnose` at the step actually used,
    and returns the resolved config. Inside
    :func:`~ailc_cli.config.diagnostics.already_checked`, a config with
    exactly the values checked (at their own step) is not checked again.

    Raises
    ------
    ConfigError
        With one entry per offending field.
    """
    if (dt is None or dt == cfg.simulation.dt) and checked_diagnosis(cfg) is not None:
        # the values of a config validated and diagnosed already (already_checked: a sweep point its coordinator
        # checked, issue 22): validating them again gives the same config, and diagnosing it the same diagnosis
        return resolve(cfg)
    data = cfg.model_dump(mode="python")
    if dt is not None:
        data["simulation"]["dt"] = dt
    checked = config_from_dict(data)
    diag = diagnose(checked)
    if diag.errors:
        raise ConfigError(diag.errors)
    return resolve(cfg)


def config_to_yaml(cfg: ExperimentConfig) -> str:
    """The config as YAML text, every default written out."""
    return yaml.safe_dump(cfg.model_dump(mode="json"), sort_keys=False, default_flow_style=None, width=100)


#: Options added after results files of schema 1 were first written, each with the value that
#: reproduces the behaviour of a file made before it existed. :func:`config_hash` leaves an option
#: out while it has that value, so adding an option whose default changes nothing keeps the hash of
#: every earlier run and sweep point (and so keeps them resumable). Register a new option here, as
#: ``"section.key": neutral_value``, in the change that adds it.
ADDED_OPTIONS: dict[str, Any] = {
    "controller.kind": "ailc_ffnn",  # controller kinds (issue 8): before them every run was the paper's controller
    # scenarios (issue 10, spec B4): off, they simulate what ailc simulated before them
    "measurement": {"noise": {"sigma": 0.0, "dt": None}, "quantization": {"counts_per_rev": None}},
    "seed": 0,
    "plant.payload": {"mass": 0.0, "mode": "step", "from_iteration": 1},
    "plant.disturbance.t0": 0.0,
    "plant.disturbance.spread": 0.2,
    "plant.torque_limit": None,  # torque limits (issue 19): without one the torque is the law's, as before
    # serial_dh's modified convention and tool (issue 19): standard DH and no tool, as before them
    "plant.convention": "standard",
    "plant.tool": None,
    "plant.link_scale": {},  # a URDF link's mass and inertia scale (issue 22): the file's, as before it
    "plugins": [],  # plugins (issue 21): a config without them runs only ailc's own kinds
}

_HASH_EXCLUDED = {"output", "name"}

#: Per-joint values that may be given once for every joint (issue 8); before, they were lists of n.
#: The hash payload writes them as lists of n, so a value given once hashes like the same list.
PER_JOINT_FIELDS = (
    "reference.amplitude",
    "reference.frequency",
    "reference.phase",
    "reference.offset",
    "plant.friction.viscous",
    "plant.friction.coulomb",
    "plant.disturbance.amplitude",
    "plant.disturbance.frequency",
    "plant.disturbance.phase",
    "plant.torque_limit",
)


def _payload(cfg: ExperimentConfig) -> dict[str, Any]:
    """The resolved values the hash covers, with per-joint values written per joint."""
    payload = cfg.model_dump(mode="json", exclude=_HASH_EXCLUDED)
    n = cfg.n_joints
    for dotted in PER_JOINT_FIELDS:
        *parents, leaf = dotted.split(".")
        node: Any = payload  # a mapping of the dump, or None where the path leaves it
        for part in parents:
            node = node.get(part) if isinstance(node, dict) else None
        if isinstance(node, dict) and isinstance(node.get(leaf), (int, float)):
            node[leaf] = [float(node[leaf])] * n
    ref = payload.get("reference")
    if isinstance(ref, dict) and isinstance(cfg.reference, Table):  # the samples, not where they were read from
        ref["sha256"] = table_digest(cfg.reference.path)
        del ref["path"]
    plant = payload.get("plant")
    if isinstance(plant, dict) and isinstance(plant.get("path"), str):
        # a plant's file (the urdf kind's, issue 19): its bytes, not where they were read from
        plant["sha256"] = file_sha256(plant["path"])
        del plant["path"]
    # plugins: the code, not where it was read from (a file's SHA-256; a module's name and version);
    # none: no key, as before plugins existed
    kinds = [("plant", cfg.plant.kind), ("controller", cfg.controller.kind)]
    records = hash_records([p.model_dump() for p in cfg.plugins], kinds)
    payload.pop("plugins", None)
    if records:
        payload["plugins"] = records
    return payload


def file_sha256(path: str) -> str:
    """SHA-256 of a file's bytes (a URDF file's, for the config hash); a :class:`ConfigError` if unreadable."""
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError as exc:
        raise ConfigError(
            ConfigIssue("plant.path", f"cannot read '{shortened(path)}' ({exc.strerror or exc}).", "check the path."),
            None,
        ) from None


def _digest(payload: dict[str, Any]) -> str:
    text = json.dumps(payload, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def legacy_config_hash(cfg: ExperimentConfig) -> str:
    """SHA-256 of every resolved value, without ``output`` and ``name`` (the hash of ailc up to aa824c1).

    Results files and sweep points made before :data:`ADDED_OPTIONS` existed
    carry this hash. While no option is registered it equals :func:`config_hash`.
    """
    return _digest(_payload(cfg))


def config_hash(cfg: ExperimentConfig) -> str:
    """SHA-256 of the resolved config without ``output``, ``name`` and options at their neutral value.

    Two configs that simulate the same experiment hash alike whatever their
    key order, output path or name: this is what sweeps and resume compare.
    Options of :data:`ADDED_OPTIONS` that hold their neutral value are left
    out, so a config hashes as it did before those options existed.
    """
    payload = _payload(cfg)
    for dotted, neutral in ADDED_OPTIONS.items():
        node: Any = payload
        *parents, leaf = dotted.split(".")
        for part in parents:
            node = node.get(part) if isinstance(node, dict) else None
            if node is None:
                break
        if isinstance(node, dict) and leaf in node and node[leaf] == neutral:
            del node[leaf]
    return _digest(payload)


def _flatten(data: Any, prefix: str = "") -> dict[str, Any]:
    if isinstance(data, dict):
        out: dict[str, Any] = {}
        for k, v in data.items():
            out.update(_flatten(v, f"{prefix}.{k}" if prefix else str(k)))
        return out
    return {prefix: data}


def _by_digest(block: Any) -> Any:
    """A stored block that records its file's digest, without the file's path (as :func:`_payload` writes it)."""
    if isinstance(block, dict) and isinstance(block.get("sha256"), str) and "path" in block:
        return {k: v for k, v in block.items() if k != "path"}
    return block


def _without_digests(stored: dict[str, Any]) -> tuple[dict[str, Any], dict[str, str]]:
    """``stored`` without the file digests its reference and plant record, and those digests by block."""
    out, recorded = dict(stored), {}
    for block in ("reference", "plant"):
        node = stored.get(block)
        if isinstance(node, dict) and isinstance(node.get("sha256"), str):
            recorded[block] = node["sha256"]
            out[block] = {k: v for k, v in node.items() if k != "sha256"}
    return out, recorded


def config_differences(stored_yaml: str, stored_hash: str, cfg: ExperimentConfig) -> list[str]:
    """How ``cfg`` differs from the config a results file was made with (empty: the same experiment).

    The file holds its resolved config with every default then in force
    (``/config``) and its hash. The two are the same experiment when the
    stored hash equals :func:`config_hash` or :func:`legacy_config_hash` of
    ``cfg``, or when the stored values, read by today's schema (which fills
    options added since with their defaults), hash like ``cfg``. Otherwise
    the differing keys are listed as ``key: file value -> now value``.
    """
    if stored_hash in (config_hash(cfg), legacy_config_hash(cfg)):
        return []
    try:
        stored = load_yaml(stored_yaml, "the results file's config")
    except ConfigError:
        stored = None
    if not isinstance(stored, dict):
        return ["/config: the file's stored config is not a YAML mapping"]
    ref = stored.get("reference")
    if isinstance(ref, dict) and ref.get("kind") == "table" and "sha256" not in ref:
        # written before the table's digest was recorded: reading the stored config again would read today's
        # table, so it cannot show that the table is the same; the stored hash (which covers it) differs
        return [
            "reference.sha256: the file records no digest of its table (written by an older ailc) and its config "
            "hash differs, so the table may have changed since"
        ]
    stored_cfg: ExperimentConfig | None = None
    recorded: dict[str, str] = {}
    try:
        stored_cfg = load_config(data=stored, check=False)
        if config_hash(stored_cfg) == config_hash(cfg):
            return []
    except ConfigError:
        # a recorded digest that today's file does not match refuses the stored config: read it without the
        # digests (so both sides take the hash's form), then put the recorded ones back below
        stripped, recorded = _without_digests(stored)
        with suppress(ConfigError):  # a stored config that no longer validates is compared key by key below
            stored_cfg = load_config(data=stripped, check=False) if recorded else None
    # both sides in the hash's own form (per-joint values written per joint), so that only real changes show
    old = (
        _flatten(_payload(stored_cfg))
        if stored_cfg is not None
        else _flatten({k: _by_digest(v) for k, v in stored.items() if k not in _HASH_EXCLUDED})
    )
    old.update({f"{block}.sha256": digest for block, digest in recorded.items()})
    new = _flatten(_payload(cfg))
    added: dict[str, Any] = {}  # the neutral values leaf by leaf (an option may be a whole block)
    for k, v in ADDED_OPTIONS.items():
        added.update(_flatten(v, k) if isinstance(v, dict) else {k: v})
    diffs = []
    for key in sorted(set(old) | set(new)):
        a, b = old.get(key, "(absent)"), new.get(key, "(absent)")
        if a != b and not (key not in old and added.get(key, object()) == b):
            diffs.append(f"{key}: {a!r} in the file, {b!r} now")
    return diffs or ["the stored config hash differs although every value is equal (a changed default?)"]
