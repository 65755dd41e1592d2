"""The linearised loop with a computation delay and a velocity filter (vpp.zoh_delay): its theorems and its boundary."""

from __future__ import annotations

import numpy as np
import pytest

from vpp.controllers import STIFF, VPPGains
from vpp.performance import Performance
from vpp.robot import load
from vpp.sampling import zoh_stability
from vpp.task_inertia import task_lambdas
from vpp.zoh_delay import delay_polynomial, delayed_maps, delayed_radii, jury_stable_d1
from vpp.zoh_loop import funnel_rate, mode_radii, vpp_critical_rate_hz

ROBOT = load("paper")
RNG = np.random.default_rng(11)


def test_no_delay_no_filter_is_the_two_state_map() -> None:
    b_e, b_v = -RNG.uniform(1e2, 1e6, 50), -RNG.uniform(1.0, 3e3, 50)
    assert np.allclose(delayed_radii(b_e, b_v, 1e-3, 0), mode_radii(b_e, b_v, 1e-3))


@pytest.mark.parametrize("d", [1, 2, 3])
def test_the_companion_matrix_has_the_closed_form_polynomial(d: int) -> None:
    for b_e, b_v in zip(-RNG.uniform(1e2, 1e6, 10), -RNG.uniform(1.0, 3e3, 10), strict=True):
        eig = np.sort_complex(np.linalg.eigvals(delayed_maps(np.array([b_e]), np.array([b_v]), 1e-3, d)[0]))
        roots = np.sort_complex(np.roots(delay_polynomial(b_e, b_v, 1e-3, d)))
        assert np.allclose(eig, roots, atol=1e-7)


def test_the_jury_conditions_of_one_period_decide_as_the_radius() -> None:
    agree = 0
    for b_e, b_v, dt in zip(-RNG.uniform(1e2, 1e6, 400), -RNG.uniform(1.0, 3e3, 400), RNG.uniform(1e-4, 2e-3, 400), strict=True):
        r = float(delayed_radii(np.array([b_e]), np.array([b_v]), dt, 1)[0])
        if abs(r - 1.0) > 1e-9:
            assert jury_stable_d1(b_e, b_v, dt) == (r < 1.0)
            agree += 1
    assert agree > 350


def _rate(name: str, d: int) -> float:
    r = zoh_stability(name, ROBOT, delay_periods=d).critical_rate_hz
    assert r is not None
    return r


def test_the_delay_raises_the_critical_rate() -> None:
    """d = 0: the closed form (a + Kv/lambda_min)/2 (573 Hz); d = 1, 2 need more; the stiff impedance too."""
    lam = float(task_lambdas(ROBOT).min())
    rates = {d: _rate("vpp", d) for d in (0, 1, 2)}
    assert rates[0] == pytest.approx(vpp_critical_rate_hz(VPPGains(), Performance(), lam), rel=1e-4)
    assert 1200.0 < rates[1] < 1250.0 and rates[2] > rates[1]
    imp = {d: _rate("impedance", d) for d in (0, 1, 2)}
    assert imp[0] < imp[1] < imp[2] and imp[0] == pytest.approx(max(STIFF.kd / (2 * lam), STIFF.kp / (2 * STIFF.kd)), rel=1e-4)


def test_one_period_boundary_by_jury_equals_the_bisected_one() -> None:
    """The closed-form Jury test bisected on the rate (the critical mode, lambda_min) gives zoh_stability's figure."""
    lam = float(task_lambdas(ROBOT).min())
    a, b = funnel_rate(VPPGains(), Performance()), VPPGains().kv / lam
    lo, hi = 100.0, 1e5
    for _ in range(60):
        mid = float(np.sqrt(lo * hi))
        if jury_stable_d1(-a * b, -(a + b), 1.0 / mid):
            hi = mid
        else:
            lo = mid
    assert hi == pytest.approx(zoh_stability("vpp", ROBOT, delay_periods=1).critical_rate_hz, rel=1e-4)


def test_the_stability_figures_say_the_delay_and_default_to_none() -> None:
    st = zoh_stability("vpp", ROBOT, control_rate=1000.0, delay_periods=1)
    assert not st.stable and st.as_json()["delay_periods"] == 1
    assert zoh_stability("vpp", ROBOT, control_rate=1000.0).as_json()["delay_periods"] == 0
    assert zoh_stability("vpp", ROBOT, control_rate=1300.0, delay_periods=1).stable
