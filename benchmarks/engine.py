"""Engine benchmark: cost of one control step of the default VPP simulation.

Prints, from one run of the paper's 3 s experiment (10 N pulse, 1 kHz control):
  - us per control step of the whole simulation loop (median of repeats),
  - us of the bare Pinocchio calls that one step makes (same calls, same count),
  - their ratio, and the real-time factor of the 3 s run.

Usage: python benchmarks/engine.py [--repeats N] [--json]
Pin to one core for the figure the issue asks for: taskset -c 0 python benchmarks/engine.py
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np
import pinocchio as pin

from vpp.disturbances import Pulse
from vpp.integrators import TABLEAUS
from vpp.simulation import SimConfig, Simulation


def bare_pinocchio_us(sim: Simulation, n: int = 20000) -> float:
    """The Pinocchio calls of one control step, called back to back (no Python math around them)."""
    r = sim.robot
    m, d, f = r.model, r.data, r.frame_id
    q, v = sim.q.copy(), sim.v.copy() + 0.1
    tau = np.zeros(3)
    lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    stages = TABLEAUS[sim.config.integrator].stages * sim.config.substeps
    best = float("inf")
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(n):
            pin.computeJointJacobiansTimeVariation(m, d, q, v)
            pin.getFrameJacobian(m, d, f, lwa)
            pin.getFrameJacobianTimeVariation(m, d, f, lwa)
            pin.updateFramePlacement(m, d, f)
            pin.crba(m, d, q)
            pin.computeCoriolisMatrix(m, d, q, v)
            pin.computeGeneralizedGravity(m, d, q)
            for _ in range(stages):
                pin.aba(m, d, q, v, tau)
        best = min(best, (time.perf_counter() - t0) / n * 1e6)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()

    cfg = SimConfig()
    duration = 3.0
    n = int(round(duration / cfg.control_dt))
    walls = []
    for _ in range(args.repeats):
        sim = Simulation("paper", disturbances=[Pulse(10.0)], config=cfg)
        t0 = time.perf_counter()
        sim.step(n)
        walls.append(time.perf_counter() - t0)
    wall = statistics.median(walls)
    step_us = wall / n * 1e6
    bare = bare_pinocchio_us(sim)
    out = {
        "integrator": f"{cfg.integrator} x{cfg.substeps}, control {1 / cfg.control_dt:.0f} Hz ZOH",
        "us_per_step": round(step_us, 2),
        "us_bare_pinocchio": round(bare, 2),
        "ratio": round(step_us / bare, 2),
        "real_time_factor": round(duration / wall, 1),
        "wall_s_3s_run": round(wall, 4),
    }
    if args.json:
        print(json.dumps(out))
    else:
        print(f"engine: {out['integrator']}")
        print(f"  {out['us_per_step']:8.2f} us per control step (median of {args.repeats} runs of 3 s)")
        print(f"  {out['us_bare_pinocchio']:8.2f} us of bare Pinocchio calls per step")
        print(f"  {out['ratio']:8.2f} x ratio")
        print(f"  {out['real_time_factor']:8.1f} x real time (3 s paper run in {out['wall_s_3s_run']} s)")


if __name__ == "__main__":
    main()
