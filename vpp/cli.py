"""Command line: ``vpp pulse | threshold | wall`` (also ``python -m vpp``).

Each subcommand prints readable text, or exactly one JSON object with --json.
Bad arguments: one line on stderr naming the problem, exit code 2.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from collections.abc import Callable, Sequence
from typing import Any, NoReturn

from vpp.controllers import STIFF, VPPGains
from vpp.errors import InvalidParameter, VppError
from vpp.performance import Performance
from vpp.robot import load, robot_names
from vpp.sampling import SAMPLING_LIMIT, SAMPLING_WARN, impedance_sampling_ratio, vpp_sampling_ratio
from vpp.simulation import SimConfig

EXIT_USAGE = 2


class _Parser(argparse.ArgumentParser):
    """argparse that reports a bad argument in one line, without the usage block."""

    def error(self, message: str) -> NoReturn:
        sys.stderr.write(f"vpp: error: {message}\n")
        raise SystemExit(EXIT_USAGE)


def _common(p: argparse.ArgumentParser) -> None:
    d = VPPGains()
    f = Performance()
    g = p.add_argument_group("gains and funnel (defaults: the paper's)")
    g.add_argument("--k", type=float, default=d.k, help=f"field gain k [m/s] (default {d.k})")
    g.add_argument("--ks", type=float, default=d.ks, help=f"proportional gain ks [1/s] (default {d.ks})")
    g.add_argument("--kv", type=float, default=d.kv, help=f"damping gain Kv [N s/m] (default {d.kv})")
    g.add_argument("--rho0", type=float, default=f.rho0, help=f"funnel start rho0 [m] (default {f.rho0})")
    g.add_argument("--rho-inf", type=float, default=f.rho_inf, help=f"funnel end rho_inf [m] (default {f.rho_inf})")
    g.add_argument("--l", type=float, default=f.l, help=f"funnel decay rate l [1/s] (default {f.l})")
    p.add_argument("--robot", choices=robot_names(), default="paper", help="robot model (default paper)")
    p.add_argument("--control-rate", type=float, default=1000.0, help="control rate [Hz], zero-order hold (default 1000)")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def _setup(a: argparse.Namespace) -> tuple[VPPGains, Performance, SimConfig]:
    gains = VPPGains(k=a.k, ks=a.ks, kv=a.kv)
    perf = Performance(rho0=a.rho0, rho_inf=a.rho_inf, l=a.l)
    if not (math.isfinite(a.control_rate) and 20.0 <= a.control_rate <= 1e5):
        raise InvalidParameter(f"--control-rate must be between 20 and 100000 Hz, got {a.control_rate}")
    cfg = SimConfig(control_dt=1.0 / a.control_rate)
    ratio = vpp_sampling_ratio(gains, perf, cfg.control_dt)
    if ratio >= SAMPLING_WARN:
        sys.stderr.write(
            f"vpp: warning: k h'(0) dt / rho_inf = {ratio:.2f} at {a.control_rate:g} Hz is at the sampled-data limit "
            f"(~{SAMPLING_LIMIT:g}): the VPP loop may oscillate out of the funnel; lower k, raise rho_inf or --control-rate\n"
        )
    return gains, perf, cfg


def _emit(a: argparse.Namespace, data: dict[str, Any], text: str) -> None:
    if a.json:
        print(json.dumps(data))
    else:
        print(text)


def _fmt3(v: Sequence[float], scale: float = 1.0, fmt: str = ".4g") -> str:
    return "[" + ", ".join(format(c * scale, fmt) for c in v) + "]"


def cmd_pulse(a: argparse.Namespace) -> int:
    from vpp.experiments import pulse_experiment

    gains, perf, cfg = _setup(a)
    m, _ = pulse_experiment(a.amplitude, a.axis, load(a.robot), gains, perf, cfg)
    data = m.as_json()
    back = (
        "never left" if m.nominal else ("never returned" if m.back_to_nominal_s is None else f"{m.back_to_nominal_s:.3f} s after the pulse")
    )
    text = "\n".join(
        [
            f"pulse {m.amplitude:g} N along {m.axis} on robot {a.robot} (VPP, k={gains.k:g}, ks={gains.ks:g}, Kv={gains.kv:g})",
            f"  max |x|               {_fmt3(m.max_abs_x)}",
            f"  max |e|  [mm]         {_fmt3(m.max_abs_error_m, 1000.0)}",
            f"  apparent stiffness    {m.apparent_stiffness_n_per_m:.4g} N/m",
            f"  mode                  {'nominal throughout' if m.nominal else 'left the funnel (contact reaction)'}",
            f"  back to nominal       {back}",
            f"  {m.steps} control steps in {m.wall_s:.3f} s ({m.steps * cfg.control_dt / m.wall_s:.1f}x real time)",
        ]
    )
    _emit(a, data, text)
    return 0


def cmd_threshold(a: argparse.Namespace) -> int:
    from vpp.experiments import threshold

    gains, perf, cfg = _setup(a)
    t0 = time.perf_counter()
    th = threshold(a.axis, load(a.robot), gains, perf, cfg, tol=0.05)
    wall = time.perf_counter() - t0
    data = {"threshold_n": th.threshold_n, "bracket_n": list(th.bracket_n)}
    text = (
        f"largest pulse keeping the nominal mode: {th.threshold_n:.3f} N "
        f"(bracket [{th.bracket_n[0]:.3f}, {th.bracket_n[1]:.3f}] N, {th.runs} runs, {wall:.1f} s)\n"
        f"  Theorem 1 estimate Kv*pi*k/4 = {gains.kv * math.pi * gains.k / 4:.3f} N; the paper reports approximately 12 N"
    )
    _emit(a, data, text)
    return 0


def cmd_wall(a: argparse.Namespace) -> int:
    from vpp.experiments import wall_experiment

    gains, perf, cfg = _setup(a)
    if a.delay is not None and a.controller != "switched":
        raise InvalidParameter("--delay applies only to --controller switched")
    delay = 0.2 if a.delay is None else a.delay
    if a.controller in ("impedance", "switched"):
        ratio = impedance_sampling_ratio(load(a.robot), STIFF.kd, cfg.control_dt)
        if ratio >= SAMPLING_LIMIT:
            sys.stderr.write(
                f"vpp: warning: stiff impedance (Kd={STIFF.kd:g}) exceeds the ZOH stability limit at {a.control_rate:g} Hz "
                f"(Kd dt / lambda_min(Mp) = {ratio:.2f} >= 2); try --control-rate 10000\n"
            )
    m, _ = wall_experiment(a.controller, delay, load(a.robot), gains, perf, cfg)
    data = m.as_json()
    name = a.controller + (f" (delay {delay:g} s)" if a.controller == "switched" else "")
    text = "\n".join(
        [
            f"spring obstacle (1000 N/m, 1.0-1.5 s) against {name} on robot {a.robot}, control {a.control_rate:g} Hz",
            f"  peak interaction force   {m.peak_force_n:.4g} N",
            f"  max |e|                  {m.max_abs_error_m * 1000:.4g} mm",
            f"  final |e|                {m.final_error_m * 1000:.4g} mm",
        ]
    )
    _emit(a, data, text)
    return 0


def float_arg(lower: float | None = None, inclusive: bool = True) -> Callable[[str], float]:
    """argparse type: a finite float, >= lower (or > lower with inclusive=False) if lower is given."""

    def parse(s: str) -> float:
        try:
            v = float(s)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a number: {s!r}") from None
        if not math.isfinite(v):
            raise argparse.ArgumentTypeError(f"must be finite, got {s}")
        if lower is not None and (v < lower if inclusive else v <= lower):
            raise argparse.ArgumentTypeError(f"must be a finite number {'>=' if inclusive else '>'} {lower:g}, got {s}")
        return v

    return parse


COMMANDS: dict[str, Callable[[argparse.Namespace], int]] = {}


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="vpp", description="Prescribed performance control with vanishing vector fields (headless experiments)")
    sub = p.add_subparsers(dest="command", parser_class=_Parser, metavar="COMMAND")
    sub.required = True

    sp = sub.add_parser("pulse", help="the paper's tanh pulse experiment (Fig. 4/5)")
    sp.add_argument("--amplitude", type=float_arg(), required=True, help="pulse amplitude FE [N]")
    sp.add_argument("--axis", choices=["x", "y", "z"], default="x")
    _common(sp)
    COMMANDS["pulse"] = cmd_pulse

    st = sub.add_parser("threshold", help="largest pulse amplitude keeping the nominal mode (bisection to 0.05 N)")
    st.add_argument("--axis", choices=["x", "y", "z"], default="x")
    _common(st)
    COMMANDS["threshold"] = cmd_threshold

    sw = sub.add_parser("wall", help="the spring-obstacle experiment (Fig. 7)")
    sw.add_argument("--controller", choices=["vpp", "impedance", "switched"], default="vpp")
    sw.add_argument("--delay", type=float_arg(0.0), default=None, help="switching delay [s] for --controller switched (default 0.2)")
    _common(sw)
    COMMANDS["wall"] = cmd_wall

    # further subcommands (figures, sweep) register here
    try:
        from vpp import figures_cli  # type: ignore[attr-defined,unused-ignore]
    except ImportError:
        pass
    else:
        figures_cli.register(sub, _common, COMMANDS)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return COMMANDS[args.command](args)
    except VppError as exc:
        sys.stderr.write(f"vpp: error: {exc}\n")
        return EXIT_USAGE
    except KeyboardInterrupt:
        sys.stderr.write("vpp: interrupted\n")
        return 130
    except BrokenPipeError:  # e.g. `vpp pulse ... | head`
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0


if __name__ == "__main__":
    raise SystemExit(main())
