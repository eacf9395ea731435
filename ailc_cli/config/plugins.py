"""Plugins: the code that defines a config's own kinds, named in the config (issue 21).

An experiment config or a robot file may list, under ``plugins:``, Python
files (relative to the file that names them, like robot and table files) or
importable module names. The loader loads them **before** the config is
validated, so that the kinds they register are known when ``plant.kind`` and
``controller.kind`` are looked up::

    plugins: [pid.py]                  # a file beside this config
    plugins: [{module: my_lab.kinds}]  # an importable module

**Loading a plugin runs its code**, with the rights of the user who runs
ailc: name only files you trust. A config that names no plugin runs no code
of its own (an installed package's entry points, :mod:`ailc_cli.registry`,
are loaded only when a config names a kind nothing registered).

What this module does:

- :func:`root_plugins` (from :func:`~ailc_cli.config.loader.resolve_references`):
  every entry as a mapping, a file's path made absolute relative to the
  folder of the file that names it, with the SHA-256 of its bytes;
- :func:`load_plugins` (from :func:`~ailc_cli.config.loader.config_from_dict`):
  each entry loaded, once per process: a file by its resolved path and
  SHA-256, under the stable module name ``ailc_plugin_<stem>_<sha256[:12]>``;
  a module by name, recorded with its distribution's version. An entry that
  gives ``sha256`` (a stored config, a sweep point) or ``version`` must
  find the same bytes or version: a config names one piece of code, and the
  config hash covers it (:func:`hash_records`);
- :func:`provide` (Dask workers): the bytes of plugin files shipped with a
  task, used instead of the coordinator's path, which a cluster worker may
  not have.

A plugin that fails to import, or that registers no kind, is a
:class:`~ailc_cli.registry.PluginError` (exit 2) naming the file and the
plugin's own error in one line, without a traceback.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import json
import os
import re
import sys
import tempfile
from collections.abc import Iterable
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from types import ModuleType
from typing import Any

from ..registry import REGISTRIES, PluginError, origin_of, registered_since, snapshot

#: The keys of a plugin entry (``Plugin`` in the schema).
ENTRY_KEYS = ("file", "module", "sha256", "version")


@dataclass(frozen=True)
class LoadedPlugin:
    """One plugin loaded in this process: its entry and what it registered.

    ``entry`` is ``{"file": absolute path, "sha256": ...}`` or ``{"module":
    name, "version": ...}``; ``kinds`` the ``(registry, name, kind object)``
    it registered.
    """

    entry: dict[str, str | None]
    module: ModuleType
    kinds: tuple[tuple[str, str, Any], ...]

    @property
    def label(self) -> str:
        """``file /abs/pid.py`` or ``module my_lab.kinds``, as messages show it."""
        return f"file {self.entry['file']}" if "file" in self.entry else f"module {self.entry['module']}"

    def kind_names(self) -> list[str]:
        """``"controller kind 'pid'"``, one per kind it registered."""
        return [f"{what} kind {name!r}" for what, name, _ in self.kinds]

    def activate(self) -> None:
        """Make its kinds the registered ones again (another version of the same file replaced them)."""
        registries = {r.what: r for r in REGISTRIES}
        for what, name, kind in self.kinds:
            if registries[what].registered().get(name) is not kind:
                registries[what].register(kind, replace=True)


_FILES: dict[tuple[str, str], LoadedPlugin] = {}  # (resolved path, sha256) -> the plugin loaded from those bytes
_MODULES: dict[str, LoadedPlugin] = {}
_PROVIDED: dict[str, bytes] = {}  # the coordinator's path -> the bytes shipped with a task (Dask workers)


def is_file_name(text: str) -> bool:
    """Whether a plugin entry written as a string names a file (``.py``, or a path) rather than a module."""
    return text.endswith(".py") or "/" in text or "\\" in text


def _issue(message: str, fix: str = "") -> PluginError:
    return PluginError(f"plugins: {message}" + (f" Fix: {fix}" if fix else ""))


def normalize(entry: Any, where: str = "plugins") -> dict[str, Any]:
    """An entry as a mapping with ``file`` or ``module`` (a string is a file if :func:`is_file_name`)."""
    if isinstance(entry, dict):
        entry = {k: v for k, v in entry.items() if v is not None}  # a dumped config's unset keys
    if isinstance(entry, str) and entry.strip():
        return {"file": entry} if is_file_name(entry) else {"module": entry}
    if isinstance(entry, dict) and not set(entry) - set(ENTRY_KEYS) and ("file" in entry) != ("module" in entry):
        if all(isinstance(entry[k], str) and entry[k] for k in ("file", "module") if k in entry):
            return dict(entry)
    raise _issue(
        f"{where} entry {entry!r} is neither a Python file nor a module name.",
        "list file names (pid.py, relative to this file) or module names (my_lab.kinds), "
        "or mappings {file: ...} / {module: ...}.",
    )


def entries_of(raw: Any, where: str = "plugins") -> list[dict[str, Any]]:
    """The ``plugins:`` value of a config or robot file as a list of entries (``None``: none)."""
    if raw is None:
        return []
    if isinstance(raw, (str, dict)):
        raw = [raw]
    if not isinstance(raw, list):
        raise _issue(f"must be a list of files or modules, not {raw!r}.", "write e.g. plugins: [pid.py].")
    return [normalize(e, where) for e in raw]


def file_bytes(path: str) -> bytes:
    """The bytes of plugin file ``path``: shipped with the task (:func:`provide`) or read from disk.

    Raises
    ------
    PluginError
        When the file cannot be read.
    """
    if path in _PROVIDED:
        return _PROVIDED[path]
    try:
        return Path(path).read_bytes()
    except OSError as exc:
        raise _issue(
            f"cannot read the plugin file '{path}' ({exc.strerror or exc}).",
            "check the path (relative to the file that names it), or restore the file.",
        ) from None


def digest(data: bytes) -> str:
    """The SHA-256 of a plugin file's bytes, hex: what the config and its hash record of the file."""
    return hashlib.sha256(data).hexdigest()


def root_plugins(raw: Any, base: Path) -> list[dict[str, Any]]:
    """The entries of ``raw`` with each file's path absolute (relative to ``base``) and its SHA-256 filled in.

    Reads the files, runs nothing. A ``sha256`` already given is kept (the
    loader checks it).
    """
    out = []
    for e in entries_of(raw):
        if "file" in e:
            path = e["file"] if e["file"] in _PROVIDED else str((base / os.path.expanduser(e["file"])).resolve())
            e = {**e, "file": path}
            if not e.get("sha256"):
                e["sha256"] = digest(file_bytes(path))
        out.append(e)
    return out


def with_rooted_plugins(
    raw: dict[str, Any], base: Path, robot: dict[str, Any] | None = None, robot_base: Path | None = None
) -> dict[str, Any]:
    """``raw`` with its ``plugins`` rooted at ``base`` and a robot file's rooted at ``robot_base`` after them.

    ``raw`` itself is not changed; without plugins on either side it is returned as it is.
    """
    robot_entries = (robot or {}).get("plugins")
    if "plugins" not in raw and robot_entries is None:
        return raw
    ours = root_plugins(raw.get("plugins"), base)
    theirs = root_plugins(robot_entries, robot_base or base) if robot_entries is not None else []
    return {**raw, "plugins": merge(ours, theirs)}


def merge(*lists: Iterable[dict[str, Any]]) -> list[dict[str, Any]]:
    """The entries of ``lists`` in order, each once."""
    out: list[dict[str, Any]] = []
    for entries in lists:
        for e in entries:
            if e not in out:
                out.append(e)
    return out


def provide(files: dict[str, bytes] | None) -> None:
    """Use these bytes for plugin files of these paths in this process (a Dask worker: the task ships them)."""
    _PROVIDED.update(files or {})


def shipped_files(entries: Iterable[dict[str, Any]]) -> dict[str, bytes]:
    """``{path: bytes}`` of the file plugins among ``entries``: what a task carries to a worker without the files."""
    return {e["file"]: file_bytes(e["file"]) for e in entries if e.get("file")}


# ------------------------------------------------------------------ loading
def _module_name(path: str, sha: str) -> str:
    stem = re.sub(r"\W", "_", Path(path).stem) or "plugin"
    return f"ailc_plugin_{stem}_{sha[:12]}"


def _local_copy(path: str, data: bytes, sha: str) -> Path:
    """A file on this machine with the shipped bytes (compiled code and the stepper cache key on a source file)."""
    base = os.environ.get("AILC_CACHE_DIR") or str(
        Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "ailc"
    )
    for folder in (Path(base) / "plugins" / sha, Path(tempfile.gettempdir()) / f"ailc-plugins-{sha}"):
        target = folder / Path(path).name
        try:
            folder.mkdir(parents=True, exist_ok=True)
            if not (target.is_file() and target.read_bytes() == data):
                tmp = target.with_suffix(f".{os.getpid()}.tmp")
                tmp.write_bytes(data)
                os.replace(tmp, target)
            return target
        except OSError:
            continue
    raise _issue(f"cannot write a local copy of the plugin file '{path}' on this worker.")


def _same_bytes(path: Path, data: bytes) -> bool:
    """Whether ``path`` holds ``data`` (then it is loaded from there: the stepper cache keys on the path too)."""
    try:
        return path.is_file() and path.read_bytes() == data
    except OSError:
        return False


def _failed(what: str, exc: BaseException) -> PluginError:
    line = f"{type(exc).__name__}: {exc}".strip().splitlines()
    fix = (
        "install it where ailc runs (on every worker of a Dask cluster, in the same version), or remove it "
        "from plugins:."
        if what.startswith("module") and isinstance(exc, ModuleNotFoundError)
        else "correct the plugin (run it with python to see where), or remove it from plugins:."
    )
    return _issue(f"the plugin {what} failed to load: {line[0] if line else type(exc).__name__}.", fix)


def _run(what: str, load: Any) -> tuple[ModuleType, tuple[tuple[str, str, Any], ...]]:
    """Run ``load()`` (which imports the plugin) and return the module and the kinds it registered."""
    before = snapshot()
    theirs = {(w, n) for p in loaded() for w, n, _ in p.kinds}  # kinds of plugins loaded before may be redefined
    for r in REGISTRIES:
        r.replaceable = {n for w, n in theirs if w == r.what}
    try:
        module = load()
    except PluginError:
        raise
    except BaseException as exc:  # the plugin's own error (or SystemExit): one line, no traceback of ailc's frames
        if isinstance(exc, KeyboardInterrupt):
            raise
        raise _failed(what, exc) from None
    finally:
        for r in REGISTRIES:
            r.replaceable = set()
    registries = {r.what: r for r in REGISTRIES}
    kinds = tuple((w, n, registries[w].registered()[n]) for w, n in registered_since(before))
    return module, kinds


def _load_file(entry: dict[str, Any]) -> LoadedPlugin:
    path = entry["file"]
    data = file_bytes(path)
    sha = digest(data)
    if entry.get("sha256") and entry["sha256"] != sha:
        raise _issue(
            f"the plugin file '{path}' has changed since this config was resolved "
            f"(SHA-256 {entry['sha256'][:16]} recorded, {sha[:16]} now): the results made with it came from "
            "other code.",
            "restore the file, or run the experiment afresh from its config (a new hash: nothing is reused).",
        )
    known = _FILES.get((path, sha))
    if known is not None:
        known.activate()
        return known
    source = Path(path)
    if path in _PROVIDED and not _same_bytes(source, data):  # a cluster worker without the coordinator's file
        source = _local_copy(path, data, sha)
    if not source.is_file():
        raise _issue(f"no plugin file '{path}'.", "check the path (relative to the file that names it).")
    name = _module_name(path, sha)
    stale = [old for (p, _), old in _FILES.items() if p == path]  # earlier versions of this file
    for old in stale:  # the new version may register the same names
        for what, kind_name, _k in old.kinds:
            next(r for r in REGISTRIES if r.what == what).pop(kind_name)

    def load() -> ModuleType:
        spec = importlib.util.spec_from_file_location(name, source)
        if spec is None or spec.loader is None:
            raise ImportError(f"not a Python file: {source}")
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module  # numba and pickle look a function's module up by name
        try:
            spec.loader.exec_module(module)
        except BaseException:
            sys.modules.pop(name, None)
            raise
        return module

    try:
        module, kinds = _run(f"file '{path}'", load)
    except PluginError:
        if stale:  # the last version's kinds come back: the failed edit changed nothing registered
            stale[-1].activate()
        raise
    if not kinds:
        sys.modules.pop(name, None)
        if stale:
            stale[-1].activate()
        raise _issue(
            f"the plugin file '{path}' registers no plant or controller kind.",
            "call register_controller(ControllerKind(...)) or register_plant(PlantKind(...)) in it "
            "(docs/extending.md).",
        )
    loaded = LoadedPlugin({"file": path, "sha256": sha}, module, kinds)
    _FILES[(path, sha)] = loaded
    return loaded


def module_version(name: str, module: ModuleType | None = None) -> str | None:
    """The version of the distribution that holds module ``name`` (else its ``__version__``; ``None``: unknown)."""
    top = name.split(".", 1)[0]
    for dist in metadata.packages_distributions().get(top, []):
        try:
            return metadata.version(dist)
        except metadata.PackageNotFoundError:
            continue
    version = getattr(module or sys.modules.get(top), "__version__", None)
    return str(version) if version is not None else None


def _load_module(entry: dict[str, Any]) -> LoadedPlugin:
    name = entry["module"]
    known = _MODULES.get(name)
    if known is None:
        preloaded = name in sys.modules
        before = snapshot()
        module, kinds = _run(f"module '{name}'", lambda: importlib.import_module(name))
        if preloaded and not kinds:  # imported before (by the user's code): its kinds are those its classes define
            kinds = tuple(
                (r.what, n, k)
                for r in REGISTRIES
                for n, k in before[r.what].items()
                if getattr(getattr(k, "config", None), "__module__", "") == name
            )
        if not kinds:
            raise _issue(
                f"the plugin module '{name}' registers no plant or controller kind.",
                "have it call register_controller or register_plant when imported (docs/extending.md).",
            )
        known = LoadedPlugin({"module": name, "version": module_version(name, module)}, module, kinds)
        _MODULES[name] = known
    known.activate()
    wanted = entry.get("version")
    if wanted and wanted != known.entry["version"]:
        raise _issue(
            f"the plugin module '{name}' is version {known.entry['version'] or 'unknown'} here, but this config "
            f"was resolved with version {wanted}.",
            "install the same version (on every worker of a cluster), or run the experiment afresh from its config.",
        )
    return known


def load_entry(entry: dict[str, Any]) -> LoadedPlugin:
    """Load one normalised entry (a file with an absolute path, or a module): once per process.

    Raises
    ------
    PluginError
        The file is missing or changed since its ``sha256`` was recorded, the
        module's version differs from the recorded one, the import fails, or
        it registers nothing.
    """
    return _load_file(entry) if "file" in entry else _load_module(entry)


def load_plugins(raw: Any, base: Path | None = None) -> list[LoadedPlugin]:
    """Load every entry of a ``plugins:`` value (relative files from ``base``, else the working folder)."""
    return [load_entry(e) for e in root_plugins(raw, base or Path.cwd())]


def resolved_entries(raw: Any, base: Path | None = None) -> list[dict[str, Any]]:
    """Load the plugins of ``raw`` and return their entries as the config records them (sha256, version)."""
    return [p.entry for p in load_plugins(raw, base)]


def describe(entries: Iterable[Any]) -> list[str]:
    """One line per plugin of ``entries`` that this process loaded: what ran, and the kinds it registered."""
    lines = []
    for e in entries:
        e = normalize(e if isinstance(e, (str, dict)) else e.model_dump())
        p = _FILES.get((e["file"], e.get("sha256", ""))) if "file" in e else _MODULES.get(e["module"])
        if p is None:
            continue
        what = (
            f"the file {p.entry['file']} (SHA-256 {str(p.entry['sha256'])[:12]})"
            if "file" in p.entry
            else f"the module {p.entry['module']} ({p.entry['version'] or 'no version'})"
        )
        lines.append(f"ran the code of {what}: {', '.join(p.kind_names())}")
    return lines


def loaded() -> list[LoadedPlugin]:
    """Every plugin loaded in this process, files first."""
    return [*_FILES.values(), *_MODULES.values()]


def load_recorded(records: Any) -> list[str]:
    """Load the plugins a results file records (attribute ``plugins``, JSON) for a report or an export.

    Only the code that made the file is run: a file whose bytes no longer
    match the recorded SHA-256 is not loaded. Returns one warning per plugin
    that could not be loaded (gone, changed, failing), which the command
    prints; the file's numbers are read all the same, but its kinds' own
    metric descriptions and headline are then unknown.
    """
    if isinstance(records, bytes):
        records = records.decode()
    if not records:
        return []
    try:
        entries = json.loads(records) if isinstance(records, str) else list(records)
    except (TypeError, ValueError):
        return ["the results file's 'plugins' attribute is not a JSON list: its plugins were not loaded."]
    notes = []
    for e in entries:
        if not isinstance(e, dict) or not (e.get("file") or e.get("module")):
            continue  # an entry point's kind: found by name when it is looked up
        entry = {k: e[k] for k in ENTRY_KEYS if e.get(k)}
        try:
            load_entry(entry)
        except PluginError as exc:
            what = f"plugin file '{e['file']}'" if e.get("file") else f"plugin module '{e['module']}'"
            gone = bool(e.get("file")) and not Path(e["file"]).exists() and e["file"] not in _PROVIDED
            why = "is gone" if gone else f"was not loaded ({str(exc).removeprefix('plugins: ')})"
            notes.append(
                f"the {what} this results file was made with {why}; its numbers are shown, but its kinds' own "
                "metric descriptions and headline are unknown here."
            )
    return notes


# --------------------------------------------------------- hash and provenance
def hash_records(entries: Iterable[Any], kinds: Iterable[tuple[str, str]] = ()) -> list[dict[str, Any]]:
    """What the config hash covers of the plugins: a file's SHA-256 (not its path), a module's name and version.

    ``kinds`` are ``(registry, name)`` of the config's kinds: one that an
    installed package's entry point registered adds its distribution and version.
    """
    out: list[dict[str, Any]] = []
    for e in entries:
        e = e if isinstance(e, dict) else dict(e)
        if e.get("file"):
            out.append({"sha256": e.get("sha256") or digest(file_bytes(e["file"]))})
        else:
            out.append({"module": e["module"], "version": e.get("version")})
    for what, name in kinds:
        origin = origin_of(what, name)
        if origin is not None and origin.record() not in out:
            out.append(origin.record())
    return out


def provenance(entries: Iterable[Any], kinds: Iterable[tuple[str, str]] = ()) -> list[dict[str, Any]]:
    """What a results file records of the plugins: each file's path and SHA-256, each module's name and version."""
    out: list[dict[str, Any]] = []
    for e in entries:
        e = e if isinstance(e, dict) else dict(e)
        out.append({k: e[k] for k in ENTRY_KEYS if e.get(k)})
    for what, name in kinds:
        origin = origin_of(what, name)
        if origin is not None:
            out.append({**origin.record(), "kind": f"{what} {name}"})
    return out
