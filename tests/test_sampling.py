"""The sampled-data rule: the spectral radius of the linearised zero-order-hold loop, validated against simulation.

Each grid point runs the paper's task with no push for 6 s (the arm holds its
final pose for the last 3 s). A loop is "simulated unstable" if the error is
still growing at the end (max|x| over the last 0.5 s above 1e-4, while every
stable run has decayed to roundoff). Where the growth is measurable at the final
pose, the measured growth per control period must equal the predicted radius there.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from vpp.cli.stability import stability_command, stability_report
from vpp.controllers import COMPLIANT, STIFF, ImpedanceGains, VPPGains
from vpp.errors import InvalidParameter, SimulationDiverged, SingularConfiguration
from vpp.performance import Performance
from vpp.robot import load
from vpp.sampling import control_rate, zoh_stability
from vpp.simulation import RunResult, SimConfig, run
from vpp.task_inertia import lambda_min_along_task, task_lambdas, task_poses
from vpp.zoh_loop import impedance_critical_rate_hz, mode_radii, vpp_boundary_product, vpp_critical_k, vpp_critical_rate_hz, zoh_map
from vpp.zoh_margins import REL_TOL

ROBOT = load("paper")
DURATION = 6.0
GRID = [(kv, hz, k) for kv in (15.0, 30.0, 60.0) for hz in (500.0, 1000.0, 2000.0) for k in (0.3, 0.4, 0.7, 0.75, 0.8, 1.5)]


def simulate(controller: str, hz: float, gains: VPPGains | None = None) -> RunResult | None:
    """The run, or None if it diverged (joint speeds beyond 1e3 rad/s, or a singular pose: unstable, out of the funnel)."""
    config = SimConfig(control_dt=1.0 / hz, substeps=max(1, int(round(1000.0 / hz))))
    try:
        return run(DURATION, ROBOT, controller, gains=gains, config=config)
    except (SimulationDiverged, SingularConfiguration):  # an unstable loop can also swing the arm into a singularity
        return None


def grows(res: RunResult, scale: float) -> bool:
    """The error is not decaying: at the end it is above 1e-4 of ``scale`` (a stable loop decays to roundoff)."""
    return float(np.max(np.abs(res.e[res.t >= DURATION - 0.5]))) > 1e-4 * scale


def growth_per_period(res: RunResult, hz: float, scale: float) -> float | None:
    """exp(slope of ln max|e|) per period at the final pose (t >= 3.2 s), over 50 ms windows where 1e-9 < |e|/scale < 1e-4."""
    t0 = 3.2
    m = res.t >= t0
    t, e = res.t[m], np.max(np.abs(res.e[m]), axis=1) / scale
    n = int(round(0.05 * hz))
    w = t.size // n
    if w < 3:
        return None
    tw = t[: w * n].reshape(w, n)[:, 0]
    ew = e[: w * n].reshape(w, n).max(axis=1)
    i_min = int(np.argmin(ew))  # decaying before it, growing after it (an unstable loop grows from roundoff)
    part = slice(i_min, None) if ew[-1] > 10.0 * ew[i_min] else slice(0, i_min + 1)
    tw, ew = tw[part], ew[part]
    keep = (ew > 1e-9) & (ew < 1e-4)
    if keep.sum() < 4:
        return None
    slope = np.polyfit(tw[keep], np.log(ew[keep]), 1)[0]
    return float(math.exp(slope / hz))


def vpp_row(kv: float, hz: float, k: float) -> dict[str, object]:
    g = VPPGains(k=k, kv=kv)
    st = zoh_stability("vpp", ROBOT, g, control_rate=hz)
    final = zoh_stability("vpp", ROBOT, g, control_rate=hz, q=task_poses(ROBOT)[-1])
    res = simulate("vpp", hz, g)
    if res is None:
        return {
            "kv": kv,
            "hz": hz,
            "k": k,
            "radius": st.spectral_radius,
            "radius_final": final.spectral_radius,
            "predicted_stable": st.stable,
            "simulated_stable": False,
            "left_funnel": True,
            "max_x": math.inf,
            "growth": None,
        }
    after = res.t >= 0.5
    return {
        "kv": kv,
        "hz": hz,
        "k": k,
        "radius": st.spectral_radius,
        "radius_final": final.spectral_radius,
        "predicted_stable": st.stable,
        "simulated_stable": not grows(res, 1e-3),
        "left_funnel": bool(np.any(res.mode[after])),
        "max_x": float(np.max(np.abs(res.x[after]))),
        "growth": growth_per_period(res, hz, 1e-3),
    }


@pytest.mark.slow  # 54 simulated runs, about 30 s
@pytest.mark.parametrize(("kv", "hz", "k"), GRID)
def test_prediction_matches_simulation(kv: float, hz: float, k: float) -> None:
    """Predicted stable (spectral radius < 1) iff the simulated error decays; measured growth = predicted radius at the final pose."""
    row = vpp_row(kv, hz, k)
    assert row["predicted_stable"] == row["simulated_stable"], row
    if row["growth"] is not None:
        assert row["growth"] == pytest.approx(row["radius_final"], abs=2e-3), row
    if row["predicted_stable"]:
        assert not row["left_funnel"], row


def test_the_issue_examples() -> None:
    """k = 0.4 at 500 Hz leaves the funnel with no push; k = 0.7 at 1 kHz does not; k = 0.8 at 1 kHz does."""
    for k, hz, leaves in ((0.4, 500.0, True), (0.7, 1000.0, False), (0.8, 1000.0, True)):
        row = vpp_row(30.0, hz, k)
        assert row["left_funnel"] == leaves and row["predicted_stable"] == (not leaves), row


def test_impedance_prediction_matches_simulation() -> None:
    """The paper's stiff impedance: unstable at 1 kHz, stable at 2 kHz; the compliant one stable at 1 kHz; the simulation agrees."""
    cases = (("impedance", 1000.0, False), ("impedance", 2000.0, True), ("compliant", 1000.0, True))
    for name, hz, stable in cases:
        st = zoh_stability(name, ROBOT, control_rate=hz)
        assert st.stable == stable, st
        res = simulate(name, hz)
        assert (res is not None and not grows(res, 1e-3)) == stable, (name, hz)
    assert zoh_stability("switched", ROBOT, control_rate=1000.0).spectral_radius == zoh_stability("impedance", ROBOT).spectral_radius


def test_decoupled_model_equals_the_full_one() -> None:
    """With equal gains per axis the 6-state map has the eigenvalues of three 2-state loops, one per eigenvalue of Mp."""
    g = VPPGains()
    a = g.ks + g.k * math.pi**2 / 4 / 1e-3
    dt = 1e-3
    q = task_poses(ROBOT)[10]
    lams = np.linalg.eigvalsh(ROBOT.Mp(q))
    scalar: list[complex] = []
    for lam in lams:
        b = g.kv / lam
        scalar.extend(np.linalg.eigvals(zoh_map(np.array([[-a * b]]), np.array([[-(a + b)]]), dt)))
    full = zoh_stability("vpp", ROBOT, g, q=q).spectral_radius
    assert max(abs(z) for z in scalar) == pytest.approx(full, rel=1e-12)
    # the closed-form 2-state radii the margins are bisected with, over all the task's poses
    assert float(np.max(mode_radii(-a * g.kv / task_lambdas(ROBOT), -(a + g.kv / task_lambdas(ROBOT)), dt))) == pytest.approx(
        zoh_stability("vpp", ROBOT, g).spectral_radius, rel=1e-12
    )


@pytest.mark.slow
def test_the_margins_straddle_the_unit_circle_and_the_simulation_agrees() -> None:
    """critical_k and critical_rate_hz (bisected on the linearised model) sit where the radius crosses 1, the decoupled
    loops give the full radius over every pose, and the simulated arm is unstable just below the critical rate, stable above."""
    g = VPPGains()
    st = zoh_stability("vpp", ROBOT, g)
    assert st.critical_k is not None and st.critical_rate_hz is not None and st.critical_mode_abs is not None
    assert st.critical_mode_lambda == pytest.approx(st.lambda_min)
    below, above = (zoh_stability("vpp", ROBOT, VPPGains(k=st.critical_k * f), control_rate=1000.0) for f in (0.999, 1.001))
    assert below.stable and not above.stable
    slow, fast = (zoh_stability("vpp", ROBOT, g, control_rate=st.critical_rate_hz * f) for f in (0.999, 1.001))
    assert not slow.stable and fast.stable
    # the slow mode is the spectral radius; the critical mode is another, further inside at 1 kHz
    assert st.critical_mode_abs < st.spectral_radius < 1.0
    for hz, stable in ((0.97 * st.critical_rate_hz, False), (1.03 * st.critical_rate_hz, True)):
        res = simulate("vpp", hz, g)
        assert (res is not None and not grows(res, 1e-3)) == stable, hz


def test_radius_tends_to_one_from_below_as_the_rate_grows() -> None:
    """Continuous-time limit: the slowest pole exp(-dt min(a, Kv/lam_max)) -> 1."""
    radii = [zoh_stability("vpp", ROBOT, control_rate=hz).spectral_radius for hz in (1e3, 1e4, 1e5)]
    assert radii[0] < radii[1] < radii[2] < 1.0


def test_stability_command_json_contract() -> None:
    """What `vpp stability --json` prints: at least spectral_radius and stable (stable keys)."""
    data, text = stability_command("vpp", 1000.0, ROBOT, k=0.8)
    assert set(data) >= {"spectral_radius", "stable", "control_rate", "law", "critical_k", "critical_rate_hz"} and data["stable"] is False
    data, _ = stability_command("impedance", 2000.0, ROBOT)
    assert data["stable"] is True and data["law"] == "impedance"
    data, _ = stability_command("compliant", 1000.0, ROBOT, kd=400.0)
    assert data["spectral_radius"] == zoh_stability("compliant", ROBOT, ImpedanceGains(kp=COMPLIANT.kp, kd=400.0)).spectral_radius
    with pytest.raises(InvalidParameter):
        stability_command("vpp", 1000.0, ROBOT, k=-1.0)


@pytest.mark.slow
def test_cli_stability_subcommand() -> None:
    """`vpp stability --controller NAME --control-rate HZ [gains] --json` prints spectral_radius and stable; bad input exits 2."""
    import json
    import subprocess
    import sys

    def vpp(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run([sys.executable, "-m", "vpp", "stability", *args], capture_output=True, text=True, timeout=120)

    done = vpp("--json")
    assert done.returncode == 0, done.stderr
    data = json.loads(done.stdout)
    assert data["stable"] is True and data["spectral_radius"] == pytest.approx(zoh_stability("vpp", ROBOT).spectral_radius)
    done = vpp("--controller", "impedance", "--control-rate", "1000", "--json")
    assert json.loads(done.stdout)["stable"] is False
    done = vpp("--k", "0.8")
    assert done.returncode == 0 and "UNSTABLE" in done.stdout
    bad = vpp("--controller", "pid")
    assert bad.returncode == 2 and "invalid choice" in bad.stderr
    bad = vpp("--kv", "-3")
    assert bad.returncode == 2 and "error" in bad.stderr


def test_control_rate_and_report_and_bad_input() -> None:
    assert control_rate("vpp", ROBOT) == 1000.0
    assert control_rate("impedance", ROBOT) == 2000.0
    assert control_rate("vpp", ROBOT, VPPGains(k=0.8)) == 2000.0
    data, text = stability_report(zoh_stability("impedance", ROBOT))
    assert data["stable"] is False and zoh_stability("impedance", ROBOT).spectral_radius == data["spectral_radius"] > 1.0  # type: ignore[operator]
    assert "UNSTABLE" in text
    with pytest.raises(InvalidParameter, match="unknown controller"):
        zoh_stability("pid", ROBOT)
    with pytest.raises(InvalidParameter, match="takes VPPGains"):
        zoh_stability("vpp", ROBOT, STIFF)
    with pytest.raises(InvalidParameter, match="takes ImpedanceGains"):
        zoh_stability("impedance", ROBOT, VPPGains())
    with pytest.raises(InvalidParameter):
        zoh_stability("vpp", ROBOT, control_rate=0.0)
    assert zoh_stability("compliant", ROBOT, ImpedanceGains(kp=COMPLIANT.kp, kd=COMPLIANT.kd)).stable


def test_the_closed_form_is_the_jury_boundary_of_the_two_state_loop() -> None:
    """dt (a + b) < 2 iff both eigenvalues of the 2-state VPP loop are inside the unit circle (b = Kv/lambda), on a grid
    of (a, b) and on either side of the boundary; for impedance, dt Kd/lambda < 2 and dt < 2 Kd/Kp."""
    for a in (1.0, 50.0, 990.0, 1800.0):
        for b in (10.0, 150.0, 900.0):
            for product in (0.5, 1.9, 2.0 * (1 - 1e-6), 2.0 * (1 + 1e-6), 2.5):
                h = product / (a + b)  # the period that gives this dt (a + b)
                r = float(mode_radii(np.array([-a * b]), np.array([-(a + b)]), h)[0])
                assert (r < 1.0) == (product < 2.0), (a, b, product, r)
    for kp, kd, lam in ((24500.0, 450.0, 0.2), (400.0, 50.0, 0.2), (1e6, 1.0, 0.2)):
        for hz in np.geomspace(1.0, 1e5, 60):
            r = float(mode_radii(np.array([-kp / lam]), np.array([-kd / lam]), 1.0 / hz)[0])
            assert (r < 1.0) == (hz > impedance_critical_rate_hz(ImpedanceGains(kp=kp, kd=kd), lam)), (kp, kd, hz, r)
    assert vpp_boundary_product(VPPGains(), Performance(), 0.2, 1000.0) == pytest.approx((5.0 + 0.4 * math.pi**2 / 4 / 1e-3 + 150.0) / 1e3)


@pytest.mark.slow
def test_the_bisected_margins_equal_the_closed_form() -> None:
    """zoh_stability's critical k and rate (bisected on the radii, relative tolerance REL_TOL) equal the closed form
    (a + Kv/lambda_min)/2 and (2 rate - Kv/lambda_min - ks) rho_inf / h'(0); with the paper's gains 0.746 m/s and 573 Hz."""
    perf = Performance()
    lam = float(task_lambdas(ROBOT).min())
    for g in (VPPGains(), VPPGains(k=0.2, kv=15.0), VPPGains(k=1.0, ks=10.0, kv=60.0)):
        for hz in (1000.0, 2000.0):
            st = zoh_stability("vpp", ROBOT, g, control_rate=hz)
            assert st.lambda_min == lam
            assert st.critical_rate_hz == pytest.approx(vpp_critical_rate_hz(g, perf, lam), rel=2 * REL_TOL)
            closed_k = vpp_critical_k(g.ks, g.kv, perf, lam, hz)
            assert closed_k is not None and st.critical_k == pytest.approx(closed_k, rel=2 * REL_TOL)
    for name, gains in (("impedance", STIFF), ("compliant", COMPLIANT)):
        st = zoh_stability(name, ROBOT, gains)
        assert st.critical_rate_hz == pytest.approx(impedance_critical_rate_hz(gains, lam), rel=2 * REL_TOL)
    switched = zoh_stability("switched", ROBOT).critical_rate_hz
    assert switched == pytest.approx(max(impedance_critical_rate_hz(g, lam) for g in (STIFF, COMPLIANT)), rel=2 * REL_TOL)
    paper = zoh_stability("vpp", ROBOT)
    assert round(vpp_critical_k(5.0, 30.0, perf, lam, 1000.0) or 0.0, 3) == round(paper.critical_k or 0.0, 3) == 0.746
    assert round(vpp_critical_rate_hz(VPPGains(), perf, lam)) == round(paper.critical_rate_hz or 0.0) == 573


def test_lambda_min_along_the_task() -> None:
    """lambda_min(Mp) at pd(t): 0.219 kg at the start, largest mid-task (0.2655 kg at 1.4-1.5 s), smallest at the end (0.195 kg)."""
    t, lam = lambda_min_along_task(ROBOT)
    assert t[0] == 0.0 and t[-1] == 3.0 and t.size == lam.size == 31
    assert round(float(lam[0]), 3) == 0.219 and round(float(lam[-1]), 3) == 0.195
    assert 1.4 <= float(t[np.argmax(lam)]) <= 1.5 and round(float(lam.max()), 4) == 0.2655  # mid-task
    assert float(lam.min()) == float(lam[-1]) == float(task_lambdas(ROBOT).min())


if __name__ == "__main__":  # the validation table
    for kv, hz, k in GRID:
        r = vpp_row(kv, hz, k)
        gr = f"{r['growth']:.4f}" if r["growth"] is not None else "-"
        print(
            f"Kv={kv:4.0f} {hz:5.0f} Hz k={k:4.2f}: radius {r['radius']:.4f} (final pose {r['radius_final']:.4f}) "
            f"pred {'stable' if r['predicted_stable'] else 'UNSTABLE'}; sim {'stable' if r['simulated_stable'] else 'UNSTABLE'}"
            f" growth/period {gr}, max|x| = {r['max_x']:.3g}{' LEFT' if r['left_funnel'] else ''}"
        )
