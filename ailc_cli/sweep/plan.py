"""From a sweep definition to validated points: configs, hashes, invalid points.

Every point is the base config (with ``set`` applied) plus its swept
values, validated as fully as ``ailc run`` would (:func:`load_config`). A
point is identified by :func:`~ailc_cli.config.loader.config_hash` of its
resolved config; its file is ``points/<hash[:16]>.h5``. A folder made by
an older ailc may name its points by the hash that version computed
(:func:`known_hashes`); such a finished point keeps its recorded name.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Collection, Sequence
from contextlib import suppress
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..config import loader
from ..config.loader import apply_values, config_hash, load_config, read_yaml
from ..config.schema import ExperimentConfig
from ..errors import ConfigError
from .spec import SEED_KEY, SweepError, SweepSpec, variant_keys as keys_of_variants

ID_LENGTH = 16


@dataclass
class Point:
    """One experiment of a sweep.

    Attributes
    ----------
    values : dict
        The swept keys of this point and their values.
    cfg : ExperimentConfig
        The validated, resolved config.
    sha256 : str
        :func:`config_hash` of ``cfg``.
    stored_sha256 : str
        The hash the sweep folder records the point by, when an older ailc
        named its finished file (see :func:`known_hashes`); empty otherwise.
    labels : dict
        Its variant of every axis of the sweep, by axis name (empty without axes).
    """

    values: dict[str, Any]
    cfg: ExperimentConfig
    sha256: str
    stored_sha256: str = ""
    labels: dict[str, str] = field(default_factory=dict)

    @property
    def recorded_sha256(self) -> str:
        """The hash of the point's manifest entry and file."""
        return self.stored_sha256 or self.sha256

    @property
    def id(self) -> str:
        return self.recorded_sha256[:ID_LENGTH]

    @property
    def file(self) -> str:
        """Path of the results file relative to the sweep directory."""
        return f"points/{self.id}.h5"


@dataclass
class InvalidPoint:
    """A point whose config does not validate, with the reason.

    ``labels`` names its variants in a sweep with ``axes`` (as :attr:`Point.labels`).
    """

    values: dict[str, Any]
    error: str
    labels: dict[str, str] = field(default_factory=dict)

    def describe(self, variant_keys: Collection[str] = ()) -> str:
        """The point as messages show it (:func:`format_values`; ``variant_keys`` are the variants' keys)."""
        return format_values(self.values, self.labels, variant_keys)


@dataclass
class Plan:
    """The validated points of a sweep and the ones that failed validation."""

    base_raw: dict[str, Any]
    base_sha256: str
    points: list[Point] = field(default_factory=list)
    invalid: list[InvalidPoint] = field(default_factory=list)
    base_hashes: list[str] = field(default_factory=list)
    variant_keys: set[str] = field(default_factory=set)


def format_values(
    values: dict[str, Any], labels: dict[str, str] | None = None, variant_keys: Collection[str] = ()
) -> str:
    """``key=value`` pairs on one line, keys shortened to their last part when unique.

    A point of a sweep with ``axes`` is named by its variants (``labels``),
    then by the values of the keys no variant sets (a grid's, a zip's, the
    seed): ``controller=pd scenario=noise m2=6.0``. ``variant_keys`` are the
    keys the variants set, which their names stand for.
    """
    if labels:
        variants = [f"{axis}={name or '?'}" for axis, name in labels.items()]
        others = {k: v for k, v in values.items() if k not in variant_keys}
        return " ".join([*variants, format_values(others)] if others else variants)
    if not values:
        return "(base)"
    last = [k.rsplit(".", 1)[-1] for k in values]
    short = len(set(last)) == len(last)
    return " ".join(f"{(k.rsplit('.', 1)[-1] if short else k)}={json.dumps(v)}" for k, v in values.items())


def base_data(spec: SweepSpec) -> dict[str, Any]:
    """The base config as plain data with ``spec.set`` applied (robot and table files resolved beside it)."""
    raw = read_yaml(spec.base)
    raw = loader.resolve_references(raw, Path(spec.base).parent, spec.base)
    raw.pop("output", None)  # points are written under the sweep directory
    apply_values(raw, spec.set)
    return raw


def point_config(base_raw: dict[str, Any], values: dict[str, Any]) -> ExperimentConfig:
    """Validate ``base_raw`` with ``values`` applied, as ``ailc run`` would.

    Raises
    ------
    ConfigError
    """
    data = json.loads(json.dumps(base_raw))
    apply_values(data, values)
    return load_config(data=data)


def point_inputs(base_raw: dict[str, Any], values: dict[str, Any]) -> dict[str, str]:
    """The files a point's config reads when it is rebuilt, each with the SHA-256 of its bytes.

    A robot file (``plant.from``) named by a variant, ``set`` or the grid,
    a URDF plant's file (``plant.path``, the base's too) and a ``table``
    reference's file: the manifest keeps the base config's own robot file
    inline, but these are read again on every resume, so
    the manifest records what they held (``points[].inputs``) and a resume
    can tell an edited file from an ailc that hashes differently.
    An unreadable file's digest is ``"unreadable"``.
    """
    data = json.loads(json.dumps(base_raw))
    apply_values(data, values)
    files: list[str] = []
    plant, ref = data.get("plant"), data.get("reference")
    if isinstance(plant, dict) and isinstance(plant.get("from"), str):
        files.append(plant["from"])
        with suppress(ConfigError):  # the robot file's own plant.path (a URDF); an unreadable one is listed above
            plant = loader.resolve_references(data, Path.cwd()).get("plant")
    if isinstance(plant, dict) and isinstance(plant.get("path"), str):  # a URDF plant's file (issue 19)
        files.append(plant["path"])
    if isinstance(ref, dict) and ref.get("kind") == "table" and isinstance(ref.get("path"), str):
        files.append(ref["path"])
    return {name: file_digest(name) for name in files}


def file_digest(path: str) -> str:
    """SHA-256 of the bytes of ``path`` (``"unreadable"`` when it cannot be read)."""
    try:
        with open(path, "rb") as fh:
            return hashlib.file_digest(fh, "sha256").hexdigest()
    except OSError:
        return "unreadable"


def known_hashes(cfg: ExperimentConfig) -> list[str]:
    """:func:`config_hash` of ``cfg``, then the hash older ailc versions gave it, if another.

    ``ailc_cli.config.loader.legacy_config_hash``, when this ailc has one, is
    the config hash of the versions whose sweep folders name points by it.
    """
    out = [config_hash(cfg)]
    legacy = getattr(loader, "legacy_config_hash", None)
    if legacy is not None:
        try:
            old = legacy(cfg)
        except Exception:  # a config the old scheme cannot express has no old name
            old = None
        if old and old not in out:
            out.append(old)
    return out


def base_hash(base_raw: dict[str, Any]) -> str:
    """Hash of the base config without the swept values (schema checks only).

    Raises
    ------
    ConfigError
        When the base alone breaks the schema (an unknown key, a wrong type).
    """
    return base_hashes(base_raw)[0]


def base_hashes(base_raw: dict[str, Any]) -> list[str]:
    """:func:`known_hashes` of the base config (schema checks only; raises as :func:`base_hash`)."""
    return known_hashes(load_config(data=base_raw, check=False))


def plan_sweep(spec: SweepSpec) -> Plan:
    """:func:`make_plan` of every point of ``spec``, each named by its variants."""
    named = spec.expand_named()
    values = [v for v, _ in named]
    return make_plan(base_data(spec), values, [labels for _, labels in named], keys_of_variants(spec.axes))


def make_plan(
    base_raw: dict[str, Any],
    expanded: list[dict[str, Any]],
    labels: Sequence[dict[str, str]] | None = None,
    variant_keys: Collection[str] = (),
) -> Plan:
    """Validate every point; collect the invalid ones instead of stopping at the first.

    Parameters
    ----------
    base_raw : dict
        The base config as plain data (:func:`base_data`).
    expanded : list of dict
        Every point's swept values (:meth:`SweepSpec.expand`).
    labels : sequence of dict, optional
        Every point's variant of each axis, in the order of ``expanded``
        (:meth:`SweepSpec.expand_named`); none without axes.
    variant_keys : collection of str
        The keys the variants set (:func:`~ailc_cli.sweep.spec.variant_keys`):
        messages name a point by its variants and its other values.

    Raises
    ------
    SweepError
        When two points resolve to one config (they would share a file).
    """
    hashes = base_hashes(base_raw)
    plan = Plan(base_raw=base_raw, base_sha256=hashes[0], base_hashes=hashes, variant_keys=set(variant_keys))
    seen: dict[str, tuple[dict[str, Any], dict[str, str]]] = {}
    names = list(labels) if labels is not None else [{} for _ in expanded]
    for values, variants in zip(expanded, names, strict=True):
        try:
            cfg = point_config(base_raw, values)
        except ConfigError as exc:
            detail = " ".join(str(i) for i in exc.issues)
            plan.invalid.append(InvalidPoint(values, detail, dict(variants)))
            continue
        sha = config_hash(cfg)
        if sha in seen:
            raise SweepError(
                f"Points {format_values(*seen[sha], plan.variant_keys)} and "
                f"{format_values(values, variants, plan.variant_keys)} resolve to the same "
                "experiment (same config hash), so they would share one results file. "
                "Fix: remove the duplicate value from the grid, or the variant that changes nothing."
            )
        seen[sha] = (values, variants)
        plan.points.append(Point(values, cfg, sha, labels=dict(variants)))
    return plan


def check_invalid(plan: Plan, skip_invalid: bool) -> None:
    """Refuse a plan with invalid points unless ``skip_invalid``; refuse an empty plan.

    Raises
    ------
    SweepError
        Listing each invalid point with its values and the reason.
    """
    if plan.invalid and not skip_invalid:
        shown = plan.invalid[:10]
        lines = "; ".join(f"[{p.describe(plan.variant_keys)}] {p.error.rstrip('.')}" for p in shown)
        more = f" (and {len(plan.invalid) - len(shown)} more)" if len(plan.invalid) > len(shown) else ""
        raise SweepError(
            f"{len(plan.invalid)} of {len(plan.invalid) + len(plan.points)} sweep points are invalid, "
            f"so the sweep did not start: {lines}{more}. Fix for the sweep: change those values, or pass "
            "--skip-invalid to run only the valid points."
        )
    if not plan.points:
        raise SweepError(
            "No valid point to run. Fix: check the grid values against 'ailc validate' of the base config."
        )


def seed_warning(spec: SweepSpec, plan: Plan) -> str | None:
    """A warning when ``repeat`` seeds cannot matter (the schedule is not random)."""
    if spec.repeat is None and SEED_KEY not in spec.grid:
        return None
    if any(p.cfg.initial_conditions.then == "random" for p in plan.points):
        return None
    return (
        "the sweep varies initial_conditions.random.seed but initial_conditions.then is not 'random', so the "
        "seed changes nothing and repeats run the same experiment. Fix: set initial_conditions.then=random."
    )
