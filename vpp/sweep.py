"""The Fig. 6 sweep: apparent stiffness K_stiff = FE / max|e_x| against the pulse amplitude FE.

Each amplitude is one 3 s pulse run (SPEC §3). The runs are independent, so
they are spread over a process pool (:func:`run_jobs`, 2 workers by default);
every worker process loads its own robot once (:func:`cached_robot`). Jobs
are plain picklable values (robot name, gains and config dataclasses), and
results come back in submission order, so a parallel sweep gives exactly the
numbers of a serial one.
"""

from __future__ import annotations

import math
import multiprocessing
import threading
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from typing import Any

import numpy as np

from vpp.controllers import VPPGains
from vpp.errors import InvalidParameter
from vpp.experiments import pulse_experiment
from vpp.figures_progress import Progress
from vpp.performance import Performance
from vpp.robot import Robot, load
from vpp.simulation import SimConfig

DEFAULT_WORKERS = 2
_ROBOTS: dict[str, Robot] = {}


def cached_robot(name: str) -> Robot:
    """The named robot, built once per process (Pinocchio model + data are not shared between processes)."""
    rob = _ROBOTS.get(name)
    if rob is None:
        rob = _ROBOTS[name] = load(name)
    return rob


Job = tuple[Callable[..., Any], tuple[Any, ...]]


def _context() -> Any:
    """'fork' (cheapest: ~0.1 s for two workers) when this process has a single thread; otherwise
    'forkserver' (forking a multi-threaded process can deadlock the child), else 'spawn'."""
    methods = multiprocessing.get_all_start_methods()
    if "fork" in methods and threading.active_count() == 1:
        return multiprocessing.get_context("fork")
    return multiprocessing.get_context("forkserver" if "forkserver" in methods else "spawn")


def run_jobs(jobs: Sequence[Job], workers: int = DEFAULT_WORKERS, progress: Progress | None = None, notes: Sequence[str] = ()) -> list[Any]:
    """Call ``fn(*args)`` for every job, on ``workers`` processes (1 = serially, in this process).

    Functions must be module-level (picklable). Results are returned in the
    order of ``jobs`` whatever the completion order; ``progress`` advances by
    one per finished job, ``notes[i]`` naming job i.
    """
    if workers < 1:
        raise InvalidParameter(f"workers must be >= 1, got {workers}")
    names = list(notes) + [""] * (len(jobs) - len(notes))
    results: list[Any] = [None] * len(jobs)
    if workers == 1 or len(jobs) <= 1:
        for i, (fn, args) in enumerate(jobs):
            results[i] = fn(*args)
            if progress is not None:
                progress.advance(1, names[i])
        return results
    with ProcessPoolExecutor(max_workers=min(workers, len(jobs)), mp_context=_context()) as pool:
        futures = {pool.submit(fn, *args): i for i, (fn, args) in enumerate(jobs)}
        for fut in as_completed(futures):
            i = futures[fut]
            results[i] = fut.result()
            if progress is not None:
                progress.advance(1, names[i])
    return results


@dataclass(frozen=True)
class SweepPoint:
    """One pulse run of the sweep: K_stiff [N/m], nominal mode throughout, max |x_axis|."""

    amplitude: float
    stiffness_n_per_m: float
    nominal: bool
    max_abs_x: float
    max_abs_error_m: float


def pulse_point(amplitude: float, axis: str, robot: str, gains: VPPGains, performance: Performance, config: SimConfig) -> SweepPoint:
    """The pulse run of amplitude FE reduced to its Fig. 6 numbers (a pool job)."""
    m, _ = pulse_experiment(amplitude, axis, cached_robot(robot), gains, performance, config)
    i = "xyz".index(axis)
    return SweepPoint(float(amplitude), m.apparent_stiffness_n_per_m, m.nominal, m.max_abs_x[i], m.max_abs_error_m[i])


@dataclass(frozen=True)
class Sweep:
    """The sweep of Fig. 6, in amplitude order."""

    points: tuple[SweepPoint, ...]
    axis: str
    workers: int
    wall_s: float | None = None
    """Wall time of the sweep alone [s]; None when its runs were interleaved with others (``vpp figures``)."""

    @property
    def amplitudes(self) -> list[float]:
        return [p.amplitude for p in self.points]

    @property
    def stiffness(self) -> list[float]:
        return [p.stiffness_n_per_m for p in self.points]

    @property
    def modes(self) -> list[str]:
        return ["nominal" if p.nominal else "contact_reaction" for p in self.points]

    def as_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "axis": self.axis,
            "amplitudes_n": self.amplitudes,
            "stiffness_n_per_m": self.stiffness,
            "mode": self.modes,
            "max_abs_x": [p.max_abs_x for p in self.points],
            "workers": self.workers,
        }
        if self.wall_s is not None:
            out["wall_s"] = self.wall_s
        return out


def amplitudes(n: int = 60, lo: float = 1.0, hi: float = 60.0) -> list[float]:
    """n amplitudes evenly spaced from lo to hi [N] (default 1, 2, ..., 60 N)."""
    if not isinstance(n, int) or n < 1:
        raise InvalidParameter(f"the number of amplitudes must be an integer >= 1, got {n!r}")
    if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 < lo <= hi):
        raise InvalidParameter(f"amplitude range must satisfy 0 < lo <= hi, got [{lo}, {hi}]")
    return [float(a) for a in np.linspace(lo, hi, n)]


def sweep_jobs(amps: Sequence[float], axis: str, robot: str, gains: VPPGains, performance: Performance, config: SimConfig) -> list[Job]:
    """The pool jobs of a sweep (one per amplitude)."""
    if axis not in ("x", "y", "z"):
        raise InvalidParameter(f"axis must be one of x, y, z, got {axis!r}")
    return [(pulse_point, (float(a), axis, robot, gains, performance, config)) for a in amps]


def sweep(
    amps: Sequence[float],
    axis: str = "x",
    robot: str = "paper",
    gains: VPPGains | None = None,
    performance: Performance | None = None,
    config: SimConfig | None = None,
    workers: int = DEFAULT_WORKERS,
    progress: Progress | None = None,
) -> Sweep:
    """Run the pulse experiment at every amplitude (Fig. 6), on ``workers`` processes."""
    jobs = sweep_jobs(amps, axis, robot, gains or VPPGains(), performance or Performance(), config or SimConfig())
    t0 = time.perf_counter()
    points = run_jobs(jobs, workers, progress, [f"{a:g} N" for a in amps])
    return Sweep(tuple(points), axis, workers, time.perf_counter() - t0)


def clusters(sw: Sweep) -> dict[str, float | int | None]:
    """The two stiffness clusters of Fig. 6: count and range of each mode, and min(nominal)/max(contact)."""
    nom = [p.stiffness_n_per_m for p in sw.points if p.nominal]
    con = [p.stiffness_n_per_m for p in sw.points if not p.nominal]
    return {
        "nominal_count": len(nom),
        "contact_count": len(con),
        "nominal_min_n_per_m": min(nom) if nom else None,
        "nominal_max_n_per_m": max(nom) if nom else None,
        "contact_min_n_per_m": min(con) if con else None,
        "contact_max_n_per_m": max(con) if con else None,
        "ratio_min_nominal_to_max_contact": (min(nom) / max(con)) if nom and con else None,
        "largest_nominal_amplitude_n": max((p.amplitude for p in sw.points if p.nominal), default=None),
        "smallest_contact_amplitude_n": min((p.amplitude for p in sw.points if not p.nominal), default=None),
    }
