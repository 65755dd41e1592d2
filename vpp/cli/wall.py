"""``vpp wall``: the spring-obstacle experiment (Fig. 7). JSON keys: those of WallMetrics.as_json."""

from __future__ import annotations

import argparse
from typing import Any

from vpp.cli.options import add_command, add_model_options, emit, float_arg, model_setup
from vpp.controllers import SWITCH_DELAY_S
from vpp.errors import InvalidParameter
from vpp.experiments import WALL_CASES, wall_experiment
from vpp.laws import law
from vpp.robot import load

CONTROLLERS = list(dict.fromkeys(w.controller for w in WALL_CASES))
"""The laws of the obstacle comparison (vpp, impedance, switched)."""


def run(a: argparse.Namespace) -> int:
    gains, perf, cfg = model_setup(a, a.controller)
    entry = law(a.controller)
    if a.delay is not None and not entry.switches:
        raise InvalidParameter("--delay applies only to --controller switched")
    delay = SWITCH_DELAY_S if a.delay is None else a.delay
    robot = load(a.robot)
    m, _ = wall_experiment(a.controller, delay, robot, gains, perf, cfg)
    name = a.controller + (f" (delay {delay:g} s)" if entry.switches else "")
    text = "\n".join(
        [
            f"spring obstacle (1000 N/m, 1.0-1.5 s) against {name} on robot {a.robot}, control {a.control_rate:g} Hz",
            f"  peak interaction force   {m.peak_force_n:.4g} N",
            f"  max |e|                  {m.max_abs_error_m * 1000:.4g} mm",
            f"  final |e|                {m.final_error_m * 1000:.4g} mm",
        ]
    )
    return emit(a, m.as_json(), text)


def register(sub: Any) -> None:
    p = add_command(sub, "wall", "the spring-obstacle experiment (Fig. 7)", run)
    p.add_argument("--controller", choices=CONTROLLERS, default="vpp")
    p.add_argument(
        "--delay", type=float_arg(0.0), default=None, help=f"switching delay [s] for --controller switched (default {SWITCH_DELAY_S:g})"
    )
    add_model_options(p)
