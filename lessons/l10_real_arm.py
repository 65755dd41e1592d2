"""Lesson 10 — From the paper to a real arm: computation delay, sensor noise and its filter, an unmodelled payload, torque limits."""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence

import numpy as np
import scipy.linalg
from matplotlib.figure import Figure

from lessons.exercises import Exercise
from lessons.kit import Claims, Page, lesson_main
from vpp import real_arm as ra
from vpp.controllers import VPPGains
from vpp.effects import Effects
from vpp.errors import VppError
from vpp.experiments import pulse_experiment
from vpp.performance import Performance
from vpp.robot import load
from vpp.sampling import zoh_stability
from vpp.simulation import SimConfig, run, run_traced
from vpp.task_inertia import task_lambdas
from vpp.zoh_delay import delayed_maps, jury_stable_d1
from vpp.zoh_loop import funnel_rate

NUMBER = 10
TITLE = "From the paper to a real arm"
MARKDOWN = "10_real_arm.md"

DELAYS = (0, 1, 2)
FILTERS_HZ = (50.0, 100.0, 200.0, 500.0)
NOISE_V = 0.01
"""Velocity noise [rad/s] of the linear-regime comparison, model against run."""
NOISE_Q = 1e-4
"""Angle noise [rad] of the same comparison."""
RATES_HZ = (1000, 1300, 2000, 2500, 5000)


def _end_pose_std(noise_q: float, noise_v: float, delay: int = 0, filter_hz: float = 0.0, rate: float = 1000.0) -> np.ndarray:
    """std of x_i of the linearised loop at the task's end pose, under white measurement noise (estimated)."""
    from vpp.effects import filter_beta
    from vpp.real_arm import _noise_system

    robot = load("paper")
    q = robot.ik(robot.spec.target)
    phi, gam = _noise_system(
        robot.Mp(q), robot.jacobian(q), VPPGains(), Performance(), 1.0 / rate, delay, filter_beta(filter_hz, 1.0 / rate)
    )
    cov = np.diag([noise_q**2] * 3 + [noise_v**2] * 3)
    p = scipy.linalg.solve_discrete_lyapunov(phi, gam @ cov @ gam.T, method="bilinear")
    return np.asarray(np.sqrt(np.diag(p)[:3]) / Performance().rho_inf)


def _late_std(noise_q: float, noise_v: float, seed: int = 2) -> np.ndarray:
    """std of what the noise changes in x_i over the last 1.5 s of a 5 s run (the end pose held; measured)."""
    clean = run(5.0)
    noisy = run(5.0, effects=Effects(noise_q=noise_q, noise_v=noise_v, seed=seed))
    return np.asarray(np.std((noisy.x - clean.x)[clean.t >= 3.5], axis=0))


def _rate(name: str, d: int, filter_hz: float = 0.0) -> float:
    r = zoh_stability(name, load("paper"), control_rate=1000.0, delay_periods=d, velocity_filter_hz=filter_hz).critical_rate_hz
    return math.nan if r is None else float(r)


EXERCISES = (
    Exercise(
        "l10_payload_kv60",
        "The payload [kg] the nominal mode absorbs, by the threshold analysis, with k = 0.4 m/s, ks = 5 1/s and Kv = 60 N s/m:",
        lambda: ra.absorbed_payload_predicted(VPPGains(kv=60.0)),
        tol=0.02,
        unit="kg",
        hint="m* = Kv max_x (ks rho_inf x + k h(x)) / (g + max p_d''_z): F* doubles with Kv",
    ),
    Exercise(
        "l10_rate_d1_stiff",
        "The critical control rate [Hz] of the stiff impedance (Kp = 24500 N/m, Kd = 450 N s/m) with one period of delay:",
        lambda: _rate("impedance", 1),
        tol=10.0,
        unit="Hz",
        hint="vpp stability --controller impedance --delay-periods 1 --json: critical_rate_hz",
    ),
)


def check() -> list[str]:  # noqa: PLR0915 (one experiment after the other, as the text tells them)
    c = Claims("lesson 10")
    robot = load("paper")
    g, perf = VPPGains(), Performance()
    lam = float(task_lambdas(robot).min())
    a = funnel_rate(g, perf)
    b = g.kv / lam
    # ---- delay: the critical rates of the linearised loop, VPP and the stiff impedance
    rates = {name: [_rate(name, d) for d in DELAYS] for name in ("vpp", "impedance")}
    for name, rs in rates.items():
        c.claim(rs[0] < rs[1] < rs[2], f"{name}: critical rate {rs[0]:.1f} / {rs[1]:.1f} / {rs[2]:.1f} Hz with 0 / 1 / 2 periods of delay")
        for d, r in zip(DELAYS, rs, strict=True):
            c.value(f"rate_{name}_d{d}", r, "{:.0f}")
    c.value("rate_vpp_d1_k", rates["vpp"][1] / 1000.0, "{:.2f}")
    c.value("ratio_d1", rates["vpp"][1] / rates["vpp"][0], "{:.2f}")
    c.value("ratio_d2", rates["vpp"][2] / rates["vpp"][0], "{:.1f}")
    c.value("a", a, "{:.0f}")
    c.value("b", b, "{:.1f}")
    # the closed-form Jury conditions of the cubic P_1, bisected on the rate, give the same boundary
    lo, hi = 100.0, 1e5
    while hi / lo > 1.0 + 1e-7:
        mid = math.sqrt(lo * hi)
        lo, hi = (lo, mid) if jury_stable_d1(-a * b, -(a + b), 1.0 / mid) else (mid, hi)
    # the mode that goes unstable: a complex pair (not z = -1 as without delay), its period in control periods
    ev = np.linalg.eigvals(delayed_maps(np.array([-a * b]), np.array([-(a + b)]), 1.0 / rates["vpp"][1], 1)[0])
    crit = ev[int(np.argmax(np.abs(ev)))]
    period = 2.0 * math.pi / abs(float(np.angle(crit)))
    c.claim(
        abs(abs(crit) - 1.0) < 1e-3 and period > 2.5,
        f"d = 1 at the critical rate: the pair at |z| = {abs(crit):.5f}, a period of {period:.2f} control periods",
    )
    c.value("period_d1", period, "{:.1f}")
    ev1k = np.linalg.eigvals(delayed_maps(np.array([-a * b]), np.array([-(a + b)]), 1e-3, 1)[0])
    z1k = ev1k[int(np.argmax(np.abs(ev1k)))]
    c.value("z1k", abs(z1k), "{:.3f}")
    c.value("osc_hz", 1000.0 * abs(float(np.angle(z1k))) / (2.0 * math.pi), "{:.0f}")
    c.claim(
        abs(hi / rates["vpp"][1] - 1.0) < 1e-4,
        f"d = 1: the Jury conditions of P_1 give {hi:.2f} Hz, the companion matrix {rates['vpp'][1]:.2f} Hz",
    )
    # ... and the runs (a tiny joint-speed kick excites every mode; unstable iff what it changes grows)
    for name in ("vpp", "impedance"):
        r1 = rates[name][1]
        g_lo, g_hi = ra.grows(0.98 * r1, 1, name, robot), ra.grows(1.02 * r1, 1, name, robot)
        c.claim(
            g_lo > 0.0 > g_hi,
            f"{name}, d = 1, runs: at 0.98 x {r1:.0f} Hz the excitation grows ({g_lo:.2f} 1/s), at 1.02 x it decays ({g_hi:.2f} 1/s)",
        )
        c.value(f"grow_{name}_lo", g_lo, "{:.2f}")
        c.value(f"grow_{name}_hi", g_hi, "{:.2f}")
    # ---- the 1 kHz oscillation with one period of delay, at the instants and between them
    late = {}
    for hz in (1000.0, 1300.0):
        res, tr = run_traced(2.0, robot, config=SimConfig(control_dt=1.0 / hz, substeps=8), effects=Effects(delay_periods=1))
        inst = float(np.abs(res.x[res.t >= 1.5]).max())
        betw = float(np.abs(tr.x[tr.t >= 1.5]).max())
        u = float(np.abs(res.u[res.t >= 1.5]).max())
        late[hz] = (inst, betw, u, float(np.abs(res.x).max()))
    (i1, b1, u1, m1), (i2, _, u2, m2) = late[1000.0], late[1300.0]
    c.claim(
        i1 > 0.1 and i2 < 1e-3 and b1 >= i1,
        f"d = 1, no push, last 0.5 s: max|x_i| {i1:.3f} at 1 kHz (between samples {b1:.3f}), {i2:.1e} at 1.3 kHz",
    )
    c.value("osc_inst", i1, "{:.2f}")
    c.value("osc_betw", b1, "{:.2f}")
    c.value("osc_u", u1, "{:.0f}")
    c.value("osc_max", m1, "{:.2f}")
    c.value("calm_max", m2, "{:.3f}")
    c.value("calm_u", u2, "{:.1f}")
    # ---- the velocity filter: its lag against the delay boundary
    for d in (0, 1):
        for fc in FILTERS_HZ:
            c.value(f"filt_d{d}_{int(fc)}", _rate("vpp", d, fc), "{:.0f}")
    c.claim(
        _rate("vpp", 1, 500.0) > rates["vpp"][1] and _rate("vpp", 0, 200.0) < rates["vpp"][0],
        "a 500 Hz filter raises the d = 1 rate; a 200 Hz filter lowers the d = 0 rate (it attenuates the fast mode)",
    )
    # ---- noise: the linearised loop's std of x against the runs', at the held end pose
    for tag, nq, nv in (("v", 0.0, NOISE_V), ("q", NOISE_Q, 0.0)):
        model = _end_pose_std(nq, nv)
        meas = _late_std(nq, nv)
        c.claim(
            bool(np.all(np.abs(meas / model - 1.0) < 0.15)),
            f"noise on {tag}: std of x_i at the end pose {np.round(meas, 4).tolist()} (runs)"
            f" against {np.round(model, 4).tolist()} (model), within 15 %",
        )
        c.value(f"std_{tag}_model", float(model.max()), "{:.4f}")
        c.value(f"std_{tag}_meas", float(meas.max()), "{:.4f}")
    c.value("std_v_per", float(_end_pose_std(0.0, 1.0).max()), "{:.2f}")
    c.value("std_q_per", float(_end_pose_std(1.0, 0.0).max()), "{:.0f}")
    exit_v = ra.noise_exit_level("v", 0, lo=0.02, hi=0.5, rel_tol=0.03)
    exit_q = ra.noise_exit_level("q", 0, lo=1e-4, hi=3e-3, rel_tol=0.03)
    c.claim(
        math.isfinite(exit_v) and math.isfinite(exit_q),
        f"seed 0: the run leaves the funnel from {exit_v:.3g} rad/s on q', {exit_q:.3g} rad on q",
    )
    c.value("exit_v", exit_v, "{:.3f}")
    c.value("exit_q", exit_q * 1e3, "{:.2f}")
    worst = max(ra.noise_x_std(0.0, exit_v, robot=robot))
    c.value("exit_v_sigma", 1.0 / worst, "{:.1f}")
    c.value("std_v_worst_per", worst / exit_v, "{:.2f}")
    filt_std = float(_end_pose_std(0.0, NOISE_V, filter_hz=100.0).max())
    c.value("std_v_filt100", filt_std, "{:.4f}")
    # ---- payload: predicted by the threshold analysis, measured by bisection
    f_star = ra.held_force_threshold(g, perf)
    acc = ra.peak_vertical_acceleration(robot)
    m_pred = ra.absorbed_payload_predicted(g, perf, robot)
    m_lo, m_hi = ra.absorbed_payload_measured(0.8, 1.0, 0.005)
    c.claim(
        m_lo < m_pred and abs(m_lo / m_pred - 1.0) < 0.05,
        f"payload: predicted {m_pred:.3f} kg, measured [{m_lo:.3f}, {m_hi:.3f}] kg (within 5 %)",
    )
    c.value("f_star", f_star, "{:.2f}")
    c.value("acc_z", acc, "{:.3f}")
    c.value("m_pred", m_pred, "{:.3f}")
    c.value("m_lo", m_lo, "{:.3f}")
    c.value("m_hi", m_hi, "{:.3f}")
    c.value("m_gap", 100.0 * (1.0 - m_lo / m_pred), "{:.0f}")
    # ---- torque limits: what the paper's pushes ask, and whether compliance survives a limit
    peaks = {int(p.amplitude_n): p.peak_nm for p in ra.pulse_torque_peaks((0.0, 10.0, 40.0))}
    c.claim(max(peaks[10]) < 2.0 * max(peaks[0]) < max(peaks[40]), "the 10 N push asks little more than the task; the 40 N push much more")
    for f, pk in peaks.items():
        for j in range(3):
            c.value(f"u{f}_j{j + 1}", pk[j], "{:.1f}")
    t_lo, t_hi, free = ra.compliance_torque_limit(40.0, lo=max(peaks[0]) + 1.0, hi=max(peaks[40]), tol=0.5)
    at = ra.push_under_limit(t_lo)
    c.claim(
        at is None or not ra.complies_as_without(at, free),
        f"40 N push: complies as without a limit from {t_hi:.1f} N m on; at {t_lo:.1f} N m its apparent stiffness is"
        f" {at.stiffness_n_per_m if at else math.nan:.0f} N/m against {free.stiffness_n_per_m:.0f} N/m",
    )
    c.value("t_lo", t_lo, "{:.1f}")
    c.value("t_hi", t_hi, "{:.1f}")
    c.value("k_free", free.stiffness_n_per_m, "{:.0f}")
    c.value("k_at", at.stiffness_n_per_m if at else math.nan, "{:.0f}")
    c.value("sat_at", at.saturated_s if at else math.nan, "{:.3f}")
    c.value("compliance_rel", 100.0 * ra.COMPLIANCE_REL, "{:.0f}")
    low = ra.push_under_limit(10.0)
    c.claim(low is not None and low.back and low.stiffness_n_per_m < free.stiffness_n_per_m, "at 10 N m the push still returns, softer")
    c.value("k_10", low.stiffness_n_per_m if low else math.nan, "{:.0f}")
    return c.done()


def figures() -> dict[str, Figure]:
    """l10_delay.png: the critical rate against the delay (VPP, stiff impedance) and against a velocity filter's cut-off;
    the no-push run at 1 kHz and 1.3 kHz with one period of delay."""
    robot = load("paper")
    fig = Figure(figsize=(7.4, 3.0), layout="constrained")
    ax1, ax2 = fig.subplots(1, 2)
    ds = list(range(0, 4))
    for name, label in (("vpp", "VPP"), ("impedance", "stiff impedance")):
        ax1.plot(ds, [_rate(name, d) for d in ds], "o-", label=label)
    fcs = np.geomspace(30.0, 3000.0, 25)
    ax1.plot([1.0] * 1, [_rate("vpp", 1)], "k+")
    ax1b = ax1.twiny()
    ax1b.semilogx(fcs, [_rate("vpp", 1, float(f)) for f in fcs], "C2:", label="VPP, d = 1, filter cut-off (top axis)")
    ax1b.set_xlabel("velocity filter cut-off [Hz]", fontsize=7)
    ax1.set_xlabel("computation delay d [control periods]")
    ax1.set_ylabel("critical control rate [Hz]")
    ax1.axhline(1000.0, color="0.5", lw=0.7, ls="--")
    h1, l1 = ax1.get_legend_handles_labels()
    h2, l2 = ax1b.get_legend_handles_labels()
    ax1.legend(h1 + h2, l1 + l2, fontsize=6.5)
    for hz, style in ((1000.0, "C3"), (1300.0, "C0")):
        res = run(2.0, robot, config=SimConfig(control_dt=1.0 / hz), effects=Effects(delay_periods=1))
        ax2.plot(res.t, res.x[:, 2], color=style, lw=0.6, label=f"{hz / 1000:g} kHz, d = 1")
    ax2.set_xlabel("t [s]")
    ax2.set_ylabel("x_z = e_z / rho")
    ax2.set_title("no push, one period of delay", fontsize=9)
    ax2.legend(fontsize=6.5)
    return {"l10_delay.png": fig}


def build(page: Page) -> None:
    robot = load("paper")
    gui = page.gui
    with page.folder("A real arm"):
        rate = gui.add_dropdown("control rate [Hz]", tuple(str(r) for r in RATES_HZ), initial_value="1000")
        delay = gui.add_slider("computation delay [control periods]", min=0, max=3, step=1, initial_value=0)
        noise = gui.add_slider("noise on q' [rad/s]", min=0.0, max=0.2, step=0.005, initial_value=0.0)
        filt = gui.add_slider("velocity filter cut-off [Hz] (0: none)", min=0.0, max=500.0, step=10.0, initial_value=0.0)
        payload = gui.add_slider("unmodelled payload [kg]", min=0.0, max=2.0, step=0.05, initial_value=0.0)
        limit = gui.add_slider("torque limit [N m] (0: none)", min=0.0, max=160.0, step=1.0, initial_value=0.0)
        amp = gui.add_slider("push FE [N] (the paper's 0.1 s pulse)", min=0.0, max=60.0, step=1.0, initial_value=0.0)
        readout = page.readout()
    p_x = page.plot("x = e / rho per axis (clipped at +-3)", ["x_x", "x_y", "x_z"])
    p_u = page.plot("u per joint [N m]", ["u_1", "u_2", "u_3"])
    arm = page.arm(robot)
    arm.show(robot.ik(robot.spec.start))

    def update() -> None:
        hz = float(rate.value)
        fx = Effects(
            delay_periods=int(delay.value),
            noise_v=float(noise.value),
            velocity_filter_hz=float(filt.value),
            payload_kg=float(payload.value),
            torque_limit=float(limit.value),
        )
        st = zoh_stability("vpp", robot, control_rate=hz, delay_periods=fx.delay_periods, velocity_filter_hz=fx.velocity_filter_hz)
        crit = st.critical_rate_hz or math.nan
        lines = [
            f"linearised loop (estimated): critical control rate **{crit:.0f} Hz** with {fx.delay_periods} period(s) of delay"
            + (f" and a {fx.velocity_filter_hz:g} Hz filter" if fx.velocity_filter_hz else "")
            + (f" — **{hz:.0f} Hz is below it: the loop is unstable**" if not st.stable else f"; {hz:.0f} Hz is above it")
        ]
        try:
            m, res = pulse_experiment(float(amp.value), config=SimConfig(control_dt=1.0 / hz), effects=fx)
        except VppError as exc:
            lines.append(f"- the run stopped: {type(exc).__name__}")
            readout.content = "\n".join(lines)
            return
        p_x.update(res.t, *(np.clip(res.x[:, i], -3, 3) for i in range(3)))
        p_u.update(res.t, *(res.u[:, i] for i in range(3)))
        lines.append(
            f"- VPP (measured), {fx.label()}: "
            + ("**nominal** throughout" if m.nominal else "**left the funnel**")
            + f"; max|x| = {max(m.max_abs_x):.2f}, peak |u| = {np.abs(res.u).max():.1f} N m"
            + (f", saturated {res.saturated_s:.3f} s" if fx.torque_limit else "")
        )
        readout.content = "\n".join(lines)
        arm.play(res.t, res.q)

    page.recompute(update, [rate, delay, noise, filt, payload, limit, amp])


def main(argv: Sequence[str] | None = None) -> int:
    return lesson_main(sys.modules[__name__], argv)


if __name__ == "__main__":
    raise SystemExit(main())
