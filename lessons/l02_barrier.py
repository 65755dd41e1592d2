"""Lesson 2 — Why not a barrier: the log-barrier version of this law (classical PPC), how it fails, and the sampled-data rule."""

from __future__ import annotations

import sys
from collections.abc import Sequence

import numpy as np

from lessons._page import Claims, Page, lesson_main
from vpp.controllers import VPPGains
from vpp.errors import FunnelViolation, SimulationDiverged
from vpp.experiments import paper_pulse, pulse_metrics
from vpp.laws import make_controller
from vpp.robot import Robot, load
from vpp.sampling import zoh_stability
from vpp.simulation import RunResult, SimConfig, Simulation
from vpp.transformation import h, ppc_epsilon

NUMBER = 2
TITLE = "Why not a barrier"
MARKDOWN = "02_barrier.md"

RATES_HZ = (1000, 500, 200, 100, 50)


def attempt(controller: str, amplitude: float, rate_hz: float, robot: Robot, duration: float = 3.0) -> tuple[RunResult, str | None]:
    """Run the pulse experiment with 'vpp' or 'ppc'; return the run up to the failure (if any) and the error's text.

    The plant is integrated with a 1 ms (or finer) step whatever the control rate.
    """
    dt = 1.0 / rate_hz
    config = SimConfig(control_dt=dt, substeps=max(1, int(round(dt / 1e-3))))
    pulse = paper_pulse(amplitude, "x") if amplitude != 0.0 else None
    sim = Simulation(robot, make_controller(controller, VPPGains()), disturbances=[pulse] if pulse else [], config=config, record=True)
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
    d = 1e-9
    xe = 1.0 - 1e-6
    slope = float((ppc_epsilon(xe + d) - ppc_epsilon(xe - d)) / (2 * d))
    c.claim(slope > 1e5, f"eps'(1 - 1e-6) = {slope:.2e} by finite differences of the library's eps: the gain grows without bound")
    c.value("slope_edge", slope, "{:.1e}")
    outside = ppc_epsilon(np.array([1.0, -1.0, 1.5, -3.0]))
    c.claim(bool(np.all(np.isnan(outside))), "eps is undefined (NaN) for |x| >= 1")
    hx = h(np.linspace(-3.0, 3.0, 6001))
    c.claim(bool(np.all(np.isfinite(hx)) and np.max(np.abs(hx)) <= np.pi / 4 + 1e-15), "h is defined everywhere and |h| <= pi/4")

    vpp40, f1 = attempt("vpp", 40.0, 1000, robot)
    ppc40, f2 = attempt("ppc", 40.0, 1000, robot)
    if c.claim(f1 is None and f2 is None, f"40 N at 1 kHz: both laws run to the end ({f1 or f2 or 'no error'})"):
        u_vpp = float(np.max(np.linalg.norm(vpp40.u, axis=1)))
        u_ppc = float(np.max(np.linalg.norm(ppc40.u, axis=1)))
        x_ppc = float(np.max(np.abs(ppc40.x)))
        x_vpp = float(np.max(np.abs(vpp40.x)))
        c.claim(x_ppc < 1.0, f"... the barrier keeps the 40 N pulse inside its funnel, max|x| = {x_ppc:.3f}")
        c.claim(u_ppc > 3.0 * u_vpp, f"... at a price: peak |u| barrier {u_ppc:.0f} N m vs VPP {u_vpp:.0f} N m ({u_ppc / u_vpp:.1f}x)")
        c.value("x40_ppc", x_ppc, "{:.2f}")
        c.value("x40_vpp", x_vpp, "{:.0f}")
        c.value("u40_ppc", u_ppc, "{:.0f}")
        c.value("u40_vpp", u_vpp, "{:.0f}")
        tj, ub, ua, crossed = torque_jump(vpp40)
        c.claim(
            crossed and ub > 3.0 * ua,
            f"VPP's torque jumps where |x_i| crosses 1: |u| {ub:.0f} -> {ua:.0f} N m within one sample at t = {tj:.3f} s",
        )
        c.value("jump_before", ub, "{:.0f}")
        c.value("jump_after", ua, "{:.0f}")
        c.value("jump_t", tj, "{:.3f}")
    # a sweep of pushes: the sampled barrier loop fails erratically near the edge; the field never does
    sweep_n = [float(a) for a in range(30, 82, 2)]
    fails, u_peak, vpp_back = [], [], []
    for a in sweep_n:
        res_p, fp_ = attempt("ppc", a, 1000, robot)
        if fp_ is not None:
            fails.append(a)
        else:
            u_peak.append(float(np.max(np.linalg.norm(res_p.u, axis=1))))
        res_v, fv_ = attempt("vpp", a, 1000, robot)
        mv = pulse_metrics(res_v, paper_pulse(a), "x") if fv_ is None else None
        vpp_back.append(mv is not None and mv.back_to_nominal_s is not None)
    survivors_above = [a for a in sweep_n if fails and a > fails[0] and a not in fails]
    c.claim(
        bool(fails) and all(vpp_back),
        f"pushes of 30-80 N (step 2 N) at 1 kHz: the barrier raises FunnelViolation at {len(fails)} of {len(sweep_n)}"
        f" (first at {fails[0] if fails else float('nan'):.0f} N; above it {len(survivors_above)} still survive: erratic);"
        " VPP runs every one and returns to nominal",
    )
    c.note("barrier failures at " + ", ".join(f"{a:.0f}" for a in fails) + " N")
    c.value("n_fail", len(fails), "{:d}")
    c.value("n_sweep", len(sweep_n), "{:d}")
    c.value("first_fail", fails[0] if fails else float("nan"), "{:.0f}")
    c.value("n_survive_above", len(survivors_above), "{:d}")
    # the sampled loop: its spectral radius predicts the rate at which both laws lose the funnel
    rad = {hz: zoh_stability("vpp", robot, control_rate=float(hz)) for hz in (1000, 500, 100, 50)}
    c.claim(
        rad[1000].stable and not rad[500].stable,
        f"linearised 1-period map: spectral radius {rad[1000].spectral_radius:.3f} at 1 kHz (stable),"
        f" {rad[500].spectral_radius:.2f} at 500 Hz",
    )
    for hz in (1000, 500, 100, 50):
        c.value(f"rad{hz}", rad[hz].spectral_radius, "{:.3f}" if hz == 1000 else "{:.2f}")
    c.value("funnel_rate", rad[1000].funnel_rate, "{:.0f}")
    c.value("adt500", rad[500].funnel_rate / 500.0, "{:.2f}")
    c.value("velocity_rate", rad[1000].velocity_rate, "{:.0f}")
    for hz in (500, 100):
        ppc_s, fp = attempt("ppc", 0.0, hz, robot)
        c.claim(
            fp is not None and fp.startswith("FunnelViolation"),
            f"no pulse, {hz} Hz control: the barrier raises FunnelViolation at t = {ppc_s.t[-1]:.2f} s",
        )
        c.value(f"t{hz}_ppc", float(ppc_s.t[-1]), "{:.2f}")
        vpp_s, fv = attempt("vpp", 0.0, hz, robot)
        e_s = float(np.max(np.abs(vpp_s.e))) if fv is None else float("nan")
        c.claim(
            fv is None and e_s < 0.2 and bool(vpp_s.mode.any()),
            f"no pulse, {hz} Hz control: VPP leaves the funnel but runs to the end with bounded error, max|e| = {1e3 * e_s:.0f} mm",
        )
        c.value(f"e{hz}_vpp", 1e3 * e_s, "{:.0f}")
    vpp50, f7 = attempt("vpp", 0.0, 50, robot)
    c.claim(
        f7 is not None and f7.startswith("SimulationDiverged"),
        f"no pulse, 50 Hz control: VPP diverges too at t = {vpp50.t[-1]:.2f} s (radius {rad[50].spectral_radius:.1f}; velocity loop"
        f" Kv/lambda_min = {rad[50].velocity_rate:.0f} 1/s against 50 Hz)",
    )
    c.value("t50_vpp", float(vpp50.t[-1]), "{:.2f}")
    return c.done()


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
        rate = gui.add_dropdown("control rate [Hz]", tuple(str(r) for r in RATES_HZ), initial_value="1000")
        readout = page.readout()
    p_x = page.plot("x_x = e_x / rho (clipped at +-3)", ["VPP", "log barrier"])
    p_u = page.plot("|u| joint torque [N m]", ["VPP", "log barrier"])

    def update() -> None:
        hz = float(rate.value)
        vpp, fv = attempt("vpp", amp.value, hz, robot)
        ppc, fp = attempt("ppc", amp.value, hz, robot)
        t = vpp.t if vpp.t.size >= ppc.t.size else ppc.t

        def pad(a: np.ndarray) -> np.ndarray:
            out = np.full(t.size, np.nan)
            out[: a.size] = a
            return out

        p_x.update(t, pad(np.clip(vpp.x[:, 0], -3, 3)), pad(np.clip(ppc.x[:, 0], -3, 3)))
        p_u.update(t, pad(np.linalg.norm(vpp.u, axis=1)), pad(np.linalg.norm(ppc.u, axis=1)))
        st = zoh_stability("vpp", robot, control_rate=hz)
        lines = [
            f"sampled loop at {hz:.0f} Hz: spectral radius **{st.spectral_radius:.3f}** ("
            + ("stable" if st.stable else "**unstable**: the funnel cannot hold")
            + ")"
        ]
        for name, res, fail in (("VPP", vpp, fv), ("log barrier", ppc, fp)):
            if fail:
                lines.append(f"- **{name}** stopped at t = {res.t[-1]:.3f} s — {fail.split(':')[0]}")
            else:
                lines.append(
                    f"- **{name}** ran 3 s; max|x_x| = {np.max(np.abs(res.x[:, 0])):.2f},"
                    f" peak |u| = {np.max(np.linalg.norm(res.u, axis=1)):.0f} N m"
                )
        readout.content = "\n".join(lines)

    page.recompute(update, [amp, rate])


def main(argv: Sequence[str] | None = None) -> int:
    return lesson_main(sys.modules[__name__], argv)


if __name__ == "__main__":
    raise SystemExit(main())
