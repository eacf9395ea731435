"""The report's figures of one run, as pure functions of a results file.

Every function takes a :class:`~ailc_cli.storage.reader.RunData` and
returns a :class:`matplotlib.figure.Figure` (made without pyplot, so no
display and no global figure list); nothing is recomputed, every line is an
array of the file. Iteration numbers are 1-based, as in the paper; the
time-signal figures show iteration ``K`` (default: the last finished one).

``convergence``
    Against iteration j, per joint: ``sup_t |ephi_ij|``, ``int ephi_ij^2 dt``
    and ``sup |e_ij|`` over ``t >= t_settle`` (metrics of spec section 10),
    log y axis. The paper's Figure 1: does learning reduce the error?
``boundary_layer``
    ``ea_i(t)`` inside the band ``+-phi_i(t)`` at iteration K, over the whole
    trial and zoomed on the start, where the layer is wide enough to matter.
    The paper's Figure 2 (it shows iteration 5).
``tracking_error``
    ``e_i(t) = qd_i - q_i`` at iteration K, whole trial and ``t >= t_settle``
    on its own scale. The paper's Figure 3.
``tracking``
    ``q_i(t)`` against ``qd_i(t)`` at iteration K. The paper's Figure 4.
``control``
    ``u_i(t)``, stored as its average over each record interval, at
    iteration K. The paper's Figure 5.
``parameters``
    ``||W_j(T)||`` and the entries of ``theta_j(T)`` against j, with the
    initial values at j = 0: the boundedness claim.
``terms``
    ``sup_t`` of the filtered-FNN term ``W^T xi``, the robust term
    ``sgn(ephi) theta^T Y`` and the stabilization term ``ephi Y^T Y`` against
    j: which part of the control law does the work.
``observer``
    The observation error ``e_tilde_i(t)`` and the observer output
    ``e_hat_i(t)`` at iteration K.

Each figure has axis labels with units, a legend, and a caption line naming
the run, the step, the record interval, the iteration and the status.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.ticker import FormatStrFormatter, LogFormatterSciNotation, LogLocator, MaxNLocator, NullFormatter

from ..metrics import euclidean_norm
from ..storage.reader import RunData, whole
from ..sweep.summary_columns import headline_of
from .context import RunView
from .convergence_study import band, study_of, untrusted
from .feedforward import fig_feedforward
from .style import BAND, NEUTRAL, add_caption, figure_legend, new_figure, series, style

#: Axis label of each plotted quantity (mathtext), with its units.
LABELS = {
    "sup_abs_ephi": r"$\sup_t\,|e_{\phi}|$ (rad)",
    "int_ephi_sq": r"$\int_0^T e_{\phi}^2\,dt$ (rad$^2$ s)",
    "sup_abs_e_settled": r"$\sup_{t \geq t_s}|e|$ (rad)",
    "sup_abs_e": r"$\sup_t\,|e|$ (rad)",
    "rms_e": r"rms$(e)$ (rad)",
    "sup_abs_fnn": r"$\sup_t\,|W^T\xi|$ (N m)",
    "sup_abs_robust": r"$\sup_t\,|\mathrm{sgn}(e_\phi)\,\theta^T Y|$ (N m)",
    "sup_abs_stab": r"$\sup_t\,|e_\phi\,Y^T Y|$ (N m)",
}
TITLES = {
    "sup_abs_ephi": "dead-zone error: peak",
    "int_ephi_sq": "dead-zone error: energy",
    "sup_abs_e_settled": "settled tracking error",
    "sup_abs_e": "tracking error: peak",
    "rms_e": "tracking error: rms",
}
#: The convergence figure of a run that has the dead-zone error: the paper's Figure 1.
CONVERGENCE = ("sup_abs_ephi", "int_ephi_sq", "sup_abs_e_settled")
#: The convergence figure of a controller kind without the dead-zone error: the common metrics (B5).
CONVERGENCE_COMMON = ("sup_abs_e", "rms_e", "sup_abs_e_settled")


def convergence_metrics(data: RunData) -> tuple[str, ...]:
    """The panels of a run's convergence figure: :data:`CONVERGENCE` or the common ones it has, and its kind's
    headline metric (``ControllerKind.headline``) after them when neither holds it (a plug-in's own)."""
    shown = (
        CONVERGENCE
        if all(m in data.metrics for m in CONVERGENCE)
        else tuple(m for m in CONVERGENCE_COMMON if m in data.metrics)
    )
    kind = data.attrs.get("controller_kind")
    headline = headline_of(kind.decode() if isinstance(kind, bytes) else kind)
    return shown if headline in shown or headline not in data.metrics else (*shown, headline)


TERM_NAMES = {"sup_abs_fnn": "filtered FNN", "sup_abs_robust": "robust learning", "sup_abs_stab": "stabilization"}


STEP_MARK = " †"
STEP_NOTE = "† step-sensitive: moved more than the tolerance when dt was halved"
STUDY_NOTE = "† not converged in the step-convergence study"
BAND_NOTE = "×: extrapolated value, shaded: finest level ± GCI, where converged or asymptotic"


def _flagged(view: RunView, metric: str) -> bool:
    """Not to trust at the stored step: by the file's convergence study, else its step check."""
    return metric in untrusted(view)


def _step_note(view: RunView, metric: str) -> str:
    """A dagger when the file's step check flagged ``metric`` (explained in the caption)."""
    return STEP_MARK if _flagged(view, metric) else ""


def _caption(view: RunView, K: int | None, metrics: tuple[str, ...] = (), extra: str = "", zeros: bool = False) -> str:
    """Caption line; a second line explains the dagger and the zero mark when used."""
    study = study_of(view) is not None
    notes = [STUDY_NOTE if study else STEP_NOTE] if any(_flagged(view, m) for m in metrics) else []
    if study and metrics:
        notes.append(BAND_NOTE)
    if zeros:
        notes.append(ZERO_NOTE)
    return view.caption(K) + extra + ("\n" + " · ".join(notes) if notes else "")


def log_axis(ax: Axes, values: np.ndarray, nonpositive: str = "mask") -> None:
    """Log y axis; over less than two decades label 1-2-5 steps, never minor ticks.

    ``nonpositive="mask"`` leaves zero values out of lines; bar charts need
    ``"clip"`` (bars start at zero).
    """
    ax.set_yscale("log", nonpositive=nonpositive)
    pos = np.asarray(values, dtype=float)
    pos = pos[np.isfinite(pos) & (pos > 0)]
    if pos.size and np.log10(pos.max() / pos.min()) < 2.0:
        ax.yaxis.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
        ax.yaxis.set_major_formatter(LogFormatterSciNotation(labelOnlyBase=False, minor_thresholds=(np.inf, np.inf)))
    ax.yaxis.set_minor_formatter(NullFormatter())


def mark_zeros(ax: Axes, j: np.ndarray, values: np.ndarray, k: int) -> bool:
    """Mark values a log axis cannot draw (zero) with a triangle on the bottom edge.

    Returns True when there were any, so the caption can explain the mark.
    """
    bad = ~(np.asarray(values) > 0)
    if not np.any(bad):
        return False
    ax.plot(
        j[bad],
        np.zeros(int(bad.sum())),
        transform=ax.get_xaxis_transform(),
        linestyle="none",
        marker="v",
        markersize=6,
        clip_on=False,
        color=series(k).color,
        label="_zero",
        zorder=5,
    )
    return True


ZERO_NOTE = "▼ on the bottom edge: value 0, not drawable on the log axis"


def draw_band(ax: Axes, view: RunView, metric: str, i: int | None, k: int | None = None) -> None:
    """The study's extrapolated value (×, dotted) and the finest level's GCI band (shaded), where usable.

    ``i`` is the joint (``None`` for a metric with one value per iteration), ``k`` the
    series whose colour to use (default the joint's).
    """
    b = band(view, metric, i)
    if b is None or not np.any(b.usable):
        return
    color = series(k if k is not None else i if i is not None else 0).color
    ext = np.where(b.usable, b.f_ext, np.nan)
    ax.fill_between(
        b.j,
        np.where(b.usable, b.low, np.nan),
        np.where(b.usable, b.high, np.nan),
        color=color,
        alpha=0.18,
        linewidth=0,
        label="_band",
    )
    ax.plot(b.j, ext, linestyle=":", linewidth=0.8, color=color, marker="x", markersize=5, label="_extrapolated")


def iteration_axis(ax: Axes) -> None:
    """Label ``ax``'s x axis as the iteration number, with integer ticks."""
    ax.set_xlabel("iteration $j$")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))


def _time_axis(ax: Axes) -> None:
    ax.set_xlabel("time $t$ (s)")


def _iterations(view: RunView) -> np.ndarray:
    return np.arange(1, view.J + 1)


def _signal(view: RunView, name: str, K: int) -> np.ndarray:
    """Signal ``name`` of iteration ``K`` (1-based), shape (N, n)."""
    return view.data.signals[name][K - 1]


# ------------------------------------------------------------ per iteration
def fig_convergence(data: RunData, iteration: int | None = None, *, label: str | None = None) -> Figure:
    """Error measures against iteration, per joint, log scale (paper Figure 1).

    Parameters
    ----------
    data : RunData
    iteration : int, optional
        Unused (the figure shows every iteration); accepted so that all
        figure functions share one signature.
    label : str, optional
        Run name in the caption (default the run's ``name``).
    """
    view = RunView(data, label)
    data = view.data  # per-iteration arrays cut to the complete iterations
    view.iteration(None)  # refuse a file without iterations
    j = _iterations(view)
    with style():
        fig = new_figure(2.6)
        # a kind without the dead-zone error (the baselines, computed torque) shows the common metrics (B5)
        shown = convergence_metrics(data)
        axes = np.atleast_1d(fig.subplots(1, len(shown)))
        zeros = False
        for ax, metric in zip(axes, shown, strict=True):
            values = data.metrics[metric]
            for i in range(view.n):
                ax.plot(j, values[:, i], label=view.joint(i), **series(i).line(with_marker=True))
                zeros |= mark_zeros(ax, j, values[:, i], i)
                draw_band(ax, view, metric, i)
            log_axis(ax, values)
            ax.set_ylabel(LABELS.get(metric, metric))
            ax.set_title(TITLES.get(metric, metric) + _step_note(view, metric))
            iteration_axis(ax)
        figure_legend(fig)
        add_caption(fig, _caption(view, None, shown, f" · t_s = {view.t_settle:g} s", zeros))
    return fig


def fig_parameters(data: RunData, iteration: int | None = None, *, label: str | None = None) -> Figure:
    """``||W_j(T)||`` and ``theta_j(T)`` against j, initial values at j = 0."""
    view = RunView(data, label)
    data = view.data  # per-iteration arrays cut to the complete iterations
    view.iteration(None)
    par = data.parameters
    j0 = np.arange(0, view.J + 1)
    with style():
        fig = new_figure(2.6)
        ax_w, ax_t = fig.subplots(1, 2)
        w = np.concatenate([[euclidean_norm(whole(par["W0"]))], data.metrics["norm_W"]])
        ax_w.plot(j0, w, label=r"$\|W_j(T)\|_F$", **series(2).line(with_marker=True))
        draw_band(ax_w, view, "norm_W", None, 2)
        ax_w.set_ylabel(r"$\|W_j(T)\|_F$ (N m)")
        ax_w.set_title("FNN weights at the end of each trial" + _step_note(view, "norm_W"))
        ax_w.yaxis.set_major_formatter(FormatStrFormatter("%.1e"))  # an offset label would hit the title
        theta = np.concatenate([whole(par["theta0"])[None], whole(par["theta_T"])])  # (J+1, 2, n_theta)
        n_theta = theta.shape[2]
        k = 0
        for row, name in enumerate(("1", "m")):
            for c in range(n_theta):
                who = f", joint {c + 1}" if n_theta > 1 else ""
                ax_t.plot(
                    j0,
                    theta[:, row, c],
                    label=rf"$\theta_{{{name}}}$ (multiplies {name}{who})",
                    **series(k).line(with_marker=True),
                )
                k += 1
        ax_t.set_ylabel(r"$\theta_j(T)$ (N m)")
        ax_t.set_title("robust-term gains at the end of each trial" + _step_note(view, "norm_theta"))
        for ax in (ax_w, ax_t):
            iteration_axis(ax)
        figure_legend(fig)
        add_caption(fig, _caption(view, None, ("norm_W", "norm_theta"), " · j = 0: initial values"))
    return fig


def fig_terms(data: RunData, iteration: int | None = None, *, label: str | None = None) -> Figure:
    """Peak size of each control-law term against j, per joint, log scale."""
    view = RunView(data, label)
    data = view.data  # per-iteration arrays cut to the complete iterations
    view.iteration(None)
    j = _iterations(view)
    with style():
        fig = new_figure(2.6)
        axes = np.atleast_1d(fig.subplots(1, view.n, sharey=True))
        zeros = False
        for i, ax in enumerate(axes):
            for k, metric in enumerate(TERM_NAMES):
                values = data.metrics[metric][:, i]
                ax.plot(
                    j, values, label=TERM_NAMES[metric] + _step_note(view, metric), **series(k).line(with_marker=True)
                )
                zeros |= mark_zeros(ax, j, values, k)
                draw_band(ax, view, metric, i, k)
            log_axis(ax, np.stack([data.metrics[m][:, i] for m in TERM_NAMES]))
            ax.set_title(f"{view.joint(i)}: peak size of each term")
            ax.set_ylabel(r"$\sup_t\,|\mathrm{term}_i(t)|$ (N m)")
            iteration_axis(ax)
        figure_legend(fig)
        add_caption(fig, _caption(view, None, tuple(TERM_NAMES), zeros=zeros))
    return fig


# -------------------------------------------------------- time signals at K
def fig_boundary_layer(data: RunData, iteration: int | None = None, *, label: str | None = None) -> Figure:
    """``ea_i(t)`` inside ``+-phi_i(t)`` at iteration K (paper Figure 2).

    The right column zooms on ``[0, min(1 s, T/4)]``, where the layer is wide.
    """
    view = RunView(data, label)
    data = view.data  # per-iteration arrays cut to the complete iterations
    K = view.iteration(iteration)
    t = data.time
    ea, phi = _signal(view, "ea", K), _signal(view, "phi", K)
    zoom = min(1.0, 0.25 * float(t[-1] - t[0]))
    with style():
        fig = new_figure(1.0 + 1.9 * view.n)
        axes = np.atleast_2d(fig.subplots(view.n, 2, squeeze=False))
        for i in range(view.n):
            for c, ax in enumerate(axes[i]):
                ax.fill_between(t, -phi[:, i], phi[:, i], color=BAND, linewidth=0, label=r"layer $\pm\phi_i(t)$")
                ax.plot(t, phi[:, i], color=NEUTRAL, linestyle="--", linewidth=0.8, label="_phi_upper")
                ax.plot(t, -phi[:, i], color=NEUTRAL, linestyle="--", linewidth=0.8, label="_phi_lower")
                ax.plot(t, ea[:, i], label=rf"$e_{{a,{i + 1}}}(t)$, {view.joint(i)}", **series(i).line())
                ax.set_ylabel(rf"$e_{{a,{i + 1}}}(t)$ (rad)")
                if c == 1:
                    ax.set_xlim(t[0], t[0] + zoom)
                    sel = t <= t[0] + zoom
                    span = max(float(np.max(np.abs(ea[sel, i]))), float(np.max(phi[sel, i])), 1e-12)
                    ax.set_ylim(-1.1 * span, 1.1 * span)
                    ax.set_title(f"{view.joint(i)}, first {zoom:g} s")
                else:
                    ax.set_xlim(t[0], t[-1])
                    ax.set_title(f"{view.joint(i)}, whole trial")
            _time_axis(axes[i, 0])
            _time_axis(axes[i, 1])
        figure_legend(fig)
        add_caption(fig, view.caption(K))
    return fig


def fig_tracking_error(data: RunData, iteration: int | None = None, *, label: str | None = None) -> Figure:
    """``e_i(t)`` at iteration K, whole trial and ``t >= t_settle`` (paper Figure 3)."""
    view = RunView(data, label)
    data = view.data  # per-iteration arrays cut to the complete iterations
    K = view.iteration(iteration)
    t, e = data.time, _signal(view, "e", K)
    ts = view.t_settle
    with style():
        fig = new_figure(2.8)
        ax_all, ax_set = fig.subplots(1, 2)
        for i in range(view.n):
            for ax in (ax_all, ax_set):
                ax.plot(t, e[:, i], label=view.joint(i), **series(i).line())
        ax_all.set_xlim(t[0], t[-1])
        ax_all.set_title("whole trial")
        ax_set.set_xlim(ts, t[-1])
        sel = t >= ts - 1e-12
        if np.any(sel):
            span = max(float(np.max(np.abs(e[sel]))), 1e-12)
            ax_set.set_ylim(-1.1 * span, 1.1 * span)
        ax_set.axhline(0.0, color=NEUTRAL, linewidth=0.6)
        ax_set.set_title(rf"after settling, $t \geq t_s$ = {ts:g} s")
        ax_set.ticklabel_format(axis="y", style="sci", scilimits=(-2, 2))
        for ax in (ax_all, ax_set):
            ax.set_ylabel(r"$e_i(t) = q_{d,i} - q_i$ (rad)")
            _time_axis(ax)
        figure_legend(fig)
        add_caption(fig, view.caption(K))
    return fig


def fig_tracking(data: RunData, iteration: int | None = None, *, label: str | None = None) -> Figure:
    """``q_i(t)`` against ``qd_i(t)`` at iteration K (paper Figure 4)."""
    view = RunView(data, label)
    data = view.data  # per-iteration arrays cut to the complete iterations
    K = view.iteration(iteration)
    t, q, qd = data.time, _signal(view, "q", K), data.reference["qd"]
    with style():
        fig = new_figure(2.6)
        axes = np.atleast_1d(fig.subplots(1, view.n, sharey=True))
        for i, ax in enumerate(axes):
            ax.plot(t, qd[:, i], color=NEUTRAL, linestyle=(0, (4, 2)), linewidth=1.6, label=r"desired $q_{d,i}(t)$")
            ax.plot(t, q[:, i], label=rf"actual $q_{{{i + 1}}}(t)$", **series(i).line())
            ax.set_xlim(t[0], t[-1])
            ax.set_title(view.joint(i))
            ax.set_ylabel(rf"$q_{{{i + 1}}}(t)$ (rad)")
            _time_axis(ax)
        figure_legend(fig)
        add_caption(fig, view.caption(K))
    return fig


def fig_control(data: RunData, iteration: int | None = None, *, label: str | None = None) -> Figure:
    """``u_i(t)`` at iteration K, averaged over each record interval (paper Figure 5).

    With a torque limit (issue 19) ``u`` is the applied torque, drawn solid,
    and the commanded ``u_cmd`` is drawn thin and dashed in grey behind it.
    """
    view = RunView(data, label)
    data = view.data  # per-iteration arrays cut to the complete iterations
    K = view.iteration(iteration)
    t, u = data.time, _signal(view, "u", K)
    u_cmd = _signal(view, "u_cmd", K) if "u_cmd" in data.signals else None
    with style():
        fig = new_figure(0.9 + 1.7 * view.n)
        axes = np.atleast_1d(fig.subplots(view.n, 1, sharex=True))
        for i, ax in enumerate(axes):
            if u_cmd is not None:
                ax.plot(
                    t,
                    u_cmd[:, i],
                    linewidth=0.6,
                    color=NEUTRAL,
                    linestyle=(0, (4, 2)),
                    label=r"commanded $u_{\mathrm{cmd}}(t)$, before the torque limit",
                )
            # solid for every joint: a chattering signal drawn dashed is unreadable
            ax.plot(
                t,
                u[:, i],
                linewidth=0.6,
                color=series(i).color,
                label=("applied " if u_cmd is not None else "")
                + rf"$u_{{{i + 1}}}(t)$, mean over each {view.record_dt:g} s interval",
            )
            ax.set_xlim(t[0], t[-1])
            ax.set_ylabel(rf"$u_{{{i + 1}}}(t)$ (N m)")
            ax.set_title(f"{view.joint(i)} torque" + _step_note(view, "sup_abs_u"))
        _time_axis(axes[-1])
        figure_legend(fig)
        add_caption(fig, _caption(view, K, ("sup_abs_u",)))
    return fig


def fig_observer(data: RunData, iteration: int | None = None, *, label: str | None = None) -> Figure:
    """Observation error ``e_tilde_i(t)`` and observer output ``e_hat_i(t)`` at K."""
    view = RunView(data, label)
    data = view.data  # per-iteration arrays cut to the complete iterations
    K = view.iteration(iteration)
    t, et, eh = data.time, _signal(view, "e_tilde", K), _signal(view, "e_hat", K)
    with style():
        fig = new_figure(0.9 + 1.7 * view.n)
        axes = np.atleast_1d(fig.subplots(view.n, 1, sharex=True))
        for i, ax in enumerate(axes):
            ax.plot(t, eh[:, i], label=r"observer output $\hat e_i(t)$", **series(0).line())
            ax.plot(t, et[:, i], label=r"observation error $\tilde e_i(t) = e_i - \hat e_i$", **series(1).line())
            ax.set_xlim(t[0], t[-1])
            ax.set_ylabel(rf"$\hat e_{{{i + 1}}},\ \tilde e_{{{i + 1}}}$ (rad)")
            ax.set_title(view.joint(i))
        _time_axis(axes[-1])
        figure_legend(fig)
        add_caption(fig, view.caption(K))
    return fig


# ------------------------------------------------------------------ registry
FigureFunction = Callable[..., Figure]


@dataclass(frozen=True)
class FigureSpec:
    """A report figure: its file stem, function, and one-line meaning."""

    name: str
    make: FigureFunction
    at_iteration: bool
    title: str
    #: signals or metrics the figure draws: it is made only for a file that has all of them
    #: (the paper controller's figures are absent from a baseline kind's report)
    requires: tuple[str, ...] = ()

    def available(self, data: RunData) -> bool:
        """Whether ``data`` holds what the figure draws."""
        return all(k in data.signals or k in data.metrics for k in self.requires)


FIGURES: dict[str, FigureSpec] = {
    s.name: s
    for s in [
        FigureSpec(
            "convergence",
            fig_convergence,
            False,
            "Error measures against iteration (paper Figure 1).",
            ("sup_abs_e_settled",),
        ),
        FigureSpec(
            "boundary_layer",
            fig_boundary_layer,
            True,
            "Auxiliary error inside the boundary layer ±φ (paper Figure 2).",
            ("ea", "phi"),
        ),
        FigureSpec("tracking_error", fig_tracking_error, True, "Tracking error (paper Figure 3)."),
        FigureSpec("tracking", fig_tracking, True, "Joint positions against the reference (paper Figure 4)."),
        FigureSpec("control", fig_control, True, "Control torque, interval-averaged (paper Figure 5)."),
        FigureSpec(
            "parameters",
            fig_parameters,
            False,
            "Adaptive parameters at the end of each trial (boundedness).",
            ("norm_W", "norm_theta"),
        ),
        FigureSpec(
            "terms", fig_terms, False, "Peak size of each control-law term (what does the work).", tuple(TERM_NAMES)
        ),
        FigureSpec("observer", fig_observer, True, "Observer output and observation error.", ("e_tilde", "e_hat")),
        FigureSpec(
            "feedforward",
            fig_feedforward,
            False,
            "Learned feedforward uff_j(t) of every iteration (PD-type ILC, baselines B2).",
            ("uff",),
        ),
    ]
}
