"""Lesson 7 — Theorem 2: the passivity-based law (31)-(33), the energy L = s^T Mp s / 2, its rate (36), the bound on s, the threshold."""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence

import numpy as np

from lessons._page import Claims, Page, lesson_main
from vpp.controllers import VPPGains
from vpp.experiments import paper_pulse, pulse_experiment, threshold
from vpp.robot import Robot, load
from vpp.simulation import RunResult, SimConfig, run

NUMBER = 7
TITLE = "Theorem 2"
MARKDOWN = "07_theorem2.md"

REFERENCE = SimConfig(control_dt=2.5e-4, substeps=1, integrator="rk4", continuous=True)
"""Continuous control (the law re-evaluated at every RK4 stage) at a 0.25 ms step: the reference for (36)."""


def energy(robot: Robot, res: RunResult, kv: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(L, dL/dt by central differences, -s^T Kv s - s^T Fc) along a run."""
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


def check() -> list[str]:
    c = Claims("lesson 7")
    robot = load("paper")
    kv = VPPGains().kv
    # (36) along a nominal run (10 N pulse) with continuous control
    r10 = run(1.6, robot, "vpp", disturbances=[paper_pulse(10.0)], config=REFERENCE)
    _, dL, rate = energy(robot, r10, kv)
    inner = slice(1, -1)
    dev10 = float(np.max(np.abs(dL - rate)[inner]) / np.max(np.abs(rate)))
    c.claim(
        dev10 < 1e-3,
        f"(36) dL/dt = -s^T Kv s - s^T Fc along the 10 N run, continuous control at 4 kHz (max deviation {dev10:.1e} of max|dL/dt|)",
    )
    c.claim(
        bool(np.all(rate[r10.fc[:, 0] == 0.0] <= 1e-15)), "... and with Fc = 0, dL/dt = -s^T Kv s <= 0: L only decreases in free motion"
    )
    # in contact reaction: (36) still holds, except where h' jumps (|x_i| crossing 1) inside one integration step
    r40 = run(1.6, robot, "vpp", disturbances=[paper_pulse(40.0)], config=REFERENCE)
    _, dL40, rate40 = energy(robot, r40, kv)
    keep = away_from_switches(r40)
    dev40 = float(np.max(np.abs(dL40 - rate40)[keep]) / np.max(np.abs(rate40)))
    dev_sw = float(np.max(np.abs(dL40 - rate40)[~keep][1:-1]) / np.max(np.abs(rate40))) if (~keep).sum() > 2 else 0.0
    c.claim(dev40 < 1e-3, f"(36) along the 40 N run, away from the instants where |x_i| crosses 1 (max deviation {dev40:.1e})")
    c.note(
        f"at the crossing the fixed-step integrator smears the jump of h' (deviation {dev_sw:.2f}): a property of the numerics, not of (36)"
    )
    zoh = run(1.6, robot, "vpp", disturbances=[paper_pulse(10.0)])
    _, dLz, ratez = energy(robot, zoh, kv)
    dev_zoh = float(np.max(np.abs(dLz - ratez)[inner]) / np.max(np.abs(ratez)))
    c.note(f"with the default 1 kHz zero-order hold, (36) is off by {dev_zoh:.1e}: sampling is not continuous time")
    # the ultimate bound on s: L' <= -|s| (Kv |s| - |Fc|), so {L <= lambda_max (F/Kv)^2 / 2} is invariant
    lam = np.array([np.linalg.eigvalsh(robot.Mp(q)) for q in r40.q])
    ratio = math.sqrt(float(lam[:, -1].max()) / float(lam[:, 0].min()))
    s_norm = np.linalg.norm(r40.s, axis=1)
    f_max = float(np.max(np.linalg.norm(r40.fc, axis=1)))
    bound = ratio * max(float(s_norm[0]), f_max / kv)
    c.claim(
        float(s_norm.max()) <= bound,
        f"ultimate bound: max|s| = {s_norm.max():.3f} m/s <= sqrt(lambda_max/lambda_min) max(|s(0)|, F/Kv) = {bound:.3f} m/s"
        f" (F/Kv = {f_max / kv:.3f})",
    )
    c.claim(float(s_norm[-1]) < 1e-3 * float(s_norm.max()), f"... and s -> 0 once the force is gone: |s(1.6 s)| = {s_norm[-1]:.1e} m/s")
    # where nominal mode ends: s ~ -Fc/Kv acts on e as a disturbance of size F/Kv, Theorem 1 holds it while F/Kv <= pi k/4
    ratios = []
    for kv_i in (15.0, 30.0, 60.0):
        g = VPPGains(kv=kv_i)
        th = threshold(gains=g, robot=robot, tol=0.2).threshold_n
        pred = kv_i * math.pi * g.k / 4.0
        ratios.append((kv_i, th, pred))
    c.claim(
        all(p <= th <= 1.4 * p for _, th, p in ratios),
        "nominal threshold vs Kv pi k/4: "
        + "; ".join(f"Kv = {k:.0f}: {th:.2f} N vs {p:.2f} N" for k, th, p in ratios)
        + " (sufficient, within 40 %)",
    )
    c.claim(
        ratios[0][1] / ratios[0][2] > ratios[1][1] / ratios[1][2] > ratios[2][1] / ratios[2][2],
        "... and the margin shrinks as Kv grows (the faster the s-loop, the closer s is to -Fc/Kv)",
    )
    return c.done()


def build(page: Page) -> None:
    gui = page.gui
    robot = load("paper")
    with page.folder("Gains and the pulse"):
        kv_s = gui.add_slider("Kv [N s/m]", min=5.0, max=100.0, step=1.0, initial_value=30.0)
        k_s = gui.add_slider("k [m/s]", min=0.05, max=0.6, step=0.01, initial_value=0.4)
        fe = gui.add_slider("FE [N]", min=0.0, max=60.0, step=0.5, initial_value=10.0)
        readout = page.readout()
    p_e = page.plot("energy rate: dL/dt and -s^T Kv s - s^T Fc (36)", ["dL/dt", "-s'Kv s - s'Fc"])
    p_s = page.plot("|s| [m/s] and |Fc|/Kv", ["|s|", "|Fc|/Kv"])
    arm = page.arm(robot)
    arm.show(robot.ik(robot.spec.start))
    config = SimConfig(control_dt=5e-4, substeps=1, integrator="rk4", continuous=True)

    def update() -> None:
        g = VPPGains(k=float(k_s.value), kv=float(kv_s.value))
        res = run(3.0, robot, "vpp", gains=g, disturbances=[paper_pulse(float(fe.value))], config=config)
        _, dL, rate = energy(robot, res, g.kv)
        p_e.update(res.t[1:-1], dL[1:-1], rate[1:-1])
        p_s.update(res.t, np.linalg.norm(res.s, axis=1), np.linalg.norm(res.fc, axis=1) / g.kv)
        nominal = not bool(res.mode.any())
        readout.content = (
            f"Kv pi k / 4 = **{g.kv * math.pi * g.k / 4:.2f} N** (Theorem 1 applied to the disturbance s ~ -Fc/Kv). "
            f"FE = {fe.value:.1f} N: "
            + ("**nominal** throughout" if nominal else f"**contact reaction** (max|x| = {np.max(np.abs(res.x)):.1f})")
        )
        arm.play(res.t, res.q)

    page.recompute(update, [kv_s, k_s, fe])

    with page.folder("Where does nominal mode end?"):
        button = gui.add_button("find the threshold (bisection, ~12 runs)")
        th_readout = page.readout("(press the button: about 1-2 s of computation)")

    def find() -> None:
        g = VPPGains(k=float(k_s.value), kv=float(kv_s.value))
        th_readout.content = "bisecting..."
        th = threshold(gains=g, robot=robot, tol=0.1)
        m, _ = pulse_experiment(th.bracket_n[1], robot=robot, gains=g)
        th_readout.content = (
            f"nominal up to **{th.threshold_n:.2f} N** ({th.runs} runs); Kv pi k/4 = {g.kv * math.pi * g.k / 4:.2f} N. "
            f"At {th.bracket_n[1]:.2f} N max|x_x| = {m.max_abs_x[0]:.1f}."
        )

    worker = page.recompute(find, run_now=False)
    button.on_click(worker.request)


def main(argv: Sequence[str] | None = None) -> int:
    return lesson_main(sys.modules[__name__], argv)


if __name__ == "__main__":
    raise SystemExit(main())
