"""From a sweep definition to validated points: configs, hashes, invalid points.

Every point is the base config (with ``set`` applied) plus its swept
values, validated as fully as ``ailc run`` would (:func:`load_config`). A
point is identified by :func:`~ailc_cli.config.loader.config_hash` of its
resolved config; its file is ``points/<hash[:2]>/<hash[:16]>.h5`` (:func:`~.state.point_file`). A folder made by
an older ailc may name its points by the hash that version computed
(:func:`known_hashes`); such a finished point keeps its recorded name.

A :class:`LazyPlan` names the points of a sweep by index, without
listing them (issue 22): :meth:`LazyPlan.point_at` validates and hashes
one point when it is needed (just before it runs), and
:meth:`LazyPlan.check_indices` picks the points a large sweep checks
before it starts (every value of every part once, applied to the first
point, and a sample of combinations). A sampled point (the ``sample:``
block) is named by its config hash and its sample index together
(:attr:`Point.id`), so two draws of one value are two points.
"""

from __future__ import annotations

import hashlib
import json
import random
import weakref
from collections.abc import Collection, Iterator, Sequence
from contextlib import suppress
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..config import loader
from ..config.diagnostics import Checked
from ..config.loader import apply_values, config_hash, load_checked, load_config, read_yaml
from ..config.schema import ExperimentConfig
from ..errors import ConfigError
from .sample import Draws, draw
from .spec import SEED_KEY, SweepError, SweepSpec, variant_keys as keys_of_variants
from .state import point_file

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
    sample : int or None
        Its sample index in a sweep with a ``sample:`` block (``None``: not a sampled point).
    index : int or None
        Its index in the sweep's :class:`LazyPlan` (``None``: rebuilt from a manifest).
    """

    values: dict[str, Any]
    cfg: ExperimentConfig
    sha256: str
    stored_sha256: str = ""
    labels: dict[str, str] = field(default_factory=dict)
    sample: int | None = None
    index: int | None = None

    @property
    def checked(self) -> Checked | None:
        """The check of :attr:`cfg` made when it was planned (:func:`checked_of`), for the point's worker."""
        return checked_of(self.cfg)

    @property
    def recorded_sha256(self) -> str:
        """The hash of the point's manifest entry and file."""
        return self.stored_sha256 or self.sha256

    @property
    def id(self) -> str:
        """The hash's first 16 hex digits; of a sampled point, those of the hash and its sample index."""
        return point_id(self.recorded_sha256, self.sample)

    @property
    def file(self) -> str:
        """Path of the results file relative to the sweep directory."""
        return point_file(self.id)


def point_id(sha256: str, sample: int | None = None) -> str:
    """A point's id: ``sha256[:16]``, or for sample ``j`` the first 16 hex digits of SHA-256 of ``sha256:sample=j``.

    Two samples that draw the same values (two equal ``choice`` draws) are
    one experiment, but two points of the sweep (issue 22): their ids differ.
    """
    if sample is None:
        return sha256[:ID_LENGTH]
    return hashlib.sha256(f"{sha256}:sample={sample}".encode()).hexdigest()[:ID_LENGTH]


@dataclass
class InvalidPoint:
    """A point whose config does not validate, with the reason.

    ``labels`` names its variants in a sweep with ``axes`` (as :attr:`Point.labels`).
    """

    values: dict[str, Any]
    error: str
    labels: dict[str, str] = field(default_factory=dict)
    sample: int | None = None

    def record(self) -> dict[str, Any]:
        """The manifest's ``skipped_invalid`` entry of this point."""
        out: dict[str, Any] = {"values": self.values, "error": self.error}
        if self.labels:
            out["labels"] = self.labels
        if self.sample is not None:
            out["sample"] = self.sample
        return out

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

    The checks are :func:`~ailc_cli.config.loader.load_config`'s
    (:func:`~ailc_cli.config.loader.load_checked`: one copy of the base, not
    two); their diagnosis is kept with the config for its worker
    (:func:`checked_of`), so that the run does not diagnose it again (issue 22).

    Raises
    ------
    ConfigError
    """
    data = json.loads(json.dumps(base_raw))  # the point's own copy: apply_values writes into it
    apply_values(data, values)
    cfg, checked = load_checked(data)
    if checked is not None:
        _remember(cfg, checked)
    return cfg


#: :func:`point_config`'s checks by the id of the config they are of, while it lives (a weak reference each).
_CHECKS: dict[int, tuple[weakref.ref[ExperimentConfig], Checked]] = {}


def _remember(cfg: ExperimentConfig, checked: Checked) -> None:
    key = id(cfg)

    def forget(_ref: weakref.ref[ExperimentConfig]) -> None:  # the config is gone: its id may name another soon
        _CHECKS.pop(key, None)

    _CHECKS[key] = (weakref.ref(cfg, forget), checked)


def checked_of(cfg: ExperimentConfig) -> Checked | None:
    """The check :func:`point_config` made of ``cfg`` (its values and their diagnosis), if it made ``cfg``.

    A config changed since still matches only if its values are the same
    (:func:`~ailc_cli.config.diagnostics.already_checked` compares them).
    """
    found = _CHECKS.get(id(cfg))
    return found[1] if found is not None and found[0]() is cfg else None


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
    """:func:`make_plan` of every point of ``spec``, each named by its variants (every point listed)."""
    lazy = LazyPlan(spec, base_data(spec))
    return lazy.plan(range(lazy.count))


class LazyPlan:
    """The points of a sweep by index (issue 22): none listed, each validated and hashed when asked for.

    Point ``i`` is the grid's point ``i`` (:class:`~ailc_cli.sweep.spec.Expansion`)
    without a ``sample:`` block; with one of ``n`` samples crossing the rest,
    grid point ``i // n`` with sample ``i % n``; with ``cross: false``, the
    grid's points come first, then the ``n`` samples applied to the base alone.

    Parameters
    ----------
    spec : SweepSpec
        What varies (its ``set`` is already in ``base_raw``).
    base_raw : dict
        The base config as plain data with ``set`` applied (:func:`base_data`,
        or the manifest's recorded base on ``--resume``).
    """

    def __init__(self, spec: SweepSpec, base_raw: dict[str, Any]) -> None:
        spec.check_keys()
        self.spec = spec
        self.base_raw = base_raw
        self.expansion = spec.expansion()
        self.count = spec.count
        self.variant_keys = keys_of_variants(spec.axes)
        self._draws: Draws | None = None
        self._hashes: list[str] | None = None

    @property
    def draws(self) -> Draws | None:
        """The samples, drawn on first use (``None`` without a ``sample:`` block)."""
        if self._draws is None and self.spec.sample is not None:
            self._draws = draw(self.spec.sample)
        return self._draws

    @property
    def base_hashes(self) -> list[str]:
        """:func:`base_hashes` of the base (schema checks only)."""
        if self._hashes is None:
            self._hashes = base_hashes(self.base_raw)
        return self._hashes

    def _split(self, index: int) -> tuple[int | None, int | None]:
        """(grid index or ``None``, sample index or ``None``) of point ``index``."""
        if not 0 <= index < self.count:
            raise IndexError(index)
        sample = self.spec.sample
        if sample is None:
            return index, None
        if not self.spec.part_lengths():
            return None, index
        if sample.cross:
            return divmod(index, sample.n)
        grid = self.expansion.count
        return (index, None) if index < grid else (None, index - grid)

    def values_at(self, index: int) -> tuple[dict[str, Any], dict[str, str], int | None]:
        """``(values, labels, sample index)`` of point ``index``, decoded from the parts and the draws."""
        grid, j = self._split(index)
        values, labels = self.expansion.at(grid) if grid is not None else ({}, {})
        if j is not None:
            draws = self.draws
            assert draws is not None
            values = {**values, **draws.values(j)}
        return values, labels, j

    def point_at(self, index: int) -> Point | InvalidPoint:
        """Point ``index`` validated as ``ailc run`` would and hashed, or the reason it is invalid."""
        values, labels, j = self.values_at(index)
        try:
            cfg = point_config(self.base_raw, values)
        except ConfigError as exc:
            return InvalidPoint(values, " ".join(str(i) for i in exc.issues), dict(labels), j)
        return Point(values, cfg, config_hash(cfg), labels=dict(labels), sample=j, index=index)

    def check_indices(self, limit: int, combinations: int = 200, seed: int = 0) -> list[int]:
        """The points checked before a sweep starts: all of them up to ``limit``; else a sample (issue 22).

        Beyond ``limit`` points: every value of every part once, applied to
        the first point (the point with that value and position 0 of every
        other part: a point of the sweep, so a value valid only with
        another part's value is not refused), the first sample, and
        ``combinations`` points drawn at random (seeded: the same sweep
        checks the same points).
        """
        if self.count <= limit:
            return list(range(self.count))
        chosen: dict[int, None] = {0: None}
        sample, parts = self.spec.sample, self.spec.part_lengths()
        scale = sample.n if sample is not None and sample.cross and parts else 1  # grid point g is g * n + 0
        for k, length in enumerate(self.expansion.radices):
            for d in range(length):
                digits = [0] * len(parts)
                digits[k] = d
                chosen[self.expansion.index(digits) * scale] = None
        if sample is not None and not sample.cross and parts:
            chosen[self.expansion.count] = None  # the first sample, on the base alone
        rng = random.Random(seed)
        for _ in range(min(combinations, self.count)):
            chosen[rng.randrange(self.count)] = None
        return sorted(chosen)

    def plan(self, indices: Sequence[int] | range) -> Plan:
        """Validate the points ``indices`` (:func:`make_plan`'s rules: invalid points collected, duplicates refused)."""
        hashes = self.base_hashes
        plan = Plan(
            base_raw=self.base_raw,
            base_sha256=hashes[0],
            base_hashes=hashes,
            variant_keys=set(self.variant_keys),
        )
        seen: dict[str, tuple[dict[str, Any], dict[str, str]]] = {}
        for i in indices:
            p = self.point_at(i)
            if isinstance(p, InvalidPoint):
                plan.invalid.append(p)
                continue
            if p.id in seen:
                raise duplicate_error(seen[p.id], (p.values, p.labels), plan.variant_keys)
            seen[p.id] = (p.values, p.labels)
            plan.points.append(p)
        return plan

    def iter_points(self, start: int = 0) -> Iterator[tuple[int, Point | InvalidPoint]]:
        """``(index, point)`` of every point from ``start``, one at a time (:meth:`point_at`)."""
        for i in range(start, self.count):
            yield i, self.point_at(i)


def duplicate_error(
    first: tuple[dict[str, Any], dict[str, str]],
    second: tuple[dict[str, Any], dict[str, str]],
    variant_keys: Collection[str] = (),
) -> SweepError:
    """Two points that resolve to one config (they would share one results file)."""
    return SweepError(
        f"Points {format_values(*first, variant_keys)} and {format_values(*second, variant_keys)} resolve to the "
        "same experiment (same config hash), so they would share one results file. "
        "Fix: remove the duplicate value from the grid, or the variant that changes nothing."
    )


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
            raise duplicate_error(seen[sha], (values, variants), plan.variant_keys)
        seen[sha] = (values, variants)
        plan.points.append(Point(values, cfg, sha, labels=dict(variants)))
    return plan


def check_invalid(plan: Plan, skip_invalid: bool, count: int | None = None) -> None:
    """Refuse a plan with invalid points unless ``skip_invalid``; refuse an empty plan.

    ``count``: the sweep's points when ``plan`` holds only those checked
    before the start (:meth:`LazyPlan.check_indices`).

    Raises
    ------
    SweepError
        Listing each invalid point with its values and the reason.
    """
    if plan.invalid and not skip_invalid:
        shown = plan.invalid[:10]
        lines = "; ".join(f"[{p.describe(plan.variant_keys)}] {p.error.rstrip('.')}" for p in shown)
        more = f" (and {len(plan.invalid) - len(shown)} more)" if len(plan.invalid) > len(shown) else ""
        checked = len(plan.invalid) + len(plan.points)
        of = f"{checked} sweep points" if count is None or count == checked else f"{checked} checked points"
        more_points = "" if count is None or count == checked else f" (of {count:,})"
        raise SweepError(
            f"{len(plan.invalid)} of {of}{more_points} are invalid, "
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
