"""``vpp threshold``: the largest pulse keeping the nominal mode. JSON keys: threshold_n, bracket_n."""

from __future__ import annotations

import argparse
import time
from typing import Any

from vpp.cli.options import add_axis, add_command, add_model_options, emit, model_setup
from vpp.experiments import threshold
from vpp.robot import load
from vpp.theorem2 import force_level_estimate

TOL_N = 0.05


def run(a: argparse.Namespace) -> int:
    gains, perf, cfg = model_setup(a)
    t0 = time.perf_counter()
    th = threshold(a.axis, load(a.robot), gains, perf, cfg, tol=TOL_N)
    wall = time.perf_counter() - t0
    text = (
        f"largest pulse keeping the nominal mode: {th.threshold_n:.3f} N "
        f"(bracket [{th.bracket_n[0]:.3f}, {th.bracket_n[1]:.3f}] N, {th.runs} runs, {wall:.1f} s)\n"
        f"  estimated level Kv*pi*k/4 = {force_level_estimate(gains):.3f} N (an estimate, not a bound); "
        "the paper reports approximately 12 N"
    )
    return emit(a, {"threshold_n": th.threshold_n, "bracket_n": list(th.bracket_n)}, text)


def register(sub: Any) -> None:
    p = add_command(sub, "threshold", f"largest pulse amplitude keeping the nominal mode (bisection to {TOL_N:g} N)", run)
    add_axis(p)
    add_model_options(p)
