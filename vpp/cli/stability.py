"""``vpp stability``: the linearised zero-order-hold loop of a law at a control rate. JSON keys: spectral_radius, stable, ...

Keys (a contract): law, control_rate, spectral_radius, stable, funnel_rate, velocity_rate, lambda_min, and
critical_mode_abs, critical_mode_lambda, critical_k (null for impedance laws), critical_rate_hz, delay_periods,
velocity_filter_hz (``--delay-periods D``, ``--velocity-filter HZ``: the loop with d periods of computation delay
and a first-order filter on the measured velocity, :mod:`vpp.zoh_delay`; every figure accounts for them; see
:class:`vpp.sampling.Stability`; the critical figures are bisected on the same linearised model). Exit code 0
whatever the verdict: the verdict is data.
"""

from __future__ import annotations

import argparse
from typing import Any

from vpp.cli.options import add_command, add_delay_option, add_model_options, emit, float_arg
from vpp.controllers import COMPLIANT, STIFF, ImpedanceGains, VPPGains
from vpp.laws import LAWS, law
from vpp.performance import Performance
from vpp.robot import Robot, load
from vpp.sampling import Stability, zoh_stability


def stability_report(st: Stability) -> tuple[dict[str, object], str]:
    """(the JSON dict, the text) that ``vpp stability`` prints."""
    verdict = "stable" if st.stable else "UNSTABLE"
    loops = (
        f"funnel loop a = {st.funnel_rate:.0f} 1/s, velocity loop Kv/lambda up to {st.velocity_rate:.0f} 1/s"
        if st.law in ("vpp", "ppc")
        else f"damping loop Kd/lambda up to {st.velocity_rate:.0f} 1/s"
    )
    margin = ""
    if st.critical_mode_abs is not None and st.critical_mode_lambda is not None:
        margin += f"\n  critical mode: |z| = {st.critical_mode_abs:.4f} (the direction with lambda = {st.critical_mode_lambda:.3f} kg)"
    if st.critical_k is not None:
        margin += f"; unstable from k = {st.critical_k:.4g} m/s at {st.control_rate:g} Hz"
    if st.critical_rate_hz is not None:
        margin += f"; stable above {st.critical_rate_hz:.4g} Hz with these gains"
    delay = (f"{st.delay_periods} period(s) of computation delay" if st.delay_periods else "no computation delay") + (
        f", velocity filter {st.velocity_filter_hz:g} Hz" if st.velocity_filter_hz else ""
    )
    text = (
        f"{st.law} at {st.control_rate:g} Hz (zero-order hold, linearised about the nominal state; {delay},"
        f" Mp frozen over a period): spectral radius {st.spectral_radius:.4f} -> {verdict}\n  {loops},"
        f" lambda_min(Mp) = {st.lambda_min:.3f} kg" + margin + "\n  (critical figures bisected on the same linearised model)"
    )
    return st.as_json(), text


def stability_command(
    controller: str = "vpp",
    control_rate: float = 1000.0,
    robot: Robot | None = None,
    k: float | None = None,
    ks: float | None = None,
    kv: float | None = None,
    kp: float | None = None,
    kd: float | None = None,
    performance: Performance | None = None,
    delay_periods: int = 0,
    velocity_filter_hz: float = 0.0,
) -> tuple[dict[str, object], str]:
    """``vpp stability [--controller NAME] [--control-rate HZ] [--k --ks --kv | --kp --kd] --json``: (JSON dict, text).

    Gains not given keep the law's defaults (the paper's VPP gains; STIFF for 'impedance', COMPLIANT for 'compliant').
    """
    rob = robot if robot is not None else load("paper")
    gains: VPPGains | ImpedanceGains | None = None
    if controller in ("vpp", "ppc"):
        d = VPPGains()
        gains = VPPGains(k=d.k if k is None else k, ks=d.ks if ks is None else ks, kv=d.kv if kv is None else kv)
    elif controller in ("impedance", "compliant") and (kp is not None or kd is not None):
        d2 = STIFF if controller == "impedance" else COMPLIANT
        gains = ImpedanceGains(kp=d2.kp if kp is None else kp, kd=d2.kd if kd is None else kd)
    return stability_report(
        zoh_stability(controller, rob, gains, performance, control_rate, delay_periods=delay_periods, velocity_filter_hz=velocity_filter_hz)
    )


def run(a: argparse.Namespace) -> int:
    name = law(a.controller).name
    perf = Performance(rho0=a.rho0, rho_inf=a.rho_inf, l=a.l)
    data, text = stability_command(
        name, a.control_rate, load(a.robot), a.k, a.ks, a.kv, a.kp, a.kd, performance=perf, delay_periods=a.delay_periods,
        velocity_filter_hz=a.velocity_filter,
    )  # fmt: skip
    return emit(a, data, text)


def register(sub: Any) -> None:
    p = add_command(sub, "stability", "spectral radius of a law's linearised zero-order-hold loop at a control rate", run)
    p.add_argument("--controller", choices=list(LAWS), default="vpp", help="the law (default vpp; k, ks, Kv apply to vpp and ppc)")
    add_model_options(p)
    add_delay_option(p)
    p.add_argument(
        "--velocity-filter", type=float_arg(0.0), default=0.0, help="first-order low-pass on the measured velocity, cut-off [Hz] (0: none)"
    )
    g = p.add_argument_group("impedance gains (defaults: the law's own)")
    g.add_argument(
        "--kp", type=float_arg(), default=None, help=f"impedance Kp [N/m] (impedance: {STIFF.kp:g}, compliant: {COMPLIANT.kp:g})"
    )
    g.add_argument(
        "--kd", type=float_arg(), default=None, help=f"impedance Kd [N s/m] (impedance: {STIFF.kd:g}, compliant: {COMPLIANT.kd:g})"
    )
