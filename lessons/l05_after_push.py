"""Lesson 5 — After the push: Remark 2 (ISS in contact reaction, return time ln|x(te)|/ks) and Remark 1 (choosing rho0)."""

from __future__ import annotations

import math
import sys
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.figure import Figure

from lessons.exercises import Exercise
from lessons.kit import Claims, Page, lesson_main
from vpp.controllers import VPPGains
from vpp.disturbances import Pulse
from vpp.experiments import paper_pulse, pulse_experiment
from vpp.invariant_set import invariant_set_numeric, min_rho0, return_time
from vpp.performance import Performance
from vpp.robot import load
from vpp.scalar import ScalarRun, simulate_scalar
from vpp.simulation import SimConfig

if TYPE_CHECKING:
    from lessons.shown import Replay

NUMBER = 5
TITLE = "After the push"
MARKDOWN = "05_after_push.md"


EXERCISES = (
    Exercise(
        "l05_design_ks",
        "The smallest ks [1/s] that brings x back from |x| = 50 into the funnel within 0.5 s (Remark 2):",
        lambda: design_ks(50.0, 0.5),
        tol=0.02,
        unit="1/s",
        hint="the return time is ln|x(te)| / ks",
    ),
    Exercise(
        "l05_return",
        "Remark 2's return time [s] from |x(te)| = 86.7 with ks = 5 1/s:",
        lambda: return_time(86.7, 5.0),
        tol=0.002,
        unit="s",
        hint="ln|x(te)| / ks",
    ),
)


K = 0.4
FUNNEL = Performance()
T0, TE = 0.3, 0.4  # the scalar push: d = A on [T0, TE), 0 otherwise


def push(amplitude: float, t0: float = T0, te: float = TE) -> Callable[[float], float]:
    return lambda t: amplitude if t0 <= t < te else 0.0


def crossing_back(t: np.ndarray, x: np.ndarray, after: float) -> float:
    """The first time after ``after`` at which |x| is back below 1, interpolated in ln|x| between samples (nan if never)."""
    ln = np.log(np.maximum(np.abs(x), 1e-300))
    idx = np.flatnonzero((t > after) & (ln < 0.0))
    if not idx.size:
        return math.nan
    i = int(idx[0])
    return float(t[i - 1] + ln[i - 1] * (t[i] - t[i - 1]) / (ln[i - 1] - ln[i]))


def after_push(amplitude: float, ks: float, te: float = TE) -> tuple[ScalarRun, float, float, float]:
    """Scalar run with a rectangular push; (run, x(te), measured return time, predicted ln|x(te)|/ks)."""
    t_end = te + 0.3 + math.log(1.0 + amplitude / (ks * FUNNEL.rho_inf)) / ks
    n = int(round(t_end / 2e-4)) + 1  # output every 0.2 ms
    run = simulate_scalar(push(amplitude, T0, te), 0.0, t_end, FUNNEL, k=K, ks=ks, max_step=1e-3, n_out=n)
    i_te = int(np.searchsorted(run.t, te - 1e-12))
    x_te = float(run.x[i_te])  # the first output sample at or after te (d = 0 from te on)
    measured = crossing_back(run.t, run.x, te) - float(run.t[i_te])
    predicted = return_time(x_te, ks) if abs(x_te) >= 1.0 else 0.0
    return run, x_te, measured, predicted


def pulse_off(pulse: Pulse, fraction: float = 0.01) -> float:
    """When the tanh pulse has fallen to ``fraction`` of its amplitude: end + artanh(1 - 2 fraction) / sharpness [s].

    At ``pulse.end`` the pulse is still at half its amplitude (tanh(0) = 0): the push has not ended there.
    """
    return pulse.end + math.atanh(1.0 - 2.0 * fraction) / pulse.sharpness


def design_ks(x_off: float, within: float) -> float:
    """Exercise 4: the smallest ks that brings |x| from x_off back to 1 within ``within`` seconds: ln(x_off) / within."""
    return math.log(x_off) / within


def check() -> list[str]:
    c = Claims("lesson 5")
    worst_dt = 0.0
    worst_shape = 0.0
    worst_iss = -math.inf
    cases = []
    for amplitude in (0.5, 2.0):
        for ks in (2.0, 5.0, 10.0):
            run, x_te, measured, predicted = after_push(amplitude, ks)
            cases.append((amplitude, ks, x_te, measured, predicted))
            worst_dt = max(worst_dt, abs(measured - predicted))
            # shape: from t1 = te + 2 ms on (clear of the solver step that straddles the jump of d at te)
            i1 = int(np.searchsorted(run.t, TE + 2e-3))
            t1, x1 = float(run.t[i1]), float(run.x[i1])
            decay = (run.t >= t1) & (np.abs(run.x) >= 1.0)
            pred = x1 * np.exp(-ks * (run.t[decay] - t1))
            worst_shape = max(worst_shape, float(np.max(np.abs(run.x[decay] / pred - 1.0))))
            worst_iss = max(worst_iss, float(np.max(np.abs(run.x))) - max(1.0, amplitude / (ks * FUNNEL.rho_inf)))
    c.claim(
        all(abs(x) >= 1.0 for _, _, x, _, _ in cases),
        "every push leaves the funnel: |x(te)| = " + ", ".join(f"{x:.0f}" for _, _, x, _, _ in cases),
    )
    c.claim(
        worst_shape < 1e-5,
        f"Remark 2: after te, x(t) = x(te) exp(-ks (t - te)) while |x| >= 1 (max relative deviation {worst_shape:.1e} < 1e-5)",
    )
    c.claim(
        worst_dt < 1e-4,
        "Remark 2: return time = ln|x(te)|/ks: "
        + "; ".join(f"A={a:g}, ks={k:g}: {m * 1e3:.2f} vs {p * 1e3:.2f} ms" for a, k, _, m, p in cases)
        + f" (max deviation {worst_dt * 1e3:.4f} ms < 0.1 ms)",
    )
    c.claim(worst_iss <= 1e-9, "ISS in contact reaction: |x(t)| <= max(1, A / (ks rho_inf)) throughout")
    _, x_small, _, _ = after_push(0.3, 5.0)
    c.claim(abs(x_small) < 1.0, f"a push A = 0.3 m/s <= pi k/4 stays in the funnel: |x(te)| = {abs(x_small):.2f}")
    c.value("x_small", abs(x_small), "{:.2f}")
    # Remark 1: choosing rho0 for a start e(0) under a disturbance bound Delta; varsigma2 by root finding (independent of (24))
    e0, delta = 0.01, 0.25
    s2 = invariant_set_numeric(delta, K).varsigma2
    r0 = e0 / s2
    c.value("s2", s2, "{:.4f}")
    c.value("r0_mm", 1e3 * r0, "{:.2f}")
    good = simulate_scalar(lambda t: delta, e0, 1.0, Performance(rho0=r0, rho_inf=1e-3, l=20.0), k=K, ks=5.0, n_out=1001)
    c.claim(
        float(np.max(np.abs(good.x))) <= s2 + 1e-9 and abs(min_rho0(e0, delta, K) - r0) < 1e-9,
        f"Remark 1: rho0 = |e(0)|/varsigma2 = {1e3 * r0:.2f} mm (varsigma2 = {s2:.4f} by brentq, = vpp's min_rho0)"
        f" and d = +Delta: max|x| = {np.max(np.abs(good.x)):.4f} <= varsigma2 (run)",
    )
    bad = simulate_scalar(lambda t: delta, e0, 1.0, Performance(rho0=1.001 * e0, rho_inf=1e-3, l=20.0), k=K, ks=5.0, n_out=1001)
    c.claim(
        float(np.max(np.abs(bad.x))) >= 1.0,
        f"... while rho0 = 1.001 |e(0)| (inside, but outside D0) leaves the funnel: max|x| = {np.max(np.abs(bad.x)):.1f}",
    )
    c.value("bad_x", float(np.max(np.abs(bad.x))), "{:.0f}")
    # exercise 4 (design): ks to be back from 50 funnel widths within 0.5 s, run from x(0) = 50 with d = 0
    ks_d = design_ks(50.0, 0.5)
    back = {}
    for f in (1.0, 0.95):
        run = simulate_scalar(lambda t: 0.0, 50.0 * FUNNEL.rho0, 1.0, FUNNEL, k=K, ks=f * ks_d, max_step=1e-3, n_out=5001)
        back[f] = crossing_back(run.t, run.x, 0.0)
    c.claim(
        abs(back[1.0] - 0.5) < 1e-4 and back[0.95] > 0.5,
        f"design: ks = ln 50 / 0.5 s = {ks_d:.3f} 1/s brings x from 50 back to 1 in {back[1.0]:.4f} s (run); 0.95 ks in {back[0.95]:.4f} s",
    )
    c.value("ks_design", ks_d, "{:.2f}")
    c.value("back_design", back[1.0], "{:.3f}")
    c.value("back_design_low", back[0.95], "{:.3f}")
    # the robot: the same law per axis, but the tanh pulse is still at half amplitude at te and s lags the reference
    robot = load("paper")
    metrics, res = pulse_experiment(40.0, robot=robot)
    pulse = paper_pulse(40.0)
    t_off = pulse_off(pulse)
    i_end = int(np.searchsorted(res.t, pulse.end - 1e-12))
    i_off = int(np.searchsorted(res.t, t_off - 1e-12))
    x_end, x_off = float(abs(res.x[i_end, 0])), float(abs(res.x[i_off, 0]))
    ks = VPPGains().ks
    back_abs = pulse.end + (metrics.back_to_nominal_s if metrics.back_to_nominal_s is not None else math.nan)
    t_pred_end, t_pred = return_time(x_end, ks), return_time(x_off, ks)
    t_meas = back_abs - float(res.t[i_off])
    lag = t_meas - t_pred
    sel = (res.t > t_off + 0.2) & (np.abs(res.x[:, 0]) > 1.5)
    rate = -float(np.polyfit(res.t[sel], np.log(np.abs(res.x[sel, 0])), 1)[0])
    lam = np.linalg.eigvalsh(robot.Mp(res.q[i_off]))
    kv = VPPGains().kv
    c.claim(
        x_off > 1.0 and 0.0 < lag < 0.1 and abs(rate / ks - 1.0) < 0.02,
        f"robot, 40 N: at te = {pulse.end:.2f} s the pulse is at {pulse.magnitude(pulse.end) / 40.0:.0%} (|x_x| = {x_end:.1f},"
        f" ln|x|/ks = {t_pred_end:.3f} s); below 1 % at {t_off:.3f} s: |x_x| = {x_off:.1f}, predicted {t_pred:.3f} s,"
        f" measured {t_meas:.3f} s (lag {1e3 * lag:.0f} ms); ln|x_x| then falls at {rate:.2f} 1/s (ks = {ks:g})",
    )
    c.value("x_te", x_end, "{:.1f}")
    c.value("t_pred_te", t_pred_end, "{:.3f}")
    c.value("t_off", t_off, "{:.3f}")
    c.value("x_off", x_off, "{:.1f}")
    c.value("t_pred", t_pred, "{:.3f}")
    c.value("t_meas", t_meas, "{:.3f}")
    c.value("t_meas_te", metrics.back_to_nominal_s if metrics.back_to_nominal_s is not None else math.nan, "{:.3f}")
    c.value("lag_ms", 1e3 * lag, "{:.0f}")
    c.value("rate", rate, "{:.2f}")
    c.value("s_off", float(res.s[i_off, 0]), "{:.2f}")
    # these are 1 kHz numbers: with continuous-time control the same pulse carries x a little less far
    m_ct, res_ct = pulse_experiment(40.0, robot=robot, config=SimConfig(control_dt=2.5e-4, substeps=1, integrator="rk4", continuous=True))
    x_off_ct = float(abs(np.interp(t_off, res_ct.t, res_ct.x[:, 0])))
    drop = 1.0 - x_off_ct / x_off
    c.claim(
        0.0 < drop < 0.05,
        f"continuous-time control: |x_x| = {x_off_ct:.1f} at the push's end, {100 * drop:.1f} % below the 1 kHz run's {x_off:.1f}",
    )
    c.value("x_off_ct", x_off_ct, "{:.1f}")
    c.value("x_off_drop_pct", 100 * drop, "{:.1f}")
    c.value("tau_lo_ms", 1e3 * float(lam[0]) / kv, "{:.0f}")
    c.value("tau_hi_ms", 1e3 * float(lam[-1]) / kv, "{:.0f}")
    for ex in EXERCISES:  # the exercises' answers, which the text's answers quote
        c.value(ex.key, ex.value, "{:.4g}")
    return c.done()


def figures() -> dict[str, Figure]:
    """l05_return.png: the robot's ln|x_x| after a 40 N pulse, the pulse, and the prediction from te and from the push's end."""
    robot = load("paper")
    _, res = pulse_experiment(40.0, robot=robot)
    pulse = paper_pulse(40.0)
    ks = VPPGains().ks
    fig = Figure(figsize=(6.6, 3.2), layout="constrained")
    ax = fig.subplots()
    ax.plot(res.t, np.log(np.maximum(np.abs(res.x[:, 0]), 1e-3)), label="ln|x_x| (run)")
    for t0, style, name in ((pulse.end, ":", "from te (pulse at 50 %)"), (pulse_off(pulse), "--", "from the push's end (1 %)")):
        i = int(np.searchsorted(res.t, t0 - 1e-12))
        tt = res.t[res.t >= t0]
        ax.plot(tt, math.log(abs(res.x[i, 0])) - ks * (tt - t0), style, label="ln|x(t0)| - ks (t - t0), " + name)
    ax.axhline(0.0, color="k", lw=0.7)
    tw = ax.twinx()
    tw.plot(res.t, [pulse.magnitude(float(t)) for t in res.t], color="C3", lw=0.8)
    tw.set_ylabel("pulse [N]", color="C3")
    ax.set_xlim(0.85, 2.2)
    ax.set_ylim(-2.5, 5.0)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("ln|x_x|")
    ax.set_title("the way back after the paper's 40 N pulse", fontsize=10)
    ax.legend(fontsize=7, loc="upper right")
    return {"l05_return.png": fig}


def build(page: Page) -> None:
    gui = page.gui
    robot = load("paper")
    with page.folder("Scalar system: a push d = A for 0.3 <= t < te"):
        amp = gui.add_slider("A [m/s]", min=0.0, max=3.0, step=0.05, initial_value=1.0)
        te_s = gui.add_slider("te [s]", min=0.32, max=0.6, step=0.01, initial_value=0.4)
        ks_s = gui.add_slider("ks [1/s]", min=1.0, max=20.0, step=0.5, initial_value=5.0)
        readout = page.readout()
    p_s = page.plot("ln|x|: after te it falls on the line ln|x(te)| - ks (t - te)", ["ln|x|", "prediction", "ln 1 = 0 (edge of D)"])

    def update_scalar() -> None:
        a, te, ks = float(amp.value), float(te_s.value), float(ks_s.value)
        t_end = te + 0.3 + math.log(1.0 + a / (ks * FUNNEL.rho_inf)) / ks
        run = simulate_scalar(push(a, T0, te), 0.0, t_end, FUNNEL, k=K, ks=ks, max_step=1e-3, n_out=int(t_end / 1e-3) + 1)
        i = int(np.searchsorted(run.t, te - 1e-12))
        x_te = float(run.x[i])
        lnx = np.log(np.maximum(np.abs(run.x), 1e-6))
        if abs(x_te) >= 1.0:
            pred = np.where(run.t >= te, math.log(abs(x_te)) - ks * (run.t - te), np.nan)
            after = np.flatnonzero((run.t > te) & (np.abs(run.x) < 1.0))
            measured = f"{1e3 * (run.t[after[0]] - te):.0f} ms" if after.size else "later than the plot"
            readout.content = (
                f"|x(te)| = {abs(x_te):.1f}: back in the funnel after {measured}; ln|x(te)|/ks = {1e3 * return_time(x_te, ks):.0f} ms"
            )
        else:
            pred = np.full(run.t.size, np.nan)
            readout.content = (
                f"|x(te)| = {abs(x_te):.2f} < 1: the push did not leave the funnel (A <= pi k/4 = {math.pi * K / 4:.3f} m/s holds it)"
            )
        p_s.update(run.t, lnx, pred, np.zeros(run.t.size))

    page.recompute(update_scalar, [amp, te_s, ks_s])

    with page.folder("The robot: the paper's pulse along x"):
        fe = gui.add_slider("FE [N]", min=5.0, max=80.0, step=1.0, initial_value=40.0)
        robot_readout = page.readout()
    p_r = page.plot("robot: ln|x_x| and the scalar prediction", ["ln|x_x|", "prediction"])
    arm = page.arm(robot)
    arm.show(robot.ik(robot.spec.start))

    def update_robot() -> None:
        m, res = pulse_experiment(float(fe.value), robot=robot)
        pulse = paper_pulse(float(fe.value))
        i = int(np.searchsorted(res.t, pulse.end - 1e-12))
        x_te = float(abs(res.x[i, 0]))
        lnx = np.log(np.maximum(np.abs(res.x[:, 0]), 1e-6))
        if x_te >= 1.0:
            pred = np.where(res.t >= pulse.end, math.log(x_te) - 5.0 * (res.t - pulse.end), np.nan)
            robot_readout.content = f"|x_x(te)| = {x_te:.1f}: predicted return {return_time(x_te, 5.0):.3f} s, measured " + (
                f"{m.back_to_nominal_s:.3f} s after the pulse" if m.back_to_nominal_s is not None else "not back by the end of the run"
            )
        else:
            pred = np.full(res.t.size, np.nan)
            robot_readout.content = f"|x_x(te)| = {x_te:.2f}: " + (
                "nominal throughout" if m.nominal else "left and came back during the pulse"
            )
        p_r.update(res.t, lnx, pred)
        arm.play(res.t, res.q)

    page.recompute(update_robot, [fe])


def replays() -> tuple[Replay, ...]:
    """What the static site replays beside this text: the paper's 40 N pulse run (lessons.reproduction)."""
    from lessons.reproduction import FIG5

    return (FIG5,)


def main(argv: Sequence[str] | None = None) -> int:
    return lesson_main(sys.modules[__name__], argv)


if __name__ == "__main__":
    raise SystemExit(main())
