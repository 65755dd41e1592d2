"""``vpp pulse``: the paper's tanh pulse experiment (Fig. 4/5). JSON keys: those of PulseMetrics.as_json."""

from __future__ import annotations

import argparse
from typing import Any

from vpp.cli.options import add_axis, add_command, add_model_options, emit, float_arg, fmt3, model_setup
from vpp.experiments import pulse_experiment
from vpp.robot import load


def run(a: argparse.Namespace) -> int:
    gains, perf, cfg = model_setup(a)
    m, _ = pulse_experiment(a.amplitude, a.axis, load(a.robot), gains, perf, cfg)
    back = (
        "never left" if m.nominal else ("never returned" if m.back_to_nominal_s is None else f"{m.back_to_nominal_s:.3f} s after the pulse")
    )
    text = "\n".join(
        [
            f"pulse {m.amplitude:g} N along {m.axis} on robot {a.robot} (VPP, k={gains.k:g}, ks={gains.ks:g}, Kv={gains.kv:g})",
            f"  max |x|               {fmt3(m.max_abs_x)}",
            f"  max |e|  [mm]         {fmt3(m.max_abs_error_m, 1000.0)}",
            f"  apparent stiffness    {m.apparent_stiffness_n_per_m:.4g} N/m",
            f"  mode                  {'nominal throughout' if m.nominal else 'left the funnel (contact reaction)'}",
            f"  back to nominal       {back}",
            f"  {m.steps} control steps in {m.wall_s:.3f} s ({m.steps * cfg.control_dt / m.wall_s:.1f}x real time)",
        ]
    )
    return emit(a, m.as_json(), text)


def register(sub: Any) -> None:
    p = add_command(sub, "pulse", "the paper's tanh pulse experiment (Fig. 4/5)", run)
    p.add_argument("--amplitude", type=float_arg(), required=True, help="pulse amplitude FE [N]")
    add_axis(p)
    add_model_options(p)
