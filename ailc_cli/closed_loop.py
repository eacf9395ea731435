"""The composed closed loop of a config as plain Python calls: ``f(t, x)`` and one trial, for tests and notebooks.

The iteration loop (:mod:`ailc_cli.iterations`) drives the same compiled functions in
chunks; this class exposes them one call at a time. It stands on the
iteration loop's layer (it starts trial ``j`` as the loop does, from the
schedule), above the engine it composes::

    loop = ClosedLoop(cfg)
    x0 = loop.initial_state(1, loop.initial_carry())
    dx = loop.f(0.0, x0, loop.initial_carry())        # the plain right-hand side
    loop.offsets["iW"], loop.offsets["iq"]             # where each block lives in x
"""

from __future__ import annotations

import numpy as np

from .controllers import controller_kind
from .engine.compose import stepper_for
from .engine.layout import make_scratch
from .iterations import prepare, start_trial
from .plants import plant_kind


class ClosedLoop:
    """The closed loop of one config: plant kind x controller kind, composed and compiled.

    Parameters
    ----------
    cfg : ExperimentConfig
    dt : float, optional
        Step override.
    fuse : bool
        Let a controller with the fused extension take RK4 bookkeeping into its
        right-hand side (the fast path of grid rules; ``False`` is plain RK4 on ``f(t, x)``).
    """

    def __init__(self, cfg, *, dt: float | None = None, fuse: bool = True):
        self.cfg = cfg
        self.setup = prepare(cfg, dt, fuse=fuse)
        self.engine = self.setup.engine
        self.kind = controller_kind(cfg.controller.kind)
        self.module = stepper_for(cfg.plant.kind, cfg.controller.kind)
        self.scratch = make_scratch(self.engine)
        self.plant_p = np.ascontiguousarray(plant_kind(cfg.plant.kind).parameters(cfg.plant), dtype=float)

    @property
    def params(self):
        """The engine's parameters (:data:`~ailc_cli.engine.layout.EngineParams`)."""
        return self.engine.params

    @property
    def controller(self):
        """The controller's :class:`~ailc_cli.controllers.base.ControllerSetup`."""
        return self.engine.controller

    @property
    def offsets(self) -> dict[str, int]:
        """Every block's start in the state vector: the engine's ``iq, iqd, iIu`` (and with a torque limit
        ``iIu_cmd``, issue 19) and the controller's ``i*``."""
        keep = ("iq", "iqd", "iIu") + (("iIu_cmd",) if self.engine.params.limited else ())
        out = {k: v for k, v in self.engine.params._asdict().items() if k in keep}
        out.update(
            {
                k: v
                for k, v in self.controller.params._asdict().items()
                if k.startswith("i") and isinstance(v, int) and not isinstance(v, bool)
            }
        )
        return out

    def initial_carry(self) -> np.ndarray:
        """What the first trial reads (N_p, carry_width)."""
        ctl, P = self.controller, self.engine.params
        if not ctl.carry:
            return np.zeros((P.n_profile, 1))
        return np.ascontiguousarray(self.kind.initial_carry(ctl, P.n_profile), dtype=float)

    def initial_state(self, j: int, carry_prev: np.ndarray) -> np.ndarray:
        """Trial ``j``'s initial state (the schedule's ``q(0)``, ``q'(0)`` and the controller's states)."""
        x0, self.plant_p = start_trial(self.cfg, self.setup, j, carry_prev)
        return x0

    def f(self, t: float, x: np.ndarray, carry_prev: np.ndarray) -> np.ndarray:
        """The plain closed-loop derivative at ``(t, x)``; the controller's intermediate signals stay in its work."""
        ctl, B = self.controller, self.scratch
        dx = np.empty(self.engine.params.size)
        self.module.rhs_at(
            float(t),
            np.ascontiguousarray(x, dtype=float),
            self.engine.params,
            self.engine.arrays,
            self.plant_p,
            B,
            ctl.params,
            ctl.arrays,
            ctl.work,
            np.ascontiguousarray(carry_prev),
            dx,
        )
        return dx

    def trial(self, x0: np.ndarray, carry_prev: np.ndarray) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
        """One whole trial from ``x0`` in one compiled call: ``(status, record rows, carry rows, final state)``."""
        P, ctl, B = self.engine.params, self.controller, self.scratch
        B.x[:] = x0
        sig = np.full((P.n_samples, P.rec_size), np.nan)
        carry = np.full((P.n_profile, max(P.carry_width, 1)), np.nan)
        cursor = np.zeros(self.module.CURSOR_SIZE, dtype=np.int64)
        n_steps = (P.n_samples - 1) * P.record_every
        status = self.module.simulate_chunk(
            P,
            self.engine.arrays,
            self.plant_p,
            B,
            ctl.params,
            ctl.arrays,
            ctl.work,
            np.ascontiguousarray(carry_prev),
            cursor,
            n_steps + 1,
            sig,
            carry,
        )
        return int(status), sig, carry, B.x.copy()
