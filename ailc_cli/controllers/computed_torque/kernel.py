"""The compiled law of computed torque (B3), loaded on first use: the commanded acceleration and its record.

``a = qd'' + Kd (qd' - q') + Kp e`` from the **true** state (an oracle),
into ``u``; the engine turns it into a torque with the model's inverse
dynamics (the kind's ``model_torque``). Layout: :data:`.kind.Params`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ...jit import stage_block

if TYPE_CHECKING:
    from .kind import Arrays, Params, Work


@stage_block
def rhs(
    ts: np.ndarray, y: np.ndarray, x: np.ndarray, CP: Params, CA: Arrays, CW: Work, dx: np.ndarray, u: np.ndarray
) -> None:
    """The commanded acceleration from the **true** state (an oracle), into ``u``; the engine applies the model."""
    for i in range(CP.n):
        e = ts[CP.ts_qd + i] - x[CP.iq + i]
        ed = ts[CP.ts_qd_dot + i] - x[CP.iqd + i]
        a = ts[CP.ts_qd_ddot + i] + CA.Kd[i] * ed + CA.Kp[i] * e
        CW.a_cmd[i] = a
        u[i] = a


@stage_block
def record(k: int, x: np.ndarray, CP: Params, CA: Arrays, CW: Work, row: np.ndarray) -> None:
    """``a_cmd`` into its columns."""
    for i in range(CP.n):
        row[CP.rec + i] = CW.a_cmd[i]
