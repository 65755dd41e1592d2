"""Controllers: the joint-space form equals the operational-space law (32); gains are validated."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vpp.controllers import (
    COMPLIANT,
    STIFF,
    VPP,
    ClassicalPPC,
    Impedance,
    ImpedanceGains,
    SwitchedGains,
    SwitchedImpedance,
    VPPGains,
)
from vpp.errors import FunnelViolation, InvalidParameter
from vpp.laws import LAWS, law, make_controller
from vpp.performance import Performance
from vpp.robot import load
from vpp.transformation import h, h_prime

ROBOT = load("paper")
Q0 = ROBOT.ik(ROBOT.spec.start)
small = st.floats(min_value=-0.5, max_value=0.5)


def _state(dq, v):  # type: ignore[no-untyped-def]
    q = Q0 + np.array(dq) * 0.3
    return q, np.array(v), ROBOT.kinematics(q, np.array(v))


@settings(max_examples=30, deadline=None)
@given(dq=st.tuples(small, small, small), v=st.tuples(small, small, small), t=st.floats(0.0, 3.0), err=st.tuples(small, small, small))
def test_vpp_joint_form_equals_operational_law_32(dq, v, t, err) -> None:  # type: ignore[no-untyped-def]
    """u = J^T up with up = -Kv s + Mp p_r'' + Cp p_r' + Gp (32) and p_r' from (31)."""
    q, v, kin = _state(dq, v)
    perf = Performance()
    g = VPPGains()
    rho, _, alpha, alpha_dot = perf.terms(t)
    p = np.array(kin.p)
    pd = p - np.array(err) * 1.5 * rho  # some axes inside the funnel, some outside
    vd = np.array([0.05, -0.02, 0.01])
    ad = np.array([0.3, 0.1, -0.2])
    u, s = VPP(g).torque(t, kin, (pd.tolist(), vd.tolist(), ad.tolist()), (rho, alpha, alpha_dot), None)
    # textbook operational-space evaluation with numpy
    J = ROBOT.jacobian(q)
    pdot = J @ v
    e, ed = p - pd, pdot - vd
    x = e / rho
    prd = vd - (alpha + g.ks) * e - g.k * h(x)
    xd = (ed + alpha * e) / rho
    prdd = ad - alpha_dot * e - (alpha + g.ks) * ed - g.k * h_prime(x) * xd
    s_ref = pdot - prd
    up = -g.kv * s_ref + ROBOT.Mp(q) @ prdd + ROBOT.Cp(q, v) @ prd + ROBOT.Gp(q)
    assert s is not None and np.allclose(s, s_ref, atol=1e-12)
    assert np.allclose(u, J.T @ up, rtol=1e-8, atol=1e-8)


@settings(max_examples=20, deadline=None)
@given(dq=st.tuples(small, small, small), v=st.tuples(small, small, small))
def test_impedance_joint_form_equals_operational_law(dq, v) -> None:  # type: ignore[no-untyped-def]
    """u = J^T up with up = Mp p_d'' + Cp p_d' + Gp - Kd e' - Kp e (docs/model.md §3)."""
    q, v, kin = _state(dq, v)
    p = np.array(kin.p)
    pd, vd, ad = p - 0.003, np.array([0.05, -0.02, 0.01]), np.array([0.3, 0.1, -0.2])
    u, s = Impedance(COMPLIANT).torque(0.5, kin, (pd.tolist(), vd.tolist(), ad.tolist()), (1e-3, 0.0, 0.0), None)
    J = ROBOT.jacobian(q)
    e, ed = p - pd, J @ v - vd
    up = ROBOT.Mp(q) @ ad + ROBOT.Cp(q, v) @ vd + ROBOT.Gp(q) - COMPLIANT.kd * ed - COMPLIANT.kp * e
    assert s is None
    assert np.allclose(u, J.T @ up, rtol=1e-8, atol=1e-8)


def test_classical_ppc_reports_leaving_its_funnel() -> None:
    """Outside |x| < 1 classical PPC is undefined: it raises FunnelViolation naming the axis, never NaN."""
    q, v, kin = _state((0, 0, 0), (0, 0, 0))
    pd = list(kin.p)
    pd[1] -= 0.002  # e_y = 2 mm > rho = 1 mm
    with pytest.raises(FunnelViolation, match="axis y"):
        ClassicalPPC().torque(5.0, kin, (pd, [0.0] * 3, [0.0] * 3), (1e-3, 0.0, 0.0), None)
    pd[1] += 0.0019  # inside: finite torque, larger than VPP's near the boundary
    u_ppc, _ = ClassicalPPC().torque(5.0, kin, (pd, [0.0] * 3, [0.0] * 3), (1e-3, 0.0, 0.0), None)
    assert all(math.isfinite(c) for c in u_ppc)


def test_switched_impedance_switches_after_delay() -> None:
    c = SwitchedImpedance(SwitchedGains(delay=0.2))
    assert c.active_gains(1.5, None) is STIFF
    assert c.active_gains(1.1, 1.0) is STIFF
    assert c.active_gains(1.2, 1.0) is COMPLIANT
    assert c.active_gains(2.5, 1.0) is COMPLIANT


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda: VPPGains(k=-0.1), "k must be > 0"),
        (lambda: VPPGains(ks=float("nan")), "ks must be finite"),
        (lambda: VPPGains(kv=float("inf")), "kv must be finite"),
        (lambda: VPPGains(kv="a"), "kv must be a number"),
        (lambda: ImpedanceGains(kp=0.0, kd=1.0), "kp must be > 0"),
        (lambda: SwitchedGains(delay=-1.0), "delay must be >= 0"),
        (lambda: make_controller("pid"), "unknown controller"),
    ],
)
def test_bad_gains_are_refused_with_the_value_named(make, match: str) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(InvalidParameter, match=match):
        make()


def test_make_controller_names() -> None:
    assert isinstance(make_controller("vpp"), VPP) and not isinstance(make_controller("vpp"), ClassicalPPC)
    assert isinstance(make_controller("ppc"), ClassicalPPC)
    assert make_controller("impedance").gains is STIFF
    assert make_controller("compliant").gains is COMPLIANT
    assert make_controller("switched", delay=0.001).gains.delay == 0.001


def test_the_registry_names_every_law_once_and_builds_its_class() -> None:
    assert list(LAWS) == ["vpp", "impedance", "compliant", "switched", "ppc"]
    for name, entry in LAWS.items():
        c = make_controller(name, VPPGains(k=0.5), delay=0.01)
        assert type(c) is entry.cls and isinstance(c.gains, entry.gains_type)
        assert entry.takes_vpp_gains == (c.gains == VPPGains(k=0.5))
    assert [n for n, e in LAWS.items() if e.theorem1] == ["vpp"]
    assert law("stiff") is LAWS["impedance"]
