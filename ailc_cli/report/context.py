"""What a report needs to know about one results file, beyond its arrays.

The run's short name, the config it was made with (parsed from the stored
YAML), the iteration a time-signal figure shows, the caption line, and the
one-line status statement of a run that did not complete. Everything here
is read from the file; nothing is recomputed.
"""

from __future__ import annotations

import dataclasses
from functools import cached_property
from typing import Any

import numpy as np

from ..config.safe_yaml import load_yaml
from ..errors import AilcUserError, ConfigError
from ..storage.reader import RunData


class ReportError(AilcUserError):
    """A report request that cannot be met (bad option, nothing to show)."""


PER_ITERATION_PARAMETERS = ("W_T", "theta_T")


def _complete_iterations(d: RunData) -> int:
    """The smallest count over ``iterations_completed`` and every per-iteration dataset.

    A file killed in the middle of an append then shows only the iterations
    stored completely.
    """
    counts = [np.shape(a)[0] for a in (*d.signals.values(), *d.metrics.values())]
    counts += [d.parameters[k].shape[0] for k in PER_ITERATION_PARAMETERS if k in d.parameters]
    if "iterations_completed" in d.attrs:
        counts.append(int(d.attrs["iterations_completed"]))
    return int(min(counts)) if counts else 0


def _trimmed(d: RunData) -> RunData:
    """``d`` with every per-iteration array cut to the complete iterations (``d`` itself if they agree)."""
    J = _complete_iterations(d)
    arrays = [*d.signals.values(), *d.metrics.values()] + [
        d.parameters[k] for k in PER_ITERATION_PARAMETERS if k in d.parameters
    ]
    if all(np.shape(a)[0] == J for a in arrays):
        return d
    return dataclasses.replace(
        d,
        signals={k: v[:J] for k, v in d.signals.items()},
        metrics={k: v[:J] for k, v in d.metrics.items()},
        parameters={k: (v[:J] if k in PER_ITERATION_PARAMETERS else v) for k, v in d.parameters.items()},
    )


class RunView:
    """Read-only helpers over a :class:`~ailc_cli.storage.reader.RunData`.

    The data may be read whole (:func:`~ailc_cli.storage.reader.load_results`) or an iteration at a time
    (:func:`~ailc_cli.storage.reader.open_run`, as ``ailc report`` reads): the figures take one iteration's
    row of a signal, ``signals[name][K - 1]``, and never the whole dataset.

    Parameters
    ----------
    data : RunData
        The loaded results file.
    label : str, optional
        Short name in legends and captions; default the run's ``name``
        attribute (the config's ``name:``).
    """

    def __init__(self, data: RunData, label: str | None = None):
        self.data = _trimmed(data)
        self.label = label or str(data.attrs.get("name") or data.path.stem)

    # ----------------------------------------------------------- basic facts
    @property
    def J(self) -> int:
        """Number of finished iterations stored (0 for a run that stopped in the first)."""
        return _complete_iterations(self.data)

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self.data.attrs.get("n_joints") or self.data.reference["qd"].shape[1])

    @property
    def status(self) -> str:
        return self.data.status or "unknown"

    @cached_property
    def config(self) -> dict[str, Any]:
        """The resolved config stored in the file, as plain data."""
        try:
            cfg = load_yaml(self.data.config_yaml, str(self.data.path)) or {}
        except ConfigError as exc:
            raise ReportError(
                f"Results file '{self.data.path}' holds a config that cannot be read ({exc.issues[0].message}). "
                "Fix: re-run the experiment."
            ) from None
        return cfg if isinstance(cfg, dict) else {}

    @property
    def t_settle(self) -> float:
        """Start of the settled window of ``sup_abs_e_settled``, s."""
        sim = self.config.get("simulation") or {}
        return float(sim.get("t_settle", 0.0))

    @property
    def dt(self) -> float:
        return float(self.data.attrs.get("dt", float("nan")))

    @property
    def record_dt(self) -> float:
        return float(self.data.attrs.get("record_dt", float("nan")))

    def joint(self, i: int) -> str:
        """Legend name of joint ``i`` (0-based)."""
        return f"joint {i + 1}"

    # ------------------------------------------------------------- iteration
    def iteration(self, K: int | None) -> int:
        """Check a 1-based iteration number; ``None`` means the last finished one.

        Raises
        ------
        ReportError
            No finished iteration, or ``K`` outside ``1..J``.
        """
        if self.J == 0:
            raise ReportError(
                f"Results file '{self.data.path}' holds no finished iteration, so there are no time signals to plot."
            )
        if K is None:
            return self.J
        if not 1 <= int(K) <= self.J:
            raise ReportError(
                f"--iteration {K} is out of range: '{self.data.path}' holds iterations 1 to {self.J}. "
                f"Fix: pass --iteration between 1 and {self.J}, or leave it out for the last."
            )
        return int(K)

    # ---------------------------------------------------------------- labels
    def caption(self, iteration: int | None = None) -> str:
        """Provenance line of a figure: run, step, record interval, iteration(s), status."""
        what = (
            f"iteration {iteration} of {self.J}"
            if iteration is not None
            else (f"iterations 1–{self.J}" if self.J > 1 else f"iteration {self.J}")
        )
        return f"{self.label} · dt = {self.dt:g} s · record_dt = {self.record_dt:g} s · {what} · status {self.status}"

    def status_line(self) -> str | None:
        """One sentence for a run that did not complete, ``None`` if it did."""
        if self.status == "complete":
            return None
        count = f"{self.J} finished iteration{'s' if self.J != 1 else ''}"
        planned = self.data.attrs.get("iterations_planned")
        of = f" (of {planned} planned)" if planned else ""
        message = str(self.data.attrs.get("message") or "").strip().rstrip(".")
        if not message and self.status == "diverged" and "diverged_iteration" in self.data.attrs:
            message = (
                f"diverged in iteration {self.data.attrs['diverged_iteration']} near "
                f"t = {float(self.data.attrs.get('diverged_time', float('nan'))):.4g} s"
            )
        head = {
            "diverged": "This run DIVERGED",
            "interrupted": "This run was INTERRUPTED",
            "running": "This run is still RUNNING or was killed (status 'running')",
            "failed": "This run FAILED",
        }.get(self.status, f"This run did not complete (status '{self.status}')")
        detail = f": {message}." if message else "."
        return f"{head}{detail} The report shows the {count}{of} stored in the file."
