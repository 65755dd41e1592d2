"""Theorem 2 on the paper's arm: the eigenvalue range of Mp, the proven force level and the a-posteriori check."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import eigh

from vpp.controllers import VPPGains
from vpp.errors import InvalidParameter
from vpp.experiments import pulse_experiment
from vpp.robot import load
from vpp.theorem2 import (
    a_posteriori,
    contact_stiffness,
    force_level_estimate,
    initial_error,
    initial_s,
    invariance_force_level,
    mp_eigen_range,
    nominal_stiffness,
    proven_force_level,
    sublevel_entry_time,
    theorem1_applies,
    transient_time,
    velocity_disturbance,
)
from vpp.trajectory import paper_trajectory

ROBOT = load("paper")
GAINS = VPPGains()
LAM = mp_eigen_range(ROBOT)


def test_the_eigen_range_bounds_the_kinetic_energy_along_the_task() -> None:
    """p'^T Mp p' = q'^T H q' (the same kinetic energy), so 2T / |p'|^2 must lie in [lam_min, lam_max] along the path.

    H comes from Pinocchio's CRBA and p' = J q' from its Jacobian: a check independent of how Mp is formed.
    """
    lo, hi = LAM
    assert 0.0 < lo < hi
    traj = paper_trajectory(ROBOT)
    rng = np.random.default_rng(0)
    q = ROBOT.ik(ROBOT.spec.start)
    seen, extremes = [], []
    targets = [ROBOT.spec.start] + [traj(float(t))[0] for t in np.linspace(0.0, 3.0, 61)]  # the start pose, then the path
    for target in targets:
        q = ROBOT.ik(target, seeds=[q.tolist()])
        H, J = ROBOT.mass_matrix(q), ROBOT.jacobian(q)
        for _ in range(20):
            qd = rng.normal(size=3)
            pd = J @ qd
            seen.append(float(qd @ H @ qd) / float(pd @ pd))
        # the extremes of that Rayleigh quotient: the generalised eigenvalues of H qd = lam J^T J qd
        extremes.extend(eigh(H, J.T @ J, eigvals_only=True))
    assert lo * (1 - 1e-9) <= min(seen) and max(seen) <= hi * (1 + 1e-9)
    assert min(extremes) == pytest.approx(lo, rel=1e-3) and max(extremes) == pytest.approx(hi, rel=1e-3)


def test_the_three_force_levels_are_ordered_proven_below_estimate() -> None:
    proven = proven_force_level(GAINS, *LAM)
    assert proven == pytest.approx(force_level_estimate(GAINS) / (2.0 * np.sqrt(LAM[1] / LAM[0])))
    assert 1.0 < proven < 1.6 < force_level_estimate(GAINS) == pytest.approx(30.0 * np.pi * 0.4 / 4.0)


def test_a_pulse_at_the_proven_level_stays_nominal_and_passes_the_a_posteriori_check() -> None:
    """Theorem 2 through (41) and Theorem 1: ||Fc|| <= proven level => |s_i| <= pi k / 4 => nominal (measured on a run)."""
    level = proven_force_level(GAINS, *LAM)
    m, res = pulse_experiment(level, robot=ROBOT)
    after = res.t >= 0.5  # the ultimate bound: after the s(0) transient of the funnel's start
    assert m.nominal and theorem1_applies(res.s[after], GAINS, res.x[after])
    # the bound (41) itself, on the measured s: ||s|| <= sqrt(lam_M / lam_m) 2 max||Fc|| / kv
    bound = np.sqrt(LAM[1] / LAM[0]) * 2.0 * level / GAINS.kv
    assert float(np.max(np.linalg.norm(res.s[after], axis=1))) <= bound


@pytest.mark.parametrize(("amplitude", "expected"), [(10.0, True), (40.0, False)])
def test_the_a_posteriori_check_agrees_with_the_runs_mode(amplitude: float, expected: bool) -> None:
    m, res = pulse_experiment(amplitude, robot=ROBOT)
    after = res.t >= 0.5
    assert theorem1_applies(res.s[after], GAINS, res.x[after]) is expected
    assert m.nominal is expected


def test_the_invariance_level_is_twice_the_papers_and_holds_on_a_run() -> None:
    """The sublevel set of L: no factor 2 of the split (38). A pulse at that level: the run keeps ||s|| within
    sqrt(lam_M / lam_m) max||Fc|| / kv <= pi k / 4 after the transient, it stays nominal and passes the full check (with x)."""
    level = invariance_force_level(GAINS, *LAM)
    assert level == pytest.approx(2.0 * proven_force_level(GAINS, *LAM), rel=1e-12)
    m, res = pulse_experiment(level, robot=ROBOT)
    s0 = initial_s(ROBOT, GAINS)
    t_star = sublevel_entry_time(GAINS, *LAM, s0)
    start = int(np.searchsorted(res.t, t_star))
    bound = np.sqrt(LAM[1] / LAM[0]) * level / GAINS.kv
    assert m.nominal and float(np.max(np.linalg.norm(res.s[start:], axis=1))) <= bound <= np.pi * GAINS.k / 4 * (1 + 1e-12)
    assert theorem1_applies(res.s, GAINS, res.x, start)


def test_the_transient_of_40_from_the_tasks_start() -> None:
    """s(0) from rest (computed) equals the run's first s (measured); (40)'s term starts above pi k / 4 and falls below it
    at transient_time; the sublevel set is entered in half that time; the run's ||s|| stays below (40) meanwhile."""
    s0 = initial_s(ROBOT, GAINS)
    _, res = pulse_experiment(0.0, robot=ROBOT)
    assert np.allclose(res.s[0], s0, rtol=1e-9, atol=1e-12)
    ratio = np.sqrt(LAM[1] / LAM[0])
    assert ratio * np.linalg.norm(s0) > np.pi * GAINS.k / 4
    t1, t2 = transient_time(GAINS, *LAM, s0), sublevel_entry_time(GAINS, *LAM, s0)
    assert 0.0 < t2 < t1 < 0.95 and t1 == pytest.approx(2 * t2)
    first = res.t <= t1
    envelope = ratio * np.linalg.norm(s0) * np.exp(-GAINS.kv * res.t[first] / (2 * LAM[1]))
    assert np.all(np.linalg.norm(res.s[first], axis=1) <= envelope * (1 + 1e-9))
    assert transient_time(GAINS, *LAM, np.zeros(3)) == 0.0


def test_the_a_posteriori_check_needs_the_start_in_d0() -> None:
    """H2: the same s, a start outside D0 (|x| above varsigma2) fails; inside passes; varsigma2 = 1/2 at Delta = pi k / 4."""
    lim = np.pi * GAINS.k / 4
    s = np.full((5, 3), 0.5 * lim)
    inside, outside = np.full((5, 3), 0.1), np.full((5, 3), 0.95)
    assert theorem1_applies(s, GAINS) and theorem1_applies(s, GAINS, inside) and not theorem1_applies(s, GAINS, outside)
    ap = a_posteriori(np.full((5, 3), lim), GAINS, inside)
    assert ap.varsigma2 == pytest.approx(0.5) and ap.holds
    late = a_posteriori(np.vstack([np.full((2, 3), 2 * lim), np.full((3, 3), 0.5 * lim)]), GAINS, inside, start=2)
    assert late.holds and late.delta == pytest.approx(0.5 * lim)
    with pytest.raises(InvalidParameter, match="start"):
        a_posteriori(s, GAINS, inside, start=5)
    with pytest.raises(InvalidParameter, match="same length"):
        a_posteriori(s, GAINS, inside[:3])


def test_stiffness_estimates_and_initial_error() -> None:
    assert nominal_stiffness(GAINS, __import__("vpp").Performance()) == pytest.approx(30.0 * (5.0 + 0.4 * np.pi**2 / 4 / 1e-3))
    assert contact_stiffness(GAINS) == 150.0
    assert np.allclose(initial_error(ROBOT), 1e-3)
    assert np.allclose(initial_error(ROBOT, paper_trajectory(ROBOT)), 1e-3)
    assert velocity_disturbance([3.0, -6.0, 0.0], GAINS) == pytest.approx(0.2)


def test_bad_inputs_are_refused() -> None:
    with pytest.raises(InvalidParameter, match="lam_max"):
        proven_force_level(GAINS, 2.0, 1.0)
    with pytest.raises(InvalidParameter, match="fc"):
        velocity_disturbance([float("nan"), 0.0, 0.0], GAINS)
    with pytest.raises(InvalidParameter, match="samples"):
        mp_eigen_range(ROBOT, samples=1)
    with pytest.raises(InvalidParameter, match="finite"):
        theorem1_applies(np.full((2, 3), np.inf), GAINS)
