"""What every ``vpp`` subcommand shares: the parser class, validators, the model options and their set-up."""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable, Sequence
from typing import Any, NoReturn

from vpp.controllers import VPPGains
from vpp.effects import MAX_DELAY_PERIODS, MAX_PAYLOAD_KG, Effects
from vpp.laws import law
from vpp.performance import Performance
from vpp.reproduce import progress
from vpp.robot import Robot, load, robot_names
from vpp.sampling import zoh_stability
from vpp.simulation import SimConfig

EXIT_USAGE = 2
RATE_RANGE_HZ = (20.0, 1e5)
"""Control rates accepted on the command line [Hz]."""

Command = Callable[[argparse.Namespace], int]


class Parser(argparse.ArgumentParser):
    """argparse that reports a bad argument in one line, without the usage block."""

    def error(self, message: str) -> NoReturn:
        sys.stderr.write(f"vpp: error: {message}\n")
        raise SystemExit(EXIT_USAGE)


def float_arg(lower: float | None = None, inclusive: bool = True, upper: float | None = None) -> Callable[[str], float]:
    """argparse type: a finite float, >= lower (> lower with inclusive=False) and <= upper when given."""

    def parse(s: str) -> float:
        try:
            v = float(s)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a number: {s!r}") from None
        if not math.isfinite(v):
            raise argparse.ArgumentTypeError(f"must be finite, got {s}")
        if lower is not None and upper is not None and not (lower <= v <= upper):
            raise argparse.ArgumentTypeError(f"must be between {lower:g} and {upper:g}, got {s}")
        if lower is not None and (v < lower if inclusive else v <= lower):
            raise argparse.ArgumentTypeError(f"must be a finite number {'>=' if inclusive else '>'} {lower:g}, got {s}")
        return v

    return parse


def int_arg(lower: int, upper: int | None = None) -> Callable[[str], int]:
    """argparse type: an integer >= lower (and <= upper when given)."""

    def parse(s: str) -> int:
        try:
            v = int(s)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not an integer: {s!r}") from None
        if v < lower or (upper is not None and v > upper):
            bound = f"between {lower} and {upper}" if upper is not None else f">= {lower}"
            raise argparse.ArgumentTypeError(f"must be an integer {bound}, got {s}")
        return v

    return parse


positive_float = float_arg(0.0, inclusive=False)
rate_arg = float_arg(RATE_RANGE_HZ[0], upper=RATE_RANGE_HZ[1])


def add_command(sub: Any, name: str, help: str, run: Command) -> argparse.ArgumentParser:
    """A subcommand ``name`` whose parsed arguments are handed to ``run``."""
    p: argparse.ArgumentParser = sub.add_parser(name, help=help)
    p.set_defaults(run=run)
    return p


def add_axis(p: argparse.ArgumentParser) -> None:
    p.add_argument("--axis", choices=["x", "y", "z"], default="x", help="pulse direction (default x)")


def add_model_options(p: argparse.ArgumentParser) -> None:
    """--k --ks --kv --rho0 --rho-inf --l (the paper's defaults), --robot, --control-rate, --json."""
    d = VPPGains()
    f = Performance()
    g = p.add_argument_group("gains and funnel (defaults: the paper's)")
    g.add_argument("--k", type=float_arg(), default=d.k, help=f"field gain k [m/s] (default {d.k})")
    g.add_argument("--ks", type=float_arg(), default=d.ks, help=f"proportional gain ks [1/s] (default {d.ks})")
    g.add_argument("--kv", type=float_arg(), default=d.kv, help=f"damping gain Kv [N s/m] (default {d.kv})")
    g.add_argument("--rho0", type=float_arg(), default=f.rho0, help=f"funnel start rho0 [m] (default {f.rho0})")
    g.add_argument("--rho-inf", type=float_arg(), default=f.rho_inf, help=f"funnel end rho_inf [m] (default {f.rho_inf})")
    g.add_argument("--l", type=float_arg(), default=f.l, help=f"funnel decay rate l [1/s] (default {f.l})")
    p.add_argument("--robot", choices=robot_names(), default="paper", help="robot model (default paper)")
    p.add_argument("--control-rate", type=rate_arg, default=1000.0, help="control rate [Hz], zero-order hold (default 1000)")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def add_delay_option(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--delay-periods",
        type=int_arg(0, MAX_DELAY_PERIODS),
        default=0,
        help="computation delay d [control periods]: the torque computed at t_k acts over [t_(k+d), t_(k+d+1)) (default 0)",
    )


def add_effects_options(p: argparse.ArgumentParser) -> None:
    """--delay-periods --noise-q --noise-v --velocity-filter --payload --torque-limit --seed (vpp.effects; defaults: ideal)."""
    g = p.add_argument_group("a real arm (vpp.effects; defaults: the paper's ideal implementation)")
    add_delay_option(g)  # type: ignore[arg-type]
    g.add_argument("--noise-q", type=float_arg(0.0), default=0.0, help="std of the noise on each measured joint angle [rad] (default 0)")
    g.add_argument("--noise-v", type=float_arg(0.0), default=0.0, help="std of the noise on each measured joint speed [rad/s] (default 0)")
    g.add_argument(
        "--velocity-filter", type=float_arg(0.0), default=0.0, help="first-order low-pass on the measured speeds, cut-off [Hz] (0: none)"
    )
    g.add_argument(
        "--payload",
        type=float_arg(0.0, upper=MAX_PAYLOAD_KG),
        default=0.0,
        help="point mass at the end effector the controller does not know [kg]",
    )
    g.add_argument("--torque-limit", type=float_arg(0.0), default=0.0, help="|u_i| <= this per joint [N m] (0: no limit)")
    g.add_argument("--seed", type=int_arg(0), default=0, help="seed of the measurement noise (default 0)")


def effects_of(a: argparse.Namespace) -> Effects:
    """The :class:`vpp.effects.Effects` of the parsed options of :func:`add_effects_options`."""
    return Effects(
        delay_periods=a.delay_periods,
        noise_q=a.noise_q,
        noise_v=a.noise_v,
        velocity_filter_hz=a.velocity_filter,
        payload_kg=a.payload,
        torque_limit=a.torque_limit,
        seed=a.seed,
    )


def add_pool_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--workers", type=int_arg(1), default=2, help="worker processes (default 2; 1 = serial)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr (it is off anyway unless stderr is a terminal)")


def model_setup(a: argparse.Namespace, law_name: str = "vpp") -> tuple[VPPGains, Performance, SimConfig]:
    """Gains, funnel and simulation config from the model options (validated).

    Warns on stderr if law ``law_name``'s sampled loop is unstable at --control-rate (:func:`warn_if_unstable`;
    with the delay and velocity filter of --delay-periods/--velocity-filter where the command has them).
    """
    gains = VPPGains(k=a.k, ks=a.ks, kv=a.kv)
    perf = Performance(rho0=a.rho0, rho_inf=a.rho_inf, l=a.l)
    cfg = SimConfig(control_dt=1.0 / a.control_rate)
    delay, filt = getattr(a, "delay_periods", 0), getattr(a, "velocity_filter", 0.0)
    warn_if_unstable(law_name, load(a.robot), gains, perf, a.control_rate, delay, filt)
    return gains, perf, cfg


def warn_if_unstable(
    name: str, robot: Robot, gains: VPPGains, perf: Performance, rate_hz: float, delay_periods: int = 0, filter_hz: float = 0.0
) -> None:
    """One warning line on stderr if law ``name``'s linearised zero-order-hold loop is unstable at ``rate_hz``
    (with ``delay_periods`` of computation delay and a velocity filter at ``filter_hz``)."""
    entry = law(name)
    st = zoh_stability(
        entry.name,
        robot,
        gains if entry.takes_vpp_gains else entry.impedance,
        perf,
        rate_hz,
        delay_periods=delay_periods,
        velocity_filter_hz=filter_hz,
    )
    if not st.stable:
        delayed = f" with {delay_periods} period(s) of delay" if delay_periods else ""
        sys.stderr.write(
            f"vpp: warning: {entry.label} is unstable under zero-order hold at {rate_hz:g} Hz{delayed} on robot {robot.name} "
            f"(spectral radius {st.spectral_radius:.3f} >= 1, critical rate {st.critical_rate_hz or math.nan:.4g} Hz,"
            " see `vpp stability`);"
            " raise --control-rate" + (" or lower k" if entry.takes_vpp_gains else "") + "\n"
        )


def show_progress(a: argparse.Namespace) -> bool:
    return progress.wanted(a.json, a.no_progress)


def emit(a: argparse.Namespace, data: dict[str, Any], text: str) -> int:
    """Print ``data`` as one JSON object under --json, else ``text``."""
    print(json.dumps(data) if a.json else text)
    return 0


def fmt3(v: Sequence[float], scale: float = 1.0, fmt: str = ".4g") -> str:
    return "[" + ", ".join(format(c * scale, fmt) for c in v) + "]"
