"""The simulation: integrator accuracy, the energy identity (36), the stepping API, faults."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vpp.controllers import VPP, VPPGains
from vpp.disturbances import Pulse, SpringObstacle, UserSpring
from vpp.errors import InvalidParameter, SimulationDiverged, SingularConfiguration
from vpp.experiments import paper_pulse
from vpp.robot import load
from vpp.sampling import zoh_stability
from vpp.simulation import SimConfig, Simulation, run, run_traced
from vpp.task_inertia import task_poses

ROBOT = load("paper")


@pytest.mark.parametrize("amplitude", [10.0, 40.0])
def test_default_integrator_agrees_with_10x_finer_step(amplitude: float) -> None:
    """Defaults (1 kHz ZOH, RK3 plant) vs a plant step 10x finer: max|x| and max|e| within 1 % (issue #2)."""
    cfg = SimConfig()
    coarse = run(3.0, ROBOT, disturbances=[paper_pulse(amplitude)], config=cfg)
    fine = run(3.0, ROBOT, disturbances=[paper_pulse(amplitude)], config=cfg.finer(10))
    for a, b in ((coarse.x, fine.x), (coarse.e, fine.e)):
        ma, mb = np.abs(a).max(axis=0), np.abs(b).max(axis=0)
        assert np.all(np.abs(ma - mb) <= 0.01 * mb)


@pytest.mark.slow  # two pulse runs, 3 s each
@pytest.mark.parametrize("amplitude", [10.0, 40.0])
def test_energy_identity_36_along_a_pulse_run(amplitude: float) -> None:
    """dL/dt = -s^T Kv s - s^T Fc (36), L = s^T Mp s / 2 (34), along a run with continuous control.

    Reference numerics (controller re-evaluated in every RK4 stage, 10 kHz
    samples); dL/dt by central differences. Tolerance: 1 % of the largest
    |right-hand side| over the run. The samples within 2 steps of an instant
    where some |x_i| crosses 1 are left out: there h' jumps, the closed-loop
    vector field is discontinuous, and both RK4 and the central difference
    are only first order across that one step (L itself stays continuous,
    checked separately).
    """
    gains = VPPGains()
    res = run(
        2.3, ROBOT, VPP(gains), disturbances=[paper_pulse(amplitude)], config=SimConfig(control_dt=1e-4, integrator="rk4", continuous=True)
    )
    L = np.array([0.5 * s @ ROBOT.Mp(q) @ s for s, q in zip(res.s, res.q, strict=True)])
    dt = res.t[1] - res.t[0]
    dL = (L[2:] - L[:-2]) / (2 * dt)
    s, fc = res.s[1:-1], res.fc[1:-1]
    rhs = -gains.kv * np.einsum("ij,ij->i", s, s) - np.einsum("ij,ij->i", s, fc)
    assert np.abs(rhs).max() > 1e-3  # the pulse does inject energy
    flips = np.flatnonzero(np.any(res.mode[1:] != res.mode[:-1], axis=1))  # mode changes between k and k+1
    near = np.zeros(res.t.size, dtype=bool)
    for k in flips:
        near[max(0, k - 2) : k + 4] = True
    keep = ~near[1:-1]
    assert keep.mean() > 0.99
    assert np.abs(dL - rhs)[keep].max() <= 0.01 * np.abs(rhs).max()
    assert np.abs(np.diff(L)).max() <= 0.01 * L.max()  # no jump in L, also across the crossings
    if amplitude == 40.0:
        assert flips.size >= 2  # out of the funnel and back: the identity holds on both sides


def test_stepping_api_gains_disturbances_reset() -> None:
    sim = Simulation(ROBOT)
    sim.step(100)
    assert sim.steps == 100 and sim.t == pytest.approx(0.1)
    first = sim.latest
    assert first.t == pytest.approx(0.099) and first.nominal and first.s is not None
    # gains change mid-run and act at once
    sim.set_gains(VPPGains(k=0.8))
    assert sim.controller.gains.k == 0.8
    with pytest.raises(InvalidParameter, match="needs VPPGains"):
        sim.set_gains("fast")  # type: ignore[arg-type]
    # a pulse injected now is felt shortly after, and it pushes along +x
    sim.add_disturbance(Pulse.now(sim.t, 40.0, (1.0, 0.0, 0.0), width=0.1))
    sim.step(100)
    assert sim.latest.fc[0] > 30.0 and not sim.latest.nominal
    assert sim.contact_onset is not None
    sim.reset()
    assert sim.steps == 0 and len(sim.disturbances) == 0 and sim.contact_onset is None
    assert np.allclose(sim.q, ROBOT.ik(ROBOT.spec.start))


def test_gain_change_mid_run_changes_the_response() -> None:
    """The threshold grows with k (Remark 1): with k raised to 0.6 mid-run before the pulse, 12 N no longer leaves the funnel.

    (k = 0.8 at 1 kHz is past the sampled-data limit k h'(0) dt / rho_inf ~ 2 and oscillates out of the funnel.)
    """
    base = Simulation(ROBOT, disturbances=[paper_pulse(12.0)], record=True)
    base.step(3000)
    assert base.history_arrays().mode.any()
    tuned = Simulation(ROBOT, disturbances=[paper_pulse(12.0)], record=True)
    tuned.step(500)
    tuned.set_gains(VPPGains(k=0.6))
    tuned.step(2500)
    assert not tuned.history_arrays().mode.any()


def test_spring_obstacle_latches_where_the_end_effector_is() -> None:
    robot = ROBOT
    n = (-1 / math.sqrt(3),) * 3
    obstacle = SpringObstacle(normal=n, t_contact=1.0)
    res = run(2.0, robot, disturbances=[obstacle])
    assert obstacle.point is not None
    i = int(round(1.0 / 1e-3))
    assert np.allclose(obstacle.point, res.p[i])
    force = np.linalg.norm(res.fc, axis=1)
    assert force[: i + 1].max() == 0.0 and force[i + 1 : 1500].max() > 1.0 and force[1501:].max() == 0.0


def test_reset_starts_the_obstacle_afresh() -> None:
    """After a reset the obstacle latches again where the end effector is then (here: a run with other gains)."""
    obstacle = SpringObstacle(normal=(-1 / math.sqrt(3),) * 3, t_contact=0.5)
    sim = Simulation(ROBOT, disturbances=[obstacle])
    sim.step(600)
    first = obstacle.point
    assert first is not None
    sim.reset()
    sim.set_gains(VPPGains(ks=2.0))
    sim.step(600)
    (again,) = sim.disturbances
    assert again is not obstacle and again.point is not None  # type: ignore[attr-defined]
    assert obstacle.point == first  # the caller's object keeps the first run's contact point


def test_divergence_is_reported_and_state_kept() -> None:
    """Absurd gains at 1 kHz make the sampled loop unstable: a clear error, no NaN state."""
    sim = Simulation(ROBOT, VPP(VPPGains(kv=1e6)))
    with pytest.raises((SimulationDiverged, SingularConfiguration)):
        sim.step(200)
    assert np.all(np.isfinite(sim.q)) and np.all(np.isfinite(sim.v))


def test_singular_start_raises_clearly() -> None:
    """Started at a stretched arm (q3 ~ 0, J singular), the first step raises SingularConfiguration; nothing is NaN."""
    sim = Simulation(ROBOT, q0=[0.7, 0.5, 1e-6])
    with pytest.raises(SingularConfiguration, match="near-singular"):
        sim.step(1)
    assert sim.steps == 0 and np.all(np.isfinite(sim.q))


def test_user_spring_out_of_reach_holds_the_arm_at_the_workspace_edge() -> None:
    """A drag far out of reach stretches the arm to the edge of its workspace but the law stays defined (no NaN)."""
    sim = Simulation(ROBOT, disturbances=[UserSpring(anchor=(3.0, 3.0, 3.0), stiffness=100.0)])
    sim.step(3000)
    p = np.array(sim.latest.p)
    assert 0.95 < np.linalg.norm(p) < 1.0  # reach l2 + l3 = 1 m
    assert np.all(np.isfinite(sim.q))


def test_bad_configuration_values() -> None:
    with pytest.raises(InvalidParameter, match="integrator"):
        SimConfig(integrator="leapfrog")
    with pytest.raises(InvalidParameter, match="substeps"):
        SimConfig(substeps=0)
    with pytest.raises(InvalidParameter, match="amplitude must be finite"):
        Pulse(amplitude=float("nan"))
    with pytest.raises(InvalidParameter, match="non-zero direction"):
        Pulse(amplitude=1.0, direction=(0.0, 0.0, 0.0))
    with pytest.raises(InvalidParameter, match="anchor"):
        UserSpring(anchor=(0.0, float("inf"), 0.0))


def test_drain_hands_over_each_record_once_in_order() -> None:
    sim = Simulation(ROBOT, record=True)
    sim.step(5)
    first = sim.drain()
    assert [r.t for r in first] == pytest.approx([0.0, 0.001, 0.002, 0.003, 0.004])
    assert sim.drain() == []
    sim.step(2)
    assert [r.t for r in sim.drain()] == pytest.approx([0.005, 0.006])
    assert sim.latest_record.t == pytest.approx(0.006)


def test_set_control_rate_keeps_the_time_and_changes_the_period() -> None:
    sim = Simulation(ROBOT)
    sim.step(300)
    sim.set_control_rate(2000.0)
    assert sim.t == pytest.approx(0.3) and sim.config.control_dt == pytest.approx(5e-4)
    sim.step(2)
    assert sim.t == pytest.approx(0.301)
    with pytest.raises(InvalidParameter):
        sim.set_control_rate(float("nan"))


def test_a_clone_has_its_own_pinocchio_data() -> None:
    twin = ROBOT.clone()
    assert twin.model is ROBOT.model and twin.data is not ROBOT.data
    q = ROBOT.ik(ROBOT.spec.start)
    p = ROBOT.fk(q)
    twin.fk(q + 0.3)  # writes the twin's data only
    assert np.allclose(ROBOT.data.oMf[ROBOT.frame_id].translation, p)


def test_disturbances_add_their_forces_and_drop_the_finished() -> None:
    from vpp.disturbances import Disturbances

    pulse = Pulse(10.0, (1.0, 0.0, 0.0), start=0.0, width=0.1)
    spring = UserSpring(anchor=(0.0, 0.0, 0.0), stiffness=100.0)
    d = Disturbances([pulse])
    assert not d.needs_state
    d.add(spring)
    assert d.needs_state and len(d) == 2
    p, v = [0.1, 0.0, 0.0], [0.0, 0.0, 0.0]
    total = d.force(0.05, p, v)
    assert total == pytest.approx([pulse.force(0.05, p, v)[0] + 10.0, 0.0, 0.0])
    split, by_kind = d.split(0.05, p, v)  # what the simulation records: the total and each kind's part
    assert split == pytest.approx(total) and set(by_kind) == {"pulse", "drag"}
    assert by_kind["drag"] == pytest.approx([10.0, 0.0, 0.0]) and by_kind["pulse"] == pytest.approx(list(pulse.force(0.05, p, v)))
    d.prune(5.0)
    assert list(d) == [spring]
    d.remove(spring)
    assert not d and not d.needs_state


def test_tracing_the_plant_changes_nothing_and_holds_every_plant_step() -> None:
    """trace_plant records the state after each of the substeps plant steps of every period (from t = 0); the control
    instants are among them, and the run itself is the same as without the trace."""
    cfg = SimConfig(substeps=4)
    plain = run(0.5, ROBOT, disturbances=[paper_pulse(10.0)], config=cfg)
    res, trace = run_traced(0.5, ROBOT, disturbances=[paper_pulse(10.0)], config=cfg)
    for name in ("t", "q", "qd", "x", "u", "fc"):
        assert np.array_equal(getattr(plain, name), getattr(res, name)), name
    assert trace.t.size == res.steps * 4 + 1
    np.testing.assert_allclose(np.diff(trace.t), cfg.plant_dt, rtol=1e-9)
    assert np.array_equal(trace.q[::4], res.q) and np.array_equal(trace.v[::4], res.qd)
    np.testing.assert_allclose(trace.x[::4], res.x, rtol=0, atol=1e-12)
    assert np.all(np.asarray(trace.max_abs_x) >= np.abs(res.x).max(axis=0) - 1e-12)
    sim = Simulation(ROBOT, config=cfg)
    sim.step(10)
    assert sim.plant_trace().t.size == 1  # not traced: only the initial state


def _growth_per_period(t: np.ndarray, x: np.ndarray, hz: float) -> float:
    """exp(slope of ln max|x|) per period at the final pose (t >= 3.2 s), over 50 ms windows after the smallest one
    (where an unstable loop starts growing from roundoff), where 1e-9 < max|x| < 1e-2 (the linear range)."""
    starts = np.arange(3.2, float(t[-1]) - 0.05, 0.05)
    env = np.array([np.abs(x[(t >= a) & (t < a + 0.05)]).max() for a in starts])
    i = int(np.argmin(env))
    tw, ew = starts[i:], env[i:]
    keep = (ew > 1e-9) & (ew < 1e-2)
    assert keep.sum() >= 10
    return float(math.exp(np.polyfit(tw[keep], np.log(ew[keep]), 1)[0] / hz))


def test_between_samples_at_570_hz_the_plant_grows_at_the_models_rate_while_the_samples_stay_small() -> None:
    """570 Hz is below the linearised loop's critical rate at the end pose: with no push the plant, traced at 8 steps per
    period, grows per period at the model's spectral radius there, and the samples hide most of it (after 1 s the largest
    |x_i| at the control instants is less than a tenth of the largest between them)."""
    hz = 570.0
    res, trace = run_traced(8.0, ROBOT, config=SimConfig(control_dt=1.0 / hz, substeps=8))
    model = zoh_stability("vpp", ROBOT, control_rate=hz, q=task_poses(ROBOT)[-1]).spectral_radius
    assert model > 1.0
    assert _growth_per_period(trace.t, trace.x, hz) == pytest.approx(model, abs=2e-3)
    late = trace.t >= 1.0
    assert 10.0 * np.abs(res.x[res.t >= 1.0]).max() < np.abs(trace.x[late]).max()
