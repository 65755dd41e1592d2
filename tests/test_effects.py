"""Implementation effects (vpp.effects): the default is the ideal run, and each effect does what it says."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vpp.effects import IDEAL, Effects, Measurement, filter_beta, with_payload
from vpp.errors import InvalidParameter
from vpp.experiments import paper_pulse
from vpp.robot import load
from vpp.simulation import SimConfig, Simulation, run

ROBOT = load("paper")


@pytest.mark.parametrize(
    "kw, needle",
    [
        ({"delay_periods": -1}, "delay_periods"),
        ({"delay_periods": 1.5}, "delay_periods"),
        ({"delay_periods": True}, "delay_periods"),
        ({"delay_periods": 21}, "delay_periods"),
        ({"noise_q": -1e-3}, "noise_q must be >= 0"),
        ({"noise_v": math.nan}, "noise_v must be finite"),
        ({"velocity_filter_hz": -5.0}, "velocity_filter_hz"),
        ({"payload_kg": 51.0}, "payload_kg"),
        ({"torque_limit": math.inf}, "torque_limit"),
        ({"seed": -1}, "seed"),
    ],
)
def test_bad_effects_are_refused_with_their_name(kw: dict, needle: str) -> None:  # type: ignore[type-arg]
    with pytest.raises(InvalidParameter, match=needle):
        Effects(**kw)


def test_the_default_is_the_ideal_run_step_for_step() -> None:
    """Effects() changes nothing: the same arrays as a run without it (the same code path)."""
    assert IDEAL.ideal and Effects(seed=7).ideal and not Effects(delay_periods=1).ideal
    assert IDEAL.label() == "ideal implementation"
    a = run(0.5, ROBOT, disturbances=[paper_pulse(40.0)])
    b = run(0.5, ROBOT, disturbances=[paper_pulse(40.0)], effects=Effects())
    assert np.array_equal(a.x, b.x) and np.array_equal(a.u, b.u)
    assert b.effects == {} and b.saturated_s == 0.0


def test_the_delay_line_applies_the_torque_computed_d_periods_ago() -> None:
    m = Measurement(Effects(delay_periods=2), 1e-3)
    out = [m.apply([float(k), 0.0, 0.0])[0] for k in range(5)]
    assert out == [0.0, 0.0, 0.0, 1.0, 2.0]  # the first torque is held until the first delayed one is ready
    m.reset()
    assert m.apply([9.0, 0.0, 0.0])[0] == 9.0


def test_saturation_and_the_time_saturated() -> None:
    m = Measurement(Effects(torque_limit=2.0), 1e-3)
    assert m.apply([3.0, -5.0, 1.0]) == [2.0, -2.0, 1.0] and m.apply([1.0, 1.0, 1.0]) == [1.0, 1.0, 1.0]
    assert m.saturated_steps == 1 and m.saturated_s == pytest.approx(1e-3)


def test_the_velocity_filter_is_the_exact_first_order_lag() -> None:
    dt, fc = 1e-3, 50.0
    beta = filter_beta(fc, dt)
    assert beta == pytest.approx(1.0 - math.exp(-2 * math.pi * fc * dt)) and filter_beta(0.0, dt) == 1.0
    m = Measurement(Effects(velocity_filter_hz=fc), dt)
    q = np.zeros(3)
    m.measure(q, np.zeros(3))
    seen = [m.measure(q, np.ones(3))[1][0] for _ in range(200)]
    assert seen[-1] == pytest.approx(1.0 - (1.0 - beta) ** 200)  # a step answered as 1 - exp(-2 pi fc t)


def test_noise_is_seeded_and_reproducible() -> None:
    fx = Effects(noise_v=1e-3, noise_q=1e-5, seed=3)
    a = run(0.3, ROBOT, effects=fx)
    b = run(0.3, ROBOT, effects=fx)
    c = run(0.3, ROBOT, effects=Effects(noise_v=1e-3, noise_q=1e-5, seed=4))
    assert np.array_equal(a.x, b.x) and not np.array_equal(a.x, c.x)
    assert a.effects["noise_v"] == 1e-3 and a.effects["seed"] == 3


def test_the_payload_is_in_the_plant_only_as_a_point_mass_at_the_end_effector() -> None:
    """The plant with payload m: the same kinematics, and H q'' + C q' + G grows by J^T m (p'' + g z)."""
    m = 0.7
    heavy = with_payload(ROBOT, m)
    q = ROBOT.ik(ROBOT.spec.start)
    v = np.array([0.3, -0.2, 0.5])
    assert np.allclose(heavy.fk(q), ROBOT.fk(q)) and np.allclose(heavy.jacobian(q), ROBOT.jacobian(q))
    qdd = np.array([1.0, -2.0, 0.5])
    J, Jd = ROBOT.jacobian(q), ROBOT.jacobian_dot(q, v)
    lhs = lambda r: r.mass_matrix(q) @ qdd + r.coriolis_matrix(q, v) @ v + r.gravity(q)  # noqa: E731
    pdd = J @ qdd + Jd @ v
    assert np.allclose(lhs(heavy) - lhs(ROBOT), J.T @ (m * (pdd + np.array([0.0, 0.0, 9.81]))))
    assert np.allclose(ROBOT.gravity(q), load("paper").gravity(q))  # the controller's model is untouched


def test_a_torque_limit_holds_in_the_records_and_counts_the_time() -> None:
    r = run(1.2, ROBOT, disturbances=[paper_pulse(40.0)], effects=Effects(torque_limit=12.0))
    assert np.abs(r.u).max() <= 12.0 + 1e-12 and r.saturated_s > 0.0
    assert r.effects["torque_limit"] == 12.0


def test_effects_need_sampled_control_and_can_change_mid_run() -> None:
    with pytest.raises(InvalidParameter, match="sampled control"):
        Simulation(ROBOT, config=SimConfig(continuous=True), effects=Effects(delay_periods=1))
    sim = Simulation(ROBOT, record=True)
    sim.step(100)
    sim.set_effects(Effects(payload_kg=0.5, torque_limit=50.0))
    sim.step(100)
    assert sim.effects.payload_kg == 0.5 and sim.t == pytest.approx(0.2)
    with pytest.raises(InvalidParameter, match="Effects"):
        sim.set_effects({"delay_periods": 1})  # type: ignore[arg-type]


def test_one_period_of_delay_at_1khz_oscillates_and_not_at_1300hz() -> None:
    """The linearised delayed loop's boundary (about 1.22 kHz, vpp.zoh_delay) shows in the simulation."""
    late = {}
    for rate in (1000.0, 1300.0):
        r = run(2.0, ROBOT, config=SimConfig(control_dt=1.0 / rate), effects=Effects(delay_periods=1))
        late[rate] = float(np.abs(r.x[r.t >= 1.5]).max())
    assert late[1000.0] > 0.2 and late[1300.0] < 0.02


@pytest.mark.parametrize("name", ["vpp", "impedance", "compliant", "switched", "ppc"])
def test_every_law_of_the_registry_runs_under_every_effect(name: str) -> None:
    fx = Effects(delay_periods=1, noise_q=1e-6, noise_v=1e-4, velocity_filter_hz=300.0, payload_kg=0.2, torque_limit=60.0, seed=5)
    r = run(0.3, ROBOT, name, config=SimConfig(control_dt=1.0 / 5000.0), effects=fx)
    assert np.all(np.isfinite(r.x)) and np.abs(r.u).max() <= 60.0 + 1e-12 and r.effects == fx.as_json()
