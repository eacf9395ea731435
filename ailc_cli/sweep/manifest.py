"""The sweep manifest ``DIR/sweep.yaml``: base config, definition, points and their status.

Only the coordinating process writes it, holding the folder's lock
(:mod:`.lock`), always atomically and durably (a temporary file, fsync,
:func:`os.replace`, fsync of the folder), so a kill never leaves half a
manifest. A point is recorded as finished only once its file is on disk.
Layout::

    ailc_sweep: 1                     # manifest format version
    created_utc, updated_utc
    base: {path, sha256, config}      # config: the base as plain data, set applied
    definition: {grid, zip, repeat, set, axes, iterations_to}   # of the latest command
    keys: [dotted keys]               # every key swept so far, in column order
    threshold: 1.0e-05                # of first_iter_<headline>_below; null: each headline's default
    coordinator: {host, pid, started_utc}   # the latest process that ran the sweep (see .lock)
    points:
      - {id, sha256, file, values, status, message, iterations_completed, wall_time, resumed_from,
         labels (axes only), inputs (robot and table files read again on resume: {path: sha256})}
    skipped_invalid: [{values, error, labels (a sweep with axes only)}]

``status`` is one of ``pending``, ``running``, ``complete``, ``diverged``,
``interrupted`` or ``failed``; the point files stay the truth (a resumed
sweep re-reads them).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from ..config.safe_yaml import load_yaml
from ..durable import atomic_write_bytes
from ..errors import ConfigError
from ..storage.provenance import utc_now
from .spec import SweepError, variant_keys
from .summary_columns import DEFAULT_ITERATIONS_TO

MANIFEST = "sweep.yaml"
FORMAT_VERSION = 1
POINT_STATUSES = ("pending", "running", "complete", "diverged", "interrupted", "failed")


@dataclass
class Manifest:
    """Everything a sweep directory records about its sweep (see the module docstring)."""

    base_path: str
    base_sha256: str
    base_config: dict[str, Any]
    definition: dict[str, Any]
    keys: list[str]
    #: of every point's ``first_iter_<headline>_below``; ``None``: each headline's default (a sweep mixing kinds
    #: whose headlines differ, and no threshold given; see :func:`~ailc_cli.sweep.prepare.prepare_sweep`)
    threshold: float | None
    points: list[dict[str, Any]] = field(default_factory=list)
    skipped_invalid: list[dict[str, Any]] = field(default_factory=list)
    created_utc: str = field(default_factory=utc_now)
    updated_utc: str = ""
    coordinator: dict[str, Any] = field(default_factory=dict)

    # ------------------------------------------------------------ points
    def entry(self, point_id: str) -> dict[str, Any]:
        """The entry of ``point_id`` (``KeyError`` if absent)."""
        for e in self.points:
            if e["id"] == point_id:
                return e
        raise KeyError(point_id)

    def ids(self) -> set[str]:
        return {e["id"] for e in self.points}

    def set_status(self, point_id: str, status: str, message: str = "", **extra: Any) -> None:
        """Record a point's status (one of :data:`POINT_STATUSES`) and optional fields."""
        if status not in POINT_STATUSES:
            raise ValueError(f"unknown point status {status!r}")
        e = self.entry(point_id)
        e["status"] = status
        e["message"] = message
        e.update(extra)

    @property
    def iterations_to(self) -> float:
        """Threshold (rad) of the summary's ``iterations_to``: the sweep file's, else 1e-3 (B5)."""
        return float(self.definition.get("iterations_to") or DEFAULT_ITERATIONS_TO)

    @property
    def base_kind(self) -> str | None:
        """The base config's controller kind (``None``: the default kind's)."""
        block = self.base_config.get("controller")
        return block.get("kind") if isinstance(block, dict) else None

    @property
    def variant_keys(self) -> set[str]:
        """The keys the variants of the definition's axes set (:func:`~ailc_cli.sweep.spec.variant_keys`)."""
        return variant_keys(self.definition.get("axes") or {})

    def counts(self) -> dict[str, int]:
        """Number of points per status."""
        out: dict[str, int] = {}
        for e in self.points:
            out[e["status"]] = out.get(e["status"], 0) + 1
        return out

    # ----------------------------------------------------------- file I/O
    def to_dict(self) -> dict[str, Any]:
        return {
            "ailc_sweep": FORMAT_VERSION,
            "created_utc": self.created_utc,
            "updated_utc": self.updated_utc,
            "base": {"path": self.base_path, "sha256": self.base_sha256, "config": self.base_config},
            "definition": self.definition,
            "keys": self.keys,
            "threshold": self.threshold,
            "coordinator": self.coordinator,
            "points": self.points,
            "skipped_invalid": self.skipped_invalid,
        }

    def save(self, sweep_dir: Path) -> Path:
        """Write ``sweep_dir/sweep.yaml`` atomically."""
        self.updated_utc = utc_now()
        path = Path(sweep_dir) / MANIFEST
        text = "# ailc sweep manifest: written by 'ailc sweep'; do not edit while a sweep runs.\n"
        text += yaml.safe_dump(self.to_dict(), sort_keys=False, default_flow_style=None, width=100)
        atomic_write_bytes(path, text.encode())
        return path


def _bad(path: Path, what: str) -> SweepError:
    return SweepError(
        f"Cannot read sweep manifest '{path}': {what} Fix: point at a directory made by 'ailc sweep', "
        "or start a new sweep in another directory."
    )


def load_manifest(sweep_dir: Path) -> Manifest:
    """Read ``sweep_dir/sweep.yaml``.

    Raises
    ------
    SweepError
        When it is missing, not YAML or not a sweep manifest.
    """
    path = Path(sweep_dir) / MANIFEST
    if not path.is_file():
        raise _bad(path, "no such file.")
    try:
        data = load_yaml(path.read_text(encoding="utf-8"), str(path), written_by_ailc=True)
    except ConfigError as exc:
        message = exc.issues[0].message.replace("malformed YAML", "it is not valid YAML", 1)
        raise _bad(path, message if message.endswith(".") else f"{message}.") from None
    if not isinstance(data, dict) or "ailc_sweep" not in data:
        raise _bad(path, "it has no 'ailc_sweep' version key.")
    try:
        version = int(data["ailc_sweep"])
    except (TypeError, ValueError):
        raise _bad(path, f"its 'ailc_sweep' version {data['ailc_sweep']!r} is not a number.") from None
    if version > FORMAT_VERSION:
        raise SweepError(
            f"Sweep manifest '{path}' has format {data['ailc_sweep']}, newer than this ailc reads "
            f"({FORMAT_VERSION}). Fix: upgrade ailc."
        )
    try:
        base = data["base"]
        points = list(data.get("points") or [])
        for e in points:
            if not isinstance(e, dict):
                raise TypeError("points[] entries must be mappings")
            for k in ("id", "sha256", "file", "values", "status"):
                if k not in e:
                    raise KeyError(f"points[].{k}")
            inputs = e.get("inputs", {})
            if not isinstance(inputs, dict) or not all(isinstance(v, str) for v in [*inputs, *inputs.values()]):
                raise ValueError("points[].inputs (file name: sha256)")
        return Manifest(
            base_path=str(base["path"]),
            base_sha256=str(base["sha256"]),
            base_config=dict(base["config"]),
            definition=dict(data.get("definition") or {}),
            keys=list(data.get("keys") or []),
            threshold=None if data["threshold"] is None else float(data["threshold"]),
            points=points,
            skipped_invalid=list(data.get("skipped_invalid") or []),
            created_utc=str(data.get("created_utc", "")),
            updated_utc=str(data.get("updated_utc", "")),
            coordinator=dict(data.get("coordinator") or {}),
        )
    except (KeyError, TypeError, ValueError) as exc:
        raise _bad(path, f"it lacks or mangles {exc}.") from None
