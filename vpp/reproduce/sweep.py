"""The Fig. 6 sweep: apparent stiffness K_stiff = FE / max|e_x| against the pulse amplitude FE.

Each amplitude is one 3 s pulse run of the paper's set-up (docs/model.md §3).
The runs are independent and go through the process pool of
:mod:`vpp.reproduce.pool`, so a parallel sweep gives exactly the numbers of a
serial one.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from vpp.controllers import VPPGains
from vpp.errors import InvalidParameter
from vpp.experiments import pulse_experiment
from vpp.performance import Performance
from vpp.reproduce.certificate import certificate
from vpp.reproduce.pool import DEFAULT_WORKERS, Job, cached_robot, run_jobs
from vpp.simulation import SimConfig


@dataclass(frozen=True)
class SweepPoint:
    """One pulse run of the sweep: K_stiff [N/m], nominal mode throughout, max |x_axis|."""

    amplitude: float
    stiffness_n_per_m: float
    nominal: bool
    max_abs_x: float
    max_abs_error_m: float
    max_abs_s: float
    """max over the axes and the run of |s_i| [m/s] (the Delta of the a-posteriori check)."""
    certified: bool
    """Theorem 1 applies to the run a posteriori (:mod:`vpp.reproduce.certificate`)."""


def pulse_point(amplitude: float, axis: str, robot: str, gains: VPPGains, performance: Performance, config: SimConfig) -> SweepPoint:
    """The pulse run of amplitude FE reduced to its Fig. 6 numbers (a pool job)."""
    m, res = pulse_experiment(amplitude, axis, cached_robot(robot), gains, performance, config)
    i = "xyz".index(axis)
    c = certificate(res, gains)
    return SweepPoint(
        float(amplitude), m.apparent_stiffness_n_per_m, m.nominal, m.max_abs_x[i], m.max_abs_error_m[i], max(c.max_abs_s), c.certified
    )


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
    on_done: Callable[[int], None] | None = None,
) -> Sweep:
    """Run the pulse experiment at every amplitude (Fig. 6), on ``workers`` processes (``on_done``: see run_jobs)."""
    jobs = sweep_jobs(amps, axis, robot, gains or VPPGains(), performance or Performance(), config or SimConfig())
    t0 = time.perf_counter()
    points = run_jobs(jobs, workers, on_done)
    return Sweep(tuple(points), axis, workers, time.perf_counter() - t0)


@dataclass(frozen=True)
class Clusters:
    """The two stiffness clusters of Fig. 6: count and range of each mode, and min(nominal) / max(contact)."""

    nominal_count: int
    contact_count: int
    nominal_min_n_per_m: float | None
    nominal_max_n_per_m: float | None
    contact_min_n_per_m: float | None
    contact_max_n_per_m: float | None
    ratio_min_nominal_to_max_contact: float | None
    largest_nominal_amplitude_n: float | None
    smallest_contact_amplitude_n: float | None

    def as_json(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> Clusters:
        return cls(**d)


def clusters(sw: Sweep) -> Clusters:
    """The clusters of a sweep."""
    nom = [p.stiffness_n_per_m for p in sw.points if p.nominal]
    con = [p.stiffness_n_per_m for p in sw.points if not p.nominal]
    return Clusters(
        nominal_count=len(nom),
        contact_count=len(con),
        nominal_min_n_per_m=min(nom) if nom else None,
        nominal_max_n_per_m=max(nom) if nom else None,
        contact_min_n_per_m=min(con) if con else None,
        contact_max_n_per_m=max(con) if con else None,
        ratio_min_nominal_to_max_contact=(min(nom) / max(con)) if nom and con else None,
        largest_nominal_amplitude_n=max((p.amplitude for p in sw.points if p.nominal), default=None),
        smallest_contact_amplitude_n=min((p.amplitude for p in sw.points if not p.nominal), default=None),
    )
