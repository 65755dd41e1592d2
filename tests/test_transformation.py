"""T, V, h of Section II-B: properties (5), (10)-(12), h = dV/dx / 2, and rho/alpha of (3)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from vpp.errors import InvalidParameter
from vpp.performance import Performance
from vpp.transformation import C_H, H_M, T, T_prime, V, field, h, h_prime, ppc_epsilon

inside = st.floats(min_value=-0.999999, max_value=0.999999, allow_nan=False)
anywhere = st.floats(min_value=-50.0, max_value=50.0, allow_nan=False)
outside = st.one_of(st.floats(min_value=1.0, max_value=1e6), st.floats(min_value=-1e6, max_value=-1.0))


def test_T_at_zero_and_saturation() -> None:
    """(5) T(0) = 0; (4) T = +-1 on and beyond the boundary."""
    assert float(T(0.0)) == 0.0
    assert float(T(1.0)) == 1.0 and float(T(-1.0)) == -1.0
    assert np.all(T([1.5, 7.0, 1e9]) == 1.0) and np.all(T([-1.5, -1e9]) == -1.0)


@given(inside)
def test_T_strictly_increasing_in_D(x: float) -> None:
    """(5) dT/dx > 0 on D (checked analytically and by a finite difference)."""
    assert float(T_prime(x)) > 0.0
    eps = 1e-7
    a, b = max(-1.0, x - eps), min(1.0, x + eps)
    assert float(T(b)) > float(T(a))


@given(st.floats(min_value=1e-3, max_value=1 - 1e-3))
def test_T_concave_in_first_quadrant_convex_in_third(x: float) -> None:
    """(5) d2T/dx2 < 0 for 0 < x < 1 and > 0 for -1 < x < 0 (central second difference)."""
    eps = 1e-4

    def d2(y: float) -> float:
        return float(T(y + eps) - 2 * T(y) + T(y - eps)) / eps**2

    assert d2(x) < 0.0
    assert d2(-x) > 0.0


@given(anywhere)
def test_V_is_T_squared_in_unit_range(x: float) -> None:
    """(6), (8): V = T^2 with values in [0, 1], V > 0 away from 0, V = 1 outside D."""
    assert float(V(x)) == pytest.approx(float(T(x)) ** 2, abs=1e-12)
    assert 0.0 <= float(V(x)) <= 1.0
    if abs(x) > 1e-150:  # below that sin^2 underflows the double range
        assert float(V(x)) > 0.0


@given(outside)
def test_h_vanishes_outside_D(x: float) -> None:
    """(10) h(x) = 0 for x outside D; V = 1 there."""
    assert float(h(x)) == 0.0
    assert float(V(x)) == 1.0
    assert field(x) == (0.0, 0.0)


@given(anywhere)
def test_sector_bound_11(x: float) -> None:
    """(11) 0 <= x h(x) <= c_h x^2 with c_h = pi^2/4."""
    xh = x * float(h(x))
    assert xh >= 0.0
    assert xh <= C_H * x * x * (1 + 1e-12) + 1e-300


@given(anywhere)
def test_bound_12(x: float) -> None:
    """(12) |h| <= h_M = pi/4."""
    assert abs(float(h(x))) <= H_M + 1e-15


def test_h_M_attained_at_one_half() -> None:
    """|h| reaches h_M = pi/4 at |x| = 1/2 (Fig. 3), so the bound (12) is tight."""
    assert float(h(0.5)) == pytest.approx(math.pi / 4, rel=1e-15)
    assert float(h(-0.5)) == pytest.approx(-math.pi / 4, rel=1e-15)
    xs = np.linspace(-1.5, 1.5, 300001)
    assert np.max(np.abs(h(xs))) == pytest.approx(H_M, rel=1e-9)


@given(st.floats(min_value=-0.999, max_value=0.999))
def test_h_is_half_gradient_of_V(x: float) -> None:
    """(9) h = T' T = (1/2) dV/dx, by central differences."""
    eps = 1e-6
    dV = float(V(x + eps) - V(x - eps)) / (2 * eps)
    assert float(h(x)) == pytest.approx(0.5 * dV, abs=1e-8)
    assert float(h(x)) == pytest.approx(float(T_prime(x) * T(x)), abs=1e-12)


@given(st.floats(min_value=-0.999, max_value=0.999))
def test_h_prime_by_finite_differences(x: float) -> None:
    """h'(x) = (pi^2/4) cos(pi x) in D, by central differences; the fast path agrees."""
    eps = 1e-6
    fd = float(h(x + eps) - h(x - eps)) / (2 * eps)
    assert float(h_prime(x)) == pytest.approx(fd, abs=1e-7)
    hv, hp = field(x)
    assert hv == pytest.approx(float(h(x)), abs=1e-15)
    assert hp == pytest.approx(float(h_prime(x)), abs=1e-14)


def test_h_continuous_at_boundary_but_h_prime_jumps() -> None:
    """h is continuous at +-1; h' jumps from -pi^2/4 to 0 (docs/model.md §1)."""
    for b in (1.0, -1.0):
        assert abs(float(h(b - math.copysign(1e-9, b)))) < 1e-8
        assert float(h(b)) == 0.0
    assert float(h_prime(1 - 1e-9)) == pytest.approx(-(math.pi**2) / 4, rel=1e-9)
    assert float(h_prime(1.0)) == 0.0


def test_classical_log_transformation_blows_up_and_is_undefined_outside() -> None:
    """The classical PPC transformation grows without bound at the boundary and is NaN beyond it."""
    assert float(ppc_epsilon(0.0)) == 0.0
    assert float(ppc_epsilon(1 - 1e-12)) > 10.0
    assert math.isnan(float(ppc_epsilon(1.0))) and math.isnan(float(ppc_epsilon(-3.0)))


# ---- the performance function (3) --------------------------------------------------------


@given(st.floats(min_value=0.0, max_value=10.0))
def test_performance_function_3(t: float) -> None:
    """rho decreasing from rho0 to rho_inf; 0 < alpha <= alpha(0) < l, alpha decreasing; derivatives by FD."""
    p = Performance()
    assert p.rho_inf <= float(p.rho(t)) <= p.rho0
    a = float(p.alpha(t))
    assert 0.0 <= a <= float(p.alpha(0.0)) < p.l
    eps = 1e-6
    tt = t + eps
    assert float(p.rho_dot(tt)) == pytest.approx(float(p.rho(tt + eps) - p.rho(tt - eps)) / (2 * eps), rel=1e-5, abs=1e-12)
    assert float(p.alpha_dot(tt)) == pytest.approx(float(p.alpha(tt + eps) - p.alpha(tt - eps)) / (2 * eps), rel=1e-5, abs=1e-9)
    assert float(p.alpha_dot(tt)) <= 0.0
    rho, rho_dot, alpha, alpha_dot = p.terms(t)
    assert (rho, rho_dot, alpha, alpha_dot) == pytest.approx((float(p.rho(t)), float(p.rho_dot(t)), a, float(p.alpha_dot(t))))


def test_performance_validation_names_the_bad_value() -> None:
    with pytest.raises(InvalidParameter, match="rho_inf"):
        Performance(rho0=0.001, rho_inf=0.002)
    with pytest.raises(InvalidParameter, match="l must be > 0"):
        Performance(l=-1.0)
    with pytest.raises(InvalidParameter, match="rho0 must be finite"):
        Performance(rho0=float("nan"))
