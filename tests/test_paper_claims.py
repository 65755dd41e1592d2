"""The paper's Section IV claims, measured on the set-up of docs/model.md §3 (1 kHz ZOH control unless said)."""

from __future__ import annotations

import numpy as np
import pytest

from vpp.controllers import VPPGains
from vpp.experiments import Threshold, pulse_experiment, threshold, wall_experiment
from vpp.reproduce.certificate import certificate
from vpp.robot import load
from vpp.simulation import SimConfig, run
from vpp.theorem2 import force_level_estimate, mp_eigen_range, proven_force_level

ROBOT = load("paper")
PAPER_THRESHOLD_N = 12.0  # "nominal performance is achieved for disturbances up to approximately 12 N"


@pytest.fixture(scope="module")
def pulses():  # type: ignore[no-untyped-def]
    return {a: pulse_experiment(a, robot=ROBOT)[0] for a in (10.0, 40.0)}


def test_fig4_10N_stays_nominal(pulses) -> None:  # type: ignore[no-untyped-def]
    """Fig. 4: FE = 10 N, every |x_i| < 1 for the whole run."""
    m = pulses[10.0]
    assert m.nominal and max(m.max_abs_x) < 1.0 and m.back_to_nominal_s is None


def test_fig5_40N_leaves_and_returns_after_the_pulse(pulses) -> None:  # type: ignore[no-untyped-def]
    """Fig. 5: FE = 40 N drives |x_1| past 1 (contact reaction); back in the funnel after the pulse ends."""
    m = pulses[40.0]
    assert not m.nominal and m.max_abs_x[0] > 1.0
    assert m.back_to_nominal_s is not None and 0.0 < m.back_to_nominal_s < 1.9


def test_fig6_two_stiffness_clusters(pulses) -> None:  # type: ignore[no-untyped-def]
    """Fig. 6: the apparent stiffness differs by more than 10x between the modes."""
    assert pulses[10.0].apparent_stiffness_n_per_m > 10.0 * pulses[40.0].apparent_stiffness_n_per_m


@pytest.fixture(scope="module")
def measured_threshold() -> Threshold:
    return threshold(robot=ROBOT)


@pytest.mark.slow
def test_threshold_near_the_papers_12N(measured_threshold: Threshold) -> None:
    """'approximately 12 N' (the paper's 0.1 s pulse): bisection to 0.05 N; accepted within +-25 % of 12 N (measured: 10.72 N)."""
    th = measured_threshold
    assert th.bracket_n[1] - th.bracket_n[0] <= 0.05
    assert 0.75 * PAPER_THRESHOLD_N <= th.threshold_n <= 1.25 * PAPER_THRESHOLD_N


@pytest.mark.slow
def test_theorem2_proven_level_is_sufficient_and_the_check_agrees_with_the_runs(measured_threshold: Threshold) -> None:
    """Theorem 2's proven level (41) lies below the measured threshold, and a pulse of that size is nominal and
    certified a posteriori (max|s_i| <= pi k / 4); the first pulse above the threshold leaves the funnel and the
    check does not certify it (a sufficient condition must never certify a run that left)."""
    g = VPPGains()
    proven = proven_force_level(g, *mp_eigen_range(ROBOT))
    assert 0.0 < proven <= measured_threshold.threshold_n
    m, res = pulse_experiment(proven, robot=ROBOT)
    assert m.nominal and certificate(res, g).certified
    m, res = pulse_experiment(measured_threshold.bracket_n[1], robot=ROBOT)
    assert not m.nominal and not certificate(res, g).certified


@pytest.mark.slow
def test_the_threshold_depends_on_the_push_duration(measured_threshold: Threshold) -> None:
    """The 0.1 s pulse is helped by its transient (s lags -Fc / Kv): a push held 1 s leaves the funnel lower, at the
    steady-state balance, within 1 % of the estimate Kv pi k / 4; a 0.05 s pulse needs more."""
    held = threshold(robot=ROBOT, lo=8.0, hi=12.0, pulse_duration=1.0)
    short = threshold(robot=ROBOT, lo=10.0, hi=16.0, pulse_duration=0.05)
    estimate = force_level_estimate(VPPGains())
    assert held.threshold_n < measured_threshold.threshold_n < short.threshold_n
    assert abs(held.threshold_n / estimate - 1.0) < 0.01


@pytest.mark.slow
def test_threshold_is_tuned_by_k() -> None:
    """Remark 1 / Section IV: 'this level can be regulated by changing the value of k' (k = 0.6 vs 0.4)."""
    low = threshold(robot=ROBOT, tol=0.2).threshold_n
    high = threshold(robot=ROBOT, gains=VPPGains(k=0.6), tol=0.2).threshold_n
    assert high > 1.3 * low


@pytest.fixture(scope="module")
def walls_10khz():  # type: ignore[no-untyped-def]
    """Fig. 7 at 10 kHz control: the paper's stiff impedance is unstable at 1 kHz ZOH (test below)."""
    cfg = SimConfig(control_dt=1e-4)
    return {
        "vpp": wall_experiment("vpp", robot=ROBOT, config=cfg)[0],
        "stiff": wall_experiment("impedance", robot=ROBOT, config=cfg)[0],
        "switched_0.001": wall_experiment("switched", delay=0.001, robot=ROBOT, config=cfg)[0],
        "switched_0.2": wall_experiment("switched", delay=0.2, robot=ROBOT, config=cfg)[0],
    }


@pytest.mark.slow
def test_fig7_peak_force_order(walls_10khz) -> None:  # type: ignore[no-untyped-def]
    """Fig. 7: VPP has the lowest interaction force; switched (both delays) below the stiff impedance."""
    f = {k: v.peak_force_n for k, v in walls_10khz.items()}
    assert f["vpp"] < f["switched_0.001"] and f["vpp"] < f["switched_0.2"]
    assert max(f["switched_0.001"], f["switched_0.2"]) < f["stiff"]


@pytest.mark.slow  # two runs, 2-6 s
def test_free_motion_vpp_tracks_like_stiff_impedance() -> None:
    """'both the highest stiffness impedance and the proposed controller perfectly track': after the 1 mm initial
    error decays (t > 0.3 s), both errors stay below rho_inf = 1 mm (10 kHz control)."""
    cfg = SimConfig(control_dt=1e-4)
    for name in ("vpp", "impedance"):
        r = run(3.0, ROBOT, name, config=cfg)
        assert np.abs(r.e[r.t > 0.3]).max() < 1e-3


def test_stiff_impedance_unstable_at_1khz_zoh() -> None:
    """Not in the paper: with Kd = 450 and lambda_min(Mp) = 0.22 kg, Kd dt / lambda_min = 2.06 > 2 at 1 kHz,
    so the sampled stiff impedance loop is unstable there (error grows to centimetres), while it tracks at 10 kHz."""
    lam = float(np.linalg.eigvalsh(ROBOT.Mp(ROBOT.ik(ROBOT.spec.start))).min())
    assert 450.0 * 1e-3 / lam > 2.0
    r = run(3.0, ROBOT, "impedance")
    assert np.abs(r.e).max() > 0.01
