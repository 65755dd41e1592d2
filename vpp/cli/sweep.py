"""``vpp sweep``: the Fig. 6 sweep alone.

JSON keys: axis, amplitudes_n, stiffness_n_per_m, mode, max_abs_x, workers, wall_s, clusters.
"""

from __future__ import annotations

import argparse
import time
from typing import Any

from vpp.cli.options import (
    add_axis,
    add_command,
    add_model_options,
    add_pool_options,
    emit,
    int_arg,
    model_setup,
    positive_float,
    show_progress,
)
from vpp.reproduce import progress
from vpp.reproduce.sweep import amplitudes, clusters, sweep


def run(a: argparse.Namespace) -> int:
    gains, perf, cfg = model_setup(a)
    amps = amplitudes(a.amplitudes, a.min, a.max)
    t0 = time.perf_counter()
    with progress.bar(len(amps), "vpp sweep", show_progress(a)) as bar:
        sw = sweep(amps, a.axis, a.robot, gains, perf, cfg, workers=a.workers, on_done=progress.on_done(bar, [f"{x:g} N" for x in amps]))
    wall = time.perf_counter() - t0
    c = clusters(sw)
    lines = [f"pulse sweep along {a.axis}, {len(amps)} amplitudes, {a.workers} worker(s), {wall:.2f} s", "  FE [N]   K_stiff [N/m]   mode"]
    lines += [f"  {p.amplitude:7.3f}  {p.stiffness_n_per_m:13.5g}   {'nominal' if p.nominal else 'contact reaction'}" for p in sw.points]
    if c.largest_nominal_amplitude_n is not None and c.smallest_contact_amplitude_n is not None:
        lines.append(f"  nominal up to {c.largest_nominal_amplitude_n:g} N, contact reaction from {c.smallest_contact_amplitude_n:g} N")
    return emit(a, {**sw.as_json(), "wall_s": wall, "clusters": c.as_json()}, "\n".join(lines))


def register(sub: Any) -> None:
    p = add_command(sub, "sweep", "the Fig. 6 sweep: apparent stiffness and mode per pulse amplitude", run)
    p.add_argument("--amplitudes", type=int_arg(1), default=60, help="number of amplitudes (default 60)")
    p.add_argument("--min", type=positive_float, default=1.0, help="smallest amplitude [N] (default 1)")
    p.add_argument("--max", type=positive_float, default=60.0, help="largest amplitude [N] (default 60)")
    add_axis(p)
    add_pool_options(p)
    add_model_options(p)
