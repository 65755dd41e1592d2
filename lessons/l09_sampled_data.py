"""Lesson 9 — Sampled data: the control rate. The zero-order-hold loop, the mode that goes unstable, critical k and rate."""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import NullFormatter

from lessons._between import SEED, SEEDED_SECONDS, TRACE_SECONDS, TRACE_SUBSTEPS, between_figure, envelope, measured_growth, seeded, traced
from lessons.exercises import Exercise
from lessons.kit import Claims, Page, lesson_main
from lessons.l02_barrier import attempt
from vpp.controllers import VPPGains
from vpp.errors import FunnelViolation, SimulationDiverged
from vpp.experiments import is_nominal
from vpp.performance import Performance
from vpp.robot import Robot, load
from vpp.sampling import zoh_stability
from vpp.simulation import SimConfig, run
from vpp.task_inertia import lambda_min_along_task, task_lambdas
from vpp.trajectory import paper_trajectory
from vpp.zoh_loop import funnel_rate, mode_radii, vpp_critical_k, vpp_critical_rate_hz, zoh_map

if TYPE_CHECKING:
    from lessons.shown import Replay

NUMBER = 9
TITLE = "Sampled data: the control rate"
MARKDOWN = "09_sampled_data.md"

RATES_HZ = (2000, 1000, 700, 575, 570, 500, 200, 100, 50)
PLANT_STEPS = (1e-3, 5e-4, 2.5e-4)
"""Plant integration steps [s] over which step-sensitive numbers are quoted (as a range, or once converged)."""

U_NOMINAL = 10.0
"""About the largest |u| [N m] of the paper's task without push at 1 kHz (checked in :func:`check`)."""

SEED_DIES = 1e-5
"""A seeded perturbation has died out when max||x|| at the end is below this fraction of its value after the seed."""

HOLD = 6.0
"""No-push runs for the stability verdicts last this long [s]: the task (3 s), then 3 s holding its end pose."""


def leaves(robot: Robot, gains: VPPGains, hz: float) -> tuple[bool, float]:
    """(the no-push run leaves the funnel after 0.5 s or diverges, max|x| after 0.5 s): the simulated verdict of the sampled loop."""
    config = SimConfig(control_dt=1.0 / hz, substeps=max(1, int(round(1000.0 / hz))))
    try:
        res = run(HOLD, robot, "vpp", gains=gains, config=config)
    except (SimulationDiverged, FunnelViolation):
        return True, math.inf
    after = res.t >= 0.5
    x = float(np.max(np.abs(res.x[after])))
    return x >= 1.0, x


def loop_radii(gains: VPPGains, hz: float, lams: np.ndarray, perf: Performance | None = None) -> np.ndarray:
    """|z| of the 2-state loop of each eigenvalue of Mp (the decoupled blocks of the one-period map)."""
    p = perf if perf is not None else Performance()
    a = funnel_rate(gains, p)
    b = gains.kv / lams
    return mode_radii(-a * b, -(a + b), 1.0 / hz)


def _lam_min(at: int) -> float:
    """lambda_min(Mp) [kg] at pose ``at`` of the task (0: its start, -1: its end)."""
    return float(lambda_min_along_task(load("paper"))[1][at])


EXERCISES = (
    Exercise(
        "l09_rate_start",
        "The critical control rate in Hz at the pose of the desired start p_d(0) (lambda_min = 0.219 kg) with Kv = 40 N s/m,"
        " k = 0.4 m/s, ks = 5 1/s:",
        lambda: vpp_critical_rate_hz(VPPGains(kv=40.0), Performance(), _lam_min(0)),
        tol=1.0,
        unit="Hz",
        hint="f_c = (a + Kv/lambda)/2 with a = ks + k pi^2/(4 rho_inf)",
    ),
    Exercise(
        "l09_design_rate",
        "The lowest control rate in Hz for k = 0.4 m/s, ks = 5 1/s, Kv = 60 N s/m on this task (lambda_min = 0.195 kg):",
        lambda: vpp_critical_rate_hz(VPPGains(k=0.4, kv=60.0), Performance(), _lam_min(-1)),
        tol=2.0,
        unit="Hz",
        hint="the light direction binds: Kv/lambda_min doubles with Kv",
    ),
    Exercise(
        "l09_k800",
        "The largest k in m/s the linearised loop allows at 800 Hz, with ks = 5 1/s, Kv = 30 N s/m, lambda_min = 0.195 kg:",
        lambda: vpp_critical_k(5.0, 30.0, Performance(), _lam_min(-1), 800.0) or math.nan,
        tol=0.005,
        unit="m/s",
        hint="k_c = (2 f - Kv/lambda_min - ks) rho_inf / h'(0), h'(0) = pi^2/4",
    ),
)


def model_growth(gains: VPPGains, hz: float, lam: float) -> float:
    """rate * ln|z| of the light direction's 2-state loop at the eigenvalue ``lam`` of Mp [1/s] (estimated; < 0: decays)."""
    return hz * math.log(float(loop_radii(gains, hz, np.array([lam]))[0]))


def check() -> list[str]:
    c = Claims("lesson 9")
    robot = load("paper")
    g = VPPGains()
    st = zoh_stability("vpp", robot, g, control_rate=1000.0)
    lams = task_lambdas(robot)
    lam_max = float(lams.max())
    # the spectral radius is the slow mode of the heavy direction: exp(-Kv dt / lam_max), whatever k
    slow = math.exp(-g.kv * 1e-3 / lam_max)
    c.claim(
        abs(st.spectral_radius - slow) < 1e-4,
        f"1 kHz: spectral radius {st.spectral_radius:.4f} = exp(-Kv dt / lam_max) = {slow:.4f} (lam_max = {lam_max:.2f} kg, computed"
        " independently): the heavy direction's velocity loop",
    )
    radii = [zoh_stability("vpp", robot, VPPGains(k=k)).spectral_radius for k in (0.4, 0.6, 0.7)]
    c.claim(max(radii) - min(radii) < 1e-5, "... the same at k = 0.4, 0.6 and 0.7: " + ", ".join(f"{r:.5f}" for r in radii))
    c.value("rad1000", st.spectral_radius, "{:.3f}")
    c.value("lam_max", lam_max, "{:.2f}")
    c.value("lam_min", st.lambda_min, "{:.3f}")
    c.value("funnel_rate", st.funnel_rate, "{:.0f}")
    c.value("velocity_rate", st.velocity_rate, "{:.0f}")
    c.value("slow_rate", g.kv / lam_max, "{:.1f}")
    assert st.critical_k is not None and st.critical_rate_hz is not None and st.critical_mode_abs is not None
    c.value("mode_abs", st.critical_mode_abs, "{:.3f}")
    c.value("mode_lam", st.critical_mode_lambda or math.nan, "{:.3f}")
    c.value("crit_k", st.critical_k, "{:.3f}")
    c.value("crit_rate", st.critical_rate_hz, "{:.0f}")
    c.value("adt", st.funnel_rate * 1e-3, "{:.2f}")
    c.value("adt500", st.funnel_rate / 500.0, "{:.2f}")
    # the boundary in closed form: per eigen-direction 1 + tr Phi + det Phi = 4 - 2 dt (a + Kv/lambda), Phi built numerically
    a = st.funnel_rate
    worst = 0.0
    for lam in lams:
        b = g.kv / float(lam)
        phi = zoh_map(np.array([[-a * b]]), np.array([[-(a + b)]]), 1e-3)
        jury = 1.0 + float(np.trace(phi)) + float(np.linalg.det(phi))
        worst = max(worst, abs(jury - (4.0 - 2e-3 * (a + b))))
    c.claim(
        worst < 1e-9,
        f"1 + tr Phi + det Phi = 4 - 2 dt (a + Kv/lambda) at all {lams.size} eigenvalues of the task (max deviation {worst:.1e})",
    )
    rate_formula = vpp_critical_rate_hz(g, Performance(), st.lambda_min)
    k_formula = vpp_critical_k(g.ks, g.kv, Performance(), st.lambda_min, 1000.0)
    c.claim(
        k_formula is not None and abs(rate_formula / st.critical_rate_hz - 1.0) < 1e-4 and abs(k_formula / st.critical_k - 1.0) < 1e-4,
        f"closed form: critical rate (a + Kv/lambda_min)/2 = {rate_formula:.2f} Hz, critical k = {k_formula or math.nan:.4f} m/s;"
        f" bisected on the full 6-state map: {st.critical_rate_hz:.2f} Hz, {st.critical_k:.4f} m/s (agree to 1e-4)",
    )
    c.value("crit_rate_formula", rate_formula, "{:.1f}")
    c.value("kv_over_lam", g.kv / st.lambda_min, "{:.1f}")
    c.value("k800", vpp_critical_k(g.ks, g.kv, Performance(), st.lambda_min, 800.0) or math.nan, "{:.3f}")
    # at the critical rate the failing root is z = -1 with the eigenvector (e, e') = (0, 1): zero position at every sample
    lam_end = st.lambda_min
    b_end = g.kv / lam_end
    w_c, v_c = np.linalg.eig(zoh_map(np.array([[-a * b_end]]), np.array([[-(a + b_end)]]), 1.0 / rate_formula))
    i_c = int(np.argmin(w_c.real))
    vec = v_c[:, i_c].real / v_c[1, i_c].real
    c.claim(
        abs(w_c[i_c].real + 1.0) < 1e-9 and abs(vec[0]) < 1e-9,
        f"at f_c = {rate_formula:.2f} Hz the light direction's root is {w_c[i_c].real:.9f} with eigenvector (e, e') = ({vec[0]:.1e}, 1)",
    )
    # between samples along that mode: e(t) = e_k + e'_k t + (held acceleration) t^2/2, peak against the sampled |e_k|
    dt570 = 1.0 / 570.0
    w5, v5 = np.linalg.eig(zoh_map(np.array([[-a * b_end]]), np.array([[-(a + b_end)]]), dt570))
    i5 = int(np.argmin(w5.real))
    ek, vk = (float(z) for z in v5[:, i5].real)
    tt = np.linspace(0.0, dt570, 4001)
    e_between = ek + vk * tt + 0.5 * (-(a + b_end) * vk - a * b_end * ek) * tt**2
    ratio_between = float(np.max(np.abs(e_between))) / abs(ek)
    c.claim(
        abs(ratio_between / abs(vk * dt570 / (4.0 * ek)) - 1.0) < 0.01,
        f"570 Hz, the unstable mode (z = {w5[i5].real:.4f}): between samples max|e(t)| = {ratio_between:.1f} |e_k|, and"
        f" e'_k dt/4 = {abs(vk * dt570 / (4.0 * ek)):.1f} |e_k| (within 1 %):"
        f" the samples see a position almost {ratio_between:.0f}x too small",
    )
    c.value("between_ratio", ratio_between, "{:.0f}")
    c.value("z570", float(w5[i5].real), "{:.3f}")
    # the light direction's two roots at 1 kHz: the one that reaches -1 at k_c is the negative one, not the |z| reported
    roots = np.sort(np.linalg.eigvals(zoh_map(np.array([[-a * b_end]]), np.array([[-(a + b_end)]]), 1e-3)).real)
    a_c = funnel_rate(VPPGains(k=st.critical_k), Performance())
    roots_c = np.sort(np.linalg.eigvals(zoh_map(np.array([[-a_c * b_end]]), np.array([[-(a_c + b_end)]]), 1e-3)).real)
    c.claim(
        abs(roots[1] - st.critical_mode_abs) < 1e-6 and abs(roots_c[0] + 1.0) < 1e-3 and abs(roots_c[1] - roots[1]) < 0.01,
        f"1 kHz, light direction: roots {roots[1]:.4f} (the |z| reported as the critical mode's) and {roots[0]:.4f}; at k_c"
        f" = {st.critical_k:.4f} they are {roots_c[1]:.4f} and {roots_c[0]:.4f}: the negative root is the one that reaches -1",
    )
    c.value("root_pos", float(roots[1]), "{:.3f}")
    c.value("root_neg", float(roots[0]), "{:.2f}")
    c.value("root_pos_c", float(roots_c[1]), "{:.3f}")
    # the slowest pole: inside the circle only above the heavy direction's own boundary, and the radius only above f_sw
    heavy_rate = (a + g.kv / lam_max) / 2.0

    def light_over_heavy(hz: float) -> float:
        return float(loop_radii(g, hz, np.array([lam_end]))[0] - loop_radii(g, hz, np.array([lam_max]))[0])

    from scipy.optimize import brentq

    f_switch = float(brentq(light_over_heavy, rate_formula * (1 + 1e-9), 1000.0, xtol=1e-6))
    c.claim(
        float(loop_radii(g, 0.99 * heavy_rate, np.array([lam_max]))[0])
        > 1.0
        > float(loop_radii(g, 1.01 * heavy_rate, np.array([lam_max]))[0]),
        f"the heavy direction's own loop leaves the circle below (a + Kv/lam_max)/2 = {heavy_rate:.1f} Hz; the spectral radius is its"
        f" slow pole only above {f_switch:.2f} Hz (below, down to f_c = {rate_formula:.2f} Hz, the light direction's negative root)",
    )
    c.value("heavy_rate", heavy_rate, "{:.0f}")
    c.value("switch_rate", f_switch, "{:.0f}")
    # the boundary moves along the task with lambda_min(Mp)
    t_task, lam_task = lambda_min_along_task(robot)
    i_top = int(np.argmax(lam_task))
    c.value("lam_start", float(lam_task[0]), "{:.3f}")
    c.value("lam_top", float(lam_task[i_top]), "{:.3f}")
    c.value("t_top", float(t_task[i_top]), "{:.1f}")
    c.value("lam_end", float(lam_task[-1]), "{:.3f}")
    for key, lam in (("start", lam_task[0]), ("top", lam_task[i_top]), ("end", lam_task[-1])):
        c.value(f"rate_{key}", vpp_critical_rate_hz(g, Performance(), float(lam)), "{:.0f}")
    lam_570 = g.kv / (2.0 * 570.0 - a)
    c.value("lam_570", lam_570, "{:.3f}")
    c.claim(
        float(lam_task[-1]) < lam_570 < float(lam_task[0]) and abs(float(lam_task[-1]) - st.lambda_min) < 1e-12,
        f"at 570 Hz only poses with lambda_min < Kv/(2 rate - a) = {lam_570:.4f} kg are unstable: not the start ({lam_task[0]:.4f}),"
        f" the end ({lam_task[-1]:.4f} kg, the task's smallest)",
    )
    # between the control instants: the growth of the unstable mode, model (rate ln|z| at the held end pose) against the run
    t_end = paper_trajectory(robot).T
    growth_cases = (("570", g, 570.0), ("k101", VPPGains(k=1.01 * st.critical_k), 1000.0))
    for tag, gg, hz in growth_cases:
        res, tr = traced(gg.k, gg.kv, hz)
        model = model_growth(gg, hz, float(lam_task[-1]))
        meas, w0, w1 = measured_growth(tr, t_end)
        c.claim(
            model > 0.0 and math.isfinite(meas) and abs(meas / model - 1.0) < 0.01,
            f"{hz:.0f} Hz, k = {gg.k:.4f}: the mode grows at {meas:.3f} 1/s in the run (plant after every step, fitted over"
            f" {w0:.2f}-{w1:.2f} s), the model predicts {model:.3f} 1/s (within 1 %)",
        )
        c.value(f"grow_{tag}", meas, "{:.2f}")
        c.value(f"grow_{tag}_model", model, "{:.2f}")
        c.value(f"grow_{tag}_w0", w0, "{:.1f}")
        c.value(f"grow_{tag}_w1", w1, "{:.1f}")
    # nothing grows on the stable side: a seeded perturbation dies out (and the same test fails where the loop is unstable)
    dies = []
    for gg, hz in ((g, 575.0), (VPPGains(k=0.97 * st.critical_k), 1000.0), (g, 1000.0)):
        peak, late = seeded(gg.k, gg.kv, hz)
        model = model_growth(gg, hz, float(lam_task[-1]))
        dies.append(late / peak)
        c.claim(
            model < 0.0 and late < SEED_DIES * peak,
            f"{hz:.0f} Hz, k = {gg.k:.4f}: model rate {model:.2f} 1/s < 0; seeded with {SEED.amplitude:g} N for"
            f" {1e3 * SEED.width:.0f} ms at t = {SEED.start:g} s, max||x|| falls from {peak:.1e} to {late:.1e} by t = {SEEDED_SECONDS:g} s:"
            " nothing grows",
        )
    peak570, late570 = seeded(g.k, g.kv, 570.0)
    c.claim(
        late570 > 1e3 * SEED_DIES * peak570,
        f"the same seeded test at 570 Hz fails, as it must: max||x|| {peak570:.1e} after the seed, {late570:.1e} at the end",
    )
    c.value("seed_dies_max", max(dies), "{:.0e}")
    c.value("seed_570", late570 / peak570, "{:.2f}")
    # what the samples hide at 570 Hz: period-2 oscillation, sampled |x| small, |x| between samples large
    res570, tr570 = traced(g.k, g.kv, 570.0)
    last = tr570.t >= TRACE_SECONDS - 1.0
    x_inst = float(np.max(np.abs(res570.x[res570.t >= TRACE_SECONDS - 1.0])))
    x_betw = float(np.max(np.abs(tr570.x[last])))
    speed = float(np.max(np.linalg.norm(tr570.p_dot[last], axis=1)))
    u1 = float(np.max(np.abs(res570.u[res570.t >= TRACE_SECONDS - 1.0, 0])))
    # what the samples read instead: split x at the instants into the mean of two neighbours (slow) and half their jump
    xs = res570.x[res570.t >= TRACE_SECONDS - 1.0]
    slow_part = float(np.max(np.abs(0.5 * (xs[1:] + xs[:-1]))))
    alternating = float(np.max(np.abs(0.5 * (xs[1:] - xs[:-1]))))
    c.claim(
        alternating < 0.2 * slow_part and alternating < 0.02 * x_betw,
        f"570 Hz, last second, at the instants: the slowly varying part of x (mean of two neighbouring samples) up to"
        f" {slow_part:.4f}, the alternating part (half their jump) up to {alternating:.4f}: the samples read the offset, not the mode",
    )
    c.value("x570_slow", slow_part, "{:.3f}")
    c.value("x570_alt", alternating, "{:.4f}")
    res1k, tr1k = traced(g.k, g.kv, 1000.0)
    c.claim(
        x_betw > 10.0 * x_inst and not bool(res570.mode.any()) and x_betw < 1.0,
        f"570 Hz, last second: max|x_i| at the control instants {x_inst:.3f}, between them {x_betw:.3f} (plant after every step);"
        f" end effector up to {speed:.2f} m/s, joint 1 up to {u1:.0f} N m; read at the instants the run never leaves the funnel",
    )
    x1k_inst = float(np.max(np.abs(res1k.x)))
    x1k_betw = float(np.max(np.abs(tr1k.x)))
    c.claim(
        abs(x1k_betw - x1k_inst) < 1e-3 * x1k_inst,
        f"1 kHz: max|x_i| {x1k_inst:.4f} at the instants, {x1k_betw:.4f} between them (the initial error): nothing hidden;"
        f" end effector up to {tr1k.max_speed_m_per_s:.2f} m/s (the task's own speed)",
    )
    c.value("x570_inst", x_inst, "{:.3f}")
    c.value("x570_betw", x_betw, "{:.2f}")
    c.value("v570", speed, "{:.1f}")
    c.value("u570", u1, "{:.0f}")
    # how fragile the bounded picture is: a few Hz lower the same no-push run leaves the funnel at the samples
    for hz in (565.0, 560.0):
        r_low, _ = traced(g.k, g.kv, hz)
        after_task = r_low.t >= t_end
        x_low = float(np.max(np.abs(r_low.x[after_task])))
        out_at = float(r_low.t[int(np.argmax(np.any(r_low.mode, axis=1)))]) if bool(r_low.mode.any()) else math.nan
        c.claim(
            x_low > 1.0 and bool(r_low.mode.any()),
            f"{hz:.0f} Hz, no push: at the control instants max|x_i| = {x_low:.1f} after the task;"
            f" it leaves the funnel at t = {out_at:.2f} s",
        )
        c.value(f"x{hz:.0f}_inst", x_low, "{:.0f}")
        c.value(f"out{hz:.0f}_t", out_at, "{:.1f}")
    c.value("x1k_inst", x1k_inst, "{:.4f}")
    c.value("x1k_betw", x1k_betw, "{:.4f}")
    c.value("v1k", tr1k.max_speed_m_per_s, "{:.2f}")
    st500 = zoh_stability("vpp", robot, g, control_rate=500.0)
    c.value("rad500", st500.spectral_radius, "{:.2f}")
    c.claim(
        st500.funnel_rate / 500.0 < 2.0 and not st500.stable,
        f"500 Hz: a dt = {st500.funnel_rate / 500.0:.2f} < 2 (the funnel loop alone would be stable), radius {st500.spectral_radius:.2f}",
    )
    nominal_run, _ = attempt("vpp", 0.0, 1000, robot)
    u_nom = float(np.max(np.linalg.norm(nominal_run.u, axis=1)))
    c.claim(u_nom < 20.0, f"no push, 1 kHz: peak |u| = {u_nom:.2f} N m (the task's own torque)")
    c.value("u_nom", u_nom, "{:.1f}")
    c.value("u_nom_int", u_nom, "{:.0f}")
    # no push at 500 Hz and 100 Hz over plant steps: the barrier fails, VPP leaves the funnel with huge torques
    for hz in (500, 100):
        t_fail, e_max, u_max, out = [], [], [], []
        for pdt in PLANT_STEPS:
            ppc, fp = attempt("ppc", 0.0, hz, robot, plant_dt=pdt)
            vpp, fv = attempt("vpp", 0.0, hz, robot, plant_dt=pdt)
            c.claim(
                fp is not None and fp.startswith("FunnelViolation") and fv is None and bool(vpp.mode.any()),
                f"no push, {hz} Hz, plant step {pdt * 1e3:g} ms: the barrier raises FunnelViolation at t = {ppc.t[-1]:.3f} s;"
                f" VPP leaves the funnel (max|e| = {1e3 * np.max(np.abs(vpp.e)):.1f} mm,"
                f" peak |u| = {np.max(np.linalg.norm(vpp.u, axis=1)):.0f} N m)",
            )
            t_fail.append(float(ppc.t[-1]))
            e_max.append(1e3 * float(np.max(np.abs(vpp.e))))
            u_max.append(float(np.max(np.linalg.norm(vpp.u, axis=1))))
            out.append(100.0 * float(np.mean(np.any(vpp.mode, axis=1))))
        c.value(f"t{hz}_lo", min(t_fail), "{:.2f}")
        c.value(f"t{hz}_hi", max(t_fail), "{:.2f}")
        c.value(f"e{hz}_lo", min(e_max), "{:.0f}")
        c.value(f"e{hz}_hi", max(e_max), "{:.0f}")
        c.value(f"u{hz}_lo", min(u_max) / 1e3, "{:.1f}")
        c.value(f"u{hz}_hi", max(u_max) / 1e3, "{:.1f}")
        c.value(f"out{hz}", min(out), "{:.0f}")
        c.value(f"e{hz}_fine", e_max[-1], "{:.0f}")
        c.value(f"u{hz}_fine", u_max[-1], "{:.0f}")
        if hz == 100:
            c.claim(
                abs(e_max[-1] - e_max[-2]) < 1.0 and abs(u_max[-1] - u_max[-2]) < 1.0,
                f"100 Hz: VPP's max|e| converged at plant steps 0.5 and 0.25 ms ({e_max[-2]:.1f}, {e_max[-1]:.1f} mm;"
                f" {e_max[0]:.1f} mm at 1 ms)",
            )
        c.claim(
            min(u_max) > 10.0 * u_nom,
            f"{hz} Hz: VPP's peak torque {min(u_max):.0f}-{max(u_max):.0f} N m over the plant steps, more than 10x the"
            f" {u_nom:.1f} N m of the task at 1 kHz: not a usable loop",
        )
    for pdt in PLANT_STEPS:
        vpp50, f50 = attempt("vpp", 0.0, 50, robot, plant_dt=pdt)
        c.claim(
            f50 is not None and f50.startswith("SimulationDiverged"),
            f"no push, 50 Hz, plant step {pdt * 1e3:g} ms: VPP diverges at t = {vpp50.t[-1]:.2f} s",
        )
        c.value("t50_vpp", float(vpp50.t[-1]), "{:.2f}")
    # the design exercise: hold a sustained 15 N push at 1 kHz with a stable sampled loop
    design = VPPGains(k=0.4, kv=60.0)
    sd = zoh_stability("vpp", robot, design, control_rate=1000.0)
    held = is_nominal(15.0, robot=robot, gains=design, pulse_duration=1.0)
    paper_held = is_nominal(15.0, robot=robot, gains=g, pulse_duration=1.0)
    design_leaves, x_design = leaves(robot, design, 1000.0)
    c.claim(
        sd.stable
        and sd.critical_k is not None
        and design.k < sd.critical_k
        and held
        and not paper_held
        and not design_leaves
        and design.kv * math.pi * design.k / 4 > 15.0,
        f"design Kv = 60, k = 0.4: Kv pi k/4 = {design.kv * math.pi * design.k / 4:.2f} N > 15 N, critical_k at 1 kHz"
        f" {sd.critical_k:.3f} > 0.4 (radius {sd.spectral_radius:.3f}); simulated: no growth without push (max|x| = {x_design:.2f}),"
        " a 15 N push held 1 s stays nominal; the paper's Kv = 30 leaves the funnel under it",
    )
    c.value("design_level", design.kv * math.pi * design.k / 4, "{:.2f}")
    c.value("design_crit_k", sd.critical_k or math.nan, "{:.3f}")
    c.value("design_rate", sd.critical_rate_hz or math.nan, "{:.0f}")
    c.value("k07_level", g.kv * math.pi * 0.7 / 4, "{:.1f}")
    c.value("k07_margin", 100.0 * (st.critical_k - 0.7) / st.critical_k, "{:.0f}")
    for ex in EXERCISES:  # the exercises' answers, which the text's answers quote
        c.value(ex.key, ex.value, "{:.4g}")
    return c.done()


def figures() -> dict[str, Figure]:
    """l09_margins.png: |z| of the light and heavy directions' loops against k at 1 kHz; the largest |z| against the rate."""
    robot = load("paper")
    lams = task_lambdas(robot)
    lo, hi = float(lams.min()), float(lams.max())
    g = VPPGains()
    st = zoh_stability("vpp", robot, g)
    fig = Figure(figsize=(7.4, 3.0), layout="constrained")
    ax1, ax2 = fig.subplots(1, 2)
    ks = np.linspace(0.05, 1.0, 300)
    for lam, name in ((lo, f"light direction, lambda = {lo:.3f} kg"), (hi, f"heavy direction, lambda = {hi:.2f} kg")):
        ax1.plot(ks, [float(loop_radii(VPPGains(k=float(k)), 1000.0, np.array([lam]))[0]) for k in ks], label=name)
    ax1.axhline(1.0, color="k", lw=0.7)
    if st.critical_k is not None:
        ax1.axvline(st.critical_k, color="C3", ls="--", lw=0.8, label=f"critical k = {st.critical_k:.3f}")
    ax1.axvline(g.k, color="0.5", ls=":", lw=0.8, label="the paper's k = 0.4")
    ax1.set_xlabel("k [m/s]")
    ax1.set_ylabel("|z| of the loop")
    ax1.set_title("1 kHz: which mode goes unstable", fontsize=9)
    ax1.legend(fontsize=6.5)
    rates = np.geomspace(200.0, 5000.0, 200)
    ax2.semilogx(rates, [float(np.max(loop_radii(g, float(r), lams))) for r in rates])
    ax2.axhline(1.0, color="k", lw=0.7)
    if st.critical_rate_hz is not None:
        ax2.axvline(st.critical_rate_hz, color="C3", ls="--", lw=0.8, label=f"critical rate = {st.critical_rate_hz:.0f} Hz")
    ax2.axvline(1000.0, color="0.5", ls=":", lw=0.8, label="1 kHz")
    ax2.set_ylim(0.8, 1.6)
    ax2.xaxis.set_minor_formatter(NullFormatter())
    ax2.set_xlabel("control rate [Hz]")
    ax2.set_ylabel("largest |z| over the task")
    ax2.set_title("the paper's gains: the rate it needs", fontsize=9)
    ax2.legend(fontsize=6.5)
    return {"l09_margins.png": fig, "l09_between.png": between_figure(robot, g, lambda lam: model_growth(g, 570.0, lam))}


def build(page: Page) -> None:
    robot = load("paper")
    gui = page.gui
    with page.folder("Gains and the control rate"):
        k_s = gui.add_slider("k [m/s]", min=0.05, max=1.0, step=0.01, initial_value=0.4)
        kv_s = gui.add_slider("Kv [N s/m]", min=5.0, max=100.0, step=1.0, initial_value=30.0)
        rate = gui.add_dropdown("control rate [Hz]", tuple(str(r) for r in RATES_HZ), initial_value="1000")
        amp = gui.add_slider("push FE [N]", min=0.0, max=60.0, step=0.5, initial_value=0.0)
        dur = gui.add_slider("push held [s] (0.1: the paper's pulse)", min=0.1, max=2.0, step=0.1, initial_value=1.0)
        readout = page.readout()
    p_x = page.plot("x_x = e_x / rho (clipped at +-3)", ["VPP", "log barrier"])
    p_u = page.plot("|u| joint torque [N m]", ["VPP", "log barrier"])
    p_b = page.plot(
        "VPP, no push, 8 s: log10 max||x|| per control period, between samples and at them", ["between samples", "at the instants"]
    )
    arm = page.arm(robot)
    arm.show(robot.ik(robot.spec.start))

    def update() -> None:
        hz = float(rate.value)
        g = VPPGains(k=float(k_s.value), kv=float(kv_s.value))
        vpp, fv = attempt("vpp", float(amp.value), hz, robot, gains=g, pulse_duration=float(dur.value))
        ppc, fp = attempt("ppc", float(amp.value), hz, robot, gains=g, pulse_duration=float(dur.value))
        t = vpp.t if vpp.t.size >= ppc.t.size else ppc.t

        def pad(a: np.ndarray) -> np.ndarray:
            out = np.full(t.size, np.nan)
            out[: a.size] = a
            return out

        p_x.update(t, pad(np.clip(vpp.x[:, 0], -3, 3)), pad(np.clip(ppc.x[:, 0], -3, 3)))
        p_u.update(t, pad(np.linalg.norm(vpp.u, axis=1)), pad(np.linalg.norm(ppc.u, axis=1)))
        st = zoh_stability("vpp", robot, g, control_rate=hz)
        lines = [
            f"linearised loop at {hz:.0f} Hz (estimated): spectral radius {st.spectral_radius:.3f} ("
            + ("stable" if st.stable else "**unstable**")
            + f"); critical mode |z| = **{st.critical_mode_abs:.3f}**"
            + (f", critical k = **{st.critical_k:.3f}** m/s" if st.critical_k is not None else "")
            + (f", critical rate = **{st.critical_rate_hz:.0f} Hz**" if st.critical_rate_hz is not None else "")
        ]
        for name, res, fail in (("VPP", vpp, fv), ("log barrier", ppc, fp)):
            if fail:
                lines.append(f"- **{name}** stopped at t = {res.t[-1]:.3f} s — {fail.split(':')[0]}")
            else:
                lines.append(
                    f"- **{name}** (measured) ran {res.t[-1]:.1f} s: "
                    + ("**nominal** throughout" if not res.mode.any() else "**left the funnel**")
                    + f"; max|x_x| = {np.max(np.abs(res.x[:, 0])):.2f},"
                    f" peak |u| = {np.max(np.linalg.norm(res.u, axis=1)):.0f} N m"
                )
        try:
            res_t, tr = traced(g.k, g.kv, hz)
        except (SimulationDiverged, FunnelViolation) as exc:
            lines.append(f"- no-push run with the plant traced between samples: stopped, {type(exc).__name__}")
        else:
            t_env, env = envelope(tr)
            inst = np.interp(t_env, res_t.t, np.linalg.norm(res_t.x, axis=1))
            p_b.update(t_env, np.log10(np.maximum(env, 1e-16)), np.log10(np.maximum(inst, 1e-16)))
            late = t_env >= TRACE_SECONDS - 1.0
            lines.append(
                f"- no push, the plant after every one of {TRACE_SUBSTEPS} steps a period (measured), last second: max||x||"
                f" **{np.max(env[late]):.3g}** between samples, {np.max(inst[late]):.3g} at the instants; the model's growth"
                f" rate at the end pose {model_growth(g, hz, float(lambda_min_along_task(robot)[1][-1])):.2f} 1/s"
            )
        readout.content = "\n".join(lines)
        arm.play(vpp.t, vpp.q)

    page.recompute(update, [k_s, kv_s, rate, amp, dur])


def replays() -> tuple[Replay, ...]:
    """What the static site replays beside this text: the paper's gains at 1 kHz and at 500 Hz, no push, both with a
    0.5 ms plant step (the 500 Hz figures are quoted at converged plant steps), made by lesson 2's :func:`attempt`."""
    from lessons.shown import Replay, Shown, pair, paper_robot, stopped_at, u_plot, x_plot

    def make() -> Shown:
        fast, _ = attempt("vpp", 0.0, 1000.0, paper_robot(), plant_dt=5e-4)
        slow, failure = attempt("vpp", 0.0, 500.0, paper_robot(), plant_dt=5e-4)
        stopped = stopped_at(slow, failure)
        runs = [("VPP at 1 kHz", fast), ("VPP at 500 Hz", slow)]
        end = "" if stopped is None else f"; the 500 Hz run stopped at t = {stopped:.3f} s, where it failed"
        return Shown(
            pair(runs, stopped, "vpp replay: the same law at 1 kHz and at 500 Hz, no push"),
            (
                x_plot("l09-x.svg", runs, note="; solid 1 kHz, dashed 500 Hz" + end),
                u_plot("l09-u.svg", runs, "The joint torques |u| [N m] of the law at the two control rates" + end + ".", log=True),
            ),
        )

    caption = (
        "No push: the same law and gains sampled at 1 kHz (solid) and at 500 Hz (translucent), below the critical rate lesson 9 "
        "computes; the slow loop shakes the arm out of its funnel by itself."
    )
    return (Replay("l09", "The paper's gains at 1 kHz and at 500 Hz", caption, make),)


def main(argv: Sequence[str] | None = None) -> int:
    return lesson_main(sys.modules[__name__], argv)


if __name__ == "__main__":
    raise SystemExit(main())
