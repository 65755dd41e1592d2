"""Lesson 2 — Why not a barrier: the classical log transformation of prescribed performance, and how it fails."""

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
from vpp.simulation import RunResult, SimConfig, Simulation
from vpp.transformation import C_H, PPC_SLOPE, h, h_prime, ppc_epsilon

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


def check() -> list[str]:
    c = Claims("lesson 2")
    # the transformation: eps'(0) = h'(0), eps -> inf at the boundary, undefined outside
    d = 1e-6
    slope = float((ppc_epsilon(d) - ppc_epsilon(-d)) / (2 * d))
    c.claim(
        abs(slope - C_H) < 1e-6 and abs(float(h_prime(0.0)) - C_H) < 1e-12, f"eps'(0) = h'(0) = pi^2/4 = {C_H:.6f} (eps'(0) = {slope:.6f})"
    )
    near = [float(ppc_epsilon(1.0 - 10.0**-n)) for n in (2, 4, 8, 12)]
    c.claim(
        all(b > a + 5.0 for a, b in zip(near, near[1:], strict=False)),
        f"eps(1 - 10^-n) for n = 2, 4, 8, 12: {', '.join(f'{v:.1f}' for v in near)} (grows without bound)",
    )
    c.claim(
        PPC_SLOPE / (1.0 - (1.0 - 1e-9) ** 2) > 1e8,
        "eps'(x) = (pi^2/4)/(1 - x^2) exceeds 1e8 at 1 - x = 1e-9: infinite control gain at the boundary",
    )
    outside = ppc_epsilon(np.array([1.0, -1.0, 1.5, -3.0]))
    c.claim(bool(np.all(np.isnan(outside))), "eps is undefined (NaN) for |x| >= 1")
    hx = h(np.linspace(-3.0, 3.0, 6001))
    c.claim(bool(np.all(np.isfinite(hx)) and np.max(np.abs(hx)) <= np.pi / 4 + 1e-15), "h is defined everywhere and |h| <= pi/4")

    robot = load("paper")
    vpp40, f1 = attempt("vpp", 40.0, 1000, robot)
    ppc40, f2 = attempt("ppc", 40.0, 1000, robot)
    if c.claim(f1 is None and f2 is None, f"40 N at 1 kHz: both laws run to the end ({f1 or f2 or 'no error'})"):
        u_vpp = float(np.max(np.abs(vpp40.u)))
        u_ppc = float(np.max(np.abs(ppc40.u)))
        x_ppc = float(np.max(np.abs(ppc40.x)))
        c.claim(x_ppc < 1.0, f"... PPC keeps the 40 N pulse inside its funnel, max|x| = {x_ppc:.3f}")
        c.claim(u_ppc > 3.0 * u_vpp, f"... at a price: peak joint torque PPC {u_ppc:.0f} N m vs VPP {u_vpp:.0f} N m ({u_ppc / u_vpp:.1f}x)")
    ppc60, f3 = attempt("ppc", 60.0, 1000, robot)
    c.claim(f3 is not None and f3.startswith("FunnelViolation"), f"60 N at 1 kHz: PPC raises FunnelViolation at t = {ppc60.t[-1]:.3f} s")
    vpp60, f4 = attempt("vpp", 60.0, 1000, robot)
    m60 = pulse_metrics(vpp60, paper_pulse(60.0), "x") if f4 is None else None
    c.claim(
        m60 is not None and not m60.nominal and m60.back_to_nominal_s is not None,
        f"60 N at 1 kHz: VPP yields (max|x_x| = {m60.max_abs_x[0] if m60 else float('nan'):.0f}) and returns to nominal"
        f" {m60.back_to_nominal_s if m60 and m60.back_to_nominal_s else float('nan'):.2f} s after the pulse",
    )
    # the funnel's own loop gain: near x = 0 both laws give x' ~ -(ks + k h'(0) / rho) x; at rho_inf = 1 mm that is ~1000 1/s
    g = VPPGains()
    gain = g.ks + g.k * C_H / 1e-3
    c.note(
        f"loop gain near x = 0 at rho_inf: ks + k h'(0)/rho_inf = {gain:.0f} 1/s,"
        f" so dt * gain = {gain * 2e-3:.2f} at 500 Hz, {gain * 1e-3:.2f} at 1 kHz"
    )
    for hz in (500, 100):
        ppc_s, fp = attempt("ppc", 0.0, hz, robot)
        c.claim(
            fp is not None and fp.startswith("FunnelViolation"),
            f"no pulse, {hz} Hz control: PPC raises FunnelViolation at t = {ppc_s.t[-1]:.2f} s",
        )
        vpp_s, fv = attempt("vpp", 0.0, hz, robot)
        e_s = float(np.max(np.abs(vpp_s.e))) if fv is None else float("nan")
        c.claim(
            fv is None and e_s < 0.2,
            f"no pulse, {hz} Hz control: VPP runs to the end with bounded error, max|e| = {1e3 * e_s:.0f} mm"
            " (it leaves the funnel, it does not fail)",
        )
    vpp50, f7 = attempt("vpp", 0.0, 50, robot)
    lam = float(np.linalg.eigvalsh(robot.Mp(robot.ik(robot.spec.start)))[0])
    c.claim(
        f7 is not None and f7.startswith("SimulationDiverged"),
        f"no pulse, 50 Hz control: VPP diverges too at t = {vpp50.t[-1]:.2f} s (Kv dt / lambda_min(Mp) = {g.kv * 0.02 / lam:.1f} > 2:"
        " no transformation rescues a loop sampled that slowly)",
    )
    return c.done()


def build(page: Page) -> None:
    robot = load("paper")
    gui = page.gui
    with page.folder("The two transformations (k = 0.4)"):
        p_t = page.plot("k h(x) (VPP) vs k eps(x) (classical PPC, clipped at +-3)", ["k h(x)", "k eps(x)"], x_label="x")
    xs = np.linspace(-1.5, 1.5, 601)
    eps = 0.4 * ppc_epsilon(np.where(np.abs(xs) < 1.0, xs, 0.0))
    eps = np.where(np.abs(xs) < 1.0, np.clip(eps, -3.0, 3.0), np.nan)
    p_t.update(xs, 0.4 * h(xs), eps)
    with page.folder("Experiment"):
        amp = gui.add_slider("pulse FE [N]", min=0.0, max=100.0, step=1.0, initial_value=40.0)
        rate = gui.add_dropdown("control rate [Hz]", tuple(str(r) for r in RATES_HZ), initial_value="1000")
        readout = page.readout()
    p_x = page.plot("x_x = e_x / rho (clipped at +-3)", ["VPP", "PPC"])
    p_u = page.plot("|u| joint torque [N m]", ["VPP", "PPC"])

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
        lines = []
        for name, res, fail in (("VPP", vpp, fv), ("PPC", ppc, fp)):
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
