"""Benchmark of issue #4: wall time of the whole `vpp figures` set and of the Fig. 6 sweep alone.

Prints (targets on this 2-core machine: figure set <= 60 s, sweep <= 10 s):
  - the whole figure set (the default `vpp figures`: 60 amplitudes, Fig. 7 at 10 kHz, 2 workers),
    written to a temporary directory (or --out), including plotting and file writing;
  - the Fig. 6 sweep alone (60 amplitudes, 1 kHz, 2 workers), and the same sweep serially for comparison;
  - the load average before starting (the machine is shared: other work inflates the numbers).

Usage: python benchmarks/figures.py [--out DIR] [--repeats N] [--skip-serial] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time

from vpp.reproduce import FigureOptions, make_figures
from vpp.reproduce.sweep import amplitudes, sweep


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=None, help="write the figure set here (default: a temporary directory)")
    ap.add_argument("--repeats", type=int, default=1, help="repeats of each measurement; the median is reported (default 1)")
    ap.add_argument("--skip-serial", action="store_true", help="do not time the serial sweep")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()

    load = os.getloadavg()[0]
    amps = amplitudes(60)
    sweep_s = []
    for _ in range(a.repeats):
        t0 = time.perf_counter()
        sweep(amps, workers=2)
        sweep_s.append(time.perf_counter() - t0)
    serial_s = []
    if not a.skip_serial:
        t0 = time.perf_counter()
        sweep(amps, workers=1)
        serial_s.append(time.perf_counter() - t0)
    figures_s = []
    for _ in range(a.repeats):
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            make_figures(a.out or tmp, FigureOptions())
            figures_s.append(time.perf_counter() - t0)
    res = {
        "cpu_count": os.cpu_count(),
        "load_average_1min_before": load,
        "figures_s": statistics.median(figures_s),
        "sweep_60_parallel_s": statistics.median(sweep_s),
        "sweep_60_serial_s": serial_s[0] if serial_s else None,
        "repeats": a.repeats,
    }
    if a.json:
        print(json.dumps(res))
        return
    print(f"machine: {res['cpu_count']} cores, 1-min load average before start {load:.2f}")
    print(f"vpp figures (full set, 2 workers):   {res['figures_s']:6.1f} s   (target <= 60 s)")
    print(f"Fig. 6 sweep, 60 amplitudes, 2 workers: {res['sweep_60_parallel_s']:5.2f} s   (target <= 10 s)")
    if serial_s:
        print(f"Fig. 6 sweep, 60 amplitudes, serial:    {serial_s[0]:5.2f} s")


if __name__ == "__main__":
    main()
