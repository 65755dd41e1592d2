"""Lesson 7 — Theorem 2: the law (31)-(33), the energy L = s^T Mp s / 2 and its rate (36), the bound on s, three force levels."""

from __future__ import annotations

import functools
import math
import sys
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.figure import Figure

from lessons.exercises import Exercise
from lessons.kit import Claims, Page, lesson_main
from vpp.controllers import VPPGains
from vpp.experiments import DURATIONS_S, Threshold, paper_pulse, pulse_experiment, threshold, threshold_by_duration
from vpp.invariant_set import max_disturbance, max_disturbance_with_ks
from vpp.performance import Performance
from vpp.robot import Robot, load
from vpp.sampling import zoh_stability
from vpp.simulation import RunResult, SimConfig, run
from vpp.theorem2 import (
    EIGEN_SAMPLES,
    a_posteriori,
    force_level_estimate,
    initial_s,
    invariance_force_level,
    mp_eigen_range,
    proven_force_level,
    sublevel_entry_time,
    theorem1_applies,
    transient_time,
)

if TYPE_CHECKING:
    from lessons.shown import Replay

NUMBER = 7
TITLE = "Theorem 2"
MARKDOWN = "07_theorem2.md"


TUBE_GRID = 3
"""Points per axis of the grid over each box of the error tube (3: its corners, edge and face midpoints and centre)."""
EXERCISE_GAINS = VPPGains(k=0.4, kv=50.0)
"""The gains the exercises ask the levels of (Kv = 50 N s/m: not the paper's, whose levels the text quotes)."""


def box_eigenvalues(t: float, q: np.ndarray, grid: int = TUBE_GRID) -> np.ndarray:
    """The eigenvalues of Mp at a grid of grid^3 points of the box |e_i| <= rho(t) around p_d(t) on the paper's arm
    (the inverse kinematics warm-started from ``q``, the pose at p_d(t) on the task's branch)."""
    import itertools

    from vpp.trajectory import paper_trajectory

    robot = load("paper")
    pd = paper_trajectory(robot)(float(t))[0]
    side = np.linspace(-1.0, 1.0, grid) * float(Performance().rho(float(t)))
    return np.concatenate(
        [np.linalg.eigvalsh(robot.Mp(robot.ik(pd + np.array(e), seeds=[q.tolist()]))) for e in itertools.product(side, side, side)]
    )


@functools.cache
def tube_eigen_range(grid: int = TUBE_GRID) -> tuple[float, float]:
    """(lam_min, lam_max) [kg] of Mp over the poses the paper's arm can visit while every x_i is in D (the error tube):
    at each of the task's EIGEN_SAMPLES instants t, the grid of :func:`box_eigenvalues`, and the start pose."""
    from vpp.trajectory import paper_trajectory

    robot = load("paper")
    traj = paper_trajectory(robot)
    q = robot.ik(robot.spec.start)
    every = [np.linalg.eigvalsh(robot.Mp(q))]
    for t in np.linspace(0.0, traj.T, EIGEN_SAMPLES):
        q = robot.ik(traj(float(t))[0], seeds=[q.tolist(), *robot.spec.ik_seeds])
        every.append(box_eigenvalues(float(t), q, grid))
    lams = np.concatenate(every)
    return float(lams.min()), float(lams.max())


def _levels(gains: VPPGains) -> tuple[float, float]:
    """(the paper's proven level (41), the sublevel set's) [N] on the paper's arm over the error tube."""
    lam_min, lam_max = tube_eigen_range()
    return proven_force_level(gains, lam_min, lam_max), invariance_force_level(gains, lam_min, lam_max)


EXERCISES = (
    Exercise(
        "l07_inv",
        "Gains Kv = 50 N s/m and k = 0.4 m/s on the paper's arm, with lam_m, lam_M over the error tube:"
        " the force level in N that the invariance of a sublevel set of L proves, kv pi k / (4 sqrt(lam_M/lam_m)):",
        lambda: _levels(EXERCISE_GAINS)[1],
        tol=0.02,
        unit="N",
        hint="lam_m = 0.192 kg and lam_M = 6.18 kg over the tube; kv is the smallest entry of Kv",
    ),
    Exercise(
        "l07_proven",
        "The same gains (Kv = 50 N s/m, k = 0.4 m/s) and the tube's lam_m, lam_M: the paper's level (41) in N,"
        " kv pi k / (8 sqrt(lam_M/lam_m)):",
        lambda: _levels(EXERCISE_GAINS)[0],
        tol=0.02,
        unit="N",
        hint="half of the sublevel set's",
    ),
)


REFERENCE = SimConfig(control_dt=2.5e-4, substeps=1, integrator="rk4", continuous=True)
"""Continuous control (the law re-evaluated at every RK4 stage) at a 0.25 ms step: the reference for (36)."""
PAGE_CONFIG = SimConfig(control_dt=5e-4, substeps=1, integrator="rk4", continuous=True)
"""The page's runs (and the site's replay of them): 2 kHz control, an RK4 plant step (the energy plots need them)."""


def energy(robot: Robot, res: RunResult, kv: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(L, dL/dt by central differences of the measured L, -s^T Kv s - s^T Fc) along a run."""
    Mp = np.array([robot.Mp(q) for q in res.q])
    s = res.s
    L = 0.5 * np.einsum("ni,nij,nj->n", s, Mp, s)
    rate = -kv * np.einsum("ni,ni->n", s, s) - np.einsum("ni,ni->n", s, res.fc)
    return L, np.gradient(L, res.t), rate


def away_from_switches(res: RunResult, margin: int = 3) -> np.ndarray:
    """Mask of samples at least ``margin`` steps from a mode change (|x_i| crossing 1) and from the ends."""
    keep = np.ones(res.t.size, dtype=bool)
    keep[:margin] = keep[-margin:] = False
    for j in np.flatnonzero(np.any(res.mode[1:] != res.mode[:-1], axis=1)):
        keep[max(0, j - margin + 1) : j + margin + 1] = False
    return keep


def linear_s(robot: Robot, res: RunResult, kv: float) -> np.ndarray:
    """|s(t)| of the linear part of (33), Mp s' + Kv s = -Fc (Cp dropped), along the run's poses, from its s(0) (implicit Euler)."""
    s = res.s[0].copy()
    out = [float(np.linalg.norm(s))]
    for i in range(res.t.size - 1):
        dt = float(res.t[i + 1] - res.t[i])
        M = robot.Mp(res.q[i])
        s = np.linalg.solve(M + dt * kv * np.eye(3), M @ s - dt * res.fc[i + 1])
        out.append(float(np.linalg.norm(s)))
    return np.array(out)


CHECK_DURATIONS = (0.05, 0.2, 1.0, 2.0)
"""Push durations [s] the check bisects (with the paper's 0.1 s, bisected anyway); the page and the figure use DURATIONS_S."""


def a_posteriori_limit(robot: Robot, gains: VPPGains, tol: float = 0.05, lo: float = 0.0, hi: float = 30.0) -> float:
    """Largest pulse FE [N] whose run passes the a-posteriori check (|s_i| <= pi k / 4 and x(0) in D0; bisection)."""
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        _, res = pulse_experiment(mid, robot=robot, gains=gains)
        if theorem1_applies(res.s, gains, res.x):
            lo = mid
        else:
            hi = mid
    return lo


THRESHOLD_TOL = 0.005
"""The bisection of every measured threshold stops when its bracket is this narrow [N]."""


@functools.cache
def threshold_at(duration: float) -> Threshold:
    """The measured threshold of the paper's push held ``duration`` s (bisection to THRESHOLD_TOL in [8, 16] N), made once
    per process: the check and the figure ask for the same durations."""
    return threshold_by_duration((duration,), robot=load("paper"), gains=VPPGains(), tol=THRESHOLD_TOL, lo=8.0, hi=16.0)[0][1]


def middle(th: Threshold) -> float:
    """The middle of a threshold's bracket [N]: the threshold to within half the bracket."""
    return 0.5 * (th.bracket_n[0] + th.bracket_n[1])


def check() -> list[str]:
    c = Claims("lesson 7")
    robot = load("paper")
    g = VPPGains()
    kv = g.kv
    # (36) along a nominal run (10 N pulse) with continuous control
    r10 = run(1.6, robot, "vpp", disturbances=[paper_pulse(10.0)], config=REFERENCE)
    L10, dL, rate = energy(robot, r10, kv)
    inner = slice(1, -1)
    dev10 = float(np.max(np.abs(dL - rate)[inner]) / np.max(np.abs(rate)))
    c.claim(dev10 < 1e-3, f"(36) measured dL/dt = -s^T Kv s - s^T Fc along the 10 N run, continuous control (deviation {dev10:.1e})")
    free = (np.linalg.norm(r10.fc, axis=1) == 0.0) & (r10.t > r10.t[1]) & (r10.t < r10.t[-2])
    c.claim(
        bool(np.all(dL[free] <= 1e-9 * float(np.max(np.abs(dL))))),
        f"measured: L only decreases where Fc = 0 (max dL/dt there {float(np.max(dL[free])):.1e} W; {int(free.sum())} samples)",
    )
    # in contact reaction: (36) still holds, except where h' jumps (|x_i| crossing 1) inside one integration step
    r40 = run(1.6, robot, "vpp", disturbances=[paper_pulse(40.0)], config=REFERENCE)
    _, dL40, rate40 = energy(robot, r40, kv)
    keep = away_from_switches(r40)
    dev40 = float(np.max(np.abs(dL40 - rate40)[keep]) / np.max(np.abs(rate40)))
    dev_sw = float(np.max(np.abs(dL40 - rate40)[~keep][1:-1]) / np.max(np.abs(rate40))) if (~keep).sum() > 2 else 0.0
    c.claim(dev40 < 1e-3, f"(36) along the 40 N run, away from the instants where |x_i| crosses 1 (deviation {dev40:.1e})")
    c.note(f"at a crossing the fixed-step integrator smears the jump of h' (deviation {dev_sw:.2f})")
    zoh = run(1.6, robot, "vpp", disturbances=[paper_pulse(10.0)])
    _, dLz, ratez = energy(robot, zoh, kv)
    dev_zoh = float(np.max(np.abs(dLz - ratez)[inner]) / np.max(np.abs(ratez)))
    c.claim(dev_zoh > 10 * dev10, f"with 1 kHz zero-order hold (36) is off by {dev_zoh:.1e}: the sampled loop is not the continuous one")
    c.value("dev_zoh_pct", 100 * dev_zoh, "{:.0f}")
    # the bound on s: proven (41), the linear prediction, the steady-state reading
    lam_min, lam_max = mp_eigen_range(robot)
    c.value("lam_min", lam_min, "{:.3f}")
    c.value("lam_max", lam_max, "{:.2f}")
    ratio = math.sqrt(lam_max / lam_min)
    c.value("sqrt_ratio", ratio, "{:.2f}")
    c.value("eigen_poses", EIGEN_SAMPLES, "{:d}")
    for fe, r in ((10.0, r10), (40.0, r40)):
        tag = f"{fe:.0f}"
        s_norm = np.linalg.norm(r.s, axis=1)
        f_max = float(np.max(np.linalg.norm(r.fc, axis=1)))
        bound41 = ratio * 2.0 * f_max / kv
        lin = float(np.max(linear_s(robot, r, kv)))
        meas = float(s_norm.max())
        c.claim(
            meas <= bound41 and meas <= f_max / kv and abs(meas / lin - 1.0) < 0.05,
            f"{tag} N: max|s| = {meas:.3f} m/s; linear (33) without Cp predicts {lin:.3f} (within 5 %);"
            f" below F/Kv = {f_max / kv:.3f} and below the proven bound (41) {bound41:.2f} m/s",
        )
        c.value(f"s_meas_{tag}", meas, "{:.3f}")
        c.value(f"s_lin_{tag}", lin, "{:.3f}")
        c.value(f"s_bound_{tag}", bound41, "{:.2f}")
    s_end = float(np.linalg.norm(r40.s[-1]))
    c.claim(s_end < 1e-3 * float(np.max(np.linalg.norm(r40.s, axis=1))), f"s -> 0 once the force is gone: |s(1.6 s)| = {s_end:.1e} m/s")
    # the hypotheses of both proven levels: the transient of (40) from the task's start, and x_i in D0 when the bound holds
    s0 = initial_s(robot, g)
    c.claim(
        bool(np.allclose(r10.s[0], s0, rtol=1e-9, atol=1e-12)),
        f"s(0) from rest = (alpha(0) + ks) e(0) + k h(x(0)) = {s0[0]:.4f} m/s per axis (computed) = the run's first s (measured)",
    )
    start40 = ratio * float(np.linalg.norm(s0))
    t_star = transient_time(g, lam_min, lam_max, s0)
    t_omega = sublevel_entry_time(g, lam_min, lam_max, s0)
    # the eigenvalues over the error tube (the poses the arm can visit while x is in D), not only along the path
    tube_min, tube_max = tube_eigen_range()
    q0 = robot.ik(np.asarray(r10.pd[0]), seeds=[robot.ik(robot.spec.start).tolist()])
    fine = box_eigenvalues(0.0, q0, grid=5)
    c.claim(
        tube_min <= lam_min and tube_max > lam_max and abs(float(fine.max()) - tube_max) < 1e-9 * tube_max,
        f"over the error tube |e_i| <= rho(t) around the task: lam_m = {tube_min:.4f} kg, lam_M = {tube_max:.3f} kg (along the path"
        f" {lam_min:.4f}, {lam_max:.3f}); the largest at the t = 0 box, where a 5-point grid per axis finds {float(fine.max()):.3f} kg too",
    )
    tube_ratio = math.sqrt(tube_max / tube_min)
    c.value("tube_lam_min", tube_min, "{:.3f}")
    c.value("tube_lam_max", tube_max, "{:.2f}")
    c.value("tube_sqrt_ratio", tube_ratio, "{:.2f}")
    tube_proven, tube_inv = proven_force_level(g, tube_min, tube_max), invariance_force_level(g, tube_min, tube_max)
    c.value("tube_proven", tube_proven, "{:.2f}")
    c.value("tube_inv", tube_inv, "{:.2f}")
    c.value("tube_factor", proven_force_level(g, lam_min, lam_max) / tube_proven, "{:.2f}")
    tube_t_star = transient_time(g, tube_min, tube_max, s0)
    tube_t_omega = sublevel_entry_time(g, tube_min, tube_max, s0)
    c.value("tube_t_star_ms", 1e3 * tube_t_star, "{:.0f}")
    c.value("tube_t_omega_ms", 1e3 * tube_t_omega, "{:.0f}")
    c.value("tube_start40", tube_ratio * float(np.linalg.norm(s0)), "{:.2f}")
    x_at = {}
    for key, when in (("t_star", t_star), ("t_omega", t_omega), ("tube_t_star", tube_t_star), ("tube_t_omega", tube_t_omega)):
        x_at[key] = float(np.max(np.abs(r10.x[int(np.searchsorted(r10.t, when))])))
    c.claim(
        max(x_at.values()) <= 0.5 and max(tube_t_star, tube_t_omega) < paper_pulse(1.0).start,
        "H2 at every instant a bound starts to hold: max|x_i| = "
        + ", ".join(f"{v:.3f} at {k}" for k, v in x_at.items())
        + f" <= 1/2 = varsigma2 at Delta = pi k/4 (measured); the tube's t* = {1e3 * tube_t_star:.0f} ms is over before the push",
    )
    c.value("x_omega", x_at["t_omega"], "{:.3f}")
    c.value("x_tube_star", x_at["tube_t_star"], "{:.3f}")
    c.value("x_tube_omega", x_at["tube_t_omega"], "{:.3f}")
    c.value("s0", float(s0[0]), "{:.3f}")
    c.value("s0_norm", float(np.linalg.norm(s0)), "{:.3f}")
    c.value("start40", start40, "{:.2f}")
    c.value("t_star_ms", 1e3 * t_star, "{:.0f}")
    c.value("t_omega_ms", 1e3 * t_omega, "{:.0f}")
    # both transient bounds hold on the run (measured) and are over long before the push at 0.95 s
    first = r10.t <= t_star
    env = start40 * np.exp(-kv * r10.t[first] / (2.0 * lam_max))
    i_star = int(np.searchsorted(r10.t, t_star))
    x_star = float(np.max(np.abs(r10.x[i_star])))
    c.claim(
        start40 > max_disturbance(g.k)
        and bool(np.all(np.linalg.norm(r10.s[first], axis=1) <= env * (1 + 1e-9)))
        and t_star < paper_pulse(1.0).start
        and x_star <= 0.5,
        f"(40)'s term starts at {start40:.3f} m/s > pi k/4 = {max_disturbance(g.k):.3f}: the bound holds only after t* ="
        f" {1e3 * t_star:.0f} ms (paper's argument; {1e3 * t_omega:.0f} ms for the sublevel set); the run's ||s|| stays under (40)"
        f" meanwhile, and |x_i(t*)| = {x_star:.3f} <= 1/2 = varsigma2 at Delta = pi k/4 (measured): H2 holds",
    )
    c.value("x_star", x_star, "{:.3f}")
    # the two proven levels, each against a run at that level
    proven = proven_force_level(g, lam_min, lam_max)
    inv = invariance_force_level(g, lam_min, lam_max)
    estimate = force_level_estimate(g)
    for tag, level, factor in (("proven", proven, 2.0), ("inv", inv, 1.0)):
        _, rl = pulse_experiment(level, robot=robot, gains=g)
        after = rl.t >= t_star
        s_max = float(np.max(np.linalg.norm(rl.s[after], axis=1)))
        bound = ratio * factor * level / kv
        ap = a_posteriori(rl.s[after], g, rl.x[after])
        c.claim(
            s_max <= bound <= max_disturbance(g.k) * (1 + 1e-12) and ap.holds and not bool(rl.mode.any()),
            f"{tag}: a pulse of {level:.2f} N: max||s|| after t* = {s_max:.3f} m/s <= the bound {bound:.3f} <= pi k/4 (measured);"
            f" a-posteriori check with x passes; the run is nominal",
        )
        c.value(f"s_max_{tag}", s_max, "{:.3f}")
    c.value("proven", proven, "{:.2f}")
    c.value("inv", inv, "{:.2f}")
    c.value("estimate", estimate, "{:.2f}")
    c.value("pi_k_4", max_disturbance(g.k), "{:.3f}")
    post = a_posteriori_limit(robot, g, lo=8.0, hi=12.0)
    th = middle(threshold_at(0.1))
    _, at_post = pulse_experiment(post, robot=robot, gains=g)
    c.claim(
        inv <= post <= th and not bool(at_post.mode.any()),
        f"proven {proven:.2f} N <= {inv:.2f} N (invariance) <= a-posteriori {post:.2f} N (the run passes the check, nominal)"
        f" <= measured threshold {th:.2f} N (the paper's 0.1 s pulse)",
    )
    c.value("post", post, "{:.1f}")
    c.value("threshold", th, "{:.2f}")
    # the threshold against the push's duration: a held push meets the steady-state balance, near Kv pi k / 4
    brackets = {d: threshold_at(d).bracket_n for d in (0.05, 0.1, *CHECK_DURATIONS[1:])}
    th_d = {d: middle(threshold_at(d)) for d in brackets}
    c.claim(
        all(hi - lo <= THRESHOLD_TOL for lo, hi in brackets.values()),
        "every threshold bisected to a bracket of at most 0.005 N: "
        + ", ".join(f"{d:g} s: [{lo:.4f}, {hi:.4f}] N" for d, (lo, hi) in sorted(brackets.items())),
    )
    for d, key in ((0.05, "005"), (0.1, "01"), (0.2, "02"), (1.0, "1"), (2.0, "2")):
        c.value(f"br_{key}_lo", brackets[d][0], "{:.3f}")
        c.value(f"br_{key}_hi", brackets[d][1], "{:.3f}")
    c.note("measured thresholds: " + ", ".join(f"{d:g} s: {th_d[d]:.2f} N" for d in sorted(th_d)))
    c.claim(
        brackets[0.05][0] > brackets[0.1][1]
        and brackets[0.1][0] > brackets[0.2][1]
        and brackets[0.2][0] > brackets[1.0][1]
        and abs(th_d[1.0] - th_d[2.0]) <= 0.01
        and abs(th_d[1.0] / estimate - 1.0) < 0.01,
        f"the threshold falls with the push's duration: {th_d[0.05]:.2f} N (0.05 s) > {th:.2f} (0.1 s) > {th_d[0.2]:.2f} (0.2 s);"
        f" held 1 s: {th_d[1.0]:.2f} N, 2 s: {th_d[2.0]:.2f} N, within 1 % of Kv pi k/4 = {estimate:.2f} N",
    )
    for d, key in ((0.05, "th_005"), (0.2, "th_02"), (1.0, "th_1"), (2.0, "th_2")):
        c.value(key, th_d[d], "{:.2f}")
    star = g.kv * max_disturbance_with_ks(g.k, g.ks, Performance().rho_inf)
    c.claim(
        estimate < brackets[1.0][0] and brackets[1.0][1] <= star and estimate < brackets[2.0][0] and brackets[2.0][1] <= star,
        f"held 1 s and 2 s the threshold ({th_d[1.0]:.3f}, {th_d[2.0]:.3f} N, bisected to 0.005 N) lies between"
        f" Kv pi k/4 = {estimate:.2f} N"
        f" and Kv Delta* = {star:.2f} N (Delta*: lesson 4's limit with ks)",
    )
    c.value("kv_dstar", star, "{:.2f}")
    c.value("th_1_pct", 100.0 * (th_d[1.0] / estimate - 1.0), "{:.1f}")
    _, r105 = pulse_experiment(10.5, robot=robot, gains=g)
    c.claim(
        not bool(r105.mode.any()) and not theorem1_applies(r105.s, g, r105.x),
        f"10.5 N: nominal, yet max|s_i| = {np.max(np.abs(r105.s)):.3f} > pi k/4: the a-posteriori check is sufficient, not necessary",
    )
    c.value("ratio41", float(c.values["s_bound_10"]) / float(c.values["s_meas_10"]), "{:.0f}")
    # (41) needs sup ||Fc||: right after the pulse Fc = 0 while s is not
    after_pulse = (r10.t > paper_pulse(10.0).start) & (np.linalg.norm(r10.fc, axis=1) == 0.0)
    s_free = float(np.max(np.linalg.norm(r10.s[after_pulse], axis=1)))
    c.claim(
        s_free > 1e-3,
        f"10 N run: where Fc = 0 after the pulse began, ||s|| still reaches {s_free:.3f} m/s:"
        " a bound with the instantaneous ||Fc|| (= 0 there)"
        " would be false; (41) holds with sup ||Fc||",
    )
    c.value("s_free_after", s_free, "{:.3f}")
    _, r_half = pulse_experiment(5.0, robot=robot, gains=g)
    ap5 = a_posteriori(r_half.s, g, r_half.x)
    c.claim(ap5.holds, f"5 N: max|s_i| = {ap5.delta:.3f} m/s, varsigma2 = {ap5.varsigma2:.3f} >= |x(0)| = {ap5.x_start:.3f}: check passes")
    c.value("s5", ap5.delta, "{:.3f}")
    c.value("s2_5", ap5.varsigma2, "{:.2f}")
    # sampling: why the k slider stops at 0.6 (the margins are lesson 9's, checked there against runs)
    st = zoh_stability("vpp", robot, g, control_rate=1000.0)
    c.value("crit_k", st.critical_k or math.nan, "{:.3f}")
    c.value("crit_rate", st.critical_rate_hz or math.nan, "{:.0f}")
    for ex in EXERCISES:  # the exercises' answers, which the text's answers quote
        c.value(ex.key, ex.value, "{:.4g}")
    return c.done()


def figures() -> dict[str, Figure]:
    """l07_levels.png: the measured threshold against the push's duration (each bracket <= THRESHOLD_TOL), the estimate
    and the two proven levels with lambda over the error tube."""
    g = VPPGains()
    lam_min, lam_max = tube_eigen_range()
    rows = [(d, threshold_at(d)) for d in DURATIONS_S]
    fig = Figure(figsize=(6.4, 3.2), layout="constrained")
    ax = fig.subplots()
    ax.semilogx([d for d, _ in rows], [t.threshold_n for _, t in rows], "o-", label="measured threshold (tanh push of that duration)")
    levels = (
        (force_level_estimate(g), "C1", "estimated Kv pi k/4 (steady-state balance)"),
        (invariance_force_level(g, lam_min, lam_max), "C2", "proven (lambda over the error tube), invariance of a sublevel set of L"),
        (proven_force_level(g, lam_min, lam_max), "C3", "proven (lambda over the error tube), the paper's (41)"),
    )
    for v, col, name in levels:
        ax.axhline(v, color=col, ls="--", lw=1.0, label=f"{name}: {v:.2f} N")
    ax.axvline(0.1, color="0.6", ls=":", lw=0.8)
    ax.text(0.105, 12.5, "the paper's pulse", fontsize=7, color="0.4")
    ax.set_ylim(0.0, 15.0)
    ax.set_xlabel("push duration [s]")
    ax.set_ylabel("force [N]")
    ax.set_title("where nominal mode ends: a short pulse is helped by its transient", fontsize=9)
    ax.legend(fontsize=6.5, loc="lower left")
    return {"l07_levels.png": fig}


def build(page: Page) -> None:
    gui = page.gui
    robot = load("paper")
    lam_min, lam_max = mp_eigen_range(robot)
    with page.folder("Gains and the pulse"):
        kv_s = gui.add_slider("Kv [N s/m]", min=5.0, max=100.0, step=1.0, initial_value=30.0)
        k_s = gui.add_slider("k [m/s]", min=0.05, max=0.6, step=0.01, initial_value=0.4)
        fe = gui.add_slider("FE [N]", min=0.0, max=60.0, step=0.5, initial_value=10.0)
        dur = gui.add_slider("push duration [s] (0.1: the paper's pulse)", min=0.05, max=2.0, step=0.05, initial_value=0.1)
        readout = page.readout()
    p_e = page.plot("energy rate: dL/dt and -s^T Kv s - s^T Fc (36)", ["dL/dt", "-s'Kv s - s'Fc"])
    p_s = page.plot("max_i |s_i| [m/s] against pi k / 4 (the a-posteriori check)", ["max|s_i|", "pi k/4"])
    arm = page.arm(robot)
    arm.show(robot.ik(robot.spec.start))
    config = PAGE_CONFIG

    def update() -> None:
        g = VPPGains(k=float(k_s.value), kv=float(kv_s.value))
        pulse = paper_pulse(float(fe.value), "x", float(dur.value))
        res = run(max(3.0, pulse.off + 0.5), robot, "vpp", gains=g, disturbances=[pulse], config=config)
        _, dL, rate = energy(robot, res, g.kv)
        p_e.update(res.t[1:-1], dL[1:-1], rate[1:-1])
        limit = max_disturbance(g.k)
        p_s.update(res.t, np.max(np.abs(res.s), axis=1), np.full(res.t.size, limit))
        nominal = not bool(res.mode.any())
        ap = a_posteriori(res.s, g, res.x)
        st = zoh_stability("vpp", robot, g, control_rate=1000.0)
        readout.content = (
            f"proven **{proven_force_level(g, lam_min, lam_max):.2f} N** (41) and **{invariance_force_level(g, lam_min, lam_max):.2f} N**"
            f" (sublevel set of L), after the transient; estimated Kv pi k/4 = **{force_level_estimate(g):.2f} N**. "
            f"FE = {fe.value:.1f} N held {dur.value:.2f} s (measured): max|s_i| = {ap.delta:.3f} m/s "
            + ("<=" if ap.delta <= limit else ">")
            + f" pi k/4 = {limit:.3f} m/s"
            + (
                f", |x(0)| = {ap.x_start:.3f} <= varsigma2 = {ap.varsigma2:.3f} (Theorem 1 applies to (43): nominal is guaranteed). "
                if ap.holds
                else " (the check is silent). "
            )
            + ("**nominal** throughout." if nominal else f"**contact reaction** (max|x| = {np.max(np.abs(res.x)):.1f}).")
            + " 1 kHz sampled loop (estimated): "
            + ("stable" if st.stable else "**unstable**")
            + (f", critical k = {st.critical_k:.3f} m/s (lesson 9)." if st.critical_k is not None else ".")
        )
        arm.play(res.t, res.q)

    page.recompute(update, [kv_s, k_s, fe, dur])

    with page.folder("Where does nominal mode end?"):
        button = gui.add_button("measure the threshold for this push duration (bisection)")
        sweep = gui.add_button("threshold against push duration, 0.05-2 s (6 bisections)")
        th_readout = page.readout("(press a button: a few seconds to half a minute of computation)")

    def find() -> None:
        g = VPPGains(k=float(k_s.value), kv=float(kv_s.value))
        th_readout.content = "bisecting..."
        th = threshold(gains=g, robot=robot, tol=0.1, pulse_duration=float(dur.value))
        th_readout.content = (
            f"measured, push held {dur.value:.2f} s: nominal up to **{th.threshold_n:.2f} N** ({th.runs} runs); estimated Kv pi k/4 ="
            f" {force_level_estimate(g):.2f} N, proven {proven_force_level(g, lam_min, lam_max):.2f} /"
            f" {invariance_force_level(g, lam_min, lam_max):.2f} N."
        )

    def by_duration() -> None:
        g = VPPGains(k=float(k_s.value), kv=float(kv_s.value))
        th_readout.content = "bisecting for 6 durations..."
        rows = threshold_by_duration(DURATIONS_S, robot=robot, gains=g, tol=0.1)
        th_readout.content = (
            "measured threshold against push duration: "
            + ", ".join(f"{d:g} s: **{t.threshold_n:.2f} N**" for d, t in rows)
            + f". Estimated Kv pi k/4 = {force_level_estimate(g):.2f} N: a held push meets it, a short pulse is helped by its transient."
        )

    worker = page.recompute(find, run_now=False)
    button.on_click(worker.request)
    worker2 = page.recompute(by_duration, run_now=False)
    sweep.on_click(worker2.request)


def replays() -> tuple[Replay, ...]:
    """What the static site replays beside this text: the page's run at its defaults (the 10 N pulse, PAGE_CONFIG),
    with max|s_i| against Theorem 1's bound pi k/4."""
    from lessons.shown import Replay, Shown, SitePlot, paper_robot, single, thin, x_plot

    def make() -> Shown:
        g = VPPGains()
        res = run(3.0, paper_robot(), "vpp", gains=g, disturbances=[paper_pulse(10.0)], config=PAGE_CONFIG)
        limit = max_disturbance(g.k)

        def s_plot(ax: Any) -> None:
            sl = thin(res.t.size)
            ax.plot(res.t[sl], np.max(np.abs(res.s[sl]), axis=1), lw=1.3, label="max_i |s_i| (measured)")
            ax.axhline(limit, color="r", ls="--", lw=1.0, label=f"πk/4 = {limit:.3f} m/s")
            ax.set_xlabel("t [s]")
            ax.set_ylabel("[m/s]")

        caption = "The sliding variable: max_i |s_i(t)| against πk/4, Theorem 1's bound on the disturbance of (43)."
        plots = (x_plot("l07-x.svg", [("", res)]), SitePlot("l07-s.svg", caption, s_plot))
        return Shown(single(res, "vpp replay: the 10 N pulse, lesson 7"), plots)

    caption = "Lesson 7's page at its defaults: the 10 N pulse, 2 kHz control with an RK4 plant step (its energy plots need them)."
    return (Replay("l07", "A 10 N pulse, 2 kHz RK4", caption, make),)


def main(argv: Sequence[str] | None = None) -> int:
    return lesson_main(sys.modules[__name__], argv)


if __name__ == "__main__":
    raise SystemExit(main())
