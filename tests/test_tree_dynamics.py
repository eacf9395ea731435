"""The compiled tree dynamics (:mod:`ailc_cli.plants.tree_dynamics`, issue 19) against Pinocchio and physics.

Oracles:

- Pinocchio, the reference implementation, on the same tree:
  ``to_pinocchio(tree)`` for random trees (the project's strategy,
  ``tests/tree_strategies.py``), and Pinocchio's own model of the shipped
  Panda (fingers locked, ``pin.buildReducedModel``) and UR5 URDFs read back
  with ``from_pinocchio``. ``M`` (``pin.crba``), ``g``
  (``computeGeneralizedGravity``), ``C q'`` (``rnea`` at ``q'' = 0`` minus
  ``g``), inverse (``rnea``) and forward (``aba``) dynamics agree to
  :data:`TOL` relative to the largest entry, the tolerance scaled by
  ``cond(M)`` where that exceeds 10.
- What rigid-body theory guarantees: ``M`` symmetric positive definite;
  ``M' - 2C`` skew with ``C`` the Christoffel matrix, which the kernel gives
  exactly by polarisation of its Coriolis vector (``C q'`` is a quadratic
  form in ``q'`` whose symmetric bilinear form ``B`` has
  ``B(e_j, e_k)_i = Gamma_ijk``, so ``C[:, j] = B(e_j, q')``), and ``M'`` by a
  central difference of the kernel's ``M`` along ``q'``; energy (kinetic
  ``q'^T M q' / 2`` plus the potential of a forward kinematics written here)
  conserved over seconds without torque, integrated by scipy's DOP853 at
  tight tolerances calling the compiled forward dynamics.
- The robot is data: a second tree of another joint count and shape adds
  no compiled signature.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from ailc_cli.plants import tree
from ailc_cli.plants.tree import PRISMATIC, TreeModel

pin = pytest.importorskip("pinocchio")

from tests.tree_oracle import depth_first, from_pinocchio, reduced_urdf_model, to_pinocchio  # noqa: E402
from tests.tree_strategies import trees  # noqa: E402

td = pytest.importorskip("ailc_cli.plants.tree_dynamics")

ROOT = Path(__file__).resolve().parents[1]
ROBOTS = ROOT / "configs" / "robots"
TOL = 1e-10
HYP = settings(max_examples=30, deadline=None)
PANDA_FINGERS = {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0}


class Kernel:
    """The compiled functions on one tree, as matrices and vectors (numpy, one state at a time)."""

    def __init__(self, model: TreeModel):
        self.n = model.n_joints
        self.p = tree.parameters(model)
        self.work = np.zeros(tree.work_size(self.n))

    def rne(self, q, qd, qdd):
        out = np.zeros(self.n)
        td.inverse_dynamics(np.asarray(q, float), np.asarray(qd, float), np.asarray(qdd, float), self.p, self.work, out)
        return out

    def accel(self, q, qd, tau):
        out = np.zeros(self.n)
        td.forward_dynamics(np.asarray(q, float), np.asarray(qd, float), np.asarray(tau, float), self.p, self.work, out)
        return out

    def gravity(self, q):
        zero = np.zeros(self.n)
        return self.rne(q, zero, zero)

    def inertia(self, q):
        zero, g = np.zeros(self.n), self.gravity(q)
        return np.column_stack([self.rne(q, zero, e) - g for e in np.eye(self.n)])

    def coriolis_vector(self, q, qd):
        return self.rne(q, qd, np.zeros(self.n)) - self.gravity(q)

    def christoffel(self, q, qd):
        """``C(q, q')`` with ``C q' = `` the Coriolis vector, by polarisation (module docstring)."""
        c = self.coriolis_vector
        cq = c(q, qd)
        return np.column_stack([0.5 * (c(q, e + qd) - c(q, e) - cq) for e in np.eye(self.n)])


def assert_close(actual, expected, cond: float = 1.0, what: str = "", floor: float = 0.0) -> None:
    """``max |actual - expected| <= TOL * max |expected|``, the tolerance times ``cond`` if that exceeds 10.

    ``floor`` bounds the scale from below where the quantity may vanish by
    symmetry (a lone joint about its centre of mass has ``C q' = 0``, a joint
    axis along gravity ``g = 0``): a thousandth of the scale of its terms.
    """
    actual, expected = np.asarray(actual), np.asarray(expected)
    assert actual.shape == expected.shape
    scale = max(float(np.max(np.abs(expected))), floor)
    assert scale > 0
    tol = TOL * (cond if cond > 10.0 else 1.0)
    err = np.max(np.abs(actual - expected)) / scale
    assert err <= tol, f"{what}: relative error {err:.3g} > {tol:.3g} (cond(M) = {cond:.3g})"


def states(model: TreeModel, rng: np.random.Generator):
    """A random state, acceleration and torque of a tree (prismatic positions in metres, O(0.1))."""
    n = model.n_joints
    scale = np.where(model.joint_type == PRISMATIC, 0.2, np.pi)
    q = rng.uniform(-1, 1, n) * scale
    return q, rng.uniform(-2, 2, n), rng.uniform(-3, 3, n), rng.uniform(-20, 20, n)


def check_against_pinocchio(model: TreeModel, pmodel, rng: np.random.Generator, samples: int = 3) -> None:
    """Every quantity of the module docstring at ``samples`` random states; joints compared by name."""
    names = [pmodel.names[j + 1] for j in range(pmodel.njoints - 1)]
    assert sorted(names) == sorted(model.joint_names)
    assert pmodel.nq == pmodel.nv == model.n_joints
    perm = np.array([names.index(name) for name in model.joint_names])  # our joint j is Pinocchio's perm[j]
    inv = np.argsort(perm)
    data = pmodel.createData()
    k = Kernel(model)
    for _ in range(samples):
        q, qd, qdd, tau = states(model, rng)
        pq, pqd, pqdd, ptau = q[inv], qd[inv], qdd[inv], tau[inv]
        m_ref = pin.crba(pmodel, data, pq)
        m_ref = (np.triu(m_ref) + np.triu(m_ref, 1).T)[np.ix_(perm, perm)]
        cond = float(np.linalg.cond(m_ref))
        g_ref = pin.computeGeneralizedGravity(pmodel, data, pq)[perm]
        assert_close(k.inertia(q), m_ref, cond, "M")
        m_scale = float(np.max(np.abs(m_ref)))
        g_floor = 1e-3 * m_scale * float(np.linalg.norm(model.gravity))
        assert_close(k.gravity(q), g_ref, cond, "g", floor=g_floor)
        c_ref = pin.rnea(pmodel, data, pq, pqd, np.zeros_like(q))[perm] - g_ref
        assert_close(k.coriolis_vector(q, qd), c_ref, cond, "C q'", floor=1e-3 * m_scale * float(np.max(qd**2)))
        assert_close(k.rne(q, qd, qdd), pin.rnea(pmodel, data, pq, pqd, pqdd)[perm], cond, "inverse dynamics")
        assert_close(k.accel(q, qd, tau), pin.aba(pmodel, data, pq, pqd, ptau)[perm], cond, "forward dynamics")


@pytest.fixture(scope="module")
def panda():
    pmodel = reduced_urdf_model(ROBOTS / "panda.urdf", PANDA_FINGERS)
    return from_pinocchio(pmodel), pmodel


@pytest.fixture(scope="module")
def ur5():
    pmodel = reduced_urdf_model(ROBOTS / "ur5.urdf")
    return from_pinocchio(pmodel), pmodel


def test_panda_against_pinocchio(panda):
    model, pmodel = panda
    assert model.n_joints == 7
    check_against_pinocchio(model, pmodel, np.random.default_rng(0), samples=10)


def test_ur5_against_pinocchio(ur5):
    model, pmodel = ur5
    assert model.n_joints == 6
    check_against_pinocchio(model, pmodel, np.random.default_rng(1), samples=10)


def test_panda_with_fingers_against_pinocchio():
    """Unlocked, the Panda's two prismatic fingers are a branch: a tree, not a chain."""
    pmodel = reduced_urdf_model(ROBOTS / "panda.urdf")
    model = from_pinocchio(pmodel)
    assert model.n_joints == 9 and list(model.parent[-2:]) == [6, 6]
    check_against_pinocchio(model, pmodel, np.random.default_rng(2), samples=5)


@HYP
@given(model=trees(), seed=st.integers(0, 2**32 - 1))
def test_random_trees_against_pinocchio(model, seed):
    """Any numbering with parents first; Pinocchio's model is built depth first (it needs that order)."""
    check_against_pinocchio(model, to_pinocchio(depth_first(model)), np.random.default_rng(seed), samples=2)


@settings(max_examples=15, deadline=None)
@given(model=trees(), seed=st.integers(0, 2**32 - 1))
def test_inertia_symmetric_positive_definite_and_skew(model, seed):
    """``M = M^T > 0`` and ``x^T (M' - 2C) x = 0`` for every ``x`` (``M' - 2C`` skew)."""
    k = Kernel(model)
    q, qd, _, _ = states(model, np.random.default_rng(seed))
    m = k.inertia(q)
    assert_close(m, m.T, what="M symmetric")
    assert np.linalg.eigvalsh(0.5 * (m + m.T))[0] > 0.0
    h = 1e-5
    m_dot = (k.inertia(q + h * qd) - k.inertia(q - h * qd)) / (2 * h)
    c = k.christoffel(q, qd)
    m_qd = float(np.max(np.abs(m)) * np.max(np.abs(qd)))  # the scale of M' and C
    assert_close(c @ qd, k.coriolis_vector(q, qd), what="C q' from C", floor=1e-3 * m_qd * float(np.max(np.abs(qd))))
    n = m_dot - 2.0 * c
    scale = max(np.max(np.abs(m_dot)), np.max(np.abs(c)), m_qd)
    assert np.max(np.abs(n + n.T)) <= 1e-7 * scale, np.max(np.abs(n + n.T)) / scale


def potential_energy(model: TreeModel, q: np.ndarray) -> float:
    """``-sum m_j g . c_j`` with each centre of mass in the base frame by forward kinematics (written here)."""
    rot, pos = [], []
    energy = 0.0
    for j in range(model.n_joints):
        u = model.axis[j] / np.linalg.norm(model.axis[j])
        e, r = model.rotation[j], model.translation[j]
        if model.joint_type[j] == PRISMATIC:
            local_r, local_e = r + e @ u * q[j], e
        else:
            ux = np.array([[0, -u[2], u[1]], [u[2], 0, -u[0]], [-u[1], u[0], 0]])
            local_e, local_r = e @ (np.eye(3) + np.sin(q[j]) * ux + (1 - np.cos(q[j])) * ux @ ux), r
        i = model.parent[j]
        rot.append(local_e if i < 0 else rot[i] @ local_e)
        pos.append(local_r if i < 0 else rot[i] @ local_r + pos[i])
        energy -= model.mass[j] * model.gravity @ (rot[j] @ model.com[j] + pos[j])
    return float(energy)


def check_energy(model: TreeModel, seed: int, t_end: float) -> None:
    from scipy.integrate import solve_ivp

    k = Kernel(model)
    n = model.n_joints
    rng = np.random.default_rng(seed)
    q0, qd0 = states(model, rng)[:2]
    zero = np.zeros(n)

    def f(_t, x):
        return np.concatenate([x[n:], k.accel(x[:n], x[n:], zero)])

    def energy(x):
        return 0.5 * x[n:] @ k.inertia(x[:n]) @ x[n:] + potential_energy(model, x[:n])

    sol = solve_ivp(f, (0.0, t_end), np.concatenate([q0, qd0]), method="DOP853", rtol=1e-11, atol=1e-12)
    assert sol.success
    e = np.array([energy(x) for x in sol.y.T[:: max(1, sol.y.shape[1] // 50)]])
    kinetic = max(0.5 * x[n:] @ k.inertia(x[:n]) @ x[n:] for x in sol.y.T[:: max(1, sol.y.shape[1] // 50)])
    assert kinetic > 1e-3  # it moved
    drift = np.max(np.abs(e - e[0])) / kinetic
    assert drift < 1e-7, f"energy drift {drift:.3g} of the largest kinetic energy"


def test_energy_conserved_panda(panda):
    check_energy(panda[0], 3, t_end=3.0)


@settings(max_examples=3, deadline=None)
@given(model=trees(min_joints=3, max_joints=5), seed=st.integers(0, 2**32 - 1))
def test_energy_conserved_random_tree(model, seed):
    check_energy(model, seed, t_end=2.0)


def test_another_robot_compiles_nothing(panda):
    """The robot is data: the Panda (7-joint revolute chain) and a 4-joint branched tree with a prismatic joint
    run the same compiled code."""
    chain = panda[0]
    pmodel = pin.Model()
    placement = pin.SE3(np.eye(3), np.array([0.1, 0.0, 0.3]))
    inertia = pin.Inertia(1.0, np.array([0.0, 0.05, 0.1]), np.diag([0.02, 0.03, 0.04]))
    for parent, joint in (
        (0, pin.JointModelRZ()),
        (1, pin.JointModelRX()),
        (1, pin.JointModelPY()),
        (3, pin.JointModelRY()),
    ):
        jid = pmodel.addJoint(parent, joint, placement, f"j{pmodel.njoints}")
        pmodel.appendBodyToJoint(jid, inertia, pin.SE3.Identity())
    branched = from_pinocchio(pmodel)
    assert list(branched.parent) == [-1, 0, 0, 2] and branched.joint_type[2] == PRISMATIC

    def run(model):
        k = Kernel(model)
        q, qd, qdd, tau = states(model, np.random.default_rng(4))
        k.rne(q, qd, qdd)
        k.accel(q, qd, tau)

    run(chain)
    before = (len(td.forward_dynamics.signatures), len(td.inverse_dynamics.signatures))
    run(branched)
    assert (len(td.forward_dynamics.signatures), len(td.inverse_dynamics.signatures)) == before
    check_against_pinocchio(branched, pmodel, np.random.default_rng(5), samples=2)


def test_parameters_layout_and_refusals(panda):
    model = panda[0]
    p = tree.parameters(model)
    n = model.n_joints
    assert p.shape == (tree.HEADER + tree.STRIDE * n,) and p[0] == n
    np.testing.assert_array_equal(p[1:4], model.gravity)
    body = p[tree.HEADER :].reshape(n, tree.STRIDE)
    np.testing.assert_array_equal(body[:, tree.BODY_FIELDS.index("parent")], model.parent)
    np.testing.assert_allclose(body[:, tree.BODY_FIELDS.index("m")], model.mass)
    bad = TreeModel(**{**model.__dict__, "parent": np.array([-1, 0, 1, 3, 3, 4, 5])})
    with pytest.raises(ValueError, match="parent 3"):
        tree.parameters(bad)
    axis = model.axis.copy()
    axis[2] = 0.0
    with pytest.raises(ValueError, match="axis is zero"):
        tree.parameters(TreeModel(**{**model.__dict__, "axis": axis}))
