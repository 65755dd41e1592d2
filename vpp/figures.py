"""Headless reproduction of the paper's Section IV (``vpp figures``): figures, CSVs, summary.json, REPRODUCTION.md.

Runs (SPEC §3), all on one process pool (:func:`vpp.sweep.run_jobs`):
  * pulses FE = 10 N and 40 N (Fig. 4, 5, funnel.png) and the Fig. 6 sweep, at the
    base control rate (default 1 kHz ZOH, as the threshold of 10.72 N was measured);
  * the nominal-mode threshold for k and for 2k (bisection), Theorem 1's estimate Kv pi k / 4;
  * the spring obstacle against VPP, stiff impedance and switched impedance (0.001 s, 0.2 s)
    at 10 kHz control (Fig. 7): the paper's stiff impedance (Kd = 450) is discretely
    unstable at 1 kHz ZOH on this arm, so the 1 kHz numbers are recorded only for reference;
  * free motion (no disturbance) of VPP and stiff impedance at 10 kHz (tracking claim).
Every claim row of REPRODUCTION.md is computed from summary.json (:mod:`vpp.figures_claims`).
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from vpp.controllers import STIFF, VPPGains
from vpp.errors import InvalidParameter, NoInvariantSet
from vpp.experiments import PulseMetrics, Threshold, WallMetrics, pulse_experiment, threshold, wall_experiment
from vpp.figures_progress import Progress
from vpp.invariant_set import invariant_set
from vpp.performance import Performance
from vpp.sampling import impedance_sampling_ratio
from vpp.simulation import SimConfig, run
from vpp.sweep import DEFAULT_WORKERS, Job, Sweep, SweepPoint, amplitudes, cached_robot, clusters, run_jobs, sweep_jobs
from vpp.transformation import H_M, V, h

PAPER_THRESHOLD_N = 12.0
TRANSIENT_S = 0.5
"""Free-motion tracking is compared after this time, when rho(t) is within 0.1 % of rho_inf."""
WALLS = (("vpp", 0.2, "vpp"), ("impedance", 0.2, "impedance"), ("switched", 0.001, "switched_1ms"), ("switched", 0.2, "switched_200ms"))
FILES = (
    "fig4.png",
    "fig5.png",
    "fig6.png",
    "fig7.png",
    "funnel.png",
    "potential.png",
    "fig4.csv",
    "fig5.csv",
    "fig6.csv",
    "fig7.csv",
    "funnel.csv",
    "potential.csv",
    "summary.json",
    "REPRODUCTION.md",
)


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


# ----------------------------------------------------------------------------- pool jobs (module level: picklable)
def _pulse_job(amplitude: float, axis: str, robot: str, gains: VPPGains, perf: Performance, cfg: SimConfig) -> tuple[PulseMetrics, Any]:
    return pulse_experiment(amplitude, axis, cached_robot(robot), gains, perf, cfg)


def _threshold_job(
    axis: str, robot: str, gains: VPPGains, perf: Performance, cfg: SimConfig, tol: float, bracketed: bool = False
) -> Threshold:
    """Bisection on [0, 60] N (as ``vpp threshold``), or, with ``bracketed``, on [E, 1.5 E] around Theorem 1's
    estimate E = Kv pi k / 4 (fewer runs; falls back to [0, E] if E already leaves the nominal mode)."""
    rob = cached_robot(robot)
    if not bracketed:
        return threshold(axis, rob, gains, perf, cfg, tol=tol)
    est = gains.kv * H_M * gains.k
    try:
        return threshold(axis, rob, gains, perf, cfg, lo=est, hi=1.5 * est, tol=tol)
    except InvalidParameter:
        return threshold(axis, rob, gains, perf, cfg, lo=0.0, hi=est, tol=tol)


def _wall_job(
    controller: str, delay: float, robot: str, gains: VPPGains, perf: Performance, cfg: SimConfig
) -> tuple[WallMetrics, np.ndarray, np.ndarray]:
    """Obstacle run; the force series comes back at 1 ms spacing (peak from the full-rate run)."""
    m, res = wall_experiment(controller, delay, cached_robot(robot), gains, perf, cfg)
    every = max(1, int(round(1e-3 / cfg.control_dt)))
    return m, res.t[::every].copy(), np.linalg.norm(res.fc, axis=1)[::every].copy()


def _free_job(controller: str, robot: str, gains: VPPGains, perf: Performance, cfg: SimConfig) -> dict[str, float]:
    """Free motion along the paper's trajectory: Euclidean tracking error |e(t)| [m]."""
    res = run(3.0, cached_robot(robot), controller, gains, perf, (), cfg)
    err = np.linalg.norm(res.e, axis=1)
    return {
        "max_abs_error_m": float(err.max()),
        "max_abs_error_after_transient_m": float(err[res.t >= TRANSIENT_S].max()),
        "final_error_m": float(err[-1]),
        "rms_error_m": float(np.sqrt(np.mean(err**2))),
    }


# ----------------------------------------------------------------------------- measuring
def _jobs(o: FigureOptions) -> tuple[list[Job], list[str], dict[str, slice]]:
    """All runs, the longest first (so two workers finish together)."""
    g2 = VPPGains(k=o.gains.k * o.k_factor, ks=o.gains.ks, kv=o.gains.kv)
    common = (o.robot, o.gains, o.performance)
    jobs: list[Job] = []
    notes: list[str] = []
    index: dict[str, slice] = {}

    def add(key: str, items: list[Job], names: list[str]) -> None:
        index[key] = slice(len(jobs), len(jobs) + len(items))
        jobs.extend(items)
        notes.extend(names)

    add(
        "threshold_wall",
        [(_threshold_job, (o.axis, o.robot, g, o.performance, o.wall_config, o.threshold_tol, True)) for g in (o.gains, g2)],
        [f"threshold k={o.gains.k:g} (fast rate)", f"threshold k={g2.k:g} (fast rate)"],
    )
    add("wall", [(_wall_job, (c, d, *common, o.wall_config)) for c, d, _ in WALLS], [f"obstacle {n}" for _, _, n in WALLS])
    add("free", [(_free_job, (c, *common, o.wall_config)) for c in ("vpp", "impedance")], ["free vpp", "free impedance"])
    add("threshold", [(_threshold_job, (o.axis, *common, o.config, o.threshold_tol))], [f"threshold k={o.gains.k:g}"])
    add("wall_base", [(_wall_job, (c, d, *common, o.config)) for c, d, _ in WALLS], [f"obstacle {n} (base rate)" for _, _, n in WALLS])
    add("pulse", [(_pulse_job, (a, o.axis, *common, o.config)) for a in (10.0, 40.0)], ["pulse 10 N", "pulse 40 N"])
    add("k2_base", [(_pulse_job, (0.0, o.axis, o.robot, g2, o.performance, o.config))], [f"no pulse, k={g2.k:g}"])
    amps = amplitudes(o.n_amplitudes, *o.amplitude_range)
    add("sweep", sweep_jobs(amps, o.axis, o.robot, o.gains, o.performance, o.config), [f"sweep {a:g} N" for a in amps])
    return jobs, notes, index


def _invariant(delta: float, k: float) -> dict[str, Any]:
    try:
        d0 = invariant_set(delta, k)
    except NoInvariantSet:
        return {"delta_m_per_s": delta, "exists": False, "varsigma1": None, "varsigma2": None}
    return {"delta_m_per_s": delta, "exists": True, "varsigma1": d0.varsigma1, "varsigma2": d0.varsigma2}


def _pulse_summary(m: PulseMetrics, res: Any, axis: str, k: float) -> dict[str, Any]:
    i = "xyz".index(axis)
    out = {"amplitude_n": m.amplitude, **m.as_json()}
    inv = _invariant(float(np.max(np.abs(res.s[:, i]))), k)
    inv["max_abs_x_axis"] = m.max_abs_x[i]
    inv["inside_d0"] = bool(inv["exists"] and m.max_abs_x[i] <= inv["varsigma2"])
    out["invariant_set"] = inv
    return out


def _threshold_summary(th: Threshold, k: float, cfg: SimConfig) -> dict[str, Any]:
    rate = 1.0 / cfg.control_dt
    return {"k": k, "control_rate_hz": rate, "threshold_n": th.threshold_n, "bracket_n": list(th.bracket_n), "runs": th.runs}


def _wall_summary(results: list[Any], cfg: SimConfig) -> dict[str, Any]:
    return {
        "control_rate_hz": 1.0 / cfg.control_dt,
        "controllers": {name: {**r[0].as_json(), "delay_s": r[0].delay} for (_, _, name), r in zip(WALLS, results, strict=True)},
    }


def measure(o: FigureOptions, progress: Progress | None = None) -> tuple[dict[str, Any], dict[str, Any]]:
    """Run everything; return (summary without claims, raw results for the tables)."""
    jobs, notes, ix = _jobs(o)
    t0 = time.perf_counter()
    results = run_jobs(jobs, o.workers, progress, notes)
    wall_s = time.perf_counter() - t0
    r = {key: results[s] for key, s in ix.items()}
    points: list[SweepPoint] = r["sweep"]
    sw = Sweep(tuple(points), o.axis, o.workers)
    (th1,) = r["threshold"]
    th1f, th2 = r["threshold_wall"]
    (m0k2, _) = r["k2_base"][0]
    k, k2 = o.gains.k, o.gains.k * o.k_factor
    est = {kk: o.gains.kv * H_M * kk for kk in (k, k2)}
    (m10, res10), (m40, res40) = r["pulse"]
    base = _wall_summary(r["wall_base"], o.config)
    base["stiff_stability_ratio"] = impedance_sampling_ratio(cached_robot(o.robot), STIFF.kd, o.config.control_dt)
    base["note"] = (
        f"At {1.0 / o.config.control_dt:g} Hz zero-order-hold control the stiff impedance (Kd = {STIFF.kd:g}) "
        f"{'is discretely unstable' if base['stiff_stability_ratio'] >= 2 else 'is within the ZOH stability limit'} on this arm "
        f"(Kd dt / lambda_min(Mp) = {base['stiff_stability_ratio']:.2f}, unstable above 2); the Fig. 7 claims use the "
        f"{1.0 / o.wall_config.control_dt:g} Hz runs."
    )
    summary: dict[str, Any] = {
        "setup": {
            "robot": o.robot,
            "axis": o.axis,
            "gains": {"k": k, "ks": o.gains.ks, "kv": o.gains.kv},
            "performance": {"rho0": o.performance.rho0, "rho_inf": o.performance.rho_inf, "l": o.performance.l},
            "control_rate_hz": 1.0 / o.config.control_dt,
            "wall_control_rate_hz": 1.0 / o.wall_config.control_dt,
            "n_amplitudes": o.n_amplitudes,
            "amplitude_range_n": list(o.amplitude_range),
            "threshold_tol_n": o.threshold_tol,
            "workers": o.workers,
        },
        "pulse_10n": _pulse_summary(m10, res10, o.axis, k),
        "pulse_40n": _pulse_summary(m40, res40, o.axis, k),
        "sweep": {**sw.as_json(), "clusters": clusters(sw)},
        "threshold": _threshold_summary(th1, k, o.config),
        "threshold_fast": _threshold_summary(th1f, k, o.wall_config),
        "threshold_k2": _threshold_summary(th2, k2, o.wall_config),
        "k2_base_rate": {
            "k": k2,
            "control_rate_hz": 1.0 / o.config.control_dt,
            "zero_pulse_max_abs_x": list(m0k2.max_abs_x),
            "zero_pulse_nominal": m0k2.nominal,
            "field_stiffness_ratio": k2 * (math.pi**2 / 4) / o.performance.rho_inf * o.config.control_dt,
            "note": (
                f"With k = {k2:g} and no disturbance at all, the {1.0 / o.config.control_dt:g} Hz ZOH loop "
                f"{'stays nominal' if m0k2.nominal else 'leaves the funnel (max |x| = ' + format(max(m0k2.max_abs_x), '.3g') + ')'}: "
                f"the field's slope k h'(0) / rho_inf = k pi^2 / (4 rho_inf) times dt is "
                f"{k2 * (math.pi**2 / 4) / o.performance.rho_inf * o.config.control_dt:.2f} (about 2 is the discrete limit), "
                f"so the thresholds compared across k use {1.0 / o.wall_config.control_dt:g} Hz control."
            ),
        },
        "theorem1": {"estimate_n": est[k], "estimate_k2_n": est[k2], "formula": "Kv * pi * k / 4"},
        "paper": {"threshold_n": PAPER_THRESHOLD_N},
        "wall": _wall_summary(r["wall"], o.wall_config),
        "wall_base_rate": base,
        "free_motion": {
            "control_rate_hz": 1.0 / o.wall_config.control_dt,
            "transient_s": TRANSIENT_S,
            "vpp": r["free"][0],
            "impedance": r["free"][1],
        },
        "compute_wall_s": wall_s,
    }
    raw = {"res10": res10, "res40": res40, "sweep": sw, "wall": r["wall"]}
    return summary, raw


# ----------------------------------------------------------------------------- tables (= CSVs)
def tables(summary: dict[str, Any], raw: dict[str, Any]) -> dict[str, dict[str, np.ndarray]]:
    """The table behind every figure; the CSV files are these, column for column."""
    out: dict[str, dict[str, np.ndarray]] = {}
    i = "xyz".index(summary["setup"]["axis"])
    for name, res in (("fig4", raw["res10"]), ("fig5", raw["res40"])):
        out[name] = {
            "t_s": res.t,
            "e1_mm": 1e3 * res.e[:, 0],
            "e2_mm": 1e3 * res.e[:, 1],
            "e3_mm": 1e3 * res.e[:, 2],
            "rho_mm": 1e3 * res.rho,
            "neg_rho_mm": -1e3 * res.rho,
            "fc_x_n": res.fc[:, i],
        }
    sw: Sweep = raw["sweep"]
    k_stiff = np.array(sw.stiffness)
    nominal = np.array([p.nominal for p in sw.points])
    out["fig6"] = {
        "amplitude_n": np.array(sw.amplitudes),
        "stiffness_n_per_m": k_stiff,
        "nominal": nominal.astype(float),
        "max_abs_x": np.array([p.max_abs_x for p in sw.points]),
        "stiffness_nominal_n_per_m": np.where(nominal, k_stiff, np.nan),
        "stiffness_contact_n_per_m": np.where(nominal, np.nan, k_stiff),
    }
    t = raw["wall"][0][1]
    out["fig7"] = {"t_s": t, **{f"fc_{name}_n": r[2] for (_, _, name), r in zip(WALLS, raw["wall"], strict=True)}}
    r10, r40 = raw["res10"], raw["res40"]
    out["funnel"] = {"t_s": r10.t, **{f"x{j + 1}_10n": r10.x[:, j] for j in range(3)}, **{f"x{j + 1}_40n": r40.x[:, j] for j in range(3)}}
    x = np.linspace(-1.5, 1.5, 601)
    out["potential"] = {"x": x, "V": V(x), "h": h(x), "abs_h": np.abs(h(x))}
    return out


# ----------------------------------------------------------------------------- everything
def make_figures(out: str | Path, options: FigureOptions | None = None, progress: bool | None = None) -> dict[str, Any]:
    """Run the Section IV set and write FILES into ``out``; returns the summary (with claims)."""
    from vpp import figures_plot as fp
    from vpp.figures_claims import claims, reproduction_markdown

    o = options if options is not None else FigureOptions()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    n_jobs = len(_jobs(o)[0])
    with Progress(n_jobs + 8, "vpp figures", enabled=progress) as bar:
        summary, raw = measure(o, bar)
        tabs = tables(summary, raw)
        for name, tab in tabs.items():
            fp.write_csv(out / f"{name}.csv", tab)
        bar.advance(1, "CSV files")
        summary["claims"] = claims(summary)
        _plots(out, summary, tabs, bar)
        summary["total_wall_s"] = time.perf_counter() - t0
        (out / "summary.json").write_text(json.dumps(summary, indent=2, ensure_ascii=False) + "\n", encoding="utf-8")
        bar.advance(1, "summary.json")
        # the table is rendered from the file just written, never from in-memory numbers
        stored = json.loads((out / "summary.json").read_text(encoding="utf-8"))
        (out / "REPRODUCTION.md").write_text(reproduction_markdown(stored), encoding="utf-8")
        bar.advance(1, "REPRODUCTION.md")
    return summary


def _plots(out: Path, s: dict[str, Any], tabs: dict[str, dict[str, np.ndarray]], bar: Progress) -> None:
    from vpp import figures_plot as fp

    g = s["setup"]["gains"]
    rate = f"{s['setup']['control_rate_hz']:g} Hz ZOH control"
    gains = f"k={g['k']:g}, ks={g['ks']:g}, Kv={g['kv']:g}"
    p10, p40 = s["pulse_10n"], s["pulse_40n"]
    fp.save(fp.errors_figure("fig4", tabs["fig4"], f"Fig. 4: FE = 10 N pulse, nominal mode (VPP, {gains}, {rate})"), out / "fig4.png")
    bar.advance(1, "fig4.png")
    back = p40["back_to_nominal_s"]
    back_txt = f"back to nominal {back:.2f} s after the pulse" if back is not None else "never back to nominal"
    fp.save(fp.errors_figure("fig5", tabs["fig5"], f"Fig. 5: FE = 40 N pulse, contact reaction; {back_txt} ({rate})"), out / "fig5.png")
    bar.advance(1, "fig5.png")
    th = s["threshold"]["threshold_n"]
    fig6_title = f"Fig. 6: apparent stiffness over {s['setup']['n_amplitudes']} pulse amplitudes ({gains}, {rate})"
    fp.save(fp.stiffness_figure(tabs["fig6"], th, s["paper"]["threshold_n"], fig6_title), out / "fig6.png")
    bar.advance(1, "fig6.png")
    wr = s["wall"]["control_rate_hz"]
    title7 = (
        f"Fig. 7: spring obstacle (1000 N/m, 1.0-1.5 s), all four laws at {wr:g} Hz control\n"
        f"(the stiff impedance Kd = {STIFF.kd:g} is discretely unstable at {s['setup']['control_rate_hz']:g} Hz ZOH on this arm)"
    )
    fp.save(fp.wall_figure(tabs["fig7"], title7, 1.0, 0.5), out / "fig7.png")
    bar.advance(1, "fig7.png")
    s2 = {"10n": p10["invariant_set"]["varsigma2"], "40n": p40["invariant_set"]["varsigma2"]}
    deltas = {"10n": p10["invariant_set"]["delta_m_per_s"], "40n": p40["invariant_set"]["delta_m_per_s"]}
    title_f = f"Modulated errors against the funnel and Theorem 1's $D_0$ ({gains}, {rate})"
    fp.save(fp.funnel_figure(tabs["funnel"], s2, deltas, g["k"], title_f), out / "funnel.png")
    bar.advance(1, "funnel.png")
    inv = p10["invariant_set"]
    title_p = rf"Fig. 3 of the paper: $k$ = {g['k']:g}, $\Delta$ = max$|s_x|$ of the 10 N run = {inv['delta_m_per_s']:.3f} m/s"
    fig_p = fp.potential_figure(tabs["potential"], inv["delta_m_per_s"] / g["k"], inv["varsigma1"], inv["varsigma2"], H_M, title_p)
    fp.save(fig_p, out / "potential.png")
    bar.advance(1, "potential.png")
