"""The numbers a pulse run is judged by (Fig. 4-6): one dataclass for ``vpp pulse --json`` and summary.json.

K_stiff = FE / max_t |e_axis(t)| over t >= the pulse's start; the mode is contact reaction while some |x_i| >= 1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from vpp.disturbances import Pulse
from vpp.errors import InvalidParameter
from vpp.plant_trace import PlantTrace
from vpp.records import RunResult

OPTIONAL = {"optional": True}
"""Field metadata: a JSON writer (vpp.reproduce.summary) leaves the field out when it is None."""


@dataclass(frozen=True)
class InvariantSetCheck:
    """Theorem 1 on the pulse axis with Delta = max|s_axis| over the run."""

    delta_m_per_s: float
    exists: bool
    varsigma1: float | None
    varsigma2: float | None
    max_abs_x_axis: float
    inside_d0: bool


@dataclass(frozen=True)
class PulseMetrics:
    """Numbers of one pulse run (FE = ``amplitude_n``; 0 N: no push at all).

    max_abs_x, max_abs_error_m: per axis, at the control instants; back_to_nominal_s: after the push has ended
    (with no push, after t = 0), None if it never left or never came back; steps, wall_s: control steps, seconds of compute.
    invariant_set: Theorem 1's check (summary.json only); max_abs_x_between_samples: max |x_i| over every plant
    step (a run that traced the plant: :class:`vpp.plant_trace.PlantTrace`).
    Field names are summary.json's keys (fields left None are omitted there); :meth:`as_json` gives ``vpp pulse``'s.
    """

    amplitude_n: float
    max_abs_x: tuple[float, float, float]
    max_abs_error_m: tuple[float, float, float]
    apparent_stiffness_n_per_m: float
    nominal: bool
    back_to_nominal_s: float | None
    steps: int
    wall_s: float
    invariant_set: InvariantSetCheck | None = field(default=None, metadata=OPTIONAL)
    max_abs_x_between_samples: tuple[float, float, float] | None = field(default=None, metadata=OPTIONAL)

    @property
    def d0(self) -> InvariantSetCheck:
        """:attr:`invariant_set`, which summary.json's runs have (InvalidParameter for a run without it)."""
        if self.invariant_set is None:
            raise InvalidParameter("this pulse run has no invariant-set check (summary.json's runs have one)")
        return self.invariant_set

    def as_json(self) -> dict[str, object]:
        """The ``vpp pulse --json`` keys (a contract)."""
        between = self.max_abs_x_between_samples
        return {
            "max_abs_x": list(self.max_abs_x),
            "max_abs_error_m": list(self.max_abs_error_m),
            "apparent_stiffness_n_per_m": self.apparent_stiffness_n_per_m,
            "nominal": self.nominal,
            "back_to_nominal_s": self.back_to_nominal_s,
            "steps": self.steps,
            "wall_s": self.wall_s,
            "max_abs_x_between_samples": None if between is None else list(between),
        }


def _per_axis(a: np.ndarray) -> tuple[float, float, float]:
    m = np.max(np.abs(a), axis=0)
    return float(m[0]), float(m[1]), float(m[2])


def pulse_metrics(res: RunResult, pulse: Pulse | None, axis: str, trace: PlantTrace | None = None) -> PulseMetrics:
    """Metrics of a pulse run (``pulse`` None: a run with no push): max |x|, max |e|, K_stiff, nominal, time back to nominal."""
    i = "xyz".index(axis)
    start, end = (0.0, 0.0) if pulse is None else (pulse.start, pulse.end)
    amplitude = 0.0 if pulse is None else float(pulse.amplitude)
    after = res.t >= start - 1e-12
    max_e_axis = float(np.max(np.abs(res.e[after, i])))
    stiffness = abs(amplitude) / max_e_axis if max_e_axis > 0 else math.inf
    out = np.any(res.mode, axis=1)
    nominal = not bool(out.any())
    back: float | None = None
    if not nominal:
        last_out = int(np.flatnonzero(out)[-1])
        if last_out + 1 < res.t.size:
            back = max(0.0, float(res.t[last_out + 1]) - end)
    return PulseMetrics(
        amplitude_n=amplitude,
        max_abs_x=_per_axis(res.x),
        max_abs_error_m=_per_axis(res.e),
        apparent_stiffness_n_per_m=stiffness,
        nominal=nominal,
        back_to_nominal_s=back,
        steps=res.steps,
        wall_s=res.wall_s,
        max_abs_x_between_samples=None if trace is None else trace.max_abs_x,
    )
