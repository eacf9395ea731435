"""Step-convergence studies: observed order, Richardson extrapolation, Roache's GCI.

- :mod:`~ailc_cli.convergence.richardson`: the formulas and verdicts (pure numpy);
- :mod:`~ailc_cli.convergence.levels`: the levels' steps, configs and files;
- :mod:`~ailc_cli.convergence.study`: runs the levels (serial or a process pool, resumable);
- :mod:`~ailc_cli.convergence.pool`: the worker processes of a local pool (shared with the sweep's);
- :mod:`~ailc_cli.convergence.store`: the ``/convergence`` group of a results file;
- :mod:`~ailc_cli.convergence.trust`: what the tables mark as not converged;
- :mod:`~ailc_cli.convergence.command`: the CLI glue of ``ailc run --converge``.

The sweep builds on it (``ailc sweep --converge``: :mod:`ailc_cli.sweep.converge`) and the
report reads its studies (:mod:`ailc_cli.report.convergence_study`); it imports neither.

Spec section 9 (step convergence); README "Trusting the numbers".

The names below load on first use (PEP 562): reading a study (``ailc report``)
does not import the code that runs one.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ..lazy import lazy_names

if TYPE_CHECKING:
    from .richardson import VERDICTS, Analysis, Triple, analyse, triple
    from .store import ConvergenceData, load_convergence
    from .study import StudyResult, run_study

_WHERE = {
    "VERDICTS": "richardson",
    "Analysis": "richardson",
    "Triple": "richardson",
    "analyse": "richardson",
    "triple": "richardson",
    "ConvergenceData": "store",
    "load_convergence": "store",
    "StudyResult": "study",
    "run_study": "study",
}

__all__ = [
    "VERDICTS",
    "Analysis",
    "ConvergenceData",
    "StudyResult",
    "Triple",
    "analyse",
    "load_convergence",
    "run_study",
    "triple",
]


__getattr__, __dir__ = lazy_names(__name__, _WHERE)
