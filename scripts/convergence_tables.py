"""Markdown tables of a convergence study file (for docs/trust.md and docs/convergence.md).

Usage: .venv/bin/python scripts/convergence_tables.py outputs/paper-study.h5 [--iteration J] [--all] [--figure F.png]
Prints, per metric and joint at iteration J (default: the last), the observed
order of each triple, the finest-level value, the extrapolated value, the GCI
band and the verdict; then the headline (settled error of joint 1 per iteration).
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from ailc_cli.convergence import load_convergence
from ailc_cli.metrics import METRICS

HEADLINE = (
    "sup_abs_e",
    "rms_e",
    "sup_abs_e_settled",
    "sup_abs_ephi",
    "int_ephi_sq",
    "sup_abs_u",
    "l2_u",
    "norm_W",
    "theta_1",
    "theta_m",
    "max_m",
)


def _g(x: float) -> str:
    return "–" if not math.isfinite(x) else f"{x:.3g}"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("path")
    ap.add_argument("--iteration", type=int, default=None)
    ap.add_argument("--all", action="store_true", help="every metric, not only the headline ones")
    ap.add_argument("--figure", default=None, help="also save the report's convergence figure (with GCI bands) here")
    args = ap.parse_args()
    if args.figure:
        from pathlib import Path

        from ailc_cli.report.figures import fig_convergence
        from ailc_cli.report.style import save_figure
        from ailc_cli.storage.reader import load_results

        out = Path(args.figure)
        save_figure(fig_convergence(load_results(args.path)), out, out.suffix.lstrip(".") or "png")
    conv = load_convergence(args.path)
    info = conv.info
    print(
        f"levels dt = {', '.join(f'{d:g}' for d in info.dt)} s, ratio {info.ratio:g}, "
        f"status {', '.join(info.level_status)}; level wall times {', '.join(f'{w:.0f}' for w in info.wall_time)} s\n"
    )
    print("| metric | joint | order p | finest level | extrapolated | GCI band (finest ± GCI) | verdict |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    names = [k for k in METRICS if k in conv.metrics and (args.all or k in HEADLINE)]
    for name in names:
        m = conv.metrics[name]
        J = m.finest.shape[0]
        j = (args.iteration or J) - 1
        joints = [None] if m.finest.ndim == 1 else range(m.finest.shape[1])
        for i in joints:

            def at(a, j=j, i=i):
                a = np.asarray(a)[j]
                return float(a if i is None else a[i])

            f3, fe, gci, v = (
                at(m.finest),
                at(m.f_ext),
                at(m.gci),
                str(np.asarray(m.verdict)[j] if i is None else m.verdict[j][i]),
            )
            orders = ", ".join(_g(at(o)) for o in m.orders)
            if math.isfinite(gci):
                band = f"{_g(f3 - gci * abs(f3))} – {_g(f3 + gci * abs(f3))} ({gci:.2g})"
            else:
                band = "round-off" if v == "converged" else "–"
            print(f"| `{name}` | {'' if i is None else i + 1} | {orders} | {_g(f3)} | {_g(fe)} | {band} | {v} |")
    m = conv.metrics["sup_abs_e_settled"]
    print("\nsettled error, joint 1, per iteration: finest / extrapolated / GCI / verdict")
    for j in range(m.finest.shape[0]):
        print(
            f"  {j + 1}: {m.finest[j, 0]:.3e}  {m.f_ext[j, 0]:.3e}  {m.gci[j, 0]:.2g}  {m.verdict[j, 0]}  "
            f"p {m.p[j, 0]:.2f}  values {np.array2string(m.values[:, j, 0], precision=4)}"
        )


if __name__ == "__main__":
    main()
