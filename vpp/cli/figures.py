"""``vpp figures``: the Section IV figure set, CSVs, summary.json and REPRODUCTION.md.

JSON keys: out, files, claims (each: id, claim, paper, measured, criterion, pass), passed, total, wall_s, compute_wall_s.
"""

from __future__ import annotations

import argparse
from typing import Any

from vpp.cli.options import (
    add_command,
    add_model_options,
    add_pool_options,
    emit,
    int_arg,
    model_setup,
    positive_float,
    rate_arg,
    show_progress,
)
from vpp.reproduce import FILES, FigureOptions, make_figures
from vpp.simulation import SimConfig


def run(a: argparse.Namespace) -> int:
    gains, perf, cfg = model_setup(a)
    opts = FigureOptions(
        robot=a.robot,
        gains=gains,
        performance=perf,
        config=cfg,
        wall_config=SimConfig(control_dt=1.0 / a.wall_rate),
        n_amplitudes=a.amplitudes,
        threshold_tol=a.threshold_tol,
        workers=a.workers,
    )
    s = make_figures(a.out, opts, show_progress=show_progress(a))
    rows = s.claims or ()
    n_pass = sum(r.passed for r in rows)
    data: dict[str, Any] = {
        "out": str(a.out),
        "files": list(FILES),
        "claims": s.to_json()["claims"],
        "passed": n_pass,
        "total": len(rows),
        "wall_s": s.total_wall_s,
        "compute_wall_s": s.compute_wall_s,
    }
    lines = [f"wrote {len(FILES)} files to {a.out}/ in {s.total_wall_s:.1f} s ({s.compute_wall_s:.1f} s of simulation)"]
    lines += [f"  {'pass' if r.passed else 'FAIL'}  {r.claim}: {r.measured}" for r in rows]
    lines.append(f"{n_pass} of {len(rows)} claims of Section IV pass; table: {a.out}/REPRODUCTION.md")
    return emit(a, data, "\n".join(lines))


def register(sub: Any) -> None:
    p = add_command(sub, "figures", "the paper's Section IV figures, CSVs, summary.json and REPRODUCTION.md", run)
    p.add_argument("--out", required=True, help="output directory (created if missing)")
    p.add_argument("--amplitudes", type=int_arg(2), default=60, help="amplitudes of the Fig. 6 sweep, 1..60 N (default 60)")
    p.add_argument(
        "--wall-rate",
        type=rate_arg,
        default=1e4,
        help="control rate [Hz] of the Fig. 7 obstacle, free-motion and cross-k threshold runs (default 10000)",
    )
    p.add_argument("--threshold-tol", type=positive_float, default=0.05, help="bisection tolerance of the thresholds [N] (default 0.05)")
    add_pool_options(p)
    add_model_options(p)
