"""What a sweep varies: the sweep file schema and the grid/zip/repeat expansion.

A sweep file is YAML with a top-level ``base:`` key::

    base: ../paper.yaml                 # experiment config, relative to this file
    set: {simulation.iterations: 5}     # overrides applied to the base (optional)
    grid:                               # Cartesian product of these lists
      controller.lam: [5, 10]
    zip:                                # values that vary together (one group, or a list of groups)
      controller.adaptation.gamma1: [0, 0.5, 1]
      controller.adaptation.gamma2: [0, 0.5, 1]
    repeat: {seeds: [0, 1, 2]}          # or repeat: 3; sets initial_conditions.random.seed
    axes:                               # named variants: partial configs merged into the base
      controller:
        ailc_ffnn: {controller: {kind: ailc_ffnn}}
        computed_torque: {controller: {kind: computed_torque}}
      scenario:
        nominal: {}
        noise: {measurement: {noise: {sigma: 1.0e-3}}}
    sample:                             # Monte Carlo / quasi-Monte Carlo draws (optional; .sample)
      n: 64
      seed: 7
      method: sobol                     # random | sobol | halton | latin_hypercube
      params: {plant.payload.mass: {uniform: [0.0, 2.0]}}
      cross: true                       # each grid point gets the n samples (false: they stand alone)
    max_points: 1000000                 # refuse a larger sweep (default DEFAULT_MAX_POINTS)
    store: metrics                      # full (default): a results file per point; metrics: none (STORE_HELP)
    output: ../../outputs/sweeps/demo   # sweep directory (optional), relative to this file
    threshold: 1.0e-5                   # of first_iter_<headline>_below (optional; default per headline)
    iterations_to: 1.0e-3               # threshold of iterations_to, rad (optional; B5)

The points are the Cartesian product of every ``grid`` list, every ``zip``
group (its lists advance together, so they must have one length), every
``axes`` axis and the ``repeat`` seeds, in that order; the last key varies
fastest. A variant is a partial config: its leaves become dotted keys of the
point (like a zip group that advances together), and a variant that names
another ``kind`` for a block (``controller``, ``plant``, ``reference``)
replaces that block of the base instead of merging into it. Each point's
variant names (:meth:`SweepSpec.expand_named`) name it in listings and label
the summary's columns. Nothing here
knows about experiment configs: :mod:`ailc_cli.sweep.plan` applies the
values to the base config and validates the points.

The points are never all listed: :meth:`SweepSpec.expansion` decodes a
point's index into its values (a mixed-radix number whose digits are the
parts' positions, the last part fastest), and :attr:`SweepSpec.count` is
the product of the parts' lengths, known before anything is planned
(issue 22). A dotted key may address a list element by its position from 0
(``plant.links.2.m``, ``controller.gains.Kp.1``; :func:`~ailc_cli.config.loader.set_dotted`).
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import ConfigDict, Field, ValidationError, field_validator

from ..config.loader import parse_override, read_yaml
from ..config.messages import format_location
from ..config.safe_yaml import load_yaml
from ..config.schema import NumbersNotBooleans
from ..errors import AilcUserError, ConfigError, shortened
from ..metrics import HEADLINE_THRESHOLDS
from .summary_columns import column_clash

SEED_KEY = "initial_conditions.random.seed"
#: Config keys whose value names a file: relative to the sweep file in ``set``, ``grid``, ``zip`` and variants.
PATH_KEYS = ("reference.path", "plant.from", "plant.path")


#: The largest sweep planned without ``max_points`` / ``--max-points`` (issue 22: "Size is checked first").
DEFAULT_MAX_POINTS = 10**7
#: The distributions of a ``sample:`` parameter and how many numbers each takes (``None``: a list of choices).
DISTRIBUTIONS: dict[str, int | None] = {"uniform": 2, "loguniform": 2, "normal": 2, "truncnormal": 4, "choice": None}
#: ``sample.method``: plain pseudo-random draws, or a ``scipy.stats.qmc`` sequence.
SAMPLE_METHODS = ("random", "sobol", "halton", "latin_hypercube")
SampleMethod = Literal["random", "sobol", "halton", "latin_hypercube"]
#: What a sweep keeps of each point (issue 22): ``full``, its results file; ``metrics``, its per-iteration metrics.
StoreMode = Literal["full", "metrics"]
STORE_MODES = ("full", "metrics")
#: The sweep file's ``store`` and ``ailc sweep --store``: what ``metrics`` gives up (docs/sweep.md says the same).
STORE_HELP = (
    "full (default): one HDF5 results file per point; metrics: no file, each point runs in memory and the sweep "
    "keeps its per-iteration metrics only (cheap small points). metrics gives up: continuing an unfinished point "
    "(it reruns from its first iteration), --converge (refused), the report's figures that need signals, the "
    "summary's file column, and scripts that read point files (scripts/compare_step_check.py)"
)


class SweepError(AilcUserError):
    """A sweep that cannot start: bad sweep file, bad ``--grid``, invalid points, changed base."""


class Repeat(NumbersNotBooleans):
    """``repeat: {seeds: [...]}``: one copy of every point per seed."""

    model_config = ConfigDict(extra="forbid")

    seeds: list[int] = Field(min_length=1, description="the seeds, one copy of every point each")

    @field_validator("seeds")
    @classmethod
    def _distinct(cls, seeds: list[int]) -> list[int]:
        if len(set(seeds)) != len(seeds):
            raise ValueError("seeds must be distinct")
        return seeds


def check_distribution(key: str, dist: Any) -> dict[str, Any]:
    """Refuse a ``sample.params`` entry that is not one distribution with numbers it can draw from.

    ``uniform: [lo, hi]`` (lo < hi), ``loguniform: [lo, hi]`` (0 < lo < hi),
    ``normal: [mean, std]`` (std > 0), ``truncnormal: [mean, std, lo, hi]``
    (std > 0, lo < hi), ``choice: [a, b, ...]`` (any values, at least one).

    Raises
    ------
    ValueError
    """
    names = ", ".join(DISTRIBUTIONS)
    if not isinstance(dist, dict) or len(dist) != 1 or next(iter(dist)) not in DISTRIBUTIONS:
        raise ValueError(f"'{key}' must be one distribution ({names}), e.g. {{uniform: [0.0, 2.0]}}, not {dist!r}")
    name, args = next(iter(dist.items()))
    args = as_number(args)
    if not isinstance(args, list) or not args:
        raise ValueError(f"'{key}': {name} takes a list, e.g. {name}: [0.0, 1.0]")
    arity = DISTRIBUTIONS[name]
    if arity is None:
        return {name: args}
    if len(args) != arity or not all(
        isinstance(a, int | float) and not isinstance(a, bool) and math.isfinite(a) for a in args
    ):
        raise ValueError(f"'{key}': {name} takes {arity} finite numbers, not {args!r}")
    lo_hi = {"uniform": (0, 1), "loguniform": (0, 1), "truncnormal": (2, 3)}.get(name)
    if lo_hi is not None and not args[lo_hi[0]] < args[lo_hi[1]]:
        raise ValueError(f"'{key}': {name}'s lower bound {args[lo_hi[0]]} must be below its upper {args[lo_hi[1]]}")
    if name == "loguniform" and args[0] <= 0:
        raise ValueError(f"'{key}': loguniform's bounds must be positive, not {args[0]}")
    if name in ("normal", "truncnormal") and args[1] <= 0:
        raise ValueError(f"'{key}': {name}'s standard deviation must be positive, not {args[1]}")
    return {name: [float(a) for a in args]}


class Sample(NumbersNotBooleans):
    """``sample:``: ``n`` points drawn from distributions of some keys (Monte Carlo, quasi-Monte Carlo; issue 22).

    The draws are one ``n`` x ``d`` array of unit numbers (``method``:
    pseudo-random, or a ``scipy.stats.qmc`` Sobol, Halton or Latin
    hypercube sequence, scrambled by ``seed``), each column turned into its
    parameter's distribution by the inverse CDF (:mod:`ailc_cli.sweep.sample`).
    """

    model_config = ConfigDict(extra="forbid")

    n: int = Field(ge=1, description="the number of samples")
    seed: int = Field(0, ge=0, description="the seed of the draws: the same file and seed draw the same values")
    method: SampleMethod = Field(
        "random", description="random, or a scipy.stats.qmc sequence: sobol, halton, latin_hypercube"
    )
    params: dict[str, dict[str, Any]] = Field(
        min_length=1,
        description="dotted key -> one distribution: {uniform: [lo, hi]}, {loguniform: [lo, hi]}, "
        "{normal: [mean, std]}, {truncnormal: [mean, std, lo, hi]} or {choice: [a, b, ...]}",
    )
    cross: bool = Field(
        True,
        description="true: every point of the grid, zip, axes and repeat gets the n samples; "
        "false: the n samples are points of their own, beside the grid's",
    )

    @field_validator("params")
    @classmethod
    def _distributions(cls, params: dict[str, dict[str, Any]]) -> dict[str, dict[str, Any]]:
        return {key: check_distribution(key, dist) for key, dist in params.items()}


Values = list[Any]
#: What the sweep file's ``threshold`` is: its schema's description (docs/sweep.md says the same).
THRESHOLD_HELP = (
    "threshold of first_iter_<headline>_below: the first iteration whose headline metric of the point's "
    "controller kind (ControllerKind.headline), summed over joints, is below it; default: the headline's own ("
    + ", ".join(f"{v:g} for {k}" for k, v in HEADLINE_THRESHOLDS.items())
    + "); in a sweep mixing kinds of different headlines, one number for every headline"
)
#: A positive, finite threshold (``.inf`` would count every iteration as below it).
Threshold = Annotated[float, Field(gt=0, allow_inf_nan=False)]
ZipGroup = dict[str, Values]

_NUMBER = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?")


def as_number(value: Any) -> Any:
    """YAML 1.1 reads ``1e-6`` (no dot) as a string; read such strings as floats, in lists too."""
    if isinstance(value, str) and _NUMBER.fullmatch(value.strip()):
        return float(value)
    if isinstance(value, list):
        return [as_number(v) for v in value]
    return value


class SweepSpec(NumbersNotBooleans):
    """A sweep definition, from a sweep file or from ``--grid``/``--zip``/``--set``.

    Attributes
    ----------
    base : str
        Path of the base experiment config (absolute, or relative to the
        current directory once loaded by :func:`load_sweep_file`).
    set : dict
        Dotted keys to values applied to the base before the sweep values.
    grid : dict
        Dotted keys to lists of values, combined as a Cartesian product.
    zip : list of dict
        Groups of dotted keys whose lists advance together.
    axes : dict
        Axis name -> variant name -> partial config.
    repeat : Repeat or None
        Seeds for ``initial_conditions.random.seed``.
    sample : Sample or None
        Draws of some keys from distributions, crossed with the rest or beside it.
    max_points : int or None
        The largest count planned (default :data:`DEFAULT_MAX_POINTS`).
    store : str or None
        ``full`` or ``metrics`` (:data:`STORE_HELP`); ``None``: ``full``, or the folder's recorded one.
    output : str or None
        Sweep directory.
    threshold : float or None
        Threshold of ``first_iter_<headline>_below``, the headline metric of
        each point's controller kind summed over joints (:data:`THRESHOLD_HELP`).
    iterations_to : float or None
        Threshold (rad) of the summary's ``iterations_to``.
    """

    model_config = ConfigDict(extra="forbid")

    base: str = Field(description="the base experiment config, relative to this sweep file")
    set: dict[str, Any] = Field(
        default_factory=dict, description="dotted keys to values, applied to the base before the swept values"
    )
    grid: dict[str, Values] = Field(
        default_factory=dict, description="dotted keys to lists of values, combined as a Cartesian product"
    )
    zip: ZipGroup | list[ZipGroup] = Field(
        default_factory=list, description="a group (or a list of groups) of dotted keys whose lists advance together"
    )
    axes: dict[str, dict[str, dict[str, Any]]] = Field(
        default_factory=dict,
        description="axis name -> variant name -> partial config merged into the base (a comparison); "
        "the points are the product of the axes",
    )
    repeat: Repeat | int | None = Field(
        None, description="a count, or {seeds: [...]}: one copy of every point per initial_conditions.random.seed"
    )
    sample: Sample | None = Field(
        None, description="n points drawn from distributions of some keys (Monte Carlo or quasi-Monte Carlo)"
    )
    max_points: int | None = Field(
        None, ge=1, description=f"refuse a sweep of more points (default {DEFAULT_MAX_POINTS:.0e}; --max-points)"
    )
    store: StoreMode | None = Field(None, description=STORE_HELP)
    output: str | None = Field(None, description="the sweep folder, relative to this file (ailc sweep -o overrides)")
    threshold: Threshold | None = Field(None, description=THRESHOLD_HELP)
    iterations_to: Threshold | None = Field(
        None, description="threshold (rad) of iterations_to, the first iteration settled below it; default 1e-3"
    )

    @field_validator("axes")
    @classmethod
    def _variants(cls, axes: dict[str, dict[str, dict[str, Any]]]) -> dict[str, dict[str, dict[str, Any]]]:
        for axis, variants in axes.items():
            if not variants:
                raise ValueError(f"axis '{axis}' has no variants")
            for name, partial in variants.items():
                if not isinstance(partial, dict):
                    raise ValueError(f"variant '{axis}.{name}' must be a partial config (a mapping), not {partial!r}")
        return axes

    @field_validator("set")
    @classmethod
    def _set_numbers(cls, sets: dict[str, Any]) -> dict[str, Any]:
        return {k: as_number(v) for k, v in sets.items()}

    @field_validator("grid")
    @classmethod
    def _nonempty_lists(cls, grid: dict[str, Values]) -> dict[str, Values]:
        for key, values in grid.items():
            if not values:
                raise ValueError(f"'{key}' has an empty list of values")
        return {k: as_number(v) for k, v in grid.items()}

    @field_validator("zip")
    @classmethod
    def _groups(cls, groups: ZipGroup | list[ZipGroup]) -> list[ZipGroup]:
        groups = [groups] if isinstance(groups, dict) else groups
        for group in groups:
            if not group:
                raise ValueError("a zip group is empty")
            lengths = {k: len(v) for k, v in group.items()}
            if len(set(lengths.values())) != 1:
                detail = ", ".join(f"{k} has {n}" for k, n in lengths.items())
                raise ValueError(f"the lists of a zip group advance together and need one length ({detail})")
            if 0 in lengths.values():
                raise ValueError("a zip group has empty lists")
        return [{k: as_number(v) for k, v in group.items()} for group in groups]

    @field_validator("repeat")
    @classmethod
    def _repeat(cls, repeat: Repeat | int | None) -> Repeat | None:
        if isinstance(repeat, int):
            if repeat < 1:
                raise ValueError("repeat must be a positive count or {seeds: [...]}")
            return Repeat(seeds=list(range(repeat)))
        return repeat

    # ----------------------------------------------------------- derived
    @property
    def zip_groups(self) -> list[ZipGroup]:
        """The zip groups as a list (a single mapping is one group)."""
        return self.zip if isinstance(self.zip, list) else [self.zip]

    @property
    def keys(self) -> list[str]:
        """Every swept key, in expansion order (grid, zip groups, axes, seed)."""
        return list(self.key_sources())

    def key_sources(self) -> dict[str, list[str]]:
        """Every swept key, in expansion order, with what sweeps it (``grid``, ``zip``, ``axis 'a'``, ``repeat``).

        A key with more than one source is swept twice (:meth:`check_keys` refuses it).
        """
        sources: dict[str, list[str]] = {}
        groups = self.zip_groups
        parts: list[tuple[str, list[str]]] = [("grid", list(self.grid))]
        parts += [("zip" if len(groups) == 1 else f"zip group {i + 1}", list(g)) for i, g in enumerate(groups)]
        for axis, variants in self.axes.items():
            parts.append((f"axis '{axis}'", [k for partial in variants.values() for k in flatten_partial(partial)]))
        if self.repeat is not None:
            parts.append(("repeat", [SEED_KEY]))
        if self.sample is not None:
            parts.append(("sample", list(self.sample.params)))
        for where, keys in parts:
            for key in dict.fromkeys(keys):  # the variants of one axis may all set a key: one source
                sources.setdefault(key, []).append(where)
        return sources

    def check_keys(self) -> None:
        """Refuse a key swept twice, or both swept and set.

        Raises
        ------
        SweepError
        """
        sources = self.key_sources()
        for key, where in sources.items():
            if not key or any(not part for part in key.split(".")):
                raise SweepError(f"Sweep key '{key}' is not a dotted config key. Fix: write e.g. controller.lam.")
            if len(where) > 1:
                raise SweepError(
                    f"Sweep key '{key}' is swept more than once (by {' and by '.join(where)}). "
                    "Fix: give each key in one place."
                )
        check_axis_names(self.axes, sources)
        seen = set(sources)
        clash = seen & set(self.set)
        if clash:
            raise SweepError(
                f"Key(s) {', '.join(sorted(clash))} are both set and swept. "
                "Fix: drop them from set/--set, or from the grid."
            )

    def expand(self) -> list[dict[str, Any]]:
        """The points as ``{dotted key: value}`` mappings, last key fastest (the ``sample`` block aside).

        A sweep without grid, zip or repeat is one point: the base itself.
        """
        return [values for values, _ in self.expand_named()]

    def expand_named(self) -> list[tuple[dict[str, Any], dict[str, str]]]:
        """The points as in :meth:`expand`, each with its variant of every axis: ``(values, labels)``.

        ``labels`` maps axis name to variant name (empty without axes). The
        names come from the expansion itself, so a variant whose values are
        rewritten when the config is resolved keeps its name. Every point in
        a list: :meth:`expansion` decodes one at a time.
        """
        self.check_keys()
        exp = self.expansion()
        return [exp.at(i) for i in range(exp.count)]

    def parts(self) -> list[list[tuple[dict[str, Any], dict[str, str]]]]:
        """The axes of the product, in expansion order: each a list of ``(values, labels)``, one per position.

        A grid key, a zip group, an axis of variants, the repeat seeds; their
        lengths multiply to the point count (the sample block aside).
        """
        parts: list[list[tuple[dict[str, Any], dict[str, str]]]] = []
        for key, listed in self.grid.items():
            parts.append([({key: v}, {}) for v in listed])
        for group in self.zip_groups:
            n = len(next(iter(group.values())))
            parts.append([({k: vals[i] for k, vals in group.items()}, {}) for i in range(n)])
        for axis, variants in self.axes.items():
            parts.append([(flatten_partial(partial), {axis: name}) for name, partial in variants.items()])
        if isinstance(self.repeat, Repeat):  # a count was made a Repeat by the validator
            parts.append([({SEED_KEY: s}, {}) for s in self.repeat.seeds])
        return parts

    def part_lengths(self) -> list[int]:
        """The length of every part of :meth:`parts`, without building them."""
        lengths = [len(v) for v in self.grid.values()]
        lengths += [len(next(iter(g.values()))) for g in self.zip_groups]
        lengths += [len(v) for v in self.axes.values()]
        if isinstance(self.repeat, Repeat):
            lengths.append(len(self.repeat.seeds))
        return lengths

    @property
    def grid_count(self) -> int:
        """Points of the grid, zip groups, axes and repeat: the product of their lengths (1: the base alone)."""
        return math.prod(self.part_lengths())

    @property
    def count(self) -> int:
        """Every point of the sweep, known before any is planned (issue 22).

        With ``sample``: ``grid_count * n`` when the samples cross the rest,
        ``grid_count + n`` when they stand alone, ``n`` without grid, zip,
        axes or repeat.
        """
        if self.sample is None:
            return self.grid_count
        n = self.sample.n
        if not self.part_lengths():
            return n
        return self.grid_count * n if self.sample.cross else self.grid_count + n

    def expansion(self) -> Expansion:
        """The grid's points by index (:class:`Expansion`), none of them listed."""
        return Expansion(self.parts())

    def repeated_values(self) -> list[str]:
        """Where a part repeats a value (a grid list, a zip group, two variants of an axis with one partial).

        Such a part makes duplicate points: two indices, one experiment.
        Checked without expanding (issue 22); :func:`check_keys` refuses a
        key set by two parts.
        """
        found: list[str] = []
        where = [f"grid '{k}'" for k in self.grid]
        where += ["zip" if len(self.zip_groups) == 1 else f"zip group {i + 1}" for i in range(len(self.zip_groups))]
        where += [f"axis '{a}'" for a in self.axes]
        if isinstance(self.repeat, Repeat):
            where.append("repeat")
        for name, part in zip(where, self.parts(), strict=True):
            seen: dict[Any, int] = {}
            for i, (values, _) in enumerate(part):
                key = canonical(values)
                if key in seen:
                    found.append(f"{name} repeats its value at positions {seen[key] + 1} and {i + 1} ({values})")
                    break
                seen[key] = i
        return found


class Expansion:
    """The points of the product of some parts, by index: ``at(i)`` decodes ``i`` in mixed radix.

    ``i`` is a number whose digits are the positions in the parts, the last
    part the fastest digit (as :func:`itertools.product` orders them), so
    ``at(i)`` is the ``i``-th point of :meth:`SweepSpec.expand_named` without
    listing the others.
    """

    def __init__(self, parts: list[list[tuple[dict[str, Any], dict[str, str]]]]) -> None:
        self.parts = parts
        self.radices = [len(p) for p in parts]
        self.count = math.prod(self.radices)

    def digits(self, index: int) -> list[int]:
        """The position in every part of point ``index``."""
        if not 0 <= index < self.count:
            raise IndexError(index)
        out = []
        for n in reversed(self.radices):
            index, d = divmod(index, n)
            out.append(d)
        return out[::-1]

    def index(self, digits: Sequence[int]) -> int:
        """The point whose position in every part is ``digits`` (the inverse of :meth:`digits`)."""
        i = 0
        for n, d in zip(self.radices, digits, strict=True):
            i = i * n + d
        return i

    def at(self, index: int) -> tuple[dict[str, Any], dict[str, str]]:
        """``(values, labels)`` of point ``index``."""
        values: dict[str, Any] = {}
        labels: dict[str, str] = {}
        for part, d in zip(self.parts, self.digits(index), strict=True):
            part_values, part_labels = part[d]
            values.update(part_values)
            labels.update(part_labels)
        return values, labels


def canonical(value: Any) -> Any:
    """A hashable form of a value in which ``10`` and ``10.0`` are one (a repeated value, :meth:`repeated_values`)."""
    if isinstance(value, bool) or value is None or isinstance(value, str):
        return (type(value).__name__, value)
    if isinstance(value, int | float):
        return ("number", float(value))
    if isinstance(value, dict):
        return ("map", tuple(sorted((str(k), canonical(v)) for k, v in value.items())))
    if isinstance(value, list | tuple):
        return ("list", tuple(canonical(v) for v in value))
    return ("other", repr(value))


def flatten_partial(partial: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """A variant's partial config as ``{dotted key: value}`` (lists and scalars are leaves)."""
    out: dict[str, Any] = {}
    for key, value in partial.items():
        dotted = f"{prefix}.{key}" if prefix else str(key)
        if isinstance(value, dict) and value:
            out.update(flatten_partial(value, dotted))
        else:
            out[dotted] = as_number(value)
    return out


def variant_keys(axes: dict[str, dict[str, dict[str, Any]]]) -> set[str]:
    """Every dotted key some variant of ``axes`` sets (the variant's name stands for these values)."""
    return {key for variants in axes.values() for partial in variants.values() for key in flatten_partial(partial)}


def check_axis_names(axes: dict[str, dict[str, dict[str, Any]]], keys: Iterable[str]) -> None:
    """Refuse an axis or variant without a name, and an axis named like another column of the summary.

    The summary has a column per axis beside ``point_id``, the swept keys,
    ``status``, ... and the metrics; an axis of one of those names would give
    it two columns of one name, which ``summary.h5`` cannot hold.

    Raises
    ------
    SweepError
    """

    keys = list(keys)
    for axis, variants in axes.items():
        if not axis.strip():
            raise SweepError("An axis of the sweep has an empty name. Fix: name it, e.g. controller or scenario.")
        if any(not name.strip() for name in variants):
            raise SweepError(f"A variant of axis '{axis}' has an empty name. Fix: name it, e.g. pd or nominal.")
        clash = column_clash(axis, keys)
        if clash is not None:
            raise SweepError(
                f"Axis '{axis}' is named like {clash}, and the summary gives every axis a column beside that "
                "one: two columns of one name. Fix: give the axis another name, e.g. controller or scenario."
            )


# ----------------------------------------------------------------- loading
def _spec_error(exc: ValidationError, source: str) -> SweepError:
    parts = []
    for err in exc.errors():
        field = format_location(tuple(err["loc"])) or "(top level)"
        if err["type"] == "extra_forbidden":
            names = list(SweepSpec.model_fields)
            parts.append(
                f"{field}: unknown key. Fix: a sweep file has only {', '.join(names[:-1])} and {names[-1]}; "
                "put config keys under set or grid as dotted keys."
            )
        elif err["type"] in ("finite_number", "greater_than") and err["loc"][0] in ("threshold", "iterations_to"):
            parts.append(f"{field}: {err['input']!r} is not a positive finite number. Fix: write e.g. 1.0e-3.")
        elif err["type"] == "missing":
            parts.append(f"{field}: is required. Fix: add it (base: path/to/config.yaml).")
        else:
            msg = err["msg"].removeprefix("Value error, ")
            parts.append(f"{field}: {msg}.")
    seen = list(dict.fromkeys(parts))
    return SweepError(f"Invalid sweep file {source}: " + " ".join(seen[:6]))


def is_sweep_file(data: dict[str, Any]) -> bool:
    """A YAML mapping is a sweep file when it has a top-level ``base:`` key."""
    return "base" in data


def rooted(key: str, value: Any, folder: Path) -> Any:
    """``value`` of dotted ``key`` with the relative file names of :data:`PATH_KEYS` made absolute against ``folder``.

    A mapping is searched too (``reference: {kind: table, path: t.csv}``); other values are returned as they are.
    """
    if isinstance(value, dict):
        return {k: rooted(f"{key}.{k}" if key else str(k), v, folder) for k, v in value.items()}
    if key in PATH_KEYS and isinstance(value, str) and value and not Path(value).is_absolute():
        return str((folder / value).resolve())
    return value


def spec_from_dict(data: dict[str, Any], source: str, relative_to: Path | None = None) -> SweepSpec:
    """Validate sweep-file data; make its paths relative to ``relative_to`` (the sweep file's folder).

    ``base``, ``output`` and the file names of :data:`PATH_KEYS` in ``set``,
    ``grid``, ``zip`` and the variants (a table reference's ``path``, a
    robot file's ``plant.from``, a URDF plant's ``plant.path``) are read relative to ``relative_to``.
    """
    try:
        spec = SweepSpec.model_validate(data)
    except ValidationError as exc:
        raise _spec_error(exc, source) from None
    if relative_to is not None:
        spec.base = str(relative_to / spec.base)
        if spec.output is not None:
            spec.output = str(relative_to / spec.output)
        spec.set = {k: rooted(k, v, relative_to) for k, v in spec.set.items()}
        spec.grid = {k: [rooted(k, v, relative_to) for v in vs] for k, vs in spec.grid.items()}
        spec.zip = [{k: [rooted(k, v, relative_to) for v in vs] for k, vs in g.items()} for g in spec.zip_groups]
        spec.axes = {
            axis: {name: rooted("", partial, relative_to) for name, partial in variants.items()}
            for axis, variants in spec.axes.items()
        }
        if spec.sample is not None:  # a choice of robot or table files
            spec.sample.params = {
                k: {"choice": [rooted(k, v, relative_to) for v in d["choice"]]} if "choice" in d else d
                for k, d in spec.sample.params.items()
            }
    spec.check_keys()
    return spec


def load_sweep_file(path: str | Path) -> SweepSpec:
    """Read and validate a sweep file (see the module docstring).

    Raises
    ------
    SweepError
        Unknown keys, lists of the wrong shape, keys swept twice.
    ConfigError
        Unreadable YAML.
    """
    path = Path(path)
    data = read_yaml(path)
    return spec_from_dict(data, str(path), path.parent)


# ---------------------------------------------------------- command line
def parse_threshold(text: str | None, option: str, example: str) -> float | None:
    """A threshold option's text as a positive finite number (``None`` stays ``None``).

    Raises
    ------
    SweepError
        Text that is not a number, or a number that is not positive and finite.
    """
    if text is None:
        return None
    try:
        value = float(text)
    except ValueError:
        raise SweepError(f"{option} {text!r} is not a number. Fix: e.g. {option} {example}.") from None
    if not (math.isfinite(value) and value > 0):
        raise SweepError(f"{option} {text}: must be a positive finite number. Fix: e.g. {option} {example}.")
    return value


def parse_values_option(text: str, option: str = "--grid") -> tuple[str, list[Any]]:
    """Parse ``key=v1,v2,...`` into the key and its YAML-parsed values.

    The values are read as the YAML flow sequence ``[v1,v2,...]``, so
    ``0,0.5,1`` gives numbers, ``sign,tanh`` strings and
    ``[16,9],[16,32]`` two lists.

    Raises
    ------
    SweepError
    """
    example = f"{option} controller.adaptation.gamma1=0,0.5,1"
    if "=" not in text:
        raise SweepError(f"{option} '{text}' is not of the form key=v1,v2,... Fix: write e.g. {example}.")
    key, raw = (s.strip() for s in text.split("=", 1))
    if not key or any(not p for p in key.split(".")):
        raise SweepError(f"{option} '{text}' has no valid dotted key before '='. Fix: write e.g. {example}.")
    if not raw:
        raise SweepError(f"{option} '{text}' has no values after '='. Fix: write e.g. {example}.")
    try:
        values = load_yaml(f"[{raw}]", option)
    except ConfigError as exc:
        if not exc.issues[0].message.startswith("malformed YAML"):  # past a limit (config/safe_yaml.py)
            raise SweepError(f"{option} '{shortened(text, 100)}': {exc.issues[0]}") from None
        raise SweepError(
            f"{option} '{text}': the values '{raw}' are not a comma-separated list of YAML values. "
            "Fix: separate values by commas and write list values in brackets, e.g. "
            f"{option} controller.observer.Ko=[16,9],[16,32]."
        ) from None
    if not isinstance(values, list) or not values or any(v is None for v in values):
        raise SweepError(f"{option} '{text}' has an empty value. Fix: remove the stray comma.")
    return key, values


def spec_from_options(
    base: str | Path,
    grid: Sequence[str] = (),
    zip_: Sequence[str] = (),
    set_: Sequence[str] = (),
) -> SweepSpec:
    """Build a sweep from an experiment config and ``--grid``/``--zip``/``--set`` options.

    All ``--zip`` options form one group. File names in the values (a robot
    file's ``plant.from``, a table reference's ``path``) are read as if
    written in the config, relative to its folder, as ``ailc run --set``
    reads them; they are made absolute here, so the manifest names the same
    file wherever ``--resume`` is run from.
    """
    folder = Path(base).resolve().parent
    spec_grid: dict[str, Values] = {}
    for text in grid:
        key, values = parse_values_option(text, "--grid")
        if key in spec_grid:
            raise SweepError(f"--grid names '{key}' twice. Fix: list all its values in one --grid {key}=v1,v2.")
        spec_grid[key] = [rooted(key, v, folder) for v in values]
    group: ZipGroup = {}
    for text in zip_:
        key, values = parse_values_option(text, "--zip")
        if key in group:
            raise SweepError(f"--zip names '{key}' twice. Fix: give each key once.")
        group[key] = [rooted(key, v, folder) for v in values]
    sets: dict[str, Any] = {}
    for text in set_:
        parts, value = parse_override(text)
        key = ".".join(parts)
        sets[key] = rooted(key, value, folder)
    data = {"base": str(base), "grid": spec_grid, "zip": [group] if group else [], "set": sets}
    return spec_from_dict(data, "from the command line")
