"""The numpy verbs of any plant kind, with robotics-toolbox-python's names (issue "Open the engine").

``robot = ailc_cli.plants.build(cfg.plant)`` gives a :class:`Robot` with
``n``, ``inertia(q)``, ``coriolis(q, qd)``, ``gravload(q)``,
``rne(q, qd, qdd)`` and ``accel(q, qd, tau)``, for tests and notebooks. They
are derived here, once for every kind, from the kind's two compiled
functions (contract in :mod:`.base`), the way the toolbox derives them from
its ``rne``:

- ``rne(q, qd, qdd) = M q'' + C q' + G`` is the kind's ``inverse_dynamics``;
- ``gravload(q) = rne(q, 0, 0)``;
- ``inertia(q)``: column ``j`` is ``rne(q, 0, e_j) - gravload(q)``;
- ``coriolis(q, qd)``: the toolbox's construction from the velocity terms
  ``h(v) = rne(q, v, 0) - gravload(q)`` at ``v = e_i`` and ``e_i + e_j``,
  which gives the ``C`` of the Christoffel symbols (``M' - 2C`` skew);
- ``accel(q, qd, tau)`` is the kind's ``forward_dynamics``.

The inertia includes ``G^2 Jm`` where the kind has motors; friction and the
disturbance (joint-side, applied by the engine) are not in these verbs. Like
the toolbox's, each verb takes one state, shape (n,), or a batch (k, n) of
states and answers with one result or a leading axis of k.

A verb is a few calls of the kind's compiled functions from Python
(``inertia``: n + 1 per state, ``coriolis``: n (n + 1) / 2 + n + 1), with
the vectors made once per verb. (Passing the compiled functions into one
compiled loop instead was measured slower: numba types a function argument
anew at every call, about 40 us.)
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import AilcUserError
from .base import PlantKind


class Robot:
    """A plant kind's config block with its numpy verbs (module docstring).

    Parameters
    ----------
    kind : PlantKind
        The registered kind (:data:`ailc_cli.plants.PLANTS`).
    config : PlantConfig
        Its config block; its parameters are read once, here.

    Attributes
    ----------
    n : int
        Number of joints.
    p : ndarray
        The kind's flat parameters (``kind.parameters(config)``).
    """

    def __init__(self, kind: PlantKind, config: Any):
        self.kind = kind
        self.config = config
        self.n = int(config.n_joints)
        self.p = np.ascontiguousarray(kind.parameters(config), dtype=np.float64)
        self._work = np.zeros(max(1, int(kind.work_size(config))))

    def __repr__(self) -> str:
        return f"Robot(kind={self.kind.name!r}, n={self.n})"

    # ------------------------------------------------------------ helpers
    def _rows(self, name: str, x: Any) -> tuple[np.ndarray, bool]:
        """``x`` as a C-contiguous float (k, n) array, and whether it was one state."""
        a = np.asarray(x, dtype=np.float64)
        if a.ndim == 1 and a.shape[0] == self.n:
            return np.ascontiguousarray(a[None, :]), True
        if a.ndim == 2 and a.shape[1] == self.n:
            return np.ascontiguousarray(a), False
        raise AilcUserError(
            f"{name} has shape {a.shape}; this {self.kind.name} arm has n = {self.n} joints, so give shape "
            f"({self.n},) for one state or (k, {self.n}) for k states."
        )

    def _same(self, q: np.ndarray, *others: tuple[str, Any]) -> list[np.ndarray]:
        rows = []
        for name, x in others:
            r, _ = self._rows(name, x)
            if r.shape[0] != q.shape[0]:
                raise AilcUserError(f"{name} has {r.shape[0]} states but q has {q.shape[0]}; give as many of each.")
            rows.append(r)
        return rows

    # -------------------------------------------------------------- verbs
    def rne(self, q: Any, qd: Any, qdd: Any) -> np.ndarray:
        """Inverse dynamics ``tau = M(q) q'' + C(q, q') q' + G(q)``, N m (no friction).

        Parameters
        ----------
        q, qd, qdd : array_like, shape (n,) or (k, n)
            Positions (rad), velocities (rad/s), accelerations (rad/s^2).

        Returns
        -------
        ndarray, shape (n,) or (k, n)
        """
        qa, one = self._rows("q", q)
        qda, qdda = self._same(qa, ("qd", qd), ("qdd", qdd))
        out = np.empty_like(qa)
        inv, p, work = self.kind.inverse_dynamics, self.p, self._work
        for k in range(qa.shape[0]):
            inv(qa[k], qda[k], qdda[k], p, work, out[k])
        return out[0] if one else out

    def gravload(self, q: Any) -> np.ndarray:
        """Gravity load ``G(q) = rne(q, 0, 0)``, N m, shape (n,) or (k, n)."""
        qa, one = self._rows("q", q)
        zero = np.zeros(self.n)
        out = np.empty_like(qa)
        inv, p, work = self.kind.inverse_dynamics, self.p, self._work
        for k in range(qa.shape[0]):
            inv(qa[k], zero, zero, p, work, out[k])
        return out[0] if one else out

    def inertia(self, q: Any) -> np.ndarray:
        """Joint-space inertia ``M(q)`` including ``G^2 Jm``, kg m^2, shape (n, n) or (k, n, n)."""
        qa, one = self._rows("q", q)
        n = self.n
        inv, p, work = self.kind.inverse_dynamics, self.p, self._work
        zero, unit, g = np.zeros(n), np.eye(n), np.empty(n)
        cols = np.empty((n, n))
        out = np.empty((qa.shape[0], n, n))
        for k in range(qa.shape[0]):
            qk = qa[k]
            inv(qk, zero, zero, p, work, g)
            for j in range(n):
                inv(qk, zero, unit[j], p, work, cols[j])  # rne(q, 0, e_j) = M e_j + G
            out[k] = (cols - g).T
        return out[0] if one else out

    def coriolis(self, q: Any, qd: Any) -> np.ndarray:
        """Coriolis and centripetal matrix ``C(q, q')`` (Christoffel form), shape (n, n) or (k, n, n)."""
        qa, one = self._rows("q", q)
        (qda,) = self._same(qa, ("qd", qd))
        n = self.n
        inv, p, work = self.kind.inverse_dynamics, self.p, self._work
        zero, g, t = np.zeros(n), np.empty(n), np.empty(n)
        unit = np.eye(n)
        csq = np.empty((n, n))  # row i: h(e_i), the torques of qd_i^2 alone
        out = np.empty((qa.shape[0], n, n))
        for k in range(qa.shape[0]):
            qk, qdk, c = qa[k], qda[k], out[k]
            inv(qk, zero, zero, p, work, g)
            for i in range(n):
                inv(qk, unit[i], zero, p, work, csq[i])
            csq -= g
            c[:] = csq.T * qdk  # the squared terms: C[:, i] += h(e_i) qd_i
            for i in range(n):
                for j in range(i + 1, n):
                    inv(qk, unit[i] + unit[j], zero, p, work, t)
                    cij = 0.5 * (t - g - csq[i] - csq[j])  # the qd_i qd_j term, halved
                    c[:, j] += cij * qdk[i]
                    c[:, i] += cij * qdk[j]
        return out[0] if one else out

    def accel(self, q: Any, qd: Any, tau: Any) -> np.ndarray:
        """Forward dynamics ``q'' = M^-1 (tau - C q' - G)``, rad/s^2, shape (n,) or (k, n) (no friction)."""
        qa, one = self._rows("q", q)
        qda, taua = self._same(qa, ("qd", qd), ("tau", tau))
        out = np.empty_like(qa)
        fwd, p, work = self.kind.forward_dynamics, self.p, self._work
        for k in range(qa.shape[0]):
            fwd(qa[k], qda[k], taua[k], p, work, out[k])
        return out[0] if one else out
