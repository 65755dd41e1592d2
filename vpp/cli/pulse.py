"""``vpp pulse``: the paper's tanh pulse experiment (Fig. 4/5). JSON keys: those of PulseMetrics.as_json.

``--amplitude 0`` is the run with no push; ``--seconds`` its length (a push's run is lengthened to end 0.5 s
after it); ``--plant-substeps N`` integrates the plant in N steps per control period (the control held) and
``max_abs_x_between_samples`` is the largest |x_i| over all of them (``max_abs_x``: at the control instants).

A real arm (:mod:`vpp.effects`): ``--delay-periods --noise-q --noise-v --velocity-filter --payload --torque-limit
--seed``; the JSON adds ``effects`` (their values, by Effects field name) and ``saturated_s`` (time some applied
torque was at the limit [s]).
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from typing import Any

import numpy as np

from vpp.cli.options import (
    add_axis,
    add_command,
    add_effects_options,
    add_model_options,
    effects_of,
    emit,
    float_arg,
    fmt3,
    int_arg,
    model_setup,
)
from vpp.experiments import PAPER_DURATION, pulse_experiment
from vpp.robot import load

MAX_SECONDS = 600.0
"""Longest run ``--seconds`` accepts [s]."""
MAX_SUBSTEPS = 1000
"""Most plant steps per control period ``--plant-substeps`` accepts."""


def run(a: argparse.Namespace) -> int:
    effects = effects_of(a)
    gains, perf, cfg = model_setup(a)
    cfg = replace(cfg, substeps=a.plant_substeps)
    m, res = pulse_experiment(a.amplitude, a.axis, load(a.robot), gains, perf, cfg, duration=a.seconds, trace_plant=True, effects=effects)
    back = (
        "never left" if m.nominal else ("never returned" if m.back_to_nominal_s is None else f"{m.back_to_nominal_s:.3f} s after the pulse")
    )
    push = f"pulse {m.amplitude_n:g} N along {a.axis}" if m.amplitude_n != 0.0 else "no push"
    between = m.max_abs_x_between_samples if m.max_abs_x_between_samples is not None else (float("nan"),) * 3
    text = "\n".join(
        [
            f"{push} on robot {a.robot} (VPP, k={gains.k:g}, ks={gains.ks:g}, Kv={gains.kv:g}), {res.t[-1]:g} s,"
            f" {1.0 / cfg.control_dt:g} Hz control, {cfg.substeps} plant step(s) per period",
            f"  max |x|               {fmt3(m.max_abs_x)}  (at the control instants)",
            f"  max |x| between       {fmt3(between)}  (over every plant step)",
            f"  max |e|  [mm]         {fmt3(m.max_abs_error_m, 1000.0)}",
            f"  max |u|  [N m]        {fmt3(np.max(np.abs(res.u), axis=0).tolist())}  (held between the instants)",
            f"  effects               {effects.label()}" + (f"; saturated {res.saturated_s:.3f} s" if effects.torque_limit else ""),
            f"  apparent stiffness    {m.apparent_stiffness_n_per_m:.4g} N/m",
            f"  mode                  {'nominal throughout' if m.nominal else 'left the funnel (contact reaction)'}",
            f"  back to nominal       {back}",
            f"  {m.steps} control steps in {m.wall_s:.3f} s ({m.steps * cfg.control_dt / m.wall_s:.1f}x real time)",
        ]
    )
    return emit(a, {**m.as_json(), "effects": effects.as_json(), "saturated_s": res.saturated_s}, text)


def register(sub: Any) -> None:
    p = add_command(sub, "pulse", "the paper's tanh pulse experiment (Fig. 4/5); --amplitude 0: no push", run)
    p.add_argument("--amplitude", type=float_arg(), required=True, help="pulse amplitude FE [N] (0: a run with no push)")
    add_axis(p)
    p.add_argument(
        "--seconds",
        type=float_arg(0.0, inclusive=False, upper=MAX_SECONDS),
        default=PAPER_DURATION,
        help=f"the run's length [s] (default {PAPER_DURATION:g}; with a push, at least until 0.5 s after it)",
    )
    p.add_argument(
        "--plant-substeps",
        type=int_arg(1, MAX_SUBSTEPS),
        default=1,
        help="plant integration steps per control period, the control held (default 1); max_abs_x_between_samples is over all of them",
    )
    add_model_options(p)
    add_effects_options(p)
