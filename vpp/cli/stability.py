"""``vpp stability``: the linearised zero-order-hold loop of a law at a control rate. JSON keys: spectral_radius, stable, ...

Keys (a contract): law, control_rate, spectral_radius, stable, funnel_rate, velocity_rate, lambda_min, and
critical_mode_abs, critical_mode_lambda, critical_k (null for impedance laws), critical_rate_hz (see
:class:`vpp.sampling.Stability`; the critical figures are bisected on the same linearised model). Exit code 0
whatever the verdict: the verdict is data.
"""

from __future__ import annotations

import argparse
from typing import Any

from vpp.cli.options import add_command, add_model_options, emit, float_arg
from vpp.controllers import COMPLIANT, STIFF
from vpp.laws import LAWS, law
from vpp.performance import Performance
from vpp.robot import load
from vpp.sampling import stability_command


def run(a: argparse.Namespace) -> int:
    name = law(a.controller).name
    perf = Performance(rho0=a.rho0, rho_inf=a.rho_inf, l=a.l)
    data, text = stability_command(name, a.control_rate, load(a.robot), a.k, a.ks, a.kv, a.kp, a.kd, performance=perf)
    return emit(a, data, text)


def register(sub: Any) -> None:
    p = add_command(sub, "stability", "spectral radius of a law's linearised zero-order-hold loop at a control rate", run)
    p.add_argument("--controller", choices=list(LAWS), default="vpp", help="the law (default vpp; k, ks, Kv apply to vpp and ppc)")
    add_model_options(p)
    g = p.add_argument_group("impedance gains (defaults: the law's own)")
    g.add_argument(
        "--kp", type=float_arg(), default=None, help=f"impedance Kp [N/m] (impedance: {STIFF.kp:g}, compliant: {COMPLIANT.kp:g})"
    )
    g.add_argument(
        "--kd", type=float_arg(), default=None, help=f"impedance Kd [N s/m] (impedance: {STIFF.kd:g}, compliant: {COMPLIANT.kd:g})"
    )
