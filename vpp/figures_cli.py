"""``vpp figures`` (the Section IV figure set) and ``vpp sweep`` (the Fig. 6 sweep alone).

Registered into ``vpp`` by :func:`register` (see the end of ``vpp.cli.build_parser``).
Both print readable text, or exactly one JSON object on stdout with --json.
The progress bar goes to stderr, and only when stderr is a terminal and
neither --json nor --no-progress is given.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from typing import Any

from vpp.cli import float_arg
from vpp.errors import InvalidParameter
from vpp.simulation import SimConfig


def _int_at_least(lo: int) -> Callable[[str], int]:
    def parse(s: str) -> int:
        try:
            v = int(s)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not an integer: {s!r}") from None
        if v < lo:
            raise argparse.ArgumentTypeError(f"must be an integer >= {lo}, got {s}")
        return v

    return parse


_positive_float = float_arg(0.0, inclusive=False)


def _show_progress(a: argparse.Namespace) -> bool:
    return (not a.json) and (not a.no_progress) and sys.stderr.isatty()


def _pool_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--workers", type=_int_at_least(1), default=2, help="worker processes (default 2; 1 = serial)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr (it is off anyway unless stderr is a terminal)")


def cmd_figures(a: argparse.Namespace) -> int:
    from vpp.cli import _setup
    from vpp.figures import FILES, FigureOptions, make_figures

    gains, perf, cfg = _setup(a)
    if not 20.0 <= a.wall_rate <= 1e5:
        raise InvalidParameter(f"--wall-rate must be between 20 and 100000 Hz, got {a.wall_rate}")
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
    s = make_figures(a.out, opts, progress=_show_progress(a))
    rows = s["claims"]
    n_pass = sum(r["pass"] for r in rows)
    data: dict[str, Any] = {
        "out": str(a.out),
        "files": list(FILES),
        "claims": rows,
        "passed": n_pass,
        "total": len(rows),
        "wall_s": s["total_wall_s"],
        "compute_wall_s": s["compute_wall_s"],
    }
    if a.json:
        import json

        print(json.dumps(data))
        return 0
    lines = [f"wrote {len(FILES)} files to {a.out}/ in {s['total_wall_s']:.1f} s ({s['compute_wall_s']:.1f} s of simulation)"]
    lines += [f"  {'pass' if r['pass'] else 'FAIL'}  {r['claim']}: {r['measured']}" for r in rows]
    lines.append(f"{n_pass} of {len(rows)} claims of Section IV pass; table: {a.out}/REPRODUCTION.md")
    print("\n".join(lines))
    return 0


def cmd_sweep(a: argparse.Namespace) -> int:
    from vpp.cli import _setup
    from vpp.figures_progress import Progress
    from vpp.sweep import amplitudes, clusters, sweep

    gains, perf, cfg = _setup(a)
    amps = amplitudes(a.amplitudes, a.min, a.max)
    t0 = time.perf_counter()
    with Progress(len(amps), "vpp sweep", enabled=_show_progress(a)) as bar:
        sw = sweep(amps, a.axis, a.robot, gains, perf, cfg, workers=a.workers, progress=bar)
    wall = time.perf_counter() - t0
    c = clusters(sw)
    if a.json:
        import json

        print(json.dumps({**sw.as_json(), "wall_s": wall, "clusters": c}))
        return 0
    lines = [f"pulse sweep along {a.axis}, {len(amps)} amplitudes, {a.workers} worker(s), {wall:.2f} s", "  FE [N]   K_stiff [N/m]   mode"]
    lines += [f"  {p.amplitude:7.3f}  {p.stiffness_n_per_m:13.5g}   {'nominal' if p.nominal else 'contact reaction'}" for p in sw.points]
    if c["largest_nominal_amplitude_n"] is not None and c["smallest_contact_amplitude_n"] is not None:
        lines.append(
            f"  nominal up to {c['largest_nominal_amplitude_n']:g} N, contact reaction from {c['smallest_contact_amplitude_n']:g} N"
        )
    print("\n".join(lines))
    return 0


def register(
    subparsers: Any, add_common_options: Callable[[argparse.ArgumentParser], None], commands: dict[str, Callable[[argparse.Namespace], int]]
) -> None:
    """Add the ``figures`` and ``sweep`` subcommands to the ``vpp`` parser."""
    fg = subparsers.add_parser("figures", help="the paper's Section IV figures, CSVs, summary.json and REPRODUCTION.md")
    fg.add_argument("--out", required=True, help="output directory (created if missing)")
    fg.add_argument("--amplitudes", type=_int_at_least(2), default=60, help="amplitudes of the Fig. 6 sweep, 1..60 N (default 60)")
    fg.add_argument(
        "--wall-rate",
        type=_positive_float,
        default=1e4,
        help="control rate [Hz] of the Fig. 7 obstacle, free-motion and cross-k threshold runs (default 10000)",
    )
    fg.add_argument("--threshold-tol", type=_positive_float, default=0.05, help="bisection tolerance of the thresholds [N] (default 0.05)")
    _pool_options(fg)
    add_common_options(fg)
    commands["figures"] = cmd_figures

    sw = subparsers.add_parser("sweep", help="the Fig. 6 sweep: apparent stiffness and mode per pulse amplitude")
    sw.add_argument("--amplitudes", type=_int_at_least(1), default=60, help="number of amplitudes (default 60)")
    sw.add_argument("--min", type=_positive_float, default=1.0, help="smallest amplitude [N] (default 1)")
    sw.add_argument("--max", type=_positive_float, default=60.0, help="largest amplitude [N] (default 60)")
    sw.add_argument("--axis", choices=["x", "y", "z"], default="x")
    _pool_options(sw)
    add_common_options(sw)
    commands["sweep"] = cmd_sweep
