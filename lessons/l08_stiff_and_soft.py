"""Lesson 8 — Stiff and soft at once: apparent stiffness (Fig. 6), the obstacle vs switched impedance (Fig. 7), Remark 4."""

from __future__ import annotations

import sys
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from scipy.integrate import solve_ivp

from lessons.exercises import Exercise
from lessons.kit import Claims, Page, lesson_main
from vpp.controllers import STIFF, VPPGains
from vpp.disturbances import Pulse, SpringObstacle
from vpp.experiments import paper_pulse, pulse_experiment, wall_experiment
from vpp.laws import make_controller
from vpp.performance import Performance
from vpp.reproduce.sweep import amplitudes, clusters, sweep
from vpp.robot import Robot, load
from vpp.sampling import zoh_stability
from vpp.simulation import RunResult, SimConfig, run
from vpp.task_inertia import lambda_min_along_task
from vpp.theorem2 import contact_stiffness, nominal_stiffness
from vpp.trajectory import paper_trajectory
from vpp.transformation import C_H
from vpp.zoh_loop import mode_radii

if TYPE_CHECKING:
    from lessons.shown import Replay

NUMBER = 8
TITLE = "Stiff and soft at once"
MARKDOWN = "08_stiff_and_soft.md"


EXERCISES = (
    Exercise(
        "l08_kv_design",
        "The Kv [N s/m] for a static nominal stiffness of 50 kN/m with k = 0.4 m/s, ks = 5 1/s, rho_inf = 1 mm:",
        lambda: design_kv(5e4, VPPGains(), Performance()),
        tol=0.2,
        unit="N s/m",
        hint="K = Kv (ks + k h'(0)/rho_inf), h'(0) = pi^2/4",
    ),
    Exercise(
        "l08_stiffness",
        "The static nominal stiffness Kv (ks + k h'(0)/rho_inf) in N/m for Kv = 60 N s/m, k = 0.3 m/s, ks = 5 1/s, rho_inf = 1 mm:",
        lambda: nominal_stiffness(VPPGains(k=0.3, kv=60.0), Performance()),
        tol=50.0,
        unit="N/m",
        hint="h'(0) = pi^2/4",
    ),
)


FAST = SimConfig(control_dt=1e-4)
"""10 kHz control: the paper's stiff impedance (Kd = 450) is unstable at 1 kHz zero-order hold on this arm."""
WALL_CASES = (
    ("vpp", 0.2, "VPP"),
    ("switched", 0.001, "switched, 1 ms"),
    ("switched", 0.2, "switched, 0.2 s"),
    ("impedance", 0.2, "stiff impedance"),
)


def pulse_mass(robot: Robot, gains: VPPGains, perf: Performance) -> float:
    """1/(Mp^-1)_xx [kg]: the apparent mass along x at the pose where the paper's pulse hits (t = 0.95 s of the free run)."""
    free = run(0.95, robot, "vpp", gains=gains, performance=perf)
    return 1.0 / float(np.linalg.inv(robot.Mp(free.q[-1]))[0, 0])


def held_stiffness(robot: Robot, gains: VPPGains, amplitude: float, hold: float = 1.0) -> tuple[float, float, float]:
    """(FE / |e_x| with e_x read 0.85 hold s after the push starts, max|x_x|, FE / max|e_x| from the push's start on: the
    paper's definition) of a push held ``hold`` s from t = 0.95 s (tanh edges) (measured)."""
    push = Pulse(amplitude=amplitude, start=0.95, width=hold)
    res = run(3.0, robot, make_controller("vpp", gains), None, None, [push])
    i = int(np.searchsorted(res.t, 0.95 + 0.85 * hold))
    peak = float(np.max(np.abs(res.e[res.t >= 0.95, 0])))
    return amplitude / abs(float(res.e[i, 0])), float(np.max(np.abs(res.x[:, 0]))), amplitude / peak


def design_kv(stiffness: float, gains: VPPGains, perf: Performance) -> float:
    """Exercise 4: the Kv that gives the static nominal stiffness ``stiffness``: K / (ks + k h'(0) / rho_inf)."""
    return stiffness / (gains.ks + gains.k * C_H / perf.rho_inf)


def linear_stiffness(robot: Robot, gains: VPPGains, perf: Performance, field: bool) -> float:
    """FE / max|e_x| of the linear model of a pulse run: e' = -a(t) e + s, m s' + Kv s = -Fc(t) (estimated).

    a = alpha + ks (+ k h'(0)/rho with the field linearised at x = 0); m = 1/(Mp^-1)_xx, the apparent
    mass along x at the pose where the pulse hits (t = 0.95 s of the free run). Linear, so independent of FE.
    """
    m = pulse_mass(robot, gains, perf)
    pulse = paper_pulse(1.0)

    def f(t: float, z: np.ndarray) -> list[float]:
        e, s = z
        a = float(perf.alpha(t)) + gains.ks + (gains.k * C_H / float(perf.rho(t)) if field else 0.0)
        return [-a * e + s, (-gains.kv * s - float(pulse.force(t, [0.0] * 3, [0.0] * 3)[0])) / m]

    sol = solve_ivp(f, (0.8, 2.0), [0.0, 0.0], max_step=1e-4, rtol=1e-10, atol=1e-14)
    return 1.0 / float(np.max(np.abs(sol.y[0])))


def check() -> list[str]:
    c = Claims("lesson 8")
    robot = load("paper")
    g = VPPGains()
    perf = Performance()
    # Fig. 6: two clusters of apparent stiffness K = FE / max|e_x| (the 60 amplitudes of docs/fig6)
    sw = sweep(amplitudes())  # two processes, as `vpp figures` (tests/test_figures.py: the same numbers as one)
    cl = clusters(sw)
    nominal = [(p.amplitude, p.stiffness_n_per_m) for p in sw.points if p.nominal]
    contact = [(p.amplitude, p.stiffness_n_per_m) for p in sw.points if not p.nominal]
    c.claim(
        max(a for a, _ in nominal) < min(a for a, _ in contact),
        f"pulses up to {max(a for a, _ in nominal):.0f} N stay nominal,"
        f" from {min(a for a, _ in contact):.0f} N on they go to contact reaction",
    )
    ratio = float(cl.ratio_min_nominal_to_max_contact or 0.0)
    c.claim(
        ratio > 10.0,
        f"two clusters: nominal K >= {min(k for _, k in nominal):.0f} N/m,"
        f" contact K <= {max(k for _, k in contact):.0f} N/m ({ratio:.1f}x)",
    )
    c.value("ratio", ratio, "{:.1f}")
    c.value("nom_min", min(k for _, k in nominal), "{:.0f}")
    c.value("nom_max", max(k for _, k in nominal), "{:.0f}")
    c.value("con_min", min(k for _, k in contact), "{:.0f}")
    c.value("con_max", max(k for _, k in contact), "{:.0f}")
    c.value("largest_nominal", max(a for a, _ in nominal), "{:.0f}")
    k_static = nominal_stiffness(g, perf)
    k_cr = contact_stiffness(g)
    k_nom_lin = linear_stiffness(robot, g, perf, field=True)
    k_cr_lin = linear_stiffness(robot, g, perf, field=False)
    c.value("k_static", k_static, "{:.0f}")
    c.value("k_cr", k_cr, "{:.0f}")
    c.value("k_nom_lin", k_nom_lin, "{:.0f}")
    c.value("k_cr_lin", k_cr_lin, "{:.0f}")
    k1 = nominal[0][1]
    c.claim(
        abs(k1 / k_nom_lin - 1.0) < 0.1,
        f"smallest pulse: K = {k1:.0f} N/m vs the linear model with the field linearised at x = 0, {k_nom_lin:.0f} N/m (within 10 %);"
        f" static estimate Kv (ks + k h'(0)/rho_inf) = {k_static:.0f} N/m",
    )
    # what has not settled in a 0.1 s pulse: s (time constant m/Kv), not the error loop (1/(ks + k h'(0)/rho_inf))
    m_x = pulse_mass(robot, g, perf)
    tau_e = 1.0 / (g.ks + g.k * C_H / perf.rho_inf)
    tau_s = m_x / g.kv
    _, r1 = pulse_experiment(1.0, robot=robot)
    i_peak = int(np.searchsorted(r1.t, 1.0))
    s_ratio = float(r1.s[i_peak, 0]) / (-paper_pulse(1.0).magnitude(float(r1.t[i_peak])) / g.kv)
    e_ratio = float(r1.e[i_peak, 0]) / (float(r1.s[i_peak, 0]) * tau_e)
    c.claim(
        s_ratio < 0.9 and abs(e_ratio - 1.0) < 0.05 and tau_s > 10.0 * tau_e,
        f"1 N pulse at its peak (t = 1 s): s_x is {s_ratio:.0%} of its steady -F/Kv (time constant m/Kv = {1e3 * tau_s:.1f} ms,"
        f" m = {m_x:.3f} kg), while e_x = {e_ratio:.3f} s_x/(ks + k h'(0)/rho_inf): the error loop ({1e3 * tau_e:.2f} ms) has settled",
    )
    c.value("tau_e_ms", 1e3 * tau_e, "{:.2f}")
    c.value("tau_s_ms", 1e3 * tau_s, "{:.0f}")
    c.value("m_x", m_x, "{:.2f}")
    c.value("s_ratio_pct", 100.0 * s_ratio, "{:.0f}")
    # the static estimate is the stiffness of a held push, and only well below the threshold (the field is linearised at x = 0)
    k_held1, x_held1, k_held1_peak = held_stiffness(robot, g, 1.0)
    k_held9, x_held9, _ = held_stiffness(robot, g, 9.0)
    c.claim(
        abs(k_held1 / k_static - 1.0) < 0.02 and k_held9 < 0.85 * k_static and x_held9 < 1.0,
        f"a push held 1 s: 1 N meets {k_held1:.0f} N/m (max|x| = {x_held1:.2f}), within 2 % of the static {k_static:.0f} N/m;"
        f" 9 N meets {k_held9:.0f} N/m (max|x| = {x_held9:.2f}, still nominal): the linearisation holds only well below the threshold",
    )
    c.value("k_held1", k_held1, "{:.0f}")
    c.value("k_held1_peak", k_held1_peak, "{:.0f}")
    c.value("k_held9", k_held9, "{:.0f}")
    c.value("x_held9", x_held9, "{:.2f}")
    # exercise 4 (design): Kv for a static nominal stiffness of 50 kN/m, checked with a held 1 N push
    kv_d = design_kv(5e4, g, perf)
    k_d, _, _ = held_stiffness(robot, VPPGains(k=g.k, ks=g.ks, kv=kv_d), 1.0)
    c.claim(
        abs(k_d / 5e4 - 1.0) < 0.02,
        f"design: Kv = 50 kN/m / (ks + k h'(0)/rho_inf) = {kv_d:.1f} N s/m; a held 1 N push meets {k_d:.0f} N/m",
    )
    c.value("kv_design", kv_d, "{:.1f}")
    c.value("k_design", k_d, "{:.0f}")
    big = [k for a, k in contact if a >= 20.0]
    c.claim(
        all(k >= k_cr_lin for k in big) and contact[-1][1] < 1.1 * k_cr_lin,
        f"contact reaction (20-60 N): K = {min(big):.0f}-{max(big):.0f} N/m, above the linear model with h = 0, {k_cr_lin:.0f} N/m"
        f" (the nominal phase before x leaves adds stiffness), and within 10 % of it at 60 N ({contact[-1][1]:.0f});"
        f" static Kv ks = {k_cr:.0f} N/m",
    )
    c.value("k60", contact[-1][1], "{:.0f}")
    # the sampling finding: the stiff impedance needs a fast controller
    st1, st2 = (zoh_stability("impedance", robot, control_rate=hz) for hz in (1000.0, 2000.0))
    # the unstable sampled loop's growth depends on the plant's integration step: converged at a plant step of 1/8 ms
    coarse = run(1.0, robot, "impedance")
    slow = run(3.0, robot, "impedance", config=SimConfig(substeps=8))
    finer = run(1.0, robot, "impedance", config=SimConfig(substeps=16))
    fast = run(1.0, robot, "impedance", config=FAST)
    at_2k = run(1.0, robot, "impedance", config=SimConfig(control_dt=5e-4, substeps=4))
    vpp_free = run(1.0, robot, "vpp")

    def free_error(r: RunResult, until: float = 1.0) -> float:
        return float(np.max(np.abs(r.e[(r.t >= 0.3) & (r.t <= until + 1e-9)])))

    e_coarse, e_slow, e_finer, e_fast, e_vpp, e_2k = (free_error(r) for r in (coarse, slow, finer, fast, vpp_free, at_2k))
    c.claim(e_2k < 1e-5, f"... and the 2 kHz verdict by a run: free-motion error (0.3-1 s) {1e6 * e_2k:.3f} um at 2 kHz")
    c.value("imp_e2k_um", 1e6 * e_2k, "{:.2f}")
    c.claim(
        not st1.stable and st2.stable and e_slow > 1e-3 and abs(e_finer / e_slow - 1.0) < 0.01 and e_fast < 1e-6,
        f"stiff impedance: spectral radius {st1.spectral_radius:.3f} at 1 kHz (unstable), {st2.spectral_radius:.3f} at 2 kHz;"
        f" free-motion error (0.3-1 s) at 1 kHz {1e3 * e_slow:.2f} mm (plant step 1/8 ms), {1e3 * e_finer:.2f} mm (1/16 ms),"
        f" {1e3 * e_coarse:.1f} mm with the plant step = the control step; {1e6 * e_fast:.3f} um at 10 kHz",
    )
    c.value("imp_rad1k", st1.spectral_radius, "{:.2f}")
    c.value("imp_rad2k", st2.spectral_radius, "{:.2f}")
    c.value("imp_e1k_mm", 1e3 * e_slow, "{:.1f}")
    c.value("imp_e1k_coarse_mm", 1e3 * e_coarse, "{:.1f}")
    c.value("imp_e10k_um", 1e6 * e_fast, "{:.2f}")
    c.value("lam_min_imp", st1.lambda_min, "{:.3f}")
    c.value("imp_e1k_3s_mm", 1e3 * free_error(slow, 3.0), "{:.0f}")
    # the 1 kHz radius depends on the pose: the task starts unstable, passes through stable poses, ends at its worst
    t_task, lam_task = lambda_min_along_task(robot)
    radii = mode_radii(-STIFF.kp / lam_task, -STIFF.kd / lam_task, 1e-3)
    mid = radii < 1.0
    c.claim(
        radii[0] > 1.0 and bool(mid.any()) and abs(float(radii[-1]) - st1.spectral_radius) < 1e-3,
        f"stiff impedance at 1 kHz along the task: radius {radii[0]:.3f} at the start (lambda_min {lam_task[0]:.3f} kg),"
        f" {np.min(radii[mid]):.3f}-{np.max(radii[mid]):.3f} (stable) for {t_task[mid][0]:.1f}-{t_task[mid][-1]:.1f} s,"
        f" {radii[-1]:.3f} at the end (the worst, quoted above): the growth in the first second is the start pose's",
    )
    c.value("imp_rad_start", float(radii[0]), "{:.2f}")
    c.value("imp_rad_mid_lo", float(np.min(radii[mid])), "{:.3f}")
    c.value("imp_rad_mid_hi", float(np.max(radii[mid])), "{:.3f}")
    c.value("imp_mid_t0", float(t_task[mid][0]), "{:.1f}")
    c.value("imp_mid_t1", float(t_task[mid][-1]), "{:.1f}")
    c.value("imp_rad_end", float(radii[-1]), "{:.2f}")
    c.claim(e_vpp < 1e-5, f"VPP at 1 kHz tracks in free motion to {1e6 * e_vpp:.1f} um (t >= 0.3 s), deep inside its 1 mm funnel")
    c.value("vpp_e_um", 1e6 * e_vpp, "{:.1f}")
    # Fig. 7: the spring obstacle at 10 kHz control
    peaks: dict[str, float] = {}
    for name, delay, label in WALL_CASES:
        wm, _ = wall_experiment(name, delay, robot=robot, config=FAST, duration=1.6)
        peaks[label] = wm.peak_force_n
    c.note("obstacle peak force at 10 kHz: " + ", ".join(f"{k} {v:.1f} N" for k, v in peaks.items()))
    for (_, _, label), key in zip(WALL_CASES, ("peak_vpp", "peak_sw1", "peak_sw200", "peak_stiff"), strict=True):
        c.value(key, peaks[label], "{:.1f}")
    others = [v for k, v in peaks.items() if k != "VPP"]
    c.claim(
        peaks["VPP"] < min(others),
        f"VPP gives the lowest interaction force: {peaks['VPP']:.1f} N vs {min(others):.1f} N for the best impedance",
    )
    c.value("stiff_ratio", peaks["stiff impedance"] / peaks["VPP"], "{:.1f}")
    # Remark 4: a persistent contact; the force grows as long as p_d advances
    wall = SpringObstacle(normal=paper_trajectory(robot).direction, t_contact=1.0, duration=10.0, stiffness=1000.0)
    res = run(3.5, robot, "vpp", disturbances=[wall])
    f = np.linalg.norm(res.fc, axis=1)
    at = {t: float(f[int(np.searchsorted(res.t, t))]) for t in (1.1, 2.0, 2.5, 3.5)}
    grow = np.diff(f[(res.t >= 1.2) & (res.t <= 2.4)])
    c.claim(
        at[2.5] > 2.0 * at[1.1] and float(grow.min()) > -1e-3,
        "Remark 4, persistent wall: |Fc| grows while p_d advances: " + ", ".join(f"{t:g} s: {v:.1f} N" for t, v in at.items()),
    )
    for t, key in ((1.1, "f11"), (2.0, "f20"), (2.5, "f25")):
        c.value(key, at[t], "{:.0f}")
    for ex in EXERCISES:  # the exercises' answers, which the text's answers quote
        c.value(ex.key, ex.value, "{:.4g}")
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
            f"estimated (static): nominal cluster ~ Kv (ks + k h'(0)/rho_inf) = {nominal_stiffness(g, Performance()):.0f} N/m, "
            f"contact reaction ~ Kv ks = {contact_stiffness(g):.0f} N/m. Measured: nominal at FE = {nom} N; contact reaction at {cr} N."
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
                f"- {label}: peak |Fc| = **{f.max():.1f} N**, free-motion max|e_i| (0.3-1 s) ="
                f" {1e3 * np.abs(res.e[sl][(t >= 0.3) & (t < 1.0)]).max():.4f} mm"
            )
            if name == "vpp":
                arm.play(res.t[:: max(1, sl.step or 1)], res.q[:: max(1, sl.step or 1)])
        assert t is not None
        p_f.update(t, *forces)
        p_e.update(t, *errors)
        wall_readout.content = f"{rate.value} control:\n\n" + "\n".join(lines)

    worker = page.recompute(walls)
    go.on_click(worker.request)


def replays() -> tuple[Replay, ...]:
    """What the static site replays beside this text: the spring obstacle of Fig. 7 (lessons.reproduction)."""
    from lessons.reproduction import FIG7

    return (FIG7,)


def main(argv: Sequence[str] | None = None) -> int:
    return lesson_main(sys.modules[__name__], argv)


if __name__ == "__main__":
    raise SystemExit(main())
