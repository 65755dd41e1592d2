"""Theorem 1, (24), Remarks 1-2 on the scalar system (1) under control (14)."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vpp.errors import InvalidParameter, NoInvariantSet
from vpp.invariant_set import (
    balance,
    condition_17,
    ell,
    invariant_set,
    invariant_set_numeric,
    invariant_set_with_ks,
    max_disturbance,
    max_disturbance_with_ks,
    min_rho0,
    return_time,
)
from vpp.performance import Performance
from vpp.scalar import simulate_scalar
from vpp.transformation import H_M


@given(st.floats(min_value=0.05, max_value=5.0), st.floats(min_value=0.001, max_value=0.999))
def test_closed_form_24_matches_numerical_root(k: float, frac: float) -> None:
    """(24) ell = arcsin(4 Delta / (pi k)) / pi equals the numerical root of h(|x|) = Delta / k."""
    delta = frac * H_M * k
    closed = invariant_set(delta, k)
    num = invariant_set_numeric(delta, k)
    assert closed.varsigma1 == pytest.approx(num.varsigma1, abs=1e-9)
    assert closed.varsigma2 == pytest.approx(num.varsigma2, abs=1e-9)
    assert 0.0 < closed.varsigma1 < 0.5 < closed.varsigma2 < 1.0
    assert closed.ell == pytest.approx(1.0 - closed.varsigma2)


def test_condition_17_and_its_edge() -> None:
    """(17) Delta <= h_M k; beyond it there is no invariant set."""
    k = 0.4
    assert max_disturbance(k) == pytest.approx(math.pi * k / 4)
    assert condition_17(max_disturbance(k), k)
    assert not condition_17(1.0001 * max_disturbance(k), k)
    assert ell(max_disturbance(k), k) == pytest.approx(0.5)
    with pytest.raises(NoInvariantSet, match="pi k/4"):
        invariant_set(1.01 * max_disturbance(k), k)
    with pytest.raises(NoInvariantSet):
        invariant_set_numeric(1.01 * max_disturbance(k), k)


def _disturbances(delta: float, seed: int) -> list:
    """Admissible |d(t)| <= Delta: constant worst cases, sines, a random staircase."""
    rng = np.random.default_rng(seed)
    steps = rng.uniform(-delta, delta, size=64)
    freqs = rng.uniform(0.5, 40.0, size=3)
    phases = rng.uniform(0, 2 * np.pi, size=3)
    return [
        lambda t: delta,
        lambda t: -delta,
        lambda t: delta * math.sin(2 * math.pi * freqs[0] * t + phases[0]),
        lambda t: delta * (sum(math.sin(2 * math.pi * f * t + ph) for f, ph in zip(freqs, phases, strict=True)) / 3.0),
        lambda t: float(steps[min(63, int(t * 32))]),
    ]


@pytest.mark.slow  # 6 random runs, about 11 s
@settings(max_examples=6, deadline=None)
@given(
    st.floats(min_value=0.1, max_value=2.0),
    st.floats(min_value=0.05, max_value=0.95),
    st.floats(min_value=-1.0, max_value=1.0),
    st.integers(min_value=0, max_value=10_000),
)
def test_D0_is_invariant_under_admissible_disturbances(k: float, frac: float, start: float, seed: int) -> None:
    """Theorem 1: starting in D0 = {|x| <= varsigma2}, x stays in D0 for any |d| <= Delta <= pi k/4."""
    delta = frac * H_M * k
    s2 = invariant_set(delta, k).varsigma2
    perf = Performance()
    e0 = start * s2 * perf.rho0
    for d in _disturbances(delta, seed):
        r = simulate_scalar(d, e0, 1.5, perf, k=k, ks=5.0, max_step=5e-4, n_out=3001)
        assert np.max(np.abs(r.x)) <= s2 + 1e-6


def test_escape_when_delta_exceeds_pi_k_over_4() -> None:
    """Beyond (17) the constant worst case pushes x out of D: no invariant set (Theorem 1's converse)."""
    k = 0.4
    perf = Performance()
    r = simulate_scalar(lambda t: 1.1 * math.pi * k / 4, 0.0, 2.0, perf, k=k, ks=5.0, max_step=2e-4)
    assert np.max(np.abs(r.x)) > 1.0
    # just below the bound it stays, inside D0
    r = simulate_scalar(lambda t: 0.99 * math.pi * k / 4, 0.0, 2.0, perf, k=k, ks=5.0, max_step=2e-4)
    assert np.max(np.abs(r.x)) <= invariant_set(0.99 * math.pi * k / 4, k).varsigma2 + 1e-6


def test_remark_2_return_time() -> None:
    """Remark 2: after the disturbance ends at te (|x(te)| > 1, d = 0 after), |x| is back at 1 after ln|x(te)| / ks."""
    k, ks, te = 0.4, 5.0, 1.2
    perf = Performance()

    def d(t: float) -> float:
        return 0.5 if 1.0 <= t < te else 0.0  # 0.5 > pi k / 4 = 0.314: leaves the funnel

    r = simulate_scalar(d, 0.0, 3.0, perf, k=k, ks=ks, max_step=1e-4, n_out=30001)
    i_te = int(np.searchsorted(r.t, te))
    x_te = float(r.x[i_te])
    assert x_te > 1.0
    after = np.flatnonzero((r.t > te) & (np.abs(r.x) < 1.0))
    measured = float(r.t[after[0]]) - te
    assert measured == pytest.approx(return_time(x_te, ks), abs=2e-4)
    with pytest.raises(InvalidParameter):
        return_time(0.5, ks)


def test_remark_1_min_rho0() -> None:
    """Remark 1: rho0 >= |e(0)| / varsigma2; the paper's rho0 = 0.02 covers e(0) = 1 mm up to Delta = pi k/4."""
    k = 0.4
    assert min_rho0(0.001, 0.0, k) == pytest.approx(0.001)
    worst = min_rho0(0.001, max_disturbance(k), k)
    assert worst == pytest.approx(0.002)  # varsigma2 = 1/2 at the edge of (17)
    assert Performance().rho0 >= worst


def _constant(delta: float) -> Callable[[float], float]:
    return lambda t: delta


def test_balance_is_where_a_constant_disturbance_leaves_x() -> None:
    """Under a constant d = Delta the run settles at the root of k h(x) + ks rho_inf x = Delta, not at varsigma1 (ks shifts it)."""
    k, ks, perf = 0.4, 5.0, Performance()
    for delta in (0.05, 0.2, 0.3):
        r = simulate_scalar(_constant(delta), 0.0, 2.0, perf, k=k, ks=ks, max_step=1e-3, n_out=201)
        x_end = float(r.x[-1])
        assert x_end == pytest.approx(balance(delta, k, ks, perf.rho_inf), abs=1e-7)
        assert x_end < invariant_set(delta, k).varsigma1
    assert balance(0.0, k, ks, 1e-3) == 0.0
    assert balance(1.0, k, ks, 1e-3) == pytest.approx(1.0 / (ks * 1e-3))  # above Delta*: outside the funnel, h = 0
    with pytest.raises(InvalidParameter):
        balance(-0.1, k, ks, 1e-3)


def test_the_limit_with_ks_is_above_pi_k_over_4_and_sharp() -> None:
    """(17) is sufficient: with ks, a constant Delta up to Delta* = max(k h + ks rho_inf x) stays in D; just above it leaves."""
    k, ks, perf = 0.4, 5.0, Performance()
    star = max_disturbance_with_ks(k, ks, perf.rho_inf)
    assert max_disturbance(k) < star < max_disturbance(k) + ks * perf.rho_inf
    between = 0.5 * (max_disturbance(k) + star)
    inside = simulate_scalar(lambda t: between, 0.0, 2.0, perf, k=k, ks=ks, max_step=5e-4, n_out=2001)
    s = invariant_set_with_ks(between, k, ks, perf.rho_inf)
    assert float(np.max(np.abs(inside.x))) <= s.varsigma2 + 1e-6 < 1.0
    with pytest.raises(NoInvariantSet):
        invariant_set(between, k)  # Theorem 1 says nothing there
    out = simulate_scalar(lambda t: 1.01 * star, 0.0, 3.0, perf, k=k, ks=ks, max_step=5e-4, n_out=3001)
    assert float(np.max(np.abs(out.x))) > 1.0
    with pytest.raises(NoInvariantSet):
        invariant_set_with_ks(1.01 * star, k, ks, perf.rho_inf)


@pytest.mark.slow  # 4 random runs, 3-9 s
@settings(max_examples=4, deadline=None)
@given(st.floats(min_value=0.2, max_value=1.0), st.floats(min_value=0.1, max_value=0.999), st.integers(min_value=0, max_value=10_000))
def test_the_set_with_ks_is_invariant(k: float, frac: float, seed: int) -> None:
    """{|x| <= varsigma2} of k h(x) + ks rho_inf x = Delta is invariant under any |d| <= Delta (rho(t) >= rho_inf)."""
    perf, ks = Performance(), 5.0
    delta = frac * max_disturbance_with_ks(k, ks, perf.rho_inf)
    s2 = invariant_set_with_ks(delta, k, ks, perf.rho_inf).varsigma2
    for d in _disturbances(delta, seed):
        r = simulate_scalar(d, s2 * perf.rho0, 1.0, perf, k=k, ks=ks, max_step=5e-4, n_out=2001)
        assert float(np.max(np.abs(r.x))) <= s2 + 1e-6
