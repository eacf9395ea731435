"""The example notebooks run from top to bottom (nbclient), so they cannot rot.

``examples/paper.ipynb`` shows the library on the paper's experiment;
``examples/custom_plant.ipynb`` defines a plant kind in the notebook itself,
registers it and runs a controller on it (compiling a stepper of its own).
"""

from __future__ import annotations

from pathlib import Path

import nbformat
from nbclient import NotebookClient

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _execute(name: str) -> tuple[list, str]:
    """Run ``examples/NAME`` in a fresh kernel; its code cells' outputs and their printed text."""
    nb = nbformat.read(EXAMPLES / name, as_version=4)
    NotebookClient(
        nb, timeout=300, kernel_name="python3", resources={"metadata": {"path": str(EXAMPLES)}}
    ).execute()  # raises on a failing cell
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    warnings = [o["text"] for o in outputs if o.output_type == "stream" and o.get("name") == "stderr"]
    assert not [w for w in warnings if "Warning" in w], warnings  # nothing a reader would take for a problem
    return outputs, "".join(o.get("text", "") for o in outputs if o.output_type == "stream")


def test_paper_notebook_executes():
    outputs, text = _execute("paper.ipynb")
    assert sum("image/png" in o.get("data", {}) for o in outputs) == 3  # two report figures, one comparison
    assert "paper.h5 complete" in text and "beta50.h5 complete" in text
    assert "beta2 = 50," in text and "beta2 = 500," in text


def test_custom_plant_notebook_executes():
    # the notebook itself asserts the numpy verbs against the closed form and that the error shrinks
    outputs, text = _execute("custom_plant.ipynb")
    assert sum("image/png" in o.get("data", {}) for o in outputs) == 2  # convergence, tracking error
    assert "geared_link.h5 complete" in text
    assert [
        line.startswith(f"iteration {j}:")
        for j, line in enumerate((l for l in text.splitlines() if l.startswith("iteration ")), start=1)
    ] == [True] * 4
