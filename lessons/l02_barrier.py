"""Lesson 2 — Why not a barrier: the log-barrier version of this law (classical PPC) and how it fails (sampling: lesson 9)."""

from __future__ import annotations

import math
import sys
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.figure import Figure
from scipy.optimize import brentq

from lessons.exercises import Exercise
from lessons.kit import Claims, Page, lesson_main
from vpp.controllers import VPPGains
from vpp.errors import FunnelViolation, SimulationDiverged
from vpp.experiments import paper_pulse
from vpp.laws import make_controller
from vpp.pulse_metrics import pulse_metrics
from vpp.robot import Robot, load
from vpp.simulation import RunResult, SimConfig, Simulation
from vpp.transformation import h, ppc_epsilon

if TYPE_CHECKING:
    from lessons.shown import Replay

NUMBER = 2
TITLE = "Why not a barrier"
MARKDOWN = "02_barrier.md"


EXERCISES = (
    Exercise(
        "l02_x10",
        "At which |x| (a fraction of the funnel, no unit) is the barrier's slope eps'(x) twenty times the field's largest slope h'(0)?",
        lambda: brentq(lambda x: (float(ppc_epsilon(x + 1e-7)) - float(ppc_epsilon(x - 1e-7))) / 2e-7 - 20.0 * np.pi**2 / 4, 0.5, 0.999),
        tol=0.002,
        hint="eps'(x) = h'(0) / (1 - x^2)",
    ),
    Exercise(
        "l02_eps_half",
        "The barrier's transformed error at half the funnel, eps(0.5) = (pi^2/4) artanh(0.5) (a pure number, like x):",
        lambda: float(ppc_epsilon(0.5)),
        tol=0.005,
        hint="artanh(x) = ln((1 + x)/(1 - x)) / 2",
    ),
)


PLANT_STEPS = (1e-3, 5e-4, 2.5e-4)
"""Plant integration steps [s] over which step-sensitive numbers are quoted (a range, or a value once converged)."""
SWEEP_N = tuple(float(a) for a in range(44, 58, 2))
"""Pushes [N] swept around the barrier's first failure."""


def attempt(
    controller: str,
    amplitude: float,
    rate_hz: float,
    robot: Robot,
    duration: float = 3.0,
    plant_dt: float = 1e-3,
    gains: VPPGains | None = None,
    pulse_duration: float = 0.1,
) -> tuple[RunResult, str | None]:
    """Run the pulse experiment with 'vpp' or 'ppc'; return the run up to the failure (if any) and the error's text.

    The plant is integrated with a ``plant_dt`` (or finer) step whatever the control rate (RK3, the library's default).
    """
    dt = 1.0 / rate_hz
    config = SimConfig(control_dt=dt, substeps=max(1, int(round(dt / plant_dt))))
    pulse = paper_pulse(amplitude, "x", pulse_duration) if amplitude != 0.0 else None
    if pulse is not None:
        duration = max(duration, pulse.off + 0.5)
    law = make_controller(controller, gains if gains is not None else VPPGains())
    sim = Simulation(robot, law, disturbances=[pulse] if pulse else [], config=config, record=True)
    failure: str | None = None
    n = int(round(duration / dt))
    try:
        sim.step(n)
        records = [*sim.drain(), sim.probe()]
    except (FunnelViolation, SimulationDiverged) as exc:
        failure = f"{type(exc).__name__}: {exc}"
        records = sim.drain()
    return RunResult.from_records(records, wall_s=float("nan")), failure


def barrier_slopes(robot: Robot, x: float) -> tuple[float, float]:
    """The two controllers' reference velocities at one state with |x_i| = x on every axis, relative to the path's:
    (|p_r' - p_d'| of VPP, of the log-barrier version), measured through the library's controllers."""
    q = robot.ik(robot.spec.start)
    kin = robot.kinematics(q, np.zeros(3))
    rho = 1e-3
    e = x * rho
    ref = ([p - e for p in kin.p], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
    funnel = (rho, 0.0, 0.0)
    g = VPPGains()
    out = []
    for law in ("vpp", "ppc"):
        prd, _ = make_controller(law, g).reference(kin, ref, funnel)  # type: ignore[attr-defined]
        out.append(float(np.max(np.abs(prd))))
    return out[0], out[1]


def torque_jump(res: RunResult) -> tuple[float, float, float, bool]:
    """(t, |u| before, |u| after) at the largest one-sample change of |u|, and whether |x_i| crossed 1 there."""
    un = np.linalg.norm(res.u, axis=1)
    j = int(np.argmax(np.abs(np.diff(un))))
    crossed = bool(np.any(res.mode[j] != res.mode[j + 1]))
    return float(res.t[j]), float(un[j]), float(un[j + 1]), crossed


def check() -> list[str]:
    c = Claims("lesson 2")
    robot = load("paper")
    # the barrier, measured through the library: same action as the field near x = 0, unbounded near the edge
    v_small, p_small = barrier_slopes(robot, 0.01)
    c.claim(
        abs(p_small / v_small - 1.0) < 1e-3, f"near x = 0 both laws command the same velocity (|x| = 0.01: ratio {p_small / v_small:.5f})"
    )
    c.value("ratio_small", p_small / v_small, "{:.5f}")
    v_edge, p_edge = barrier_slopes(robot, 1.0 - 1e-6)
    c.claim(p_edge > 5.0 * v_edge, f"at |x| = 1 - 1e-6 the barrier commands {p_edge / v_edge:.1f}x the field's velocity")
    c.value("ratio_edge", p_edge / v_edge, "{:.1f}")
    # how the ratio is formed: both commands share the linear term ks e = ks rho x (alpha = 0 at rho = rho_inf)
    g0, rho_b, xe0 = VPPGains(), 1e-3, 1.0 - 1e-6
    lin = g0.ks * rho_b * xe0
    formed = (lin + g0.k * float(ppc_epsilon(xe0))) / (lin + g0.k * float(h(xe0)))
    c.claim(
        abs(formed / (p_edge / v_edge) - 1.0) < 1e-6,
        f"... = (ks rho x + k eps(x)) / (ks rho x + k h(x)) = {formed:.1f} at rho = 1 mm;"
        f" eps/h itself is {float(ppc_epsilon(xe0) / h(xe0)):.2e}",
    )
    c.value("eps_over_h", float(ppc_epsilon(xe0) / h(xe0)), "{:.1e}")
    c.value("eps_edge", float(ppc_epsilon(xe0)), "{:.1f}")
    d = 1e-9
    xe = 1.0 - 1e-6
    slope = float((ppc_epsilon(xe + d) - ppc_epsilon(xe - d)) / (2 * d))
    c.claim(slope > 1e5, f"eps'(1 - 1e-6) = {slope:.2e} by finite differences of the library's eps: the gain grows without bound")
    c.value("slope_edge", slope, "{:.1e}")
    outside = ppc_epsilon(np.array([1.0, -1.0, 1.5, -3.0]))
    c.claim(bool(np.all(np.isnan(outside))), "eps is undefined (NaN) for |x| >= 1")
    hx = h(np.linspace(-3.0, 3.0, 6001))
    c.claim(bool(np.all(np.isfinite(hx)) and np.max(np.abs(hx)) <= np.pi / 4 + 1e-15), "h is defined everywhere and |h| <= pi/4")

    # the exercise: how close to the edge is the barrier's slope ten times the field's largest slope?
    x10 = math.sqrt(0.9)
    d = 1e-7
    fd = float((ppc_epsilon(x10 + d) - ppc_epsilon(x10 - d)) / (2 * d))
    c.claim(
        abs(fd / (10.0 * np.pi**2 / 4) - 1.0) < 1e-6,
        f"exercise: eps'(x) = 10 h'(0) at x = sqrt(0.9) = {x10:.4f} (finite difference of the library's eps: {fd:.4f} = 10 pi^2/4)",
    )
    c.value("x10", x10, "{:.3f}")
    # 40 N at 1 kHz: VPP's peak torque is converged in the plant step, the barrier's is not (quoted as a range)
    u_ppc, x_ppc, u_vpp = [], [], []
    for pdt in PLANT_STEPS:
        ppc40, f2 = attempt("ppc", 40.0, 1000, robot, plant_dt=pdt)
        vpp40, f1 = attempt("vpp", 40.0, 1000, robot, plant_dt=pdt)
        c.claim(f1 is None and f2 is None, f"40 N at 1 kHz, plant step {pdt * 1e3:g} ms: both laws run to the end")
        u_ppc.append(float(np.max(np.linalg.norm(ppc40.u, axis=1))))
        x_ppc.append(float(np.max(np.abs(ppc40.x))))
        u_vpp.append(float(np.max(np.linalg.norm(vpp40.u, axis=1))))
        if pdt == PLANT_STEPS[0]:
            x_vpp = float(np.max(np.abs(vpp40.x)))
            tj, ub, ua, crossed = torque_jump(vpp40)
    c.claim(
        max(x_ppc) < 1.0,
        f"... the barrier keeps the 40 N pulse inside its funnel at every plant step, max|x| = {min(x_ppc):.3f}-{max(x_ppc):.3f}",
    )
    c.claim(
        min(u_ppc) > 3.0 * max(u_vpp) and (max(u_vpp) - min(u_vpp)) < 0.5,
        f"... at a price: peak |u| barrier {min(u_ppc):.0f}-{max(u_ppc):.0f} N m over plant steps 1, 0.5, 0.25 ms (not converged);"
        f" VPP {u_vpp[-1]:.1f} N m at every step (spread {max(u_vpp) - min(u_vpp):.3f} N m)",
    )
    c.value("x40_ppc", max(x_ppc), "{:.2f}")
    c.value("x40_vpp", x_vpp, "{:.0f}")
    c.value("u40_ppc_lo", min(u_ppc), "{:.0f}")
    c.value("u40_ppc_hi", max(u_ppc), "{:.0f}")
    c.value("u40_vpp", u_vpp[-1], "{:.0f}")
    c.claim(
        crossed and ub > 3.0 * ua,
        f"VPP's torque jumps where |x_i| crosses 1: |u| {ub:.0f} -> {ua:.0f} N m within one sample at t = {tj:.3f} s",
    )
    c.value("jump_before", ub, "{:.0f}")
    c.value("jump_after", ua, "{:.0f}")
    c.value("jump_t", tj, "{:.3f}")
    # a sweep of pushes around the barrier's first failure, at three plant steps: where it fails is a property of the
    # sampled, integrated loop near the edge: the first failure is the same at every step, the survivors above it are not
    first, survivors = [], []
    for pdt in PLANT_STEPS:
        fails = [a for a in SWEEP_N if attempt("ppc", a, 1000, robot, plant_dt=pdt)[1] is not None]
        first.append(fails[0] if fails else math.nan)
        survivors.append(len([a for a in SWEEP_N if fails and a > fails[0] and a not in fails]))
        c.note(
            f"plant step {pdt * 1e3:g} ms: the barrier raises FunnelViolation at " + (", ".join(f"{a:.0f}" for a in fails) or "none") + " N"
        )
    c.claim(
        all(math.isfinite(f) for f in first) and min(first) == max(first),
        f"pushes of {SWEEP_N[0]:.0f}-{SWEEP_N[-1]:.0f} N (step 2 N) at 1 kHz: the barrier first raises FunnelViolation at"
        f" {min(first):.0f}-{max(first):.0f} N over the plant steps; survivors above it: {survivors}",
    )
    c.value("first_lo", min(first), "{:.0f}")
    c.value("first_hi", max(first), "{:.0f}")
    c.value("surv_coarse", survivors[0], "{:d}")
    c.value("surv_fine", survivors[-1], "{:d}")
    back = []
    for a in (30.0, 50.0, 80.0):
        res_v, fv_ = attempt("vpp", a, 1000, robot)
        mv = pulse_metrics(res_v, paper_pulse(a), "x") if fv_ is None else None
        back.append(mv is not None and mv.back_to_nominal_s is not None)
    c.claim(all(back), "VPP runs the 30, 50 and 80 N pushes to the end and returns to nominal after each")
    for ex in EXERCISES:  # the exercises' answers, which the text's answers quote
        c.value(ex.key, ex.value, "{:.4g}")
    return c.done()


def figures() -> dict[str, Figure]:
    """l02_transformations.png: k h(x) and k eps(x) near the centre and at the edge of the funnel (k = 0.4)."""
    k = VPPGains().k
    xs = np.linspace(-1.5, 1.5, 1201)
    inside = np.abs(xs) < 1.0
    eps = np.where(inside, k * ppc_epsilon(np.where(inside, xs, 0.0)), np.nan)
    fig = Figure(figsize=(6.4, 3.0), layout="constrained")
    ax = fig.subplots()
    ax.plot(xs, k * h(xs), label="k h(x), the vanishing field (bounded, 0 outside)")
    ax.plot(xs, np.clip(eps, -3.0, 3.0), label="k eps(x), the log barrier (clipped at 3; undefined outside)")
    ax.plot(xs, k * np.pi**2 / 4 * xs, ":", color="0.5", label="common slope at 0: k pi^2/4")
    ax.axvspan(-1.5, -1.0, color="0.92")
    ax.axvspan(1.0, 1.5, color="0.92")
    ax.set_ylim(-3.2, 3.2)
    ax.set_xlabel("x = e / rho")
    ax.set_ylabel("[m/s]")
    ax.set_title("same action near x = 0; at the edge the barrier blows up, the field vanishes", fontsize=9)
    ax.legend(fontsize=7, loc="upper left")
    return {"l02_transformations.png": fig}


def build(page: Page) -> None:
    robot = load("paper")
    gui = page.gui
    with page.folder("The two transformations (k = 0.4)"):
        p_t = page.plot("k h(x) (VPP) vs k eps(x) (log barrier, clipped at +-3)", ["k h(x)", "k eps(x)"], x_label="x")
    xs = np.linspace(-1.5, 1.5, 601)
    eps = 0.4 * ppc_epsilon(np.where(np.abs(xs) < 1.0, xs, 0.0))
    eps = np.where(np.abs(xs) < 1.0, np.clip(eps, -3.0, 3.0), np.nan)
    p_t.update(xs, 0.4 * h(xs), eps)
    with page.folder("Experiment"):
        amp = gui.add_slider("pulse FE [N]", min=0.0, max=100.0, step=1.0, initial_value=40.0)
        readout = page.readout()
    p_x = page.plot("x_x = e_x / rho (clipped at +-3)", ["VPP", "log barrier"])
    p_u = page.plot("|u| joint torque [N m]", ["VPP", "log barrier"])

    def update() -> None:
        hz = 1000.0
        vpp, fv = attempt("vpp", amp.value, hz, robot)
        ppc, fp = attempt("ppc", amp.value, hz, robot)
        t = vpp.t if vpp.t.size >= ppc.t.size else ppc.t

        def pad(a: np.ndarray) -> np.ndarray:
            out = np.full(t.size, np.nan)
            out[: a.size] = a
            return out

        p_x.update(t, pad(np.clip(vpp.x[:, 0], -3, 3)), pad(np.clip(ppc.x[:, 0], -3, 3)))
        p_u.update(t, pad(np.linalg.norm(vpp.u, axis=1)), pad(np.linalg.norm(ppc.u, axis=1)))
        lines = [f"measured at {hz:.0f} Hz control (the control rate itself: lesson 9)"]
        for name, res, fail in (("VPP", vpp, fv), ("log barrier", ppc, fp)):
            if fail:
                lines.append(f"- **{name}** stopped at t = {res.t[-1]:.3f} s — {fail.split(':')[0]}")
            else:
                lines.append(
                    f"- **{name}** ran 3 s; max|x_x| = {np.max(np.abs(res.x[:, 0])):.2f},"
                    f" peak |u| = {np.max(np.linalg.norm(res.u, axis=1)):.0f} N m"
                )
        readout.content = "\n".join(lines)

    page.recompute(update, [amp])


def replays() -> tuple[Replay, ...]:
    """What the static site replays beside this text: the page's experiment at its defaults (the 40 N pulse at 1 kHz,
    VPP and the log barrier, made by :func:`attempt`; the barrier's run stops where its law failed)."""
    from lessons.shown import Replay, Shown, pair, paper_robot, stopped_at, u_plot, x_plot
    from vpp.laws import law

    def make() -> Shown:
        vpp, _ = attempt("vpp", 40.0, 1000.0, paper_robot())
        ppc, failure = attempt("ppc", 40.0, 1000.0, paper_robot())
        stopped = stopped_at(ppc, failure)
        runs = [(law("vpp").label, vpp), (law("ppc").label, ppc)]
        end = "" if stopped is None else f"; the log barrier stopped at t = {stopped:.3f} s, where its law failed"
        return Shown(
            pair(runs, stopped, "vpp replay: VPP and the log barrier under the 40 N pulse"),
            (
                x_plot("l02-x.svg", runs, axes="x", note="; solid VPP, dashed the log barrier" + end),
                u_plot("l02-u.svg", runs, "The joint torques |u| [N m] of the two laws" + end + "."),
            ),
        )

    caption = "Lesson 2's page at its defaults: the 40 N pulse at 1 kHz, VPP (solid) and the log-barrier version of the law (translucent)."
    return (Replay("l02", "VPP and the log barrier under a 40 N pulse", caption, make),)


def main(argv: Sequence[str] | None = None) -> int:
    return lesson_main(sys.modules[__name__], argv)


if __name__ == "__main__":
    raise SystemExit(main())
