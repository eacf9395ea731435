"""Prepare a sweep: merge its points with the folder's manifest and find the points still to run.

:func:`prepare_sweep` validates every point (:mod:`.plan`) and reconciles
them with the manifest ``DIR/sweep.yaml`` an earlier sweep left in the
folder: the same base (else ``--force``), points an older ailc named by
another config hash, robot or table files edited since they were recorded,
the ``--converge`` setting. Then it reads every point's file to tell the
finished points from those to continue or to rerun, and returns a
:class:`Prepared`.

Size is checked first (:func:`check_size`): the count is the product of
the parts, refused above ``max_points`` before anything is planned. A
sweep of at most :data:`CHECK_ALL` points is validated and hashed
whole, as before, and its manifest lists every point. A larger one is
checked on a sample (:meth:`~.plan.LazyPlan.check_indices`), and its other
points are planned one at a time while it runs (:meth:`Prepared.iter_run`):
each is validated and hashed just before it is handed to a worker, an
invalid one is recorded as refused (``skipped_invalid``) and the sweep
goes on, and the manifest gains its entry then (issue 22). It reads the folder only (``--dry-run`` stops here);
:func:`~ailc_cli.sweep.run.run_sweep` repeats it under the folder's lock
before it writes anything.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..config.schema import ExperimentConfig
from ..errors import ConfigError
from ..storage.paths import one_folder, path_state
from .converge import settle_converge
from .estimate import duration, point_cost, size
from .manifest import MANIFEST, Manifest, load_manifest, streamed_entries
from .plan import (
    InvalidPoint,
    LazyPlan,
    Plan,
    Point,
    base_data,
    base_hashes,
    check_invalid,
    file_digest,
    format_values,
    known_hashes,
    point_config,
    point_inputs,
    seed_warning,
)
from .sample import sobol_warning
from .spec import DEFAULT_MAX_POINTS, Repeat, SweepError, SweepSpec, check_axis_names
from .state import DB_NAME, iter_points
from .summary_columns import first_below_column, headline_of, threshold_of
from .summary_table import FINISHED, read_point_file

RESUMABLE = ("running", "interrupted", "failed")
#: A sweep of at most this many points is validated and hashed whole before it starts (and its dry run lists
#: every point); a larger one is checked on a sample and planned point by point as it runs (issue 22).
CHECK_ALL = 1000
#: Random combinations a larger sweep checks before it starts, beside every value of every part.
CHECK_COMBINATIONS = 200


def _walk(data: Any, key: str) -> tuple[bool, Any]:
    """``(found, value)`` at dotted ``key`` of plain data; a part of digits indexes a list (from 0)."""
    node = data
    for part in key.split("."):
        if isinstance(node, dict) and part in node:
            node = node[part]
        elif isinstance(node, list) and part.isdigit() and int(part) < len(node):
            node = node[int(part)]
        else:
            return False, None
    return True, node


def lookup(cfg: ExperimentConfig, key: str) -> Any:
    """The value at dotted ``key`` of the resolved config (``None`` if absent; digits index a list)."""
    return _walk(cfg.model_dump(mode="json"), key)[1]


def point_values(cfg: ExperimentConfig, keys: list[str]) -> dict[str, Any]:
    """The point's value of every key its config has (a key of another controller kind's block is left out)."""
    data = cfg.model_dump(mode="json")
    out: dict[str, Any] = {}
    for key in keys:
        found, value = _walk(data, key)
        if found:
            out[key] = value
    return out


def check_size(spec: SweepSpec, max_points: int | None, base_raw: dict[str, Any] | None = None) -> int:
    """Refuse a sweep of more than ``max_points`` points (else the spec's ``max_points``, else 10^7).

    The count is :attr:`SweepSpec.count`, the product of the parts, so this
    takes no time whatever the count (issue 22). The refusal names the count,
    the estimated CPU time and disk (from the base config's cost per point),
    and the fix.

    Raises
    ------
    SweepError
    """
    limit = max_points or spec.max_points or DEFAULT_MAX_POINTS
    count = spec.count
    if count <= limit:
        return count
    cost = ""
    try:
        c = point_cost(point_config(base_raw if base_raw is not None else base_data(spec), {}), spec.store)
        cost = (
            f", about {duration(count * c.seconds)} of CPU on one core and {size(count * c.file_bytes)} "
            "of results files before compression (estimated from the base config's steps)"
        )
    except (ConfigError, OSError, SweepError):
        pass  # a base that does not validate alone: the count says enough
    shape = " x ".join(str(n) for n in spec.part_lengths()) or "1"
    samples = f" x {spec.sample.n} samples" if spec.sample is not None and spec.sample.cross else ""
    if spec.sample is not None and not spec.sample.cross:
        samples = f" + {spec.sample.n} samples"
    raise SweepError(
        f"The sweep has {count:,} points ({shape}{samples}){cost}, more than the limit of {limit:,}, "
        "so nothing was planned. Fix: sweep fewer values (or draw a sample: block of n points instead of a "
        "dense grid), or raise the limit with --max-points N (or max_points: N in the sweep file)."
    )


@dataclass
class Prepared:
    """A sweep ready to run: the merged manifest, every point, the ones to run.

    Attributes
    ----------
    sweep_dir : Path
    manifest : Manifest
        Not written yet (``--dry-run`` stops here).
    points : dict
        Point id -> :class:`Point`, every point of the manifest.
    to_run : list of Point
        Points without a finished file of their config.
    resume : set of str
        Ids in ``to_run`` whose file holds finished iterations to continue from.
    added : int
        Points new to the directory.
    dropped : int
        Points of an old base left out of the manifest (``--force``).
    invalid : list
        Points skipped by ``--skip-invalid``.
    warnings : list of str
    lazy : LazyPlan or None
        A sweep of more than :data:`CHECK_ALL` points: the points beyond the
        manifest's, planned one at a time by :meth:`iter_run`.
    count : int
        The points of the sweep as planned (its spec's count; the manifest's on a resume).
    checked : int
        The points validated before the start (every one up to :data:`CHECK_ALL`).
    """

    sweep_dir: Path
    manifest: Manifest
    points: dict[str, Point]
    to_run: list[Point]
    added: int = 0
    dropped: int = 0
    invalid: list[InvalidPoint] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    resume: set[str] = field(default_factory=set)
    spec: SweepSpec | None = None
    options: dict[str, Any] = field(default_factory=dict)
    plan: Plan | None = None
    lazy: LazyPlan | None = None
    count: int = 0
    checked: int = 0
    refused: int = 0

    @property
    def done(self) -> int:
        """The finished points: listed ones, and streamed ones of the folder's database (:attr:`Manifest.stream`)."""
        stream = self.manifest.stream
        return len(self.points) - len(self.to_run) + (stream.finished if stream is not None else 0)

    @property
    def run_total(self) -> int:
        """The points to run: ``to_run``, plus at most the lazy plan's points the manifest does not list yet
        (nor its database as finished or refused)."""
        if self.lazy is None:
            return len(self.to_run)
        stream = self.manifest.stream
        passed = stream.done.count(1) if stream is not None else 0
        return len(self.to_run) + max(0, self.lazy.count - len(self.points) - passed)

    def iter_run(self) -> Iterator[tuple[Point, bool]]:
        """The points to run, one at a time, each with whether it continues its file: ``(point, resume)``.

        First ``to_run``; then, with a :attr:`lazy` plan, every point of it
        the manifest does not list yet, validated and hashed just now. Such
        a point is *streamed* (:mod:`.state`): it gains its entry, with its
        plan index, when it is reached, and the manifest holds that entry
        only until its final status is saved. A finished file of its config
        is taken as it is (not run), a file with finished iterations is
        continued. An index the folder's database holds as finished or
        refused (:attr:`Manifest.stream`, a resume) is passed without being
        planned again. An invalid point, or a second point of one
        experiment (found by an indexed lookup of its id, not a set of every
        id), is recorded in ``skipped_invalid`` with its message and its
        index, and the sweep goes on (issue 22).
        """
        for listed in self.to_run:
            yield listed, listed.id in self.resume
        if self.lazy is None:
            return
        manifest, lazy = self.manifest, self.lazy
        stream = manifest.stream
        if stream is not None:
            for r in manifest.skipped_invalid:  # refused before: not planned again
                if isinstance(r.get("index"), int):
                    stream.mark(r["index"])
        known = set(self.points)
        known_sha = {p.sha256 for p in self.points.values() if p.sample is None}
        refused = {_record_key(r) for r in manifest.skipped_invalid}
        axes = manifest.definition.get("axes") or {}
        for index in range(lazy.count):
            if stream is not None and stream.passed(index):
                continue
            p = lazy.point_at(index)
            if isinstance(p, InvalidPoint):
                self._refuse({**p.record(), "index": index}, refused)
                continue
            if p.id in known or (p.sample is None and p.sha256 in known_sha):
                continue  # listed by the manifest: prepare_sweep settled it
            found, first_index = manifest.stored_index(p.id)
            if found and first_index != index:
                first = lazy.values_at(first_index) if first_index is not None else (p.values, p.labels)
                why = (
                    f"resolves to the same experiment as point {first[0]} [{format_values(first[0], first[1])}] "
                    "(same config hash), so it would share its results file"
                )
                self._refuse({**InvalidPoint(p.values, why, p.labels, p.sample).record(), "index": index}, refused)
                continue
            entry = _entry(p, manifest.keys, lazy.base_raw)
            entry["index"] = index
            if axes:
                p.labels = {axis: p.labels.get(axis, "") for axis in axes}
                entry["labels"] = dict(p.labels)
            manifest.add_streamed(entry)
            state = settle_entry(entry, self.sweep_dir)
            if state != "finished":
                yield p, state == "resume"

    def _refuse(self, record: dict[str, Any], seen: set[str]) -> None:
        key = _record_key(record)
        if key not in seen:
            seen.add(key)
            self.manifest.skipped_invalid.append(record)
            self.refused += 1


def _record_key(record: dict[str, Any]) -> str:
    """A ``skipped_invalid`` record's identity (its values, variants and sample index), to record it once."""
    return json.dumps([record.get("values"), record.get("labels"), record.get("sample")], sort_keys=True, default=str)


def settle_entry(e: dict[str, Any], sweep_dir: Path) -> str:
    """Read a manifest entry's point file: ``finished`` (recorded as it is), ``resume`` or ``run`` (pending).

    A finished point whose metrics the database holds (it keeps no file) is finished without one.
    """
    pf = read_point_file(sweep_dir / e["file"], e["sha256"])
    stored = e.get("metrics_stored") or e.get("metrics") is not None
    if not pf.usable and stored and e.get("status") in FINISHED:
        return "finished"
    if pf.finished:
        e.update(status=pf.status, message=pf.message, iterations_completed=pf.iterations_completed)
        return "finished"
    if pf.usable and pf.status in RESUMABLE and pf.iterations_completed > 0:
        e.update(
            status="pending",
            message=f"resume: {pf.iterations_completed} of {pf.iterations_planned} "
            f"iterations are finished in its file (it said '{pf.status}')",
            iterations_completed=pf.iterations_completed,
        )
        return "resume"
    reason = {"missing": "", "corrupt": f"rerun: {pf.problem}", "stale": f"rerun: {pf.problem}"}.get(
        pf.status, f"rerun: its file says '{pf.status}'"
    )
    e.update(status="pending", message=reason, iterations_completed=0)
    return "run"


#: The keys of a definition that say which point a plan index is (not ``store``, ``converge``, ``iterations_to``).
PLAN_KEYS = ("grid", "zip", "set", "axes", "sample", "lazy", "repeat")


def same_stream(recorded: dict[str, Any], new: dict[str, Any]) -> bool:
    """Whether two definitions give every plan index the same point, so that streamed rows carry over."""
    return all(recorded.get(k) == new.get(k) for k in PLAN_KEYS)


def _list_streamed(manifest: Manifest, sweep_dir: Path) -> None:
    """Read the folder's streamed rows as listed entries (their flags no longer apply; memory grows with them)."""
    manifest.points.extend(streamed_entries(sweep_dir))
    manifest.stream = None


def _check_streamed_inputs(manifest: Manifest, sweep_dir: Path, force: bool) -> None:
    """Refuse (or with ``force``, plan again) the finished streamed points that read a file edited since.

    The listed points are checked by :func:`_rebuild`, point by point; the streamed ones are not rebuilt,
    so their recorded files (:attr:`~.state.Stream.inputs`, each distinct file once) are digested again
    here, and only when one changed are the rows that read it looked up.

    Raises
    ------
    SweepError
        An edited file, without ``force`` (the message of :func:`_edited_files_error`).
    """
    stream = manifest.stream
    if stream is None or not stream.inputs:
        return
    now = {f: file_digest(f) for f in {f for f, _ in stream.inputs}}
    if all(now[f] == d for f, d in stream.inputs):
        return
    edited: list[tuple[str, str, list[str]]] = []
    for e in iter_points(sweep_dir / DB_NAME, False, "idx IS NOT NULL AND inputs IS NOT NULL"):
        changed = sorted(f for f, d in (e.get("inputs") or {}).items() if now.get(f, d) != d)
        if changed and stream.passed(int(e["index"])):
            if force:
                stream.done[int(e["index"])] = 0  # planned again when reached: its new hash is run
                stream.finished -= 1
            else:
                edited.append((e["id"], format_values(e["values"], e.get("labels"), manifest.variant_keys), changed))
    if edited:
        raise _edited_files_error(sweep_dir, edited)


def _definition(spec: SweepSpec, lazy: bool = False) -> dict[str, Any]:
    out: dict[str, Any] = {"grid": spec.grid, "zip": spec.zip_groups, "set": spec.set}
    if spec.axes:
        out["axes"] = spec.axes
    if spec.sample is not None:
        out["sample"] = spec.sample.model_dump(mode="json")
    if lazy:  # the manifest lists the points reached so far; --resume plans the rest from this definition
        out["lazy"] = True
    if spec.iterations_to is not None:
        out["iterations_to"] = spec.iterations_to
    if isinstance(spec.repeat, Repeat):  # a count was made a Repeat by the validator
        out["repeat"] = {"seeds": spec.repeat.seeds}
    return out


def recorded_values(point: Point, keys: list[str]) -> dict[str, Any]:
    """What the manifest records of a point: :func:`point_values`, plus the given values that resolving leaves
    out of the config (``plant.from``: the robot file, replaced by its block), so that the point can be rebuilt
    from the record alone (``--resume DIR``)."""
    out = point_values(point.cfg, keys)
    for key, value in point.values.items():
        if key not in out and lookup(point.cfg, key) is None:
            out[key] = value
    return out


def _entry(point: Point, keys: list[str], base_raw: dict[str, Any]) -> dict[str, Any]:
    entry: dict[str, Any] = {
        "id": point.id,
        "sha256": point.recorded_sha256,
        "file": point.file,
        "values": recorded_values(point, keys),
        "status": "pending",
        "message": "",
        "iterations_completed": 0,
        "wall_time": None,
    }
    if point.sample is not None:
        entry["sample"] = point.sample
    inputs = point_inputs(base_raw, point.values)
    if inputs:
        entry["inputs"] = inputs
    return entry


def spec_of_definition(manifest: Manifest) -> SweepSpec:
    """The sweep a manifest's definition describes (its ``set`` is in the recorded base already)."""
    d = manifest.definition
    data = {k: d[k] for k in ("grid", "zip", "axes", "repeat", "sample") if d.get(k)}
    return SweepSpec.model_validate({"base": manifest.base_path, **data})


def _names(files: Iterable[str]) -> str:
    return ", ".join(repr(f) for f in files)


def _edited_files_error(sweep_dir: Path, edited: list[tuple[str, str, list[str]]]) -> SweepError:
    """A resume refused because files that points read were edited since the sweep recorded them."""
    files = sorted({f for _, _, fs in edited for f in fs})
    shown = [f"{pid} [{where}]" for pid, where, _ in edited[:3]]
    more = f" and {len(edited) - 3} more" if len(edited) > 3 else ""
    return SweepError(
        f"{'Files' if len(files) > 1 else 'File'} {_names(files)} changed since sweep directory '{sweep_dir}' "
        f"recorded {'them' if len(files) > 1 else 'it'}, and with {'them' if len(files) > 1 else 'it'} the "
        f"experiment of the points that read {'them' if len(files) > 1 else 'it'}: {', '.join(shown)}{more}. "
        "Fix: restore the file, start the sweep in a new directory with -o, or pass --force to rerun those "
        "points with the file as it is now (their earlier files stay in points/)."
    )


def _edited_base_inputs(manifest: Manifest) -> list[str]:
    """The files the recorded base reads (a robot file in ``set``, a table reference) whose edit changed the base.

    Only when the recorded base, read with today's files, no longer has its recorded hash: a file rewritten
    with the same numbers (another format, a comment) is not what changed the base, and a variant's robot
    file is not part of it.
    """
    recorded = {f: d for e in manifest.points for f, d in (e.get("inputs") or {}).items()}
    for f, d in sorted(manifest.stream.inputs) if manifest.stream is not None else ():
        recorded.setdefault(f, d)
    edited = sorted(f for f, d in point_inputs(manifest.base_config, {}).items() if recorded.get(f, d) != d)
    if edited:
        try:
            if manifest.base_sha256 in base_hashes(manifest.base_config):
                return []  # the files hold the same experiment: the change is in the base config itself
        except ConfigError:
            pass  # a file the base can no longer read (removed, or no longer a table)
    return edited


def _rebuild(
    manifest: Manifest, base_raw: dict[str, Any], warnings: list[str], sweep_dir: Path, force: bool = False
) -> dict[str, Point]:
    """The points of an existing manifest, rebuilt from their recorded values.

    A point recorded by a hash this ailc no longer computes for its config
    keeps its name when that hash is one an older ailc gave the config
    (:func:`~ailc_cli.sweep.plan.known_hashes`) and its file is finished:
    it is not rerun. A point whose hash changed because a file it reads
    (``points[].inputs``: a robot or table file) was edited is refused
    unless ``force``. Otherwise it moves to its current name and is run.

    Raises
    ------
    SweepError
        A point that no longer validates; points whose files were edited (without ``force``).
    """
    points: dict[str, Point] = {}
    names: dict[str, str] = {}  # point id -> the point as messages show it
    reads: dict[str, set[str]] = {}  # point id -> the files it reads
    edited: list[tuple[str, str, list[str]]] = []
    merged: list[str] = []
    merged_reads: set[str] = set()
    for e in list(manifest.points):
        inputs = point_inputs(base_raw, e["values"])
        try:
            cfg = point_config(base_raw, e["values"])
        except ConfigError as exc:
            raise SweepError(
                f"Point {e['id']} of the manifest [{format_values(e['values'])}] no longer validates: {exc}"
                + (f" It reads {_names(inputs)}: one may have been edited or removed since." if inputs else "")
                + " Fix for the sweep: "
                + ("restore that file, or " if inputs else "")
                + "start the sweep in a new directory with -o."
            ) from None
        hashes = known_hashes(cfg)
        p = Point(dict(e["values"]), cfg, hashes[0], labels=dict(e.get("labels") or {}), sample=e.get("sample"))
        changed = sorted(f for f, digest in (e.get("inputs") or {}).items() if inputs.get(f) != digest)
        where = format_values(e["values"], p.labels, manifest.variant_keys)
        if p.id != e["id"]:
            old = str(e.get("sha256", ""))
            if old in hashes[1:] and read_point_file(sweep_dir / e["file"], old).finished:
                p.stored_sha256 = old  # named by an older ailc's hash: finished, so kept as it is
            elif changed and not force:
                edited.append((e["id"], where, changed))
            else:
                if changed:
                    why = f"reads {_names(changed)}, edited since it was recorded"
                elif inputs:
                    why = (
                        f"resolves to another config hash (it reads {_names(inputs)}: if that was not edited, "
                        "this ailc computes the hash differently)"
                    )
                else:
                    why = "resolves to another config hash under this ailc version"
                warnings.append(
                    f"point {e['id']} [{where}] {why}; it becomes point {p.id}, run unless its file is finished."
                )
                e.update(id=p.id, sha256=p.sha256, file=p.file, status="pending", metrics=None)
        if inputs:
            e["inputs"] = inputs
        else:
            e.pop("inputs", None)
        if p.id in points:  # two recorded points, one experiment now: one file would hold both
            merged.append(f"[{names[p.id]}] and [{where}] are both {p.id}")
            merged_reads |= reads[p.id] | set(inputs)
        points[p.id] = p
        names[p.id], reads[p.id] = where, set(inputs)
    if edited:
        raise _edited_files_error(sweep_dir, edited)
    if merged:
        cause = (
            f"a file they read ({_names(sorted(merged_reads))}) was edited"
            if merged_reads
            else "this ailc hashes their configs alike"
        )
        raise SweepError(
            f"Points of sweep directory '{sweep_dir}' that were different experiments now resolve to the same "
            f"one: {'; '.join(merged)}. Probably {cause}; one results file cannot hold both. Fix: restore the "
            "file, or start the sweep in a new directory with -o."
        )
    return points


def _settle_threshold(manifest: Manifest, points: dict[str, Point], warnings: list[str]) -> None:
    """Record the default threshold of a sweep of one headline; warn when one threshold serves several."""
    headlines = list(dict.fromkeys(headline_of(p.cfg.controller.kind) for p in points.values()))
    if manifest.threshold is None and len(headlines) == 1:
        manifest.threshold = threshold_of(headlines[0], None)  # the paper's 1e-5, as the folder always recorded
    elif manifest.threshold is not None and len(headlines) > 1:
        warnings.append(
            f"threshold {manifest.threshold:g} is the threshold of every headline metric of this sweep "
            f"({', '.join(map(first_below_column, headlines))}), though those metrics differ in meaning and unit. "
            "Fix: leave threshold out for each headline's default, or sweep one kind at a time."
        )


def _settle_store(manifest: Manifest, existing: Manifest | None, store: str | None) -> None:
    """Record ``store: metrics`` in ``manifest.definition`` (``full`` is recorded by its absence); refuse it with
    ``--converge``.

    ``store`` ``None``: the folder's recorded mode, else ``full``. A folder may hold points of both modes (each
    entry has its file or its metrics), so a later command may change it.

    Raises
    ------
    SweepError
        ``store: metrics`` with ``--converge``.
    """
    chosen = store or (existing.definition.get("store") if existing is not None else None) or "full"
    if chosen == "metrics" and manifest.definition.get("converge"):
        raise SweepError(
            "--converge runs each point's convergence study into its files (the study's and its levels'), and "
            "store: metrics keeps no file, so the two cannot go together. Fix: drop --converge, or use --store full "
            "(and remove store: metrics from the sweep file)."
        )
    if chosen == "metrics":
        manifest.definition["store"] = "metrics"
    else:
        manifest.definition.pop("store", None)


def prepare_sweep(
    spec: SweepSpec | None,
    sweep_dir: Path,
    *,
    force: bool = False,
    skip_invalid: bool = False,
    threshold: float | None = None,
    plan: Plan | None = None,
    converge: dict[str, Any] | None = None,
    max_points: int | None = None,
    check_all: int | None = None,
    store: str | None = None,
) -> Prepared:
    """Validate every point, merge with an existing ``sweep_dir``, find what to run.

    Reads ``sweep_dir`` only; :func:`run_sweep` repeats the merge under the
    folder's lock before it writes anything.

    Parameters
    ----------
    spec : SweepSpec or None
        The sweep to run; ``None`` resumes the one recorded in ``sweep_dir``.
    sweep_dir : Path
    force : bool
        Accept a base config other than the recorded one (the manifest is
        rebuilt for the new base; unchanged point files are reused), and
        robot or table files edited since the manifest recorded them (the
        points that read them are rerun).
    skip_invalid : bool
        Run the valid points when some are invalid instead of refusing.
    threshold : float, optional
        Of every point's ``first_iter_<headline>_below``; default: the spec's,
        the manifest's, then the default of the points' one headline
        (:func:`~ailc_cli.metrics.headline_threshold`), recorded in the manifest.
        A sweep whose points have several headlines and no threshold records
        none: each headline takes its own default. A threshold given to such
        a sweep is one number for every headline, with a warning.
    plan : Plan, optional
        The validated points of ``spec`` from an earlier call (not validated again).
    converge : dict, optional
        ``{levels, ratio}``: every point is a convergence study
        (:mod:`.converge`); recorded in the manifest.
    max_points : int, optional
        Refuse a sweep of more points (:func:`check_size`; default: the spec's, else 10^7).
    check_all : int, optional
        Validate every point of a sweep of at most this many; a larger one is
        checked on a sample and planned as it runs (default: :data:`CHECK_ALL`,
        read at the call, so that a test can set it for a coordinator it starts).
    store : str, optional
        ``full`` or ``metrics`` (``--store``; :data:`~.spec.STORE_HELP`); default: the spec's, else the
        folder's recorded one, else ``full``. ``metrics`` is recorded in the manifest
        (``definition.store``) and refused with ``converge``.

    Raises
    ------
    SweepError
        Invalid points (without ``skip_invalid``), a changed base or edited
        robot or table files (without ``force``), duplicate points, an
        unreadable manifest.
    ConfigError
        A base config that breaks the schema.
    """
    if check_all is None:
        check_all = CHECK_ALL
    sweep_dir = one_folder(sweep_dir, "sweep_dir", "a sweep is a folder", "outputs/sweep-lam")
    if path_state(sweep_dir, "choose a shorter sweep directory (-o, or --resume DIR).") == "file":
        raise SweepError(f"Sweep directory '{sweep_dir}' is a file. Fix: choose a directory with -o.")
    # listed points as entries, streamed ones as flags (a large sweep's resume reads its state in seconds)
    existing = load_manifest(sweep_dir, listed_only=True) if (sweep_dir / MANIFEST).is_file() else None
    warnings: list[str] = []
    added = dropped = 0
    invalid: list[InvalidPoint] = []
    lazy: LazyPlan | None = None
    checked = 0

    if spec is None:
        if existing is None:
            raise SweepError(
                f"Nothing to resume in '{sweep_dir}': it has no {MANIFEST}. "
                "Fix: name a directory made by 'ailc sweep', or start the sweep with a config."
            )
        manifest = existing
        if manifest.stream is not None and not manifest.definition.get("lazy"):
            _list_streamed(manifest, sweep_dir)  # cannot happen with ailc's own folders: listed, to be safe
        points = _rebuild(manifest, manifest.base_config, warnings, sweep_dir, force)
        if threshold is not None:
            manifest.threshold = threshold
        if manifest.definition.get("lazy"):
            lazy = LazyPlan(spec_of_definition(manifest), manifest.base_config)
            _check_streamed_inputs(manifest, sweep_dir, force)
        count = lazy.count if lazy is not None else len(manifest.points)
    else:
        base_raw = plan.base_raw if plan is not None else base_data(spec)
        count = check_size(spec, max_points, base_raw)
        candidate = LazyPlan(spec, base_raw)
        if count > check_all:
            lazy = candidate
            repeats = spec.repeated_values()
            if repeats:
                raise SweepError(
                    f"The sweep has duplicate points: {'; '.join(repeats)}. Two points of one experiment would "
                    "share one results file. Fix: remove the repeated value."
                )
        if plan is None:
            plan = candidate.plan(candidate.check_indices(check_all, CHECK_COMBINATIONS))
        checked = len(plan.points) + len(plan.invalid)
        check_invalid(plan, skip_invalid or spec.sample is not None, count)  # a drawn value may be refused: never stops
        note = sobol_warning(spec.sample)
        if note:
            warnings.append(note)
        invalid = plan.invalid
        note = seed_warning(spec, plan)
        if note:
            warnings.append(note)
        chosen = threshold if threshold is not None else spec.threshold
        same_base = existing is not None and existing.base_sha256 in (plan.base_hashes or [plan.base_sha256])
        if existing is not None and not same_base and not force:
            edited = _edited_base_inputs(existing)
            because = (
                f" It reads {_names(edited)}, edited since the directory recorded {'them' if len(edited) > 1 else 'it'}"
                " (a robot file in set, or a table reference): that alone changes the base."
                if edited
                else ""
            )
            raise SweepError(
                f"The base config differs from the one sweep directory '{sweep_dir}' was made with "
                f"(base hash {existing.base_sha256[:16]} recorded, {plan.base_sha256[:16]} now; recorded base: "
                f"{existing.base_path}).{because} Mixing bases would make the summary compare unlike experiments. "
                f"Fix: write to another directory with -o, restore the base config{' or that file' if edited else ''}, "
                "or pass --force to rebuild the manifest for the new base (point files whose config is unchanged "
                "are reused)."
            )
        old = existing if same_base else None  # a manifest of the same base: its keys and threshold carry over
        keys = list(dict.fromkeys([*(old.keys if old is not None else []), *spec.keys]))
        manifest = Manifest(
            base_path=str(Path(spec.base).resolve()),
            base_sha256=plan.base_sha256,
            base_config=base_raw,
            definition=_definition(spec, lazy is not None),
            keys=keys,
            threshold=chosen if chosen is not None else (old.threshold if old is not None else None),
            skipped_invalid=[p.record() for p in plan.invalid],
        )
        points = {}
        if existing is not None:
            manifest.created_utc = existing.created_utc
            manifest.coordinator = existing.coordinator
            manifest.stored_format = existing.stored_format  # the folder's database is rewritten, not replaced
            if old is not None:
                if existing.stream is not None:
                    if lazy is not None and same_stream(existing.definition, manifest.definition):
                        manifest.stream = existing.stream  # the same sweep again: its streamed rows carry over
                        _check_streamed_inputs(existing, sweep_dir, force)
                    else:  # another sweep of the same base: its plan indices are not this one's
                        _list_streamed(existing, sweep_dir)
                manifest.points = existing.points
                points = _rebuild(manifest, base_raw, warnings, sweep_dir, force)
            elif existing.stream is not None:  # --force to a new base: the old streamed rows go too
                manifest.keep_streamed = False
        # a point kept under an older hash is not added again (a sampled point is named by its index too)
        current = {p.sha256: p for p in points.values() if p.sample is None}
        for p in [] if lazy is not None else plan.points:  # a lazy plan's points are added as they are reached
            known = points.get(p.id) or (current.get(p.sha256) if p.sample is None else None)
            if known is not None:
                known.labels = p.labels  # named by this sweep's variants (the stored names of a renamed variant)
            else:
                points[p.id] = p
                manifest.points.append(_entry(p, keys, base_raw))
                added += 1
        if existing is not None and old is None:
            dropped = len(existing.ids() - set(points)) + (existing.stream.rows if existing.stream is not None else 0)
    checked_points = {p.id: p for p in (plan.points if plan is not None else [])}
    _settle_threshold(manifest, {**checked_points, **points}, warnings)
    settle_converge(manifest, existing, converge, resuming=spec is None)
    _settle_store(manifest, existing, store or (spec.store if spec is not None else None))
    axes = manifest.definition.get("axes") or {}
    check_axis_names(axes, manifest.keys)  # also against the keys of earlier sweeps in this folder
    # every key for every point, taken from its config (old points gain new keys)
    for e in manifest.points:
        point = points[e["id"]]
        e["values"] = recorded_values(point, manifest.keys)
        if axes:  # the variant of every axis, by name: what listings and the summary call the point
            # from the expansion, or the manifest for a point this sweep does not list ("" for an axis it lacks)
            point.labels = {axis: point.labels.get(axis, "") for axis in axes}
            e["labels"] = dict(point.labels)

    to_run, resume = [], set()
    for e in manifest.points:
        state = settle_entry(e, sweep_dir)
        if state != "finished":
            to_run.append(points[e["id"]])
            if state == "resume":
                resume.add(e["id"])
    options = {
        "force": force,
        "skip_invalid": skip_invalid,
        "threshold": threshold,
        "converge": converge,
        "max_points": max_points,
        "check_all": check_all,
        "store": store,
    }
    return Prepared(
        sweep_dir,
        manifest,
        points,
        to_run,
        added,
        dropped,
        invalid,
        warnings,
        resume,
        spec,
        options,
        plan,
        lazy,
        count,
        checked,
    )


__all__ = ["CHECK_ALL", "Prepared", "check_size", "lookup", "point_values", "prepare_sweep", "recorded_values"]
