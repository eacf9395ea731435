"""Writing a results file: a run's header, its iterations as they finish, its final status.

:class:`ResultsWriter` is the results sink ailc ships (:mod:`.sink`); the
file's layout is :mod:`.layout`. Every change (the header, each iteration,
the final status) is a commit of :class:`~ailc_cli.storage.commit.FilePair`:
written and fsynced in a working copy, then renamed into place. A run killed at any instant (SIGKILL, power
loss) leaves the file as of its last commit, which opens and holds every
finished iteration with the profiles of the last one; ``status`` then still
says ``running``. SIGINT and SIGTERM wait for a commit to end.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import Any

import h5py
import numpy as np

from .. import interrupts
from ..config.loader import config_differences, config_hash, config_to_yaml
from ..config.schema import ExperimentConfig
from ..controllers import is_oracle
from ..errors import AilcUserError, CodeVersionError, OutputPathError
from ..iterations import IterationResult, Resume, Setup
from ..metrics import METRICS
from ..scenarios import scenario_summary
from .commit import FilePair, storage_error
from .layout import SCHEMA_VERSION, SCHEME, SIGNAL_INFO, SQUEEZED
from .paths import check_output_path
from .provenance import environment, plugin_attrs, utc_now
from .reader import as_text, open_results, plain_value


def _user_error(exc: OSError, path: Path) -> AilcUserError | None:
    err = storage_error(exc, path)
    if err is None and isinstance(exc, (PermissionError, FileNotFoundError, NotADirectoryError, IsADirectoryError)):
        err = OutputPathError(
            f"Cannot write '{path}' ({exc.strerror or exc}). Fix: choose a folder you can write to with -o."
        )
    return err


def _signal_rows(name: str, arr: np.ndarray) -> np.ndarray:
    """A signal as stored: (N, k), except that a one-column m is (N,) (schema 1)."""
    arr = np.asarray(arr, dtype=float)
    return arr[:, 0] if name in SQUEEZED and arr.ndim == 2 and arr.shape[1] == 1 else arr


def _describe(name: str) -> str:
    info = METRICS.get(name) if hasattr(METRICS, "get") else None
    return str(getattr(info, "description", "")) if info is not None else ""


def _append_rows(group: h5py.Group, name: str, j: int, row: np.ndarray, **create: Any) -> h5py.Dataset:
    """Set row ``j`` (0-based) of the resizable ``group/name``, made from the row's shape when absent."""
    if 0 in row.shape:
        raise AilcUserError(
            f"Cannot store {group.name}/{name}: its iteration rows are empty (shape {row.shape}), "
            "so the config gives an empty layout (e.g. controller.fnn.centers without centers). "
            "Fix: give every FNN input at least one center."
        )
    d = group.get(name)
    if d is None:
        # rows of iterations that did not compute it (a resumed older file) read NaN, never 0
        d = group.create_dataset(
            name,
            shape=(0, *row.shape),
            maxshape=(None, *row.shape),
            dtype=row.dtype,
            chunks=(1, *row.shape) if row.shape else (1024,),
            fillvalue=np.nan,
            **create,
        )
    if tuple(d.shape[1:]) != tuple(row.shape):
        raise ValueError(f"/{group.name}/{name}: iteration rows of shape {row.shape}, the file has {d.shape[1:]}")
    d.resize(j + 1, axis=0)
    d[j] = row
    return d


def _append_strings(group: h5py.Group, name: str, j: int, text: str) -> None:
    d = group.get(name)
    if d is None:
        d = group.create_dataset(name, shape=(0,), maxshape=(None,), dtype=h5py.string_dtype(), chunks=(256,))
    d.resize(j + 1, axis=0)
    d[j] = text


def _truncate(f: h5py.File, count: int) -> None:
    """Drop rows past ``count`` (a schema-1 file of ailc up to aa824c1 killed inside an append)."""
    for group in ("signals", "parameters", "metrics", "provenance"):
        if group in f:
            for d in f[group].values():
                if isinstance(d, h5py.Dataset) and d.maxshape and d.maxshape[0] is None and d.shape[0] > count:
                    d.resize(count, axis=0)


class ResultsWriter:
    """Create a results file and commit iterations to it as they finish.

    The results sink ailc ships (:class:`~ailc_cli.storage.sink.ResultsSink`).

    Parameters
    ----------
    path : str or Path
    cfg : ExperimentConfig
        Resolved config (stored as YAML and hashed).
    setup : ailc_cli.iterations.Setup
        Time grid, reference and schedule of the run.
    overwrite : bool
        Replace an existing file (otherwise :class:`OutputExistsError`). The
        old file stays as it was until the first iteration is committed.
    mirror : bool
        Commit every change as it comes (a live run, default). ``False``
        writes everything to the working copy and commits once, in
        :meth:`finish` (:func:`~ailc_cli.experiment.write_outcome`).

    Notes
    -----
    Use as a context manager; :meth:`finish` sets the final status. Leaving
    the block with ``KeyboardInterrupt`` marks the file ``interrupted``, with
    any other exception ``failed``; committed iterations are kept either way.
    A new file (no ``overwrite``) is committed at once with no iteration, so
    the name is claimed exclusively before any time is spent.
    """

    def __init__(
        self,
        path: str | Path,
        cfg: ExperimentConfig,
        setup: Setup,
        *,
        overwrite: bool = False,
        mirror: bool = True,
        _pair: FilePair | None = None,
    ):
        self.path = Path(path)
        self.cfg = cfg
        self.count = 0
        self.profile_dt = float(
            getattr(setup.params, "profile_dt", None) or cfg.simulation.profile_dt or cfg.simulation.record_dt
        )
        env = environment()
        self._code = (env["ailc_version"], env["git_commit"])
        engine = getattr(setup, "engine", None)
        # descriptions and units of every signal: the engine's and the controller kind's, the historic texts first
        own = {s.name: (s.description, s.units) for s in getattr(engine, "signals", ())}
        self._info = {**own, **SIGNAL_INFO}
        if "u_cmd" in own:  # with a torque limit u is the applied torque, not the law's (issue 19)
            self._info["u"] = own["u"]
        if _pair is not None:  # see reopen()
            self.pair = _pair
            return
        check_output_path(self.path, overwrite, "output")  # 'ailc run' checked it first, naming its own option
        replacing = overwrite and self.path.exists()
        try:
            self.pair = FilePair.create(self.path, overwrite=overwrite, mirror=mirror)
            self.pair.write(lambda f: self._header(f, cfg, setup, env))
            if mirror and not replacing:
                self.pair.commit()
        except OSError as exc:
            err = _user_error(exc, self.path)
            if getattr(self, "pair", None) is not None:
                self.pair.close(commit=False)
            if err is None:
                raise
            raise err from None

    def _header(self, f: h5py.File, cfg: ExperimentConfig, setup: Setup, env: dict[str, str]) -> None:
        attrs: dict[str, Any] = {
            "schema_version": SCHEMA_VERSION,
            "created_utc": utc_now(),
            "status": "running",
            "message": "",
            "iterations_completed": 0,
            "iterations_planned": cfg.simulation.iterations,
            "dt": float(setup.params.dt),
            "record_dt": float(cfg.simulation.record_dt),
            "profile_dt": self.profile_dt,
            "T": float(cfg.simulation.T),
            "scheme": SCHEME,
            "config_sha256": config_hash(cfg),
            "name": cfg.name,
            "n_joints": cfg.n_joints,
            "plant_kind": cfg.plant.kind,
            "controller_kind": cfg.controller.kind,
            "oracle": is_oracle(cfg),  # the controller reads the true plant state (baselines B1, B3)
            "scenarios": scenario_summary(cfg),
            **env,
            **plugin_attrs(cfg),
        }
        f.attrs.update(attrs)
        f.create_dataset("config", data=config_to_yaml(cfg), dtype=h5py.string_dtype())
        f.create_dataset("time", data=setup.time).attrs["units"] = "s"
        ref = f.create_group("reference")
        for name in ("qd", "qd_dot", "qd_ddot"):
            ref.create_dataset(name, data=getattr(setup, name))
        sch = f.create_group("schedule")
        for name in ("q0", "qdot0", "eps"):
            if getattr(setup, name, None) is not None:
                sch.create_dataset(name, data=getattr(setup, name))
        f.create_group("signals")
        par = f.create_group("parameters")
        for name, arr in setup.carry0.items():  # the controller's initial carry, e.g. W0, theta0
            par.create_dataset(f"{name}0", data=arr)
        f.create_group("metrics")
        f.create_group("provenance")

    @classmethod
    def reopen(
        cls, path: str | Path, cfg: ExperimentConfig, setup: Setup, *, force: bool = False
    ) -> tuple[ResultsWriter, Resume | None]:
        """Reopen an unfinished file of the same config to continue its run.

        Returns the writer and an :class:`ailc_cli.iterations.Resume` (``None``
        when no iteration had finished). Rows past ``iterations_completed``
        (a write of an older ailc cut short) and any ``/step_check`` or
        ``/diverged`` are dropped; the status goes back to ``running``.

        Parameters
        ----------
        force : bool
            Continue although the code (ailc version or git commit) differs
            from the code that computed the stored iterations; the file then
            says so in ``forced_resume``.

        Raises
        ------
        AilcUserError
            The file is of another config, already complete, diverged, or
            lacks the last iteration's profiles; :class:`CodeVersionError`
            for other code without ``force``; :class:`FileInUseError` while a
            live run holds it.
        """
        path = Path(path)
        open_results(path).close()  # the layout checks, with their messages
        try:
            pair = FilePair.reopen(path)
        except OSError as exc:
            err = _user_error(exc, path)
            if err is None:
                raise
            raise err from None
        try:
            f = pair.committed
            if f is None:  # reopen opens the committed copy first
                raise RuntimeError(f"'{path}': reopened without its committed copy")
            status = str(plain_value(f.attrs.get("status", "")))
            diffs = config_differences(
                as_text(f["config"][()]), str(plain_value(f.attrs.get("config_sha256", ""))), cfg
            )
            if diffs:
                raise AilcUserError(
                    f"Cannot resume '{path}': it was written by a different config ("
                    + "; ".join(diffs[:6])
                    + ("; ..." if len(diffs) > 6 else "")
                    + "). Fix: resume with the config that made it, or run to a new file with -o."
                )
            if status == "complete":
                raise AilcUserError(
                    f"Cannot resume '{path}': the run is already complete. Fix: nothing to do, "
                    "or run to a new file with -o."
                )
            if status == "diverged":
                raise AilcUserError(
                    f"Cannot resume '{path}': the run diverged, and continuing would diverge again. "
                    "Fix: change the config and run to a new file with -o."
                )
            count = int(f.attrs.get("iterations_completed", 0))
            writer = cls(path, cfg, setup, _pair=pair)
            writer.count = count
            others = writer._other_code(f, count)
            if others and not force:
                raise CodeVersionError(
                    f"Cannot resume '{path}': its iterations were computed by other code ({others}), this is "
                    f"ailc {writer._code[0]} at git commit {writer._code[1] or 'unknown'}. Mixing them would give "
                    "a file whose iterations no single version reproduces. Fix: resume with the code that made "
                    "it, or pass --force to continue anyway (the file then records it), or run to a new file."
                )
            profiles = writer._profiles(f, count)
            resume: Resume | None = None
            if count:
                resume = Resume(count + 1, carry_profile=profiles)
            env = environment()
            note = (
                (
                    f"resumed at iteration {count + 1} by ailc {env['ailc_version']} ({env['git_commit'] or 'no git'})"
                    f" with --force although iterations were computed by {others}"
                )
                if others
                else ""
            )
            old_note = str(plain_value(f.attrs.get("forced_resume", "")))

            def reopened(g: h5py.File) -> None:
                _truncate(g, count)
                for group in ("step_check", "diverged"):
                    if group in g:
                        del g[group]
                for group in ("signals", "parameters", "metrics", "provenance"):
                    g.require_group(group)
                extra = {"forced_resume": (old_note + "; " if old_note else "") + note} if note else {}
                g.attrs.update(
                    {
                        "status": "running",
                        "message": "",
                        "resumed_utc": utc_now(),
                        "resumed_ailc_version": env["ailc_version"],
                        "resumed_git_commit": env["git_commit"],
                        **extra,
                    }
                )
                for k in ("finished_utc", "diverged_iteration", "diverged_time", "wall_time_total"):
                    if k in g.attrs:
                        del g.attrs[k]

            pair.commit(reopened)
        except BaseException:
            pair.close(commit=False)
            raise
        return writer, resume

    def _other_code(self, f: h5py.File, count: int) -> str:
        """The code versions that computed the stored iterations, if any differs from this code ('' if none)."""
        if "provenance" in f and "ailc_version" in f["provenance"] and count:
            versions = [as_text(v) for v in f["provenance"]["ailc_version"][:count]]
            commits = [as_text(c) for c in f["provenance"]["git_commit"][:count]]
        elif count:  # files of ailc up to aa824c1: the version attributes of their creation
            versions = [str(plain_value(f.attrs.get("ailc_version", "")))] * count
            commits = [str(plain_value(f.attrs.get("git_commit", "")))] * count
        else:
            return ""
        mine_v, mine_c = self._code
        # strict=False: a damaged file's columns may differ in length; the shorter one decides, as before
        other = sorted(
            {
                (v, c)
                for v, c in zip(versions, commits, strict=False)
                if v != mine_v or (c and mine_c and c != mine_c) or bool(c) != bool(mine_c)
            }
        )
        return ", ".join(f"ailc {v} at git commit {c or 'unknown'}" for v, c in other)

    def _profiles(self, f: h5py.File, count: int) -> dict[str, np.ndarray]:
        """Every ``<c>_profile`` of the file, checked to be iteration ``count``'s."""
        par = f["parameters"]
        names = sorted(k[: -len("_T")] for k in par if k.endswith("_T"))
        profiles: dict[str, np.ndarray] = {}
        if not count:
            return profiles
        for name in names:
            d = par.get(f"{name}_profile")
            label = int(d.attrs.get("iteration", -1)) if d is not None else None
            if label != count:
                have = "none" if d is None else f"iteration {label}'s"
                raise AilcUserError(
                    f"Cannot resume '{self.path}': it lacks the {name} profile of iteration {count} "
                    f"(it has {have}). Fix: run to a new file with -o."
                )
            profiles[name] = d[...]
        if not profiles:
            raise AilcUserError(
                f"Cannot resume '{self.path}': it holds no profiles to continue from. Fix: run to a new file with -o."
            )
        return profiles

    # ------------------------------------------------------------------ writes
    def _commit(self, change: Callable[[h5py.File], None]) -> None:
        try:
            self.pair.commit(change)
        except OSError as exc:
            err = _user_error(exc, self.path)
            if err is None:
                raise
            raise err from None

    def _write(self, change: Callable[[h5py.File], None]) -> None:
        """A commit in a live run; a write into the one copy with ``mirror=False``."""
        if self.pair.mirror:
            self._commit(change)
            return
        try:
            self.pair.write(change)
        except OSError as exc:
            err = _user_error(exc, self.path)
            if err is None:
                raise
            raise err from None

    def append(self, it: IterationResult) -> None:
        """Commit one finished iteration (an ``IterationResult``): after it returns, it is on disk."""
        j = self.count
        code = self._code
        profile_dt = self.profile_dt

        def change(f: h5py.File) -> None:
            sig = f["signals"]
            for name, arr in it.signals.items():
                new = name not in sig
                d = _append_rows(
                    sig, name, j, _signal_rows(name, arr), compression="gzip", compression_opts=4, shuffle=True
                )
                if new and name in self._info:
                    d.attrs["description"], d.attrs["units"] = self._info[name]
            par = f["parameters"]
            for name, arr in it.carry_T.items():
                _append_rows(par, f"{name}_T", j, np.asarray(arr, dtype=float))
            if j == 0 and "W" in it.carry_T and "n_rules" not in f.attrs:
                f.attrs["n_rules"] = int(np.shape(it.carry_T["W"])[0])
            met = f["metrics"]
            for name, value in it.metrics.items():
                new = name not in met
                d = _append_rows(met, name, j, np.asarray(value, dtype=float))
                if new:
                    d.attrs["description"] = _describe(name)
            new = "wall_time" not in met
            d = _append_rows(met, "wall_time", j, np.asarray(float(it.wall_time)))
            if new:
                d.attrs["description"] = "seconds in the compiled loop for the iteration"
            prov = f.require_group("provenance")
            _append_strings(prov, "ailc_version", j, code[0])
            _append_strings(prov, "git_commit", j, code[1])
            for name, arr in it.carry_profile.items():
                arr = np.asarray(arr, dtype=float)
                d = par.get(f"{name}_profile")
                if d is None or d.shape != arr.shape:
                    if d is not None:
                        del par[f"{name}_profile"]
                    d = par.create_dataset(f"{name}_profile", shape=arr.shape, dtype="f8")
                d[...] = arr
                d.attrs["iteration"] = it.j
                d.attrs["dt"] = profile_dt
            f.attrs["iterations_completed"] = j + 1

        with interrupts.deferred():  # a signal during the commit is raised once the count says what the file holds
            self._write(change)
            self.count = j + 1

    def write_diverged(self, it: IterationResult) -> None:
        """Keep the signals of the trial that diverged (NaN after its last healthy sample)."""
        if it.diverged_at is None:
            raise ValueError(f"write_diverged: iteration {it.j} did not diverge (its diverged_at is None)")
        diverged_at = float(it.diverged_at)

        def change(f: h5py.File) -> None:
            # a run that diverged in its first iteration still names what it records, with 0 rows
            for group, rows in (
                ("signals", {k: _signal_rows(k, v) for k, v in it.signals.items()}),
                ("parameters", {f"{k}_T": np.asarray(v, dtype=float) for k, v in it.carry_T.items()}),
            ):
                for name, row in rows.items():
                    if name not in f[group] and 0 not in row.shape:
                        shape = row.shape
                        d = f[group].create_dataset(
                            name,
                            shape=(0, *shape),
                            maxshape=(None, *shape),
                            dtype="f8",
                            chunks=(1, *shape),
                            fillvalue=np.nan,
                        )
                        if name in self._info:
                            d.attrs["description"], d.attrs["units"] = self._info[name]
            g = f.require_group("diverged")
            g.attrs.update({"iteration": it.j, "time": diverged_at})
            sig = g.require_group("signals")
            for name, arr in it.signals.items():
                sig.create_dataset(
                    name, data=_signal_rows(name, arr), compression="gzip", compression_opts=4, shuffle=True
                )

        self._write(change)

    def set_attrs(self, **attrs: Any) -> None:
        self._write(lambda f: f.attrs.update(attrs))

    def stored_metrics(self) -> dict[str, np.ndarray]:
        """Every metric of the committed iterations, also those of an earlier session."""
        f = self.pair.latest
        return {k: d[: self.count] for k, d in f["metrics"].items() if k != "wall_time"}

    def write_step_check(self, check: StepCheck) -> None:
        """Store the ``--check-step`` comparison (see :class:`StepCheck`)."""

        def change(f: h5py.File) -> None:
            g = f.require_group("step_check")
            g.attrs.update(
                {
                    "dt": check.dt,
                    "dt_fine": check.dt_fine,
                    "tolerance": check.tolerance,
                    "status_fine": check.status_fine,
                }
            )
            rel = g.require_group("relative_change")
            for name, value in check.relative_change.items():
                d = rel.create_dataset(name, data=value)
                d.attrs["tolerance"] = check.tolerance
                d.attrs["flagged"] = bool(value > check.tolerance)
            fine = g.require_group("metrics_fine")
            for name, arr in check.metrics_fine.items():
                fine.create_dataset(name, data=arr)

        self._write(change)

    def finish(self, status: str, message: str = "", **attrs: Any) -> None:
        """Commit the final status (one of :data:`STATUSES`) and close the file.

        A run that replaces a file (``overwrite``) and ends ``interrupted``
        or ``failed`` before its first iteration leaves the old file as it
        was and removes its own working copy.
        """
        pair = getattr(self, "pair", None)
        if pair is None or pair.work is None and pair.done is None:
            return
        if pair.done is None and self.count == 0 and status in ("interrupted", "failed") and self.path.exists():
            pair.close(commit=False)
            return
        final = {"status": status, "message": message, "finished_utc": utc_now(), **attrs}
        try:
            pair.write(lambda f: f.attrs.update(final))
            pair.close()
        except OSError as exc:
            pair.close(commit=False)
            err = _user_error(exc, self.path)
            if err is None:
                raise
            raise err from None
        except BaseException:
            pair.close(commit=False)
            raise

    def __enter__(self) -> ResultsWriter:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        pair = getattr(self, "pair", None)
        if pair is None or pair.work is None and pair.done is None:
            return
        if exc_type is None:
            self.finish("interrupted", "the writer was closed without a final status")
            return
        kind = "interrupted" if issubclass(exc_type, KeyboardInterrupt) else "failed"
        message = (
            f"interrupted after {self.count} finished iterations"
            if kind == "interrupted"
            else f"{exc_type.__name__}: {exc}"
        )
        try:
            with interrupts.deferred():
                self.finish(kind, message)
        except (AilcUserError, OSError):
            pass  # e.g. the disk is still full: the committed file keeps its iterations; the first error is raised


@dataclass
class StepCheck:
    """A run's metrics against the same run at half the step (``--check-step``)."""

    dt: float
    dt_fine: float
    tolerance: float
    status_fine: str
    relative_change: dict[str, float] = field(default_factory=dict)
    metrics_fine: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def flagged(self) -> list[str]:
        return [k for k, v in self.relative_change.items() if v > self.tolerance]
