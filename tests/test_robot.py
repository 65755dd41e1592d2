"""The operational-space model (25)-(30) and the properties the proof of Theorem 2 needs."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vpp.errors import InvalidParameter, SingularConfiguration, UnreachableTarget
from vpp.robot import inv3, load

ROBOTS = {name: load(name) for name in ("paper", "ur5")}
angles = st.floats(min_value=-3.0, max_value=3.0, allow_nan=False)
config = st.tuples(angles, angles, angles)
speeds = st.tuples(*(st.floats(min_value=-2.0, max_value=2.0),) * 3)


def _well_conditioned(robot, q) -> bool:  # type: ignore[no-untyped-def]
    return robot.condition(q) < 50.0


@pytest.mark.parametrize("name", ["paper", "ur5"])
@settings(max_examples=40, deadline=None)
@given(q=config)
def test_Mp_symmetric_positive_definite(name: str, q: tuple[float, float, float]) -> None:
    """(26) Mp = (J H^-1 J^T)^-1 is symmetric positive definite away from singularities."""
    r = ROBOTS[name]
    q = np.array(q)
    if not _well_conditioned(r, q):
        return
    Mp = r.Mp(q)
    assert np.allclose(Mp, Mp.T, atol=1e-9 * np.abs(Mp).max())
    assert np.linalg.eigvalsh(0.5 * (Mp + Mp.T)).min() > 0.0


@pytest.mark.parametrize("name", ["paper", "ur5"])
@settings(max_examples=30, deadline=None)
@given(q=config, v=speeds)
def test_Mp_dot_minus_2Cp_is_skew(name: str, q: tuple[float, float, float], v: tuple[float, float, float]) -> None:
    """d/dt Mp - 2 Cp is skew-symmetric (Mp' by central differences along q' = v); Mp' - Cp is not (the paper's typo)."""
    r = ROBOTS[name]
    q, v = np.array(q), np.array(v)
    if not _well_conditioned(r, q) or np.linalg.norm(v) < 0.1:
        return
    eps = 1e-6
    Mp_dot = (r.Mp(q + eps * v) - r.Mp(q - eps * v)) / (2 * eps)
    N = Mp_dot - 2 * r.Cp(q, v)
    scale = np.abs(Mp_dot).max() + np.abs(r.Cp(q, v)).max()
    assert np.abs(N + N.T).max() <= 1e-5 * scale
    typo = Mp_dot - r.Cp(q, v)
    assert np.abs(typo + typo.T).max() > 1e-3 * scale  # the property as printed in the paper fails


@pytest.mark.parametrize("name", ["paper", "ur5"])
@settings(max_examples=30, deadline=None)
@given(q=config, v=speeds, a=speeds)
def test_operational_space_terms_reproduce_joint_dynamics(name: str, q, v, a) -> None:  # type: ignore[no-untyped-def]
    """(25)-(30): Mp p'' + Cp p' + Gp = J^-T (H q'' + C q' + G) with p' = J q', p'' = J q'' + J' q'."""
    r = ROBOTS[name]
    q, v, a = np.array(q), np.array(v), np.array(a)
    if not _well_conditioned(r, q):
        return
    tau = pin.rnea(r.model, r.data, q, v, a).copy()
    J, Jd = r.jacobian(q), r.jacobian_dot(q, v)
    p_dot, p_ddot = J @ v, J @ a + Jd @ v
    lhs = r.Mp(q) @ p_ddot + r.Cp(q, v) @ p_dot + r.Gp(q)
    up = np.linalg.solve(J.T, tau)
    assert np.allclose(lhs, up, rtol=1e-7, atol=1e-7 * np.abs(up).max())


@pytest.mark.parametrize("name", ["paper", "ur5"])
@settings(max_examples=30, deadline=None)
@given(q=config, v=speeds)
def test_jacobians_against_finite_differences(name: str, q, v) -> None:  # type: ignore[no-untyped-def]
    """J = d p_e / dq and J' = dJ/dt along v, by central differences; the fast path returns the same terms."""
    r = ROBOTS[name]
    q, v = np.array(q), np.array(v)
    eps = 1e-6
    J_fd = np.column_stack([(r.fk(q + eps * np.eye(3)[i]) - r.fk(q - eps * np.eye(3)[i])) / (2 * eps) for i in range(3)])
    assert np.allclose(r.jacobian(q), J_fd, atol=1e-8)
    Jd_fd = (r.jacobian(q + eps * v) - r.jacobian(q - eps * v)) / (2 * eps)
    assert np.allclose(r.jacobian_dot(q, v), Jd_fd, atol=1e-7)
    if r.condition(q) < 100.0:
        kin = r.kinematics(q, v)
        assert np.allclose(kin.J, r.jacobian(q)) and np.allclose(kin.J_dot, r.jacobian_dot(q, v))
        assert np.allclose(kin.p, r.fk(q)) and np.allclose(kin.p_dot, r.jacobian(q) @ v)
        assert np.allclose(kin.H, r.mass_matrix(q)) and np.allclose(kin.C, r.coriolis_matrix(q, v))
        assert np.allclose(kin.G, r.gravity(q))
        assert np.allclose(np.array(kin.J_inv) @ r.jacobian(q), np.eye(3), atol=1e-9)


@given(st.lists(st.floats(min_value=-10, max_value=10), min_size=9, max_size=9))
def test_inv3_matches_numpy(vals: list[float]) -> None:
    A = np.array(vals).reshape(3, 3)
    if abs(np.linalg.det(A)) < 1e-3:
        return
    Ai, det = inv3(A.tolist())
    assert det == pytest.approx(np.linalg.det(A), rel=1e-9, abs=1e-9)
    assert np.allclose(np.array(Ai), np.linalg.inv(A), rtol=1e-8, atol=1e-8)


def test_paper_arm_matches_spec() -> None:
    """docs/model.md §3: masses 1 kg, l2 = l3 = 0.5 m, joint 1 about z at the origin; pe(0) by IK, elbow up, q1 in the first quadrant."""
    r = ROBOTS["paper"]
    assert [r.model.inertias[i].mass for i in range(1, 4)] == pytest.approx([1.0, 1.0, 1.0])
    assert np.allclose(r.fk([0.0, 0.0, 0.0]), [1.0, 0.0, 0.0])  # stretched along x: l2 + l3
    assert np.allclose(r.fk([0.0, np.pi / 2, 0.0]), [0.0, 0.0, 1.0])  # straight up
    q0 = r.ik(r.spec.start)
    assert np.allclose(r.fk(q0), [0.55, 0.55, 0.55], atol=1e-10)
    assert 0.0 <= q0[0] <= np.pi / 2 and q0[2] < 0.0
    pin.forwardKinematics(r.model, r.data, q0)
    elbow = r.data.oMi[3].translation  # joint 3 sits at the elbow
    slope = 0.55 / np.linalg.norm([0.55, 0.55])  # the shoulder-to-end-effector line, rise over run
    assert elbow[2] > slope * np.linalg.norm(elbow[:2])  # elbow up: above that line
    I2 = r.model.inertias[2].inertia
    assert np.diag(I2) == pytest.approx([4.15e-4, 2.1e-2, 2.1e-2])
    assert r.model.gravity.linear == pytest.approx([0.0, 0.0, -9.81])


def test_ik_errors_are_clear() -> None:
    r = ROBOTS["paper"]
    with pytest.raises(UnreachableTarget, match="out of reach"):
        r.ik([1.0, 1.0, 1.0])
    with pytest.raises(SingularConfiguration):
        r.ik([0.0, 0.0, 0.6])  # on the joint-1 axis: J loses rank
    with pytest.raises(InvalidParameter):
        r.ik([float("nan"), 0.0, 0.0])
    with pytest.raises(InvalidParameter, match="unknown robot"):
        load("nao")


def test_singular_pose_raises_not_nan() -> None:
    """A fully stretched arm (q3 = 0) has a singular J: the fast path raises, it never returns NaN."""
    r = ROBOTS["paper"]
    with pytest.raises(SingularConfiguration, match="condition number"):
        r.kinematics(np.array([0.3, 0.4, 0.0]), np.zeros(3))


def test_ur5_reduced_model() -> None:
    """The UR5 with its wrist locked is a 3-DOF positional arm reaching its own start and target."""
    r = ROBOTS["ur5"]
    assert r.model.nq == 3 and [r.model.names[i] for i in range(1, 4)] == ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint"]
    for p in (r.spec.start, r.spec.target):
        assert np.allclose(r.fk(r.ik(p)), p, atol=1e-10)
