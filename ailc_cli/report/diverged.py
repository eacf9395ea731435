"""How a diverged run diverged: the diverged trial's signals up to the blow-up.

A diverged file keeps that trial under ``/diverged`` (its signals up to the
last healthy sample, NaN after; :class:`~ailc_cli.storage.reader.DivergedTrial`).
:func:`fig_diverged` draws, per joint and against time up to the divergence
time, the tracking error ``e``, the torque ``u`` and, when the controller
kind records them, the auxiliary error ``ea`` inside its boundary layer
``+-phi`` (the paper's controller). Nothing is assumed of the kind beyond
the engine's signals ``e`` and ``u``.
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from ..storage.reader import DivergedTrial, RunData
from .context import RunView
from .style import BAND, add_caption, figure_legend, new_figure, series, style

#: Rows of the figure: (signal, y label with units, what it is); a row is drawn when the trial has its signal.
ROWS = (
    ("e", r"$e_i(t) = q_{d,i} - q_i$ (rad)", "tracking error"),
    ("u", r"$u_i(t)$ (N m)", "torque"),
    ("ea", r"$e_{a,i}(t)$ in $\pm\phi_i(t)$ (rad)", "auxiliary error in the boundary layer"),
)


def healthy_samples(trial: DivergedTrial) -> int:
    """Number of leading samples at which every stored signal of the trial is finite."""
    ok = None
    for arr in trial.signals.values():
        a = np.asarray(arr, dtype=float)
        row_ok = np.isfinite(a.reshape(a.shape[0], -1)).all(axis=1)
        ok = row_ok if ok is None else ok[: len(row_ok)] & row_ok[: len(ok)]
    if ok is None or not ok.size:
        return 0
    bad = np.flatnonzero(~ok)
    return int(bad[0]) if bad.size else int(ok.size)


def drawable(data: RunData) -> bool:
    """Whether the file holds a diverged trial with at least two healthy samples (a line to draw)."""
    return data.diverged is not None and "e" in data.diverged.signals and healthy_samples(data.diverged) >= 2


def describe(data: RunData) -> str:
    """One paragraph: which trial diverged, when, and what the figure shows (or why there is none)."""
    trial = data.diverged
    if trial is None:
        return ""
    n_ok = healthy_samples(trial)
    head = f"Iteration {trial.iteration} diverged at t = {trial.time:.4g} s"
    if not drawable(data):
        return (
            f"{head}, before a second healthy sample was recorded: its initial state was already beyond "
            "simulation.divergence_bound, or it blew up within the first record interval, so there is no "
            "trial to draw. The file's /diverged group holds what was recorded."
        )
    shown = [what for name, _, what in ROWS if name in trial.signals and (name != "ea" or "phi" in trial.signals)]
    t_last = float(data.time[n_ok - 1])
    last = f" (last healthy sample at t = {t_last:.4g} s)" if f"{t_last:.4g}" != f"{trial.time:.4g}" else ""
    return (
        f"{head}{last}. The figure diverged_trial shows its "
        + ", ".join(shown)
        + " up to the divergence, from the file's /diverged group; this trial is not "
        "counted among the finished iterations."
    )


def fig_diverged(data: RunData, iteration: int | None = None, *, label: str | None = None) -> Figure:
    """The diverged trial's signals against time, up to the divergence, marked as the diverged trial.

    Parameters
    ----------
    data : RunData
        A file with ``/diverged`` holding at least two healthy samples (:func:`drawable`).
    iteration : int, optional
        Unused (the figure shows the diverged trial); accepted for the
        figure functions' common signature.
    label : str, optional
        Run name in the caption.
    """
    trial = data.diverged
    if trial is None or not drawable(data):
        raise ValueError("the file holds no diverged trial with two healthy samples to draw")
    view = RunView(data, label)
    n_ok = healthy_samples(trial)
    t = np.asarray(data.time[:n_ok], dtype=float)
    rows = [r for r in ROWS if r[0] in trial.signals and (r[0] != "ea" or "phi" in trial.signals)]
    with style():
        fig = new_figure(0.9 + 1.6 * len(rows))
        axes = np.atleast_2d(fig.subplots(len(rows), 1, sharex=True, squeeze=False))[:, 0]
        for ax, (name, ylabel, what) in zip(axes, rows, strict=True):
            arr = np.asarray(trial.signals[name], dtype=float)[:n_ok]
            arr = arr.reshape(n_ok, -1)
            if name == "ea":
                phi = np.asarray(trial.signals["phi"], dtype=float)[:n_ok].reshape(n_ok, -1)
                for i in range(phi.shape[1]):
                    ax.fill_between(
                        t,
                        -phi[:, i],
                        phi[:, i],
                        color=BAND,
                        linewidth=0,
                        label=r"layer $\pm\phi_i(t)$" if i == 0 else "_layer",
                    )
            for i in range(arr.shape[1]):
                ax.plot(t, arr[:, i], label=view.joint(i), **series(i).line())
            ax.axvline(
                trial.time, color="#b00020", linewidth=1.0, linestyle="--", label=f"divergence, t = {trial.time:.4g} s"
            )
            ax.set_xlim(t[0], max(trial.time, t[-1]))
            ax.set_ylabel(ylabel)
            ax.set_title(f"DIVERGED trial, iteration {trial.iteration}: {what}")
        axes[-1].set_xlabel("time $t$ (s)")
        figure_legend(fig)
        add_caption(
            fig,
            f"{view.label} · dt = {view.dt:g} s · record_dt = {view.record_dt:g} s · diverged trial "
            f"(iteration {trial.iteration}) up to t = {trial.time:.4g} s · status {view.status}",
        )
    return fig
