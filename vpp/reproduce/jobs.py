"""The runs of Section IV as pool jobs (set-ups: docs/model.md §3), and the options that choose them.

* pulses FE = 10 N and 40 N (Fig. 4, 5, funnel.png) and the Fig. 6 sweep at the base
  control rate (default 1 kHz zero-order hold, the rate the threshold of the paper's 0.1 s pulse is measured at);
* the nominal-mode threshold for k (base and fast rate) and for 2k (fast rate), by bisection;
* the largest pulse the a-posteriori check of Theorem 2 certifies (base rate);
* the spring obstacle against the four laws of Fig. 7 at the fast rate (default 10 kHz: the
  paper's stiff impedance is discretely unstable at 1 kHz on this arm), and at the base rate
  for reference;
* free motion of VPP and of the stiff impedance at the fast rate (the tracking claim).

Every job is a module-level function of picklable values (:mod:`vpp.reproduce.pool`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from vpp.controllers import VPPGains
from vpp.errors import InvalidParameter
from vpp.experiments import WALL_CASES, Threshold, WallMetrics, pulse_experiment, threshold, wall_experiment
from vpp.performance import Performance
from vpp.pulse_metrics import PulseMetrics
from vpp.reproduce.certificate import certificate
from vpp.reproduce.pool import DEFAULT_WORKERS, Job, cached_robot
from vpp.reproduce.sweep import amplitudes, sweep_jobs
from vpp.simulation import RunResult, SimConfig, run
from vpp.theorem2 import force_level_estimate

TRANSIENT_S = 0.5
"""Free-motion tracking is compared after this time, when rho(t) is within 0.1 % of rho_inf."""


@dataclass(frozen=True)
class FigureOptions:
    """What ``vpp figures`` runs. Defaults: the paper's set-up, 60 amplitudes 1..60 N, Fig. 7 at 10 kHz."""

    robot: str = "paper"
    gains: VPPGains = field(default_factory=VPPGains)
    performance: Performance = field(default_factory=Performance)
    config: SimConfig = field(default_factory=SimConfig)
    wall_config: SimConfig = field(default_factory=lambda: SimConfig(control_dt=1e-4))
    n_amplitudes: int = 60
    amplitude_range: tuple[float, float] = (1.0, 60.0)
    threshold_tol: float = 0.05
    k_factor: float = 2.0
    workers: int = DEFAULT_WORKERS
    axis: str = "x"

    def __post_init__(self) -> None:
        if not (math.isfinite(self.k_factor) and self.k_factor > 0 and self.k_factor != 1.0):
            raise InvalidParameter(f"k_factor must be a positive number other than 1, got {self.k_factor}")
        if not (math.isfinite(self.threshold_tol) and self.threshold_tol > 0):
            raise InvalidParameter(f"threshold_tol must be > 0, got {self.threshold_tol}")

    @property
    def gains_k2(self) -> VPPGains:
        return VPPGains(k=self.gains.k * self.k_factor, ks=self.gains.ks, kv=self.gains.kv)


@dataclass(frozen=True)
class CertifiedLevel:
    """Largest pulse the a-posteriori check certifies (bisection; None if not even 0 N), and how many of the
    certified runs of the bisection were nominal (all of them, if Theorem 1 holds)."""

    level_n: float | None
    bracket_n: tuple[float, float] | None
    runs: int
    certified_runs: int
    certified_nominal: int


def pulse_job(
    amplitude: float, axis: str, robot: str, gains: VPPGains, perf: Performance, cfg: SimConfig
) -> tuple[PulseMetrics, RunResult]:
    return pulse_experiment(amplitude, axis, cached_robot(robot), gains, perf, cfg)


def threshold_job(
    axis: str, robot: str, gains: VPPGains, perf: Performance, cfg: SimConfig, tol: float, bracketed: bool = False
) -> Threshold:
    """Bisection on [0, 60] N (as ``vpp threshold``), or, with ``bracketed``, on [E, 1.5 E] around the
    estimate E = Kv pi k / 4 (fewer runs; falls back to [0, E] if E already leaves the nominal mode)."""
    rob = cached_robot(robot)
    if not bracketed:
        return threshold(axis, rob, gains, perf, cfg, tol=tol)
    est = force_level_estimate(gains)
    try:
        return threshold(axis, rob, gains, perf, cfg, lo=est, hi=1.5 * est, tol=tol)
    except InvalidParameter:
        return threshold(axis, rob, gains, perf, cfg, lo=0.0, hi=est, tol=tol)


def certified_level_job(axis: str, robot: str, gains: VPPGains, perf: Performance, cfg: SimConfig, tol: float) -> CertifiedLevel:
    """Bisection on the pulse amplitude for the boundary of the a-posteriori check, to ``tol`` N, from [0, 2 E]."""
    rob = cached_robot(robot)
    runs = certified = nominal = 0

    def ok(amplitude: float) -> bool:
        nonlocal runs, certified, nominal
        m, res = pulse_experiment(amplitude, axis, rob, gains, perf, cfg)
        runs += 1
        c = certificate(res, gains).certified
        certified += c
        nominal += c and m.nominal
        return c

    lo, hi = 0.0, 2.0 * force_level_estimate(gains)
    if not ok(lo):
        return CertifiedLevel(None, None, runs, certified, nominal)
    while ok(hi):
        lo, hi = hi, 2.0 * hi
        if hi > 1e4:
            return CertifiedLevel(lo, None, runs, certified, nominal)
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return CertifiedLevel(lo, (lo, hi), runs, certified, nominal)


def wall_job(
    controller: str, delay: float, robot: str, gains: VPPGains, perf: Performance, cfg: SimConfig
) -> tuple[WallMetrics, np.ndarray, np.ndarray]:
    """Obstacle run; the force series comes back at 1 ms spacing (peak from the full-rate run)."""
    m, res = wall_experiment(controller, delay, cached_robot(robot), gains, perf, cfg)
    every = max(1, int(round(1e-3 / cfg.control_dt)))
    return m, res.t[::every].copy(), np.linalg.norm(res.fc, axis=1)[::every].copy()


def free_job(controller: str, robot: str, gains: VPPGains, perf: Performance, cfg: SimConfig) -> dict[str, float]:
    """Free motion along the paper's trajectory: Euclidean tracking error |e(t)| [m]."""
    res = run(3.0, cached_robot(robot), controller, gains, perf, (), cfg)
    err = np.linalg.norm(res.e, axis=1)
    return {
        "max_abs_error_m": float(err.max()),
        "max_abs_error_after_transient_m": float(err[res.t >= TRANSIENT_S].max()),
        "final_error_m": float(err[-1]),
        "rms_error_m": float(np.sqrt(np.mean(err**2))),
    }


def section_iv_jobs(o: FigureOptions) -> tuple[list[Job], list[str], dict[str, slice]]:
    """All runs, the longest first (so two workers finish together): (jobs, a name per job, key -> slice of jobs)."""
    g2 = o.gains_k2
    common: tuple[Any, ...] = (o.robot, o.gains, o.performance)
    jobs: list[Job] = []
    notes: list[str] = []
    index: dict[str, slice] = {}

    def add(key: str, items: list[Job], names: list[str]) -> None:
        index[key] = slice(len(jobs), len(jobs) + len(items))
        jobs.extend(items)
        notes.extend(names)

    add(
        "threshold_wall",
        [(threshold_job, (o.axis, o.robot, g, o.performance, o.wall_config, o.threshold_tol, True)) for g in (o.gains, g2)],
        [f"threshold k={o.gains.k:g} (fast rate)", f"threshold k={g2.k:g} (fast rate)"],
    )
    add(
        "wall", [(wall_job, (w.controller, w.delay, *common, o.wall_config)) for w in WALL_CASES], [f"obstacle {w.key}" for w in WALL_CASES]
    )
    add("free", [(free_job, (c, *common, o.wall_config)) for c in ("vpp", "impedance")], ["free vpp", "free impedance"])
    add("threshold", [(threshold_job, (o.axis, *common, o.config, o.threshold_tol))], [f"threshold k={o.gains.k:g}"])
    add("certified", [(certified_level_job, (o.axis, *common, o.config, o.threshold_tol))], ["a-posteriori level"])
    add(
        "wall_base",
        [(wall_job, (w.controller, w.delay, *common, o.config)) for w in WALL_CASES],
        [f"obstacle {w.key} (base rate)" for w in WALL_CASES],
    )
    add("pulse", [(pulse_job, (a, o.axis, *common, o.config)) for a in (10.0, 40.0)], ["pulse 10 N", "pulse 40 N"])
    add("k2_base", [(pulse_job, (0.0, o.axis, o.robot, g2, o.performance, o.config))], [f"no pulse, k={g2.k:g}"])
    amps = amplitudes(o.n_amplitudes, *o.amplitude_range)
    add("sweep", sweep_jobs(amps, o.axis, o.robot, o.gains, o.performance, o.config), [f"sweep {a:g} N" for a in amps])
    return jobs, notes, index
