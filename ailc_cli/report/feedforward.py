"""The learned feedforward of a PD-type ILC run (``pd_ilc``, ``p_ilc``; baselines spec B2), for ``ailc report``.

``feedforward``
    ``uff_j,i(t)`` per joint, one line per finished iteration (lighter to
    darker as j grows): what the learning law has built up, trial by trial.
    Iteration 1's is 0 (``uff_1 = 0``). The signal is the one the trial
    applied, on the record grid.
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from ..storage.reader import RunData
from .context import RunView
from .style import add_caption, figure_legend, new_figure, series, style


def fig_feedforward(data: RunData, iteration: int | None = None, *, label: str | None = None) -> Figure:
    """``uff_j,i(t)`` of every finished iteration, one panel per joint (B2).

    ``iteration`` is unused (every iteration is drawn); it is accepted so that
    all figure functions share one signature.
    """
    view = RunView(data, label)
    data = view.data
    view.iteration(None)  # refuse a file without iterations
    t, uff = data.time, data.signals["uff"]
    J = view.J
    with style():
        fig = new_figure(0.9 + 1.7 * view.n)
        axes = np.atleast_1d(fig.subplots(view.n, 1, sharex=True))
        for j in range(J):  # one iteration's row at a time (issue 20), drawn in every joint's panel
            row = uff[j]
            shade = 0.25 + 0.75 * (j + 1) / J
            last = j == J - 1
            for i, ax in enumerate(axes):
                ax.plot(
                    t,
                    row[:, i],
                    color=series(i).color,
                    alpha=shade,
                    linewidth=1.2 if last else 0.7,
                    label=(f"iteration {j + 1}" if (last or j == 0) and i == 0 else "_nolegend_"),
                )
        for i, ax in enumerate(axes):
            ax.set_xlim(t[0], t[-1])
            ax.set_ylabel(rf"$u_{{ff,{i + 1}}}(t)$ (N m)")
            ax.set_title(f"{view.joint(i)}: learned feedforward, iterations 1–{J} (darker: later)")
        axes[-1].set_xlabel("time $t$ (s)")
        figure_legend(fig)
        add_caption(fig, view.caption(None) + " · uff_(j+1) = Q[uff_j + Lp e_m + Ld ed] (B2)")
    return fig
