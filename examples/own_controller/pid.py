"""A PID controller of your own: PD on the measured position plus the error's integral (docs/extending.md)."""

from collections import namedtuple
from typing import Literal

from ailc_cli.config.schema import ControllerConfig
from ailc_cli.controllers import ControllerKind, ControllerSetup, register_controller
from ailc_cli.jit import stage_block


class PIDConfig(ControllerConfig):
    """u = kp e + ki int e dt + kd (qd' - v), v = (y - z) / tf, z' = v: a dirty derivative of the measured y."""

    kind: Literal["pid"] = "pid"
    kp: float = 300.0
    ki: float = 300.0
    kd: float = 100.0
    tf: float = 0.005


Params = namedtuple("Params", ["n", "iz", "ii", "kp", "ki", "kd", "tf"])


def build(cfg, base, **_):
    """2 n states from base.state on: z (the derivative's filter), then the integral of e."""
    c, n = cfg.controller, cfg.n_joints
    return ControllerSetup(Params(n, base.state, base.state + n, c.kp, c.ki, c.kd, c.tf), n_states=2 * n)


@stage_block
def rhs(ts, y, x, CP, CA, CW, dx, u):
    """qd_i = ts[i], qd'_i = ts[n + i]; y: measured positions; z_i = x[iz + i], int e_i = x[ii + i]."""
    for i in range(CP.n):
        e = ts[i] - y[i]
        v = (y[i] - x[CP.iz + i]) / CP.tf
        dx[CP.iz + i] = v
        dx[CP.ii + i] = e
        u[i] = CP.kp * e + CP.ki * x[CP.ii + i] + CP.kd * (ts[CP.n + i] - v)


def start(setup, j, x0, y0, e0, carry_prev):
    """z(0) = y(0): no derivative kick; the integral starts at 0."""
    x0[setup.params.iz : setup.params.iz + len(y0)] = y0


PID = register_controller(ControllerKind("pid", PIDConfig, build, rhs, initial_state=start))
