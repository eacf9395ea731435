"""Look of the report figures: palette, line styles, caption, saving.

Colours are the Okabe-Ito palette (distinguishable under the common forms
of colour blindness); every series also gets its own line style and marker,
so a figure stays readable when printed in greyscale. The style is applied
with :func:`matplotlib.rc_context` around figure creation and saving only,
so the caller's global matplotlib settings are never changed.
"""

from __future__ import annotations

import contextlib
import io
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib
from matplotlib.figure import Figure
from matplotlib.text import Text
from matplotlib.typing import RcKeyType

from ..storage.provenance import ailc_version

#: Okabe-Ito colours, ordered so that neighbours differ in lightness too.
OKABE_ITO = ("#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#000000", "#F0E442")
LINESTYLES = ("-", "--", "-.", ":", (0, (5, 1, 1, 1, 1, 1)), (0, (8, 2)))
MARKERS = ("o", "s", "^", "D", "v", "P", "X", "*")
HATCHES = ("", "//", "..", "xx", "\\\\", "++", "oo", "--")
#: Colour of reference / envelope lines (qd, +-phi): neutral, dark.
NEUTRAL = "#333333"
BAND = "#d9d9d9"

FORMATS = ("png", "pdf", "svg")
DEFAULT_DPI = 150
WIDTH_IN = 7.0  # a two-column journal text width

RC: dict[RcKeyType, Any] = {
    "font.size": 9,
    "axes.titlesize": 9,
    "axes.labelsize": 9,
    "legend.fontsize": 8,
    "xtick.labelsize": 8,
    "ytick.labelsize": 8,
    "axes.grid": True,
    "grid.color": "#b0b0b0",
    "grid.linewidth": 0.4,
    "grid.alpha": 0.6,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "lines.linewidth": 1.2,
    "lines.markersize": 4.5,
    "legend.frameon": True,
    "legend.framealpha": 0.9,
    "legend.edgecolor": "#cccccc",
    "pdf.fonttype": 42,  # TrueType, as journals ask (no Type 3 fonts)
    "ps.fonttype": 42,
    "svg.fonttype": "path",
    "path.simplify": True,
}


@dataclass(frozen=True)
class SeriesStyle:
    """Colour, line style and marker of the k-th series (a joint or a run)."""

    color: str
    linestyle: Any
    marker: str
    hatch: str

    def line(self, with_marker: bool = False) -> dict[str, Any]:
        """Keyword arguments for ``Axes.plot``."""
        kw: dict[str, Any] = {"color": self.color, "linestyle": self.linestyle}
        if with_marker:
            kw["marker"] = self.marker
        return kw


def series(k: int) -> SeriesStyle:
    """Style of series ``k`` (0-based); cycles after eight series."""
    return SeriesStyle(
        OKABE_ITO[k % len(OKABE_ITO)],
        LINESTYLES[k % len(LINESTYLES)],
        MARKERS[k % len(MARKERS)],
        HATCHES[k % len(HATCHES)],
    )


@contextlib.contextmanager
def style() -> Iterator[None]:
    """Apply the report style for the duration of the block."""
    with matplotlib.rc_context(RC):
        yield


def new_figure(height_in: float, width_in: float = WIDTH_IN) -> Figure:
    """A pyplot-free figure (no display, no global figure registry)."""
    return Figure(figsize=(width_in, height_in), layout="constrained")


def add_caption(fig: Figure, text: str) -> None:
    """Put the provenance caption line under the axes.

    It is the figure's bottom label (so constrained layout keeps it clear of
    the tick labels), with gid ``"caption"`` so that :func:`caption_of`
    finds it.
    """
    fig.supxlabel(text, fontsize=7, color="#444444", gid="caption")


def figure_legend(fig: Figure, ncols: int | None = None) -> None:
    """One legend above all panels, from the labelled artists of every axes.

    Labels starting with ``_`` are skipped and repeated labels kept once, so
    panels that show the same series share one entry.
    """
    handles, labels = [], []
    for ax in fig.axes:
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    fig.legend(handles, labels, loc="outside upper center", ncols=ncols or min(len(labels), 4))


def caption_of(fig: Figure) -> str:
    """The caption line of a report figure ('' when it has none)."""
    found = fig.findobj(lambda a: isinstance(a, Text) and a.get_gid() == "caption")
    return found[0].get_text() if found and isinstance(found[0], Text) else ""


def save_figure(fig: Figure, path: Path, fmt: str, dpi: int = DEFAULT_DPI) -> Path:
    """Write ``fig`` as ``fmt`` (png, pdf or svg) without date stamps.

    Dates are left out of the metadata so that regenerating a figure from
    the same file gives the same bytes (docs figures do not churn in git).
    """
    version = ailc_version()  # the package's __version__
    metas: dict[str, dict[str, Any]] = {
        "png": {"Software": f"ailc {version}"},
        "pdf": {"Creator": f"ailc {version}", "CreationDate": None},
        "svg": {"Creator": f"ailc {version}", "Date": None},
    }
    meta = metas[fmt]
    with style():
        fig.savefig(path, format=fmt, dpi=dpi, metadata=meta)
    return path


def png_bytes(fig: Figure, dpi: int = DEFAULT_DPI) -> bytes:
    """The figure as PNG bytes (for embedding in the HTML report)."""
    buf = io.BytesIO()
    with style():
        fig.savefig(buf, format="png", dpi=dpi)
    return buf.getvalue()
