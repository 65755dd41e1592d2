"""Lesson 8 — Stiff and soft at once: apparent stiffness (Fig. 6), the obstacle vs switched impedance (Fig. 7), Remark 4."""

from __future__ import annotations

import sys
from collections.abc import Sequence

import numpy as np

from lessons._page import Claims, Page, lesson_main
from vpp.controllers import STIFF, VPPGains
from vpp.disturbances import SpringObstacle
from vpp.experiments import pulse_experiment, wall_experiment
from vpp.laws import make_controller
from vpp.robot import load
from vpp.simulation import SimConfig, paper_trajectory, run
from vpp.transformation import C_H

NUMBER = 8
TITLE = "Stiff and soft at once"
MARKDOWN = "08_stiff_and_soft.md"

SWEEP_N = (2.0, 5.0, 8.0, 10.0, 20.0, 30.0, 40.0, 50.0)
FAST = SimConfig(control_dt=1e-4)
"""10 kHz control: the paper's stiff impedance (Kd = 450) is unstable at 1 kHz zero-order hold on this arm."""
WALL_CASES = (
    ("vpp", 0.2, "VPP"),
    ("switched", 0.001, "switched, 1 ms"),
    ("switched", 0.2, "switched, 0.2 s"),
    ("impedance", 0.2, "stiff impedance"),
)


def check() -> list[str]:
    c = Claims("lesson 8")
    robot = load("paper")
    g = VPPGains()
    rho_inf = 1e-3
    # Fig. 6: two clusters of apparent stiffness K = FE / max|e_x|
    k_nom = g.kv * (g.ks + g.k * C_H / rho_inf)  # s ~ -F/Kv against e' = s - (ks + k h'(0)/rho) e near x = 0
    k_cr = g.kv * g.ks  # h = 0 outside the funnel: the static stiffness of contact reaction
    nominal: list[tuple[float, float]] = []
    contact: list[tuple[float, float]] = []
    for fe in SWEEP_N:
        m, _ = pulse_experiment(fe, robot=robot)
        (nominal if m.nominal else contact).append((fe, m.apparent_stiffness_n_per_m))
    c.note("apparent stiffness: " + ", ".join(f"{fe:g} N: {k:.0f} N/m" for fe, k in nominal + contact))
    c.claim(
        [fe for fe, _ in nominal] == [fe for fe in SWEEP_N if fe <= 10.0] and len(contact) == 4,
        "pulses up to 10 N stay nominal, 20-50 N go to contact reaction",
    )
    c.claim(
        min(k for _, k in nominal) > 10.0 * max(k for _, k in contact),
        f"two clusters: nominal K >= {min(k for _, k in nominal):.0f} N/m,"
        f" contact-reaction K <= {max(k for _, k in contact):.0f} N/m (> 10x apart)",
    )
    k2 = nominal[0][1]
    c.claim(
        abs(k2 / k_nom - 1.0) < 0.15,
        f"small pulses see K = {k2:.0f} N/m ~ Kv (ks + k h'(0)/rho_inf) = {k_nom:.0f} N/m (within 15 %)",
    )
    c.claim(
        all(k_cr <= k <= 5.0 * k_cr for _, k in contact),
        f"contact reaction: K between Kv ks = {k_cr:.0f} N/m (static) and 5x that (the 0.1 s pulse ends before e settles)",
    )
    # the sampling finding: the stiff impedance needs a fast controller
    lam = min(float(np.linalg.eigvalsh(robot.Mp(q))[0]) for q in run(1.0, robot, "vpp").q[::50])
    ratio = STIFF.kd * 1e-3 / lam
    slow = run(1.0, robot, "impedance")
    fast = run(1.0, robot, "impedance", config=FAST)
    vpp_free = run(1.0, robot, "vpp")
    e_slow, e_fast, e_vpp = (float(np.max(np.abs(r.e[r.t >= 0.3]))) for r in (slow, fast, vpp_free))
    c.claim(
        ratio > 2.0 and e_slow > 1e-3 and e_fast < 1e-6,
        f"stiff impedance: Kd dt / lambda_min(Mp) = {ratio:.2f} > 2 at 1 kHz, free-motion error {1e3 * e_slow:.1f} mm;"
        f" at 10 kHz {1e6 * e_fast:.3f} um",
    )
    c.claim(
        e_vpp < 1e-5,
        f"VPP at 1 kHz tracks in free motion to {1e6 * e_vpp:.1f} um (t >= 0.3 s), deep inside its 1 mm funnel",
    )
    # Fig. 7: the spring obstacle at 10 kHz control
    peaks: dict[str, float] = {}
    for name, delay, label in WALL_CASES:
        wm, _ = wall_experiment(name, delay, robot=robot, config=FAST, duration=1.6)
        peaks[label] = wm.peak_force_n
    c.note("obstacle peak force at 10 kHz: " + ", ".join(f"{k} {v:.1f} N" for k, v in peaks.items()))
    others = [v for k, v in peaks.items() if k != "VPP"]
    c.claim(
        peaks["VPP"] < min(others) and peaks["VPP"] < 0.6 * min(others),
        f"VPP gives the lowest interaction force: {peaks['VPP']:.1f} N vs {min(others):.1f} N for the best impedance variant",
    )
    c.claim(
        peaks["stiff impedance"] > 2.5 * peaks["VPP"],
        f"the stiff impedance pushes {peaks['stiff impedance'] / peaks['VPP']:.1f}x harder ({peaks['stiff impedance']:.0f} N)",
    )
    # Remark 4: a persistent contact; the force grows as long as p_d advances
    wall = SpringObstacle(normal=paper_trajectory(robot).direction, t_contact=1.0, duration=10.0, stiffness=1000.0)
    res = run(3.5, robot, "vpp", disturbances=[wall])
    f = np.linalg.norm(res.fc, axis=1)
    at = {t: float(f[int(np.searchsorted(res.t, t))]) for t in (1.1, 1.5, 2.0, 2.5, 3.5)}
    grow = np.diff(f[(res.t >= 1.2) & (res.t <= 2.4)])
    c.claim(
        at[2.5] > 2.0 * at[1.1] and float(grow.min()) > -1e-3,
        "Remark 4, persistent wall: |Fc| grows while p_d advances: " + ", ".join(f"{t:g} s: {v:.1f} N" for t, v in at.items()),
    )
    return c.done()


def build(page: Page) -> None:
    gui = page.gui
    robot = load("paper")
    with page.folder("Fig. 6: apparent stiffness K = FE / max|e_x|"):
        kv_s = gui.add_slider("Kv [N s/m]", min=5.0, max=100.0, step=1.0, initial_value=30.0)
        k_s = gui.add_slider("k [m/s]", min=0.05, max=0.6, step=0.01, initial_value=0.4)
        sweep_readout = page.readout()
    p_k = page.plot("log10 K [N/m] vs FE [N]", ["log10 K"], x_label="FE [N]")

    def sweep() -> None:
        g = VPPGains(k=float(k_s.value), kv=float(kv_s.value))
        fes = np.array([1.0, 2.5, 5.0, 7.5, 10.0, 12.5, 15.0, 20.0, 30.0, 40.0, 50.0])
        ks, nominal = [], []
        for fe in fes:
            m, _ = pulse_experiment(float(fe), robot=robot, gains=g)
            ks.append(m.apparent_stiffness_n_per_m)
            nominal.append(m.nominal)
        p_k.update(fes, np.log10(ks))
        nom = ", ".join(f"{fe:g}" for fe, n in zip(fes, nominal, strict=True) if n) or "none"
        cr = ", ".join(f"{fe:g}" for fe, n in zip(fes, nominal, strict=True) if not n) or "none"
        sweep_readout.content = (
            f"predicted: nominal cluster ~ Kv (ks + k h'(0)/rho_inf) = {g.kv * (g.ks + g.k * C_H / 1e-3):.0f} N/m, "
            f"contact reaction >= Kv ks = {g.kv * g.ks:.0f} N/m. Nominal at FE = {nom} N; contact reaction at {cr} N."
        )

    page.recompute(sweep, [kv_s, k_s])

    with page.folder("Fig. 7: an obstacle at t = 1 s (K_env = 1000 N/m)"):
        rate = gui.add_dropdown("control rate", ("1 kHz", "10 kHz"), initial_value="1 kHz")
        persistent = gui.add_checkbox("persistent wall (Remark 4)", initial_value=False)
        go = gui.add_button("run the four controllers")
        wall_readout = page.readout("(1 kHz runs take ~1 s, 10 kHz ~10 s)")
    p_f = page.plot("|Fc| [N]", [label for _, _, label in WALL_CASES])
    p_e = page.plot("|e| [mm] (log10)", [label for _, _, label in WALL_CASES])
    arm = page.arm(robot)
    arm.show(robot.ik(robot.spec.start))

    def walls() -> None:
        config = FAST if rate.value == "10 kHz" else SimConfig()
        wall_readout.content = "running..."
        forces, errors, lines = [], [], []
        t = None
        for name, delay, label in WALL_CASES:
            wall = SpringObstacle(
                normal=paper_trajectory(robot).direction, t_contact=1.0, duration=10.0 if persistent.value else 0.5, stiffness=1000.0
            )
            res = run(3.0, robot, make_controller(name, delay=delay), disturbances=[wall], config=config)
            sl = slice(None, None, max(1, int(round(1e-3 / config.control_dt))))
            t = res.t[sl]
            f = np.linalg.norm(res.fc[sl], axis=1)
            e = np.linalg.norm(res.e[sl], axis=1)
            forces.append(f)
            errors.append(np.log10(np.maximum(1e3 * e, 1e-6)))
            lines.append(
                f"- {label}: peak |Fc| = **{f.max():.1f} N**, free-motion max|e| (0.3-1 s) = {1e3 * e[(t >= 0.3) & (t < 1.0)].max():.4f} mm"
            )
            if name == "vpp":
                arm.play(res.t[:: max(1, sl.step or 1)], res.q[:: max(1, sl.step or 1)])
        assert t is not None
        p_f.update(t, *forces)
        p_e.update(t, *errors)
        wall_readout.content = f"{rate.value} control:\n\n" + "\n".join(lines)

    worker = page.recompute(walls)
    go.on_click(worker.request)


def main(argv: Sequence[str] | None = None) -> int:
    return lesson_main(sys.modules[__name__], argv)


if __name__ == "__main__":
    raise SystemExit(main())
