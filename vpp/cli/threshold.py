"""``vpp threshold [--duration SECONDS]``: the largest pulse keeping the nominal mode. JSON keys: threshold_n, bracket_n, duration_s.

--duration is how long the push lasts (the paper's tanh pulse: 0.1 s). A short pulse is helped by the lag of the
velocity loop (s has not reached -Fc / Kv when it ends); a push held for 0.5 s or more meets the steady-state
balance, close to Kv pi k / 4.
"""

from __future__ import annotations

import argparse
import time
from typing import Any

from vpp.cli.options import add_axis, add_command, add_model_options, emit, float_arg, model_setup
from vpp.experiments import PAPER_PULSE_S, threshold
from vpp.robot import load
from vpp.theorem2 import force_level_estimate

TOL_N = 0.05


def run(a: argparse.Namespace) -> int:
    gains, perf, cfg = model_setup(a)
    t0 = time.perf_counter()
    th = threshold(a.axis, load(a.robot), gains, perf, cfg, tol=TOL_N, pulse_duration=a.duration)
    wall = time.perf_counter() - t0
    push = "the paper's 0.1 s tanh pulse" if a.duration == PAPER_PULSE_S else f"a tanh push held {a.duration:g} s"
    text = (
        f"largest push keeping the nominal mode ({push}, from t = 0.95 s): {th.threshold_n:.3f} N "
        f"(bracket [{th.bracket_n[0]:.3f}, {th.bracket_n[1]:.3f}] N, {th.runs} runs, {wall:.1f} s)\n"
        f"  estimated level Kv*pi*k/4 = {force_level_estimate(gains):.3f} N (an estimate, not a bound: the steady-state balance"
        " a sustained push meets; a short pulse is helped by its transient); the paper reports approximately 12 N for its 0.1 s pulse"
    )
    return emit(a, {"threshold_n": th.threshold_n, "bracket_n": list(th.bracket_n), "duration_s": a.duration}, text)


def register(sub: Any) -> None:
    p = add_command(sub, "threshold", f"largest pulse amplitude keeping the nominal mode (bisection to {TOL_N:g} N)", run)
    add_axis(p)
    p.add_argument(
        "--duration",
        type=float_arg(0.01, upper=10.0),
        default=PAPER_PULSE_S,
        help=f"how long the push lasts [s], 0.01-10 (default {PAPER_PULSE_S:g}: the paper's pulse)",
    )
    add_model_options(p)
