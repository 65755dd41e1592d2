"""``vpp stability``: the linearised zero-order-hold loop of a law at a control rate. JSON keys: spectral_radius, stable, ...

Keys (a contract): law, control_rate, spectral_radius, stable, funnel_rate, velocity_rate, lambda_min
(see :class:`vpp.sampling.Stability`). Exit code 0 whatever the verdict: the verdict is data.
"""

from __future__ import annotations

import argparse
from typing import Any

from vpp.cli.options import add_command, emit, float_arg, rate_arg
from vpp.controllers import COMPLIANT, STIFF, VPPGains
from vpp.laws import LAWS, law
from vpp.performance import Performance
from vpp.robot import load, robot_names
from vpp.sampling import stability_command


def run(a: argparse.Namespace) -> int:
    name = law(a.controller).name
    perf = Performance(rho0=a.rho0, rho_inf=a.rho_inf, l=a.l)
    data, text = stability_command(name, a.control_rate, load(a.robot), a.k, a.ks, a.kv, a.kp, a.kd, performance=perf)
    return emit(a, data, text)


def register(sub: Any) -> None:
    p = add_command(sub, "stability", "spectral radius of a law's linearised zero-order-hold loop at a control rate", run)
    d, f = VPPGains(), Performance()
    p.add_argument("--controller", choices=list(LAWS), default="vpp", help="the law (default vpp)")
    p.add_argument("--control-rate", type=rate_arg, default=1000.0, help="control rate [Hz], zero-order hold (default 1000)")
    g = p.add_argument_group("gains and funnel (defaults: the paper's)")
    g.add_argument("--k", type=float_arg(), default=d.k, help=f"field gain k [m/s] (vpp, ppc; default {d.k})")
    g.add_argument("--ks", type=float_arg(), default=d.ks, help=f"proportional gain ks [1/s] (vpp, ppc; default {d.ks})")
    g.add_argument("--kv", type=float_arg(), default=d.kv, help=f"damping gain Kv [N s/m] (vpp, ppc; default {d.kv})")
    g.add_argument("--rho0", type=float_arg(), default=f.rho0, help=f"funnel start rho0 [m] (default {f.rho0})")
    g.add_argument("--rho-inf", type=float_arg(), default=f.rho_inf, help=f"funnel end rho_inf [m] (default {f.rho_inf})")
    g.add_argument("--l", type=float_arg(), default=f.l, help=f"funnel decay rate l [1/s] (default {f.l})")
    g.add_argument(
        "--kp", type=float_arg(), default=None, help=f"impedance Kp [N/m] (impedance: {STIFF.kp:g}, compliant: {COMPLIANT.kp:g})"
    )
    g.add_argument(
        "--kd", type=float_arg(), default=None, help=f"impedance Kd [N s/m] (impedance: {STIFF.kd:g}, compliant: {COMPLIANT.kd:g})"
    )
    p.add_argument("--robot", choices=robot_names(), default="paper", help="robot model (default paper)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
