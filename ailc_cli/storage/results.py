"""The HDF5 results file: one per run, written iteration by iteration.

Layout (schema version :data:`SCHEMA_VERSION`; the README documents it and
later tools rely on these names)::

    /                     attributes: schema_version, ailc_version, created_utc,
                          status (running|complete|diverged|interrupted|failed),
                          message, iterations_completed, iterations_planned,
                          dt, record_dt, T, scheme, config_sha256, git_commit, name,
                          n_joints, n_rules, controller_kind, oracle (true when the
                          controller reads the true plant state, e.g. pd with measured
                          velocity), python/numpy/numba/h5py/hdf5 versions,
                          host, platform; when diverged: diverged_iteration, diverged_time;
                          when resumed: resumed_utc, resumed_ailc_version, resumed_git_commit,
                          and forced_resume when --force let other code continue it
    /config               the resolved config as YAML text (string dataset)
    /time                 (N,) s
    /reference/{qd,qd_dot,qd_ddot}          (N, n)
    /schedule/{q0,qdot0,eps}                (J_planned, n)
    /signals/<name>       (J, N, k), resizable along J, one chunk per iteration,
                          gzip; which names exist depends on the controller; a
                          one-column m is stored (J, N)
    /parameters/<c>_T     (J, ...)         what iteration j hands over, e.g. W_T (J, M, n),
                          theta_T (J, 2, n_theta) (rows multiply Y = [1, m])
    /parameters/<c>0      the initial values, e.g. W0, theta0
    /parameters/<c>_profile  the last finished iteration's profile on the profile grid,
                          e.g. W_profile (N_p, M, n), theta_profile (N_p, 2, n_theta)
                          (attributes ``iteration``, ``dt`` = profile_dt); uncompressed
    /metrics/<name>       (J, n) or (J,), attribute ``description``; wall_time (J,);
                          which names exist depends on the controller (and on the
                          ailc that wrote the file: a metric added later is absent)
    /provenance/{ailc_version,git_commit}   (J,) strings: the code that computed
                          each iteration (absent in files of ailc up to aa824c1)
    /diverged             only when diverged: attributes iteration, time; the
                          diverged trial's signals/<name> up to the last healthy
                          sample, NaN after it
    /step_check           only with --check-step: attributes dt, dt_fine, tolerance,
                          status_fine; /step_check/relative_change/<metric> (scalar,
                          attributes tolerance, flagged); /step_check/metrics_fine/<metric>

Every change (the header, each iteration, the final status) is a commit of
:class:`~ailc_cli.storage.commit.FilePair`: written and fsynced in a working
copy, then renamed into place. A run killed at any instant (SIGKILL, power
loss) leaves the file as of its last commit, which opens and holds every
finished iteration with the profiles of the last one; ``status`` then still
says ``running``. SIGINT and SIGTERM wait for a commit to end.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING, Any

import h5py
import numpy as np

from .. import interrupts
from ..config.loader import config_differences, config_hash, config_to_yaml
from ..config.schema import ExperimentConfig
from ..controllers import is_oracle
from ..errors import (
    AilcUserError,
    CodeVersionError,
    FileInUseError,
    OutputExistsError,
    OutputPathError,
    ResultsFileError,
)
from ..metrics import METRICS
from ..scenarios import scenario_summary
from .commit import FilePair, is_locked, storage_error
from .paths import WORKING_COPY_BYTES, check_name_length, path_state, writable_folder
from .provenance import environment, utc_now

if TYPE_CHECKING:  # the iteration loop's plain data (importing the loop here would load the engine for a report)
    from ..iterations import IterationResult, Resume, Setup

SCHEMA_VERSION = 1
SCHEME = "rk4-fixed-step, v re-evaluated at every stage"
STATUSES = ("running", "complete", "diverged", "interrupted", "failed")

SIGNAL_INFO: dict[str, tuple[str, str]] = {
    "q": ("joint position q_ij(t)", "rad"),
    "q_dot": ("joint velocity q_ij'(t)", "rad/s"),
    "e": ("output tracking error e = qd - q", "rad"),
    "e_hat": ("observer output eh = C^T Eh", "rad"),
    "e_tilde": ("output observation error et = e - eh", "rad"),
    "ea": ("auxiliary error ea = et + ya", "rad"),
    "phi": ("boundary-layer half width phi = eps exp(-lam t)", "rad"),
    "ephi": ("dead-zone error ephi = ea - phi sat(ea/phi)", "rad"),
    "v": ("control law v = W^T xi + robust + stab, at the sample instant", "N m"),
    "u": ("torque u = (L(s)/F(tau s))[v], average over [t_(k-1), t_k] (sample 0: u(0))", "N m"),
    "m": ("normalization signal m(t)", "1"),
    "fnn": ("filtered-FNN term W^T xi", "N m"),
    "robust": ("robust learning term sgn(ephi) theta^T Y", "N m"),
    "stab": ("stabilization term ephi Y^T Y", "N m"),
    "ed": (
        "velocity error as the controller knows it: dirty derivative of e_m, or qd' - q' if measured (baselines B1)",
        "rad/s",
    ),
    "uff": ("learned feedforward uff_j(t) the trial applied (baselines B2)", "N m"),
}
SQUEEZED = ("m",)  # signals stored (J, N) when they have one column (schema 1)


def check_output_path(path: Path, overwrite: bool, option: str = "-o") -> None:
    """Refuse an output path that cannot take a new results file; create its folder.

    Raises
    ------
    OutputExistsError
        ``path`` exists and ``overwrite`` is false.
    OutputPathError
        ``path`` is a folder, its folder cannot be made or written.
    FileInUseError
        ``overwrite`` of a file that a live run holds.
    """
    path = Path(path)
    check_name_length(path, option, WORKING_COPY_BYTES)  # also a name too long to look up
    state = path_state(path, f"choose a shorter path with {option}.")
    if state == "folder":
        raise OutputPathError(
            f"Output path '{path}' is a folder, not a results file. Fix: name a file, e.g. -o {path / 'run.h5'}."
        )
    if state == "file" and not overwrite:
        raise OutputExistsError(
            f"Output file '{path}' already exists and is never overwritten silently. "
            "Fix: choose another path with -o, or pass --overwrite to replace it."
        )
    if overwrite and is_locked(path):
        raise FileInUseError(
            f"'{path}' is held by a live ailc run, so --overwrite would replace a file that is still being "
            "written. Fix: wait for that run to end (or stop it), or write to another file with -o."
        )
    writable_folder(path.parent, f"folder of '{path}'")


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
        self._info = {**{s.name: (s.description, s.units) for s in getattr(engine, "signals", ())}, **SIGNAL_INFO}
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
            status = str(_attr(f.attrs.get("status", "")))
            diffs = config_differences(_text(f["config"][()]), str(_attr(f.attrs.get("config_sha256", ""))), cfg)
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
                from ..iterations import Resume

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
            old_note = str(_attr(f.attrs.get("forced_resume", "")))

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
            versions = [_text(v) for v in f["provenance"]["ailc_version"][:count]]
            commits = [_text(c) for c in f["provenance"]["git_commit"][:count]]
        elif count:  # files of ailc up to aa824c1: the version attributes of their creation
            versions = [str(_attr(f.attrs.get("ailc_version", "")))] * count
            commits = [str(_attr(f.attrs.get("git_commit", "")))] * count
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


# ---------------------------------------------------------------------- read
@dataclass
class DivergedTrial:
    """``/diverged``: the trial that diverged, up to its blow-up.

    ``iteration`` is 1-based, ``time`` the divergence time (s); each
    ``signals[name]`` is (N, k) (``m``: (N,)), NaN after the last healthy sample.
    """

    iteration: int
    time: float
    signals: dict[str, np.ndarray]


@dataclass
class RunData:
    """Everything in a results file, as numpy arrays (see module docstring).

    ``signals[name]`` is (J, N, n) (``m``: (J, N) or (J, N, n)), ``metrics[name]``
    (J, n) or (J,), ``parameters`` holds ``W_T, theta_T, W0, theta0`` and the
    last profiles when present, ``step_check`` is ``None`` without one;
    ``diverged`` is the :class:`DivergedTrial` of a diverged run (``None`` otherwise).
    """

    path: Path
    attrs: dict[str, Any]
    config_yaml: str
    time: np.ndarray
    reference: dict[str, np.ndarray]
    schedule: dict[str, np.ndarray]
    signals: dict[str, np.ndarray]
    parameters: dict[str, np.ndarray]
    metrics: dict[str, np.ndarray]
    metric_descriptions: dict[str, str]
    step_check: dict[str, Any] | None
    diverged: DivergedTrial | None = None

    @property
    def status(self) -> str:
        return str(self.attrs.get("status", ""))

    @property
    def iterations(self) -> int:
        return int(self.attrs.get("iterations_completed", 0))


REQUIRED = ("config", "time", "reference", "signals", "parameters", "metrics")
RANKS = {"signals": (2, 3), "metrics": (1, 2)}


def _layout_problem(f: h5py.File) -> str | None:
    """What is missing or malformed in an opened file's layout (``None`` if it is an ailc layout).

    Which signals, metrics and parameters exist depends on the controller
    and on the ailc that wrote the file, so none is required by name; every
    per-iteration dataset must hold ``iterations_completed`` rows.
    """
    missing = [k for k in REQUIRED if k not in f]
    if missing:
        return f"it lacks {', '.join('/' + m for m in missing)}."
    for name in ("config", "time"):
        if not isinstance(f[name], h5py.Dataset):
            return f"/{name} is not a dataset."
    try:
        count = int(f.attrs.get("iterations_completed", 0))
    except (TypeError, ValueError):
        return "its iterations_completed attribute is not a number."
    for group in ("reference", "signals", "parameters", "metrics"):
        if not isinstance(f[group], h5py.Group):
            return f"/{group} is not a group."
    for group in ("signals", "metrics", "parameters"):
        for name, d in f[group].items():
            if not isinstance(d, h5py.Dataset):
                return f"/{group}/{name} is not a dataset."
            per_iteration = group != "parameters" or name.endswith("_T")
            if not per_iteration:
                continue
            ranks = RANKS.get(group)
            if ranks and d.ndim not in ranks:
                return f"/{group}/{name} has {d.ndim} dimensions, not {' or '.join(map(str, ranks))}."
            if d.ndim == 0 or d.shape[0] < count:
                return (
                    f"/{group}/{name} holds {d.shape[0] if d.ndim else 0} iterations, "
                    f"but iterations_completed says {count}."
                )
    return None


def _fail(path: Path, what: str, fix: str) -> ResultsFileError:
    return ResultsFileError(f"Cannot read results file '{path}': {what} Fix: {fix}")


HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"


def _has_hdf5_signature(path: Path) -> bool:
    """Whether the file starts an HDF5 superblock at 0, 512, 1024, 2048, ... bytes.

    Read directly rather than by ``h5py.is_hdf5``, which may take HDF5's
    file lock and so fail on a file that a live run holds.
    """
    try:
        size = path.stat().st_size
        with open(path, "rb") as f:
            offset = 0
            while offset + len(HDF5_SIGNATURE) <= size:
                f.seek(offset)
                if f.read(len(HDF5_SIGNATURE)) == HDF5_SIGNATURE:
                    return True
                offset = 512 if offset == 0 else offset * 2
    except OSError:
        return False
    return False


def open_results(path: str | Path) -> h5py.File:
    """Open a results file read-only after checking it is one.

    Opens without HDF5's file lock: a live run never writes the file at the
    path (see :mod:`ailc_cli.storage.commit`), so a reader needs none.

    Raises
    ------
    ResultsFileError
        Missing file, not HDF5, corrupted, not the ailc layout, or a newer
        ``schema_version`` than this code reads.
    """
    path = Path(path)
    try:
        kind = "folder" if path.is_dir() else "file" if path.exists() else None
    except OSError as exc:  # is_dir raises on a path too long to look up (ENAMETOOLONG)
        raise _fail(path, f"it cannot be looked up ({exc.strerror or exc}).", "check the path.") from None
    if kind is None:
        raise _fail(path, "no such file.", "check the path (ailc run prints where it wrote).")
    if kind == "folder":
        raise _fail(
            path,
            "it is a directory without a sweep.yaml, so neither a results file nor a sweep.",
            "name a .h5 file made by 'ailc run', or a folder made by 'ailc sweep'.",
        )
    if not _has_hdf5_signature(path):
        raise _fail(path, "it is not an HDF5 file.", "name a .h5 file made by 'ailc run'.")
    try:
        f = h5py.File(path, "r", locking=False)
    except OSError as exc:
        raise _fail(
            path, f"HDF5 could not open it ({exc}); it is probably truncated or corrupted.", "re-run the experiment."
        ) from None
    try:
        version = f.attrs.get("schema_version")
        if version is None:
            raise _fail(
                path,
                "it has no 'schema_version' attribute, so it was not written by ailc.",
                "name a file made by 'ailc run'.",
            )
        try:
            version = int(version)
        except (TypeError, ValueError):
            raise _fail(
                path,
                f"its schema_version {version!r} is not a number, so it was not written by ailc.",
                "name a file made by 'ailc run'.",
            ) from None
        if version > SCHEMA_VERSION:
            raise _fail(
                path,
                f"its schema_version {version} is newer than this ailc reads ({SCHEMA_VERSION}), "
                "so it was written by a newer ailc.",
                "upgrade ailc (pip install -U ailc).",
            )
        problem = _layout_problem(f)
        if problem:
            raise _fail(path, problem, "name a complete file made by 'ailc run'.")
    except ResultsFileError:
        f.close()
        raise
    except Exception as exc:  # HDF5 errors reading damaged metadata
        f.close()
        raise _fail(
            path, f"HDF5 could not read its layout ({exc}); it is probably corrupted.", "re-run the experiment."
        ) from None
    return f


def _attr(value: Any) -> Any:
    if isinstance(value, bytes):
        return value.decode()
    if isinstance(value, np.generic):
        return value.item()
    return value


def _text(value: Any) -> str:
    return value.decode() if isinstance(value, bytes) else str(value)


def _rows(d: h5py.Dataset, count: int, per_iteration: bool) -> np.ndarray:
    return np.asarray(d[:count] if per_iteration and d.ndim and d.maxshape and d.maxshape[0] is None else d[...])


def _stamp(path: Path) -> tuple[int, int, int, int] | None:
    try:
        st = os.stat(path)
    except OSError:
        return None
    return (st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns)


def load_results(path: str | Path) -> RunData:
    """Read a whole results file into memory (see :class:`RunData`).

    Per-iteration datasets are read up to ``iterations_completed``. A read
    that overlaps a live run's commit (the file at the path was replaced
    meanwhile) is repeated.
    """
    path = Path(path)
    for attempt in range(5):
        before = _stamp(path)
        try:
            data = _load(path)
        except ResultsFileError:
            if attempt < 4 and _stamp(path) != before:
                continue
            raise
        if _stamp(path) == before:
            return data
    return data


def _load(path: Path) -> RunData:
    with open_results(path) as f:
        try:
            count = int(f.attrs.get("iterations_completed", 0))
            cfg_text = f["config"][()]
            data = RunData(
                path=path,
                attrs={k: _attr(v) for k, v in f.attrs.items()},
                config_yaml=_text(cfg_text),
                time=f["time"][...],
                reference={k: d[...] for k, d in f["reference"].items()},
                schedule={k: d[...] for k, d in f["schedule"].items()} if "schedule" in f else {},
                signals={k: _rows(d, count, True) for k, d in f["signals"].items()},
                parameters={k: _rows(d, count, k.endswith("_T")) for k, d in f["parameters"].items()},
                metrics={k: _rows(d, count, True) for k, d in f["metrics"].items()},
                metric_descriptions={k: str(_attr(d.attrs.get("description", ""))) for k, d in f["metrics"].items()},
                step_check=None,
            )
            if "diverged" in f and isinstance(f["diverged"], h5py.Group):
                g = f["diverged"]
                sig = g.get("signals")
                data.diverged = DivergedTrial(
                    iteration=int(_attr(g.attrs.get("iteration", 0))),
                    time=float(_attr(g.attrs.get("time", np.nan))),
                    signals={k: d[...] for k, d in sig.items()} if isinstance(sig, h5py.Group) else {},
                )
            if "step_check" in f:
                g = f["step_check"]
                data.step_check = {
                    "attrs": {k: _attr(v) for k, v in g.attrs.items()},
                    "relative_change": {k: float(d[()]) for k, d in g["relative_change"].items()},
                    "flagged": {k: bool(d.attrs.get("flagged", False)) for k, d in g["relative_change"].items()},
                    "metrics_fine": {k: d[...] for k, d in g["metrics_fine"].items()},
                }
        except (KeyError, OSError, TypeError, ValueError) as exc:
            raise _fail(path, f"its layout is damaged ({exc}).", "re-run the experiment.") from None
    return data
