"""Run the Section IV jobs on one pool and reduce them to the typed :class:`~vpp.reproduce.summary.Summary`."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from vpp.controllers import STIFF
from vpp.errors import NoInvariantSet
from vpp.experiments import WALL_CASES, Threshold, WallMetrics
from vpp.invariant_set import invariant_set
from vpp.pulse_metrics import InvariantSetCheck, PulseMetrics
from vpp.reproduce.certificate import certificate
from vpp.reproduce.jobs import TRANSIENT_S, CertifiedLevel, FigureOptions, section_iv_jobs
from vpp.reproduce.pool import cached_robot, run_jobs
from vpp.reproduce.summary import (
    APosteriori,
    FreeMotion,
    FreeRun,
    K2BaseRate,
    Paper,
    Setup,
    Summary,
    SweepSummary,
    Theorem1,
    ThresholdSummary,
    WallRow,
    WallSummary,
)
from vpp.reproduce.sweep import Sweep, SweepPoint, clusters
from vpp.sampling import impedance_sampling_ratio, vpp_sampling_ratio, zoh_stability
from vpp.simulation import RunResult, SimConfig
from vpp.theorem2 import force_level_estimate, mp_eigen_range, proven_force_level

PAPER_THRESHOLD_N = 12.0
"""'nominal performance is achieved for disturbances up to approximately 12 N' (Section IV)."""
A_POSTERIORI_RULE = "max_t |s_i(t)| <= pi k / 4 and |x_i(0)| <= varsigma2 on every axis => Theorem 1 applies to (43): nominal"


@dataclass(frozen=True)
class Raw:
    """The time series behind the figures (not stored in summary.json)."""

    res10: RunResult
    res40: RunResult
    sweep: Sweep
    wall: list[tuple[WallMetrics, np.ndarray, np.ndarray]]


def _rate(cfg: SimConfig) -> float:
    return 1.0 / cfg.control_dt


def _pulse(m: PulseMetrics, res: RunResult, axis: str, k: float) -> PulseMetrics:
    i = "xyz".index(axis)
    delta = float(np.max(np.abs(res.s[:, i])))
    try:
        d0 = invariant_set(delta, k)
        inv = InvariantSetCheck(delta, True, d0.varsigma1, d0.varsigma2, m.max_abs_x[i], m.max_abs_x[i] <= d0.varsigma2)
    except NoInvariantSet:
        inv = InvariantSetCheck(delta, False, None, None, m.max_abs_x[i], False)
    return replace(m, invariant_set=inv)


def _threshold(th: Threshold, k: float, cfg: SimConfig) -> ThresholdSummary:
    return ThresholdSummary(k, _rate(cfg), th.threshold_n, th.bracket_n, th.runs)


def _walls(results: list[Any], cfg: SimConfig) -> WallSummary:
    rows = {
        w.key: WallRow(r[0].peak_force_n, r[0].max_abs_error_m, r[0].final_error_m, r[0].delay)
        for w, r in zip(WALL_CASES, results, strict=True)
    }
    return WallSummary(_rate(cfg), rows)


def _wall_base(o: FigureOptions, results: list[Any]) -> WallSummary:
    robot = cached_robot(o.robot)
    ratio = impedance_sampling_ratio(robot, STIFF.kd, o.config.control_dt)
    st = zoh_stability("impedance", robot, STIFF, control_rate=_rate(o.config))
    note = (
        f"At {_rate(o.config):g} Hz zero-order-hold control the stiff impedance (Kd = {STIFF.kd:g} N s/m) "
        f"{'is discretely unstable' if not st.stable else 'is stable'} on this arm: the spectral radius of its "
        f"linearised sampled loop over the task's poses is {st.spectral_radius:.3f} (stable iff < 1; "
        f"Kd dt / lambda_min(Mp) = {ratio:.2f}); the Fig. 7 claims use the {_rate(o.wall_config):g} Hz runs."
    )
    base = _walls(results, o.config)
    return WallSummary(base.control_rate_hz, base.controllers, ratio, note, st.spectral_radius)


def _k2_base(o: FigureOptions, m: PulseMetrics) -> K2BaseRate:
    k2 = o.gains_k2.k
    ratio = vpp_sampling_ratio(o.gains_k2, o.performance, o.config.control_dt)
    st = zoh_stability("vpp", cached_robot(o.robot), o.gains_k2, o.performance, _rate(o.config))
    outcome = "stays nominal" if m.nominal else "leaves the funnel (max |x| >> 1: an unstable loop, its size is not meaningful)"
    note = (
        f"With k = {k2:g} m/s and no disturbance at all, the {_rate(o.config):g} Hz ZOH loop {outcome}: "
        f"the spectral radius of the linearised sampled loop is {st.spectral_radius:.3f} "
        f"({'unstable' if not st.stable else 'stable'}; the field's slope alone gives k h'(0) dt / rho_inf = {ratio:.2f}), "
        f"so the thresholds compared across k use {_rate(o.wall_config):g} Hz control."
    )
    return K2BaseRate(k2, _rate(o.config), m.max_abs_x, m.nominal, ratio, note, st.spectral_radius)


def _theorem1(o: FigureOptions, points: list[SweepPoint], res10: RunResult, res40: RunResult, level: CertifiedLevel) -> Theorem1:
    lam_min, lam_max = mp_eigen_range(cached_robot(o.robot))
    g, g2 = o.gains, o.gains_k2
    cert = [p.certified for p in points]
    c10, c40 = certificate(res10, g), certificate(res40, g)
    pulses = [(c10.certified, not bool(res10.mode.any())), (c40.certified, not bool(res40.mode.any()))]
    post = APosteriori(
        rule=A_POSTERIORI_RULE,
        sweep_max_abs_s_m_per_s=tuple(p.max_abs_s for p in points),
        sweep_certified=tuple(cert),
        certified_runs=sum(cert) + sum(c for c, _ in pulses) + level.certified_runs,
        certified_runs_nominal=sum(p.certified and p.nominal for p in points) + sum(c and n for c, n in pulses) + level.certified_nominal,
        pulse_10n_certified=c10.certified,
        pulse_40n_certified=c40.certified,
        level_n=level.level_n,
        level_bracket_n=level.bracket_n,
        level_runs=level.runs,
    )
    return Theorem1(
        estimate_n=force_level_estimate(g),
        estimate_k2_n=force_level_estimate(g2),
        formula="Kv * pi * k / 4",
        proven_n=proven_force_level(g, lam_min, lam_max),
        proven_k2_n=proven_force_level(g2, lam_min, lam_max),
        proven_formula="kv * pi * k / (8 * sqrt(lambda_max / lambda_min)), lambda: eigenvalues of Mp along the task",
        mp_lambda_min_kg=lam_min,
        mp_lambda_max_kg=lam_max,
        s0_norm_m_per_s=float(np.linalg.norm(res10.s[0])),
        a_posteriori=post,
    )


def measure(o: FigureOptions, on_done: Callable[[int], None] | None = None) -> tuple[Summary, Raw]:
    """Run everything (``on_done(i)`` after job i, see :func:`~vpp.reproduce.pool.run_jobs`); the summary has no claims yet."""
    jobs, _, ix = section_iv_jobs(o)
    t0 = time.perf_counter()
    results = run_jobs(jobs, o.workers, on_done)
    wall_s = time.perf_counter() - t0
    r = {key: results[s] for key, s in ix.items()}
    points: list[SweepPoint] = r["sweep"]
    sw = Sweep(tuple(points), o.axis, o.workers)
    (th1,) = r["threshold"]
    th1f, th2k = r["threshold_wall"]
    (m0k2, _) = r["k2_base"][0]
    (level,) = r["certified"]
    k, k2 = o.gains.k, o.gains_k2.k
    (m10, res10), (m40, res40) = r["pulse"]
    setup = Setup(
        o.robot,
        o.axis,
        o.gains,
        o.performance,
        _rate(o.config),
        _rate(o.wall_config),
        o.n_amplitudes,
        o.amplitude_range,
        o.threshold_tol,
        o.workers,
    )
    sweep = SweepSummary(
        o.axis, tuple(sw.amplitudes), tuple(sw.stiffness), tuple(sw.modes), tuple(p.max_abs_x for p in points), o.workers, clusters(sw)
    )
    free = FreeMotion(_rate(o.wall_config), TRANSIENT_S, FreeRun(**r["free"][0]), FreeRun(**r["free"][1]))
    summary = Summary(
        setup=setup,
        pulse_10n=_pulse(m10, res10, o.axis, k),
        pulse_40n=_pulse(m40, res40, o.axis, k),
        sweep=sweep,
        threshold=_threshold(th1, k, o.config),
        threshold_fast=_threshold(th1f, k, o.wall_config),
        threshold_k2=_threshold(th2k, k2, o.wall_config),
        k2_base_rate=_k2_base(o, m0k2),
        theorem1=_theorem1(o, points, res10, res40, level),
        paper=Paper(PAPER_THRESHOLD_N),
        wall=_walls(r["wall"], o.wall_config),
        wall_base_rate=_wall_base(o, r["wall_base"]),
        free_motion=free,
        compute_wall_s=wall_s,
    )
    return summary, Raw(res10, res40, sw, r["wall"])
