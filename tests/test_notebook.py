"""examples/paper.ipynb runs from top to bottom (nbclient), so the notebook cannot rot."""

from __future__ import annotations

from pathlib import Path

import nbformat
from nbclient import NotebookClient

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def test_paper_notebook_executes():
    nb = nbformat.read(EXAMPLES / "paper.ipynb", as_version=4)
    NotebookClient(nb, timeout=300, kernel_name="python3",
                   resources={"metadata": {"path": str(EXAMPLES)}}).execute()  # raises on a failing cell
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    assert sum("image/png" in o.get("data", {}) for o in outputs) == 3  # two report figures, one comparison
    text = "".join(o.get("text", "") for o in outputs if o.output_type == "stream")
    assert "paper.h5 complete" in text and "beta50.h5 complete" in text
    assert "beta1 = 50," in text and "beta1 = 500," in text
