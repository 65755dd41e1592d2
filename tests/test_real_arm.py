"""vpp.real_arm: the real-arm effects' predictions against the runs (bisections are slow)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vpp import real_arm as ra
from vpp.controllers import VPPGains
from vpp.performance import Performance
from vpp.robot import load

ROBOT = load("paper")


def test_the_held_force_threshold_and_the_predicted_payload() -> None:
    """F* = Kv max (ks rho_inf x + k h(x)) just above Kv pi k / 4; m* = F* / (g + max p_d''_z)."""
    f = ra.held_force_threshold()
    g = VPPGains()
    assert g.kv * math.pi * g.k / 4 < f < g.kv * (math.pi * g.k / 4 + g.ks * Performance().rho_inf)
    xs = np.linspace(0.0, 1.0, 200001)
    assert f == pytest.approx(g.kv * float(np.max(g.ks * 1e-3 * xs + g.k * math.pi / 4 * np.sin(math.pi * xs))), rel=1e-9)
    acc = ra.peak_vertical_acceleration(ROBOT)
    assert acc == pytest.approx(0.3 * 10 / math.sqrt(3) / 9.0, rel=1e-3)  # the quintic's peak 10/sqrt(3) * (0.3 m) / T^2
    assert ra.absorbed_payload_predicted() == pytest.approx(f / (9.81 + acc))


def test_the_payload_bracket_holds_in_two_runs() -> None:
    """Nominal with 0.9 kg, not with the predicted 0.95 kg (the transient of the first second costs a few percent)."""
    assert ra.payload_nominal(0.9) and not ra.payload_nominal(ra.absorbed_payload_predicted())


def test_the_noise_model_is_linear_and_a_filter_changes_it() -> None:
    one = np.array(ra.noise_x_std(0.0, 1.0))
    assert np.allclose(np.array(ra.noise_x_std(0.0, 0.01)), 0.01 * one)
    both = np.array(ra.noise_x_std(1e-4, 0.01))
    assert np.all(both >= np.array(ra.noise_x_std(0.0, 0.01)) - 1e-12)
    assert all(math.isinf(v) for v in ra.noise_x_std(0.0, 0.01, rate_hz=1000.0, delay_periods=1))  # unstable: no stationary std


def test_critical_rates_table() -> None:
    r = ra.critical_rates(ROBOT)
    assert [round(v) for v in r["vpp"]] == [573, 1224, 2001] and [round(v) for v in r["impedance"]] == [1153, 2335, 3786]


@pytest.mark.slow
def test_the_runs_cross_the_delayed_boundary_where_the_model_says() -> None:
    """d = 1: the kicked run's change grows below the model's critical rate and decays above it (VPP, 2 % either side)."""
    r1 = ra.critical_rates(ROBOT, (1,), ("vpp",))["vpp"][0]
    assert ra.grows(0.98 * r1, 1) > 0.0 > ra.grows(1.02 * r1, 1)


@pytest.mark.slow
def test_bisections_on_runs() -> None:
    """The measured figures of lesson 10: the absorbed payload, the noise exit, the torque limit a 40 N push complies above."""
    lo, hi = ra.absorbed_payload_measured(0.8, 1.0, 0.01)
    assert 0.9 < lo < hi <= ra.absorbed_payload_predicted() + 0.01
    exit_v = ra.noise_exit_level("v", 0, lo=0.02, hi=0.5, rel_tol=0.05)
    assert 0.03 < exit_v < 0.3
    t_lo, t_hi, free = ra.compliance_torque_limit(40.0, lo=10.0, hi=160.0, tol=1.0)
    assert 10.0 < t_lo < t_hi < 60.0 and free.left and free.back
