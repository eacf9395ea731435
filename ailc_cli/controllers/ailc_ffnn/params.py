"""The plain data the paper's compiled controller runs on: :data:`Params`, :data:`Arrays`, :data:`Work` and codes.

:func:`.kind.build` fills them from the config and :mod:`.kernel` reads
them; the module imports no numba, so that the kind's registry entry loads
without it. The integers the kernel branches on (the switching function,
the normalization signal) are coded here too.
"""

from __future__ import annotations

from collections import namedtuple

#: float64 entries per 64-byte cache line.
LINE = 8

# Rows of the per-joint auxiliary array ``CW.aux``.
AUX_EH, AUX_ET, AUX_EA, AUX_PHI, AUX_EPHI = 0, 1, 2, 3, 4
AUX_V, AUX_FNN, AUX_ROBUST, AUX_STAB = 5, 6, 7, 8
N_AUX = 9

#: Scalars and absolute offsets of the paper's controller (one numba specialisation).
Params = namedtuple(
    "Params",
    [
        # sizes and state offsets
        "n",
        "M",
        "n_m",
        "n_theta",
        "ieh",
        "iub",
        "iubd",
        "iya",
        "im",
        "ith",
        "iIe",
        "ixi",
        "iW",
        "ipad_xi",
        "npad_xi",
        "ipad_W",
        "npad_W",
        # engine offsets it reads: the reference in the time signals
        "ts_qd",
        "ts_qd_dot",
        # its own time signals and recorded columns
        "ts_phi",
        "ts_W",
        "ts_th",
        "ts_W_used",
        "ts_th_used",
        "rec",
        # filters (spec 4, 5), normalization (spec 5)
        "lam",
        "l0",
        "tau",
        "delta1",
        "delta2",
        "norm_signal",
        "m_per_joint",
        # FNN (spec 4)
        "K",
        "rule_structure",
        "fnn_uniform",
        # robust term (spec 6)
        "switching",
        "width",
        "theta_per_joint",
        # adaptive laws (spec 7); 1/(1 - g) (0 for an algebraic law) and 1/(1 + leak)
        "g1",
        "g2",
        "b1",
        "b2",
        "leak",
        "W_algebraic",
        "theta_algebraic",
        "W_rate_scale",
        "theta_rate_scale",
        "leak_keep",
        "inv_profile_dt",
        "fuse",
    ],
)

#: Arrays: observer gains per joint (spec 2-3) and the FNN's grid (spec 4).
Arrays = namedtuple("Arrays", ["k1c", "k2c", "k1o", "k2o", "centers", "inv_sigmas", "rule_table", "fnn_chain"])

#: Scratch: ``aux`` (N_AUX, n) intermediate signals, ``O3`` (M) rules, ``W_buf`` (M n) algebraic W,
#: ``th_buf`` (2 n_theta) theta(t), ``xin`` (2n) FNN inputs, ``mu`` memberships, ``eps`` (n) the
#: boundary-layer widths of the trial in progress (set by :func:`.kind.initial_state`).
Work = namedtuple("Work", ["aux", "O3", "W_buf", "th_buf", "xin", "mu", "eps"])

#: From this many rules on, ``W^T xi`` is summed by :func:`_dot_vectorised` and the O(M) blocks are fused.
DOT_VECTORISE_FROM = 64

#: ``robust.switching``: sgn (with sgn(0) = 0), sat(x/width), tanh(x/width) (spec 6, :mod:`.control_law`).
SIGN, SAT, TANH = 0, 1, 2
SWITCHING = {"sign": SIGN, "sat": SAT, "tanh": TANH}

#: ``normalization.signal``: the signal that drives m (spec 5 [choice]).
NORM_SIGNAL = {"ubar": 0, "v": 1, "u": 2}
