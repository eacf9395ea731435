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
"""

from .richardson import VERDICTS, Analysis, Triple, analyse, triple
from .store import ConvergenceData, load_convergence
from .study import StudyResult, run_study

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
