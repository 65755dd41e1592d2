"""Lesson 7 — Theorem 2: the law (31)-(33), the energy L = s^T Mp s / 2 and its rate (36), the bound on s, three force levels."""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence

import numpy as np

from lessons._page import Claims, Page, lesson_main
from vpp.controllers import VPPGains
from vpp.experiments import paper_pulse, pulse_experiment, threshold
from vpp.invariant_set import max_disturbance
from vpp.robot import Robot, load
from vpp.sampling import zoh_stability
from vpp.simulation import RunResult, SimConfig, run
from vpp.theorem2 import force_level_estimate, mp_eigen_range, proven_force_level, theorem1_applies

NUMBER = 7
TITLE = "Theorem 2"
MARKDOWN = "07_theorem2.md"

REFERENCE = SimConfig(control_dt=2.5e-4, substeps=1, integrator="rk4", continuous=True)
"""Continuous control (the law re-evaluated at every RK4 stage) at a 0.25 ms step: the reference for (36)."""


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


def a_posteriori_limit(robot: Robot, gains: VPPGains, tol: float = 0.02, hi: float = 30.0) -> float:
    """Largest pulse FE [N] whose run keeps max|s_i| <= pi k / 4 (bisection; the check of Theorem 1 on (43))."""
    lo = 0.0
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        _, res = pulse_experiment(mid, robot=robot, gains=gains)
        if theorem1_applies(res.s, gains):
            lo = mid
        else:
            hi = mid
    return lo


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
    c.value("dev_identity", max(dev10, dev40), "{:.0e}")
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
    # three force levels and the a-posteriori check
    proven = proven_force_level(g, lam_min, lam_max)
    estimate = force_level_estimate(g)
    post = a_posteriori_limit(robot, g)
    th = threshold(robot=robot, gains=g, tol=0.02).threshold_n
    _, at_post = pulse_experiment(post, robot=robot, gains=g)
    c.claim(
        proven <= post <= th and not bool(at_post.mode.any()),
        f"proven {proven:.2f} N <= a-posteriori {post:.2f} N (max|s_i| <= pi k/4 along the run, and the run is nominal)"
        f" <= measured threshold {th:.2f} N; the estimate Kv pi k/4 = {estimate:.2f} N is none of these",
    )
    c.value("proven", proven, "{:.2f}")
    c.value("estimate", estimate, "{:.2f}")
    c.value("post", post, "{:.1f}")
    c.value("threshold", th, "{:.2f}")
    c.value("pi_k_4", max_disturbance(g.k), "{:.3f}")
    _, r105 = pulse_experiment(10.5, robot=robot, gains=g)
    c.claim(
        not bool(r105.mode.any()) and not theorem1_applies(r105.s, g),
        f"10.5 N: nominal, yet max|s_i| = {np.max(np.abs(r105.s)):.3f} > pi k/4: the a-posteriori check is sufficient, not necessary",
    )
    c.value("ratio41", float(c.values["s_bound_10"]) / float(c.values["s_meas_10"]), "{:.0f}")
    _, r_half = pulse_experiment(5.0, robot=robot, gains=g)
    c.value("s5", float(np.max(np.abs(r_half.s))), "{:.3f}")
    # the same order for other Kv (every run checked a posteriori; the estimate is reported, not asserted as a bound)
    rows = []
    for kv_i in (15.0, 60.0):
        gi = VPPGains(kv=kv_i)
        pi_ = proven_force_level(gi, lam_min, lam_max)
        po = a_posteriori_limit(robot, gi, tol=0.05, hi=60.0)
        ti = threshold(robot=robot, gains=gi, tol=0.05).threshold_n
        rows.append((kv_i, pi_, po, ti, force_level_estimate(gi)))
        c.value(f"post_kv{kv_i:.0f}", po, "{:.1f}")
        c.value(f"th_kv{kv_i:.0f}", ti, "{:.1f}")
        c.value(f"est_kv{kv_i:.0f}", force_level_estimate(gi), "{:.2f}")
    c.claim(
        all(p <= po <= t for _, p, po, t, _ in rows),
        "proven <= a-posteriori <= measured for Kv = 15, 60: "
        + "; ".join(f"Kv = {k:.0f}: {p:.2f} <= {po:.2f} <= {t:.2f} N (estimate {e:.2f})" for k, p, po, t, e in rows),
    )
    # sampling: why the k slider stops at 0.6
    st7, st8 = (zoh_stability("vpp", robot, VPPGains(k=k), control_rate=1000.0) for k in (0.7, 0.8))
    r8 = run(3.0, robot, "vpp", gains=VPPGains(k=0.8))
    x8 = float(np.max(np.abs(r8.x[r8.t >= 0.5])))
    c.claim(
        st7.stable and not st8.stable and x8 >= 1.0,
        f"1 kHz zero-order hold: k = 0.7 radius {st7.spectral_radius:.3f} (stable), k = 0.8 radius {st8.spectral_radius:.3f}:"
        f" with no push the arm leaves the funnel, max|x| = {x8:.0f}",
    )
    c.value("rad7", st7.spectral_radius, "{:.3f}")
    c.value("rad8", st8.spectral_radius, "{:.3f}")
    c.value("x8", x8, "{:.0f}")
    return c.done()


def build(page: Page) -> None:
    gui = page.gui
    robot = load("paper")
    lam_min, lam_max = mp_eigen_range(robot)
    with page.folder("Gains and the pulse"):
        kv_s = gui.add_slider("Kv [N s/m]", min=5.0, max=100.0, step=1.0, initial_value=30.0)
        k_s = gui.add_slider("k [m/s]", min=0.05, max=0.6, step=0.01, initial_value=0.4)
        fe = gui.add_slider("FE [N]", min=0.0, max=60.0, step=0.5, initial_value=10.0)
        readout = page.readout()
    p_e = page.plot("energy rate: dL/dt and -s^T Kv s - s^T Fc (36)", ["dL/dt", "-s'Kv s - s'Fc"])
    p_s = page.plot("max_i |s_i| [m/s] against pi k / 4 (the a-posteriori check)", ["max|s_i|", "pi k/4"])
    arm = page.arm(robot)
    arm.show(robot.ik(robot.spec.start))
    config = SimConfig(control_dt=5e-4, substeps=1, integrator="rk4", continuous=True)

    def update() -> None:
        g = VPPGains(k=float(k_s.value), kv=float(kv_s.value))
        res = run(3.0, robot, "vpp", gains=g, disturbances=[paper_pulse(float(fe.value))], config=config)
        _, dL, rate = energy(robot, res, g.kv)
        p_e.update(res.t[1:-1], dL[1:-1], rate[1:-1])
        limit = max_disturbance(g.k)
        p_s.update(res.t, np.max(np.abs(res.s), axis=1), np.full(res.t.size, limit))
        nominal = not bool(res.mode.any())
        ok = theorem1_applies(res.s, g)
        st = zoh_stability("vpp", robot, g, control_rate=1000.0)
        readout.content = (
            f"proven **{proven_force_level(g, lam_min, lam_max):.2f} N** (41); estimated Kv pi k/4 = **{force_level_estimate(g):.2f} N**. "
            f"FE = {fe.value:.1f} N: max|s_i| = {np.max(np.abs(res.s)):.3f} m/s "
            + ("<=" if ok else ">")
            + f" pi k/4 = {limit:.3f} m/s"
            + (" (Theorem 1 applies to (43): nominal is guaranteed). " if ok else " (the check is silent). ")
            + ("**nominal** throughout." if nominal else f"**contact reaction** (max|x| = {np.max(np.abs(res.x)):.1f}).")
            + f" 1 kHz sampled loop: spectral radius {st.spectral_radius:.3f} ("
            + ("stable" if st.stable else "**unstable**")
            + ")."
        )
        arm.play(res.t, res.q)

    page.recompute(update, [kv_s, k_s, fe])

    with page.folder("Where does nominal mode end?"):
        button = gui.add_button("measure the threshold (bisection, ~12 runs)")
        th_readout = page.readout("(press the button: about 1-2 s of computation)")

    def find() -> None:
        g = VPPGains(k=float(k_s.value), kv=float(kv_s.value))
        th_readout.content = "bisecting..."
        th = threshold(gains=g, robot=robot, tol=0.1)
        m, _ = pulse_experiment(th.bracket_n[1], robot=robot, gains=g)
        th_readout.content = (
            f"measured: nominal up to **{th.threshold_n:.2f} N** ({th.runs} runs); estimated Kv pi k/4 = {force_level_estimate(g):.2f} N, "
            f"proven {proven_force_level(g, lam_min, lam_max):.2f} N. At {th.bracket_n[1]:.2f} N max|x_x| = {m.max_abs_x[0]:.1f}."
        )

    worker = page.recompute(find, run_now=False)
    button.on_click(worker.request)


def main(argv: Sequence[str] | None = None) -> int:
    return lesson_main(sys.modules[__name__], argv)


if __name__ == "__main__":
    raise SystemExit(main())
