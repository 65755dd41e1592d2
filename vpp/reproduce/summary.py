"""The typed summary of ``vpp figures``: what summary.json holds, as frozen dataclasses.

Field names are the JSON keys, in file order (``passed`` is written ``pass``;
fields marked :data:`vpp.pulse_metrics.OPTIONAL` are left out of the file when None).
The pulse runs are :class:`vpp.pulse_metrics.PulseMetrics`, the type ``vpp pulse`` reports too.
:meth:`Summary.to_json` and :meth:`Summary.from_json` convert both ways, so the
claims and the report are computed from a :class:`Summary` read back from the
file, never from numbers held only in memory.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from dataclasses import dataclass, field
from typing import Any, Union

from vpp.controllers import VPPGains
from vpp.performance import Performance
from vpp.pulse_metrics import OPTIONAL, PulseMetrics
from vpp.reproduce.sweep import Clusters

_KEYS = {"passed": "pass"}


@dataclass(frozen=True)
class Setup:
    robot: str
    axis: str
    gains: VPPGains
    performance: Performance
    control_rate_hz: float
    wall_control_rate_hz: float
    n_amplitudes: int
    amplitude_range_n: tuple[float, float]
    threshold_tol_n: float
    workers: int


@dataclass(frozen=True)
class SweepSummary:
    axis: str
    amplitudes_n: tuple[float, ...]
    stiffness_n_per_m: tuple[float, ...]
    mode: tuple[str, ...]
    max_abs_x: tuple[float, ...]
    workers: int
    clusters: Clusters


@dataclass(frozen=True)
class ThresholdSummary:
    k: float
    control_rate_hz: float
    threshold_n: float
    bracket_n: tuple[float, float]
    runs: int


@dataclass(frozen=True)
class K2BaseRate:
    k: float
    control_rate_hz: float
    zero_pulse_max_abs_x: tuple[float, float, float]
    zero_pulse_nominal: bool
    field_stiffness_ratio: float
    note: str
    spectral_radius: float | None = field(default=None, metadata=OPTIONAL)
    """Of the linearised zero-order-hold loop (vpp.sampling.zoh_stability): the loop is stable iff it is < 1."""


@dataclass(frozen=True)
class APosteriori:
    """The a-posteriori check (:mod:`vpp.reproduce.certificate`) on the runs at the base control rate."""

    rule: str
    sweep_max_abs_s_m_per_s: tuple[float, ...]
    sweep_certified: tuple[bool, ...]
    certified_runs: int
    certified_runs_nominal: int
    pulse_10n_certified: bool
    pulse_40n_certified: bool
    level_n: float | None
    """Largest pulse amplitude the check certifies (bisection), None if even 0 N is not certified."""
    level_bracket_n: tuple[float, float] | None
    level_runs: int


@dataclass(frozen=True)
class Theorem1:
    """Theorem 2's force level, three numbers kept apart: estimated, proven, measured (the thresholds)."""

    estimate_n: float
    estimate_k2_n: float
    formula: str
    proven_n: float
    proven_k2_n: float
    proven_formula: str
    mp_lambda_min_kg: float
    mp_lambda_max_kg: float
    s0_norm_m_per_s: float
    """|s(0)| of the task (the initial error makes s(0) != 0), for the transient term of (40)/(42)."""
    a_posteriori: APosteriori


@dataclass(frozen=True)
class Paper:
    threshold_n: float


@dataclass(frozen=True)
class WallRow:
    peak_force_n: float
    max_abs_error_m: float
    final_error_m: float
    delay_s: float | None


@dataclass(frozen=True)
class WallSummary:
    control_rate_hz: float
    controllers: dict[str, WallRow]
    stiff_stability_ratio: float | None = field(default=None, metadata=OPTIONAL)
    note: str | None = field(default=None, metadata=OPTIONAL)
    stiff_spectral_radius: float | None = field(default=None, metadata=OPTIONAL)
    """Of the stiff impedance's linearised zero-order-hold loop (vpp.sampling.zoh_stability): stable iff < 1."""


@dataclass(frozen=True)
class FreeRun:
    max_abs_error_m: float
    max_abs_error_after_transient_m: float
    final_error_m: float
    rms_error_m: float


@dataclass(frozen=True)
class FreeMotion:
    control_rate_hz: float
    transient_s: float
    vpp: FreeRun
    impedance: FreeRun


@dataclass(frozen=True)
class Claim:
    """One row of the reproduction table."""

    id: str
    claim: str
    paper: str
    measured: str
    criterion: str
    passed: bool


@dataclass(frozen=True)
class Summary:
    setup: Setup
    pulse_10n: PulseMetrics
    pulse_40n: PulseMetrics
    sweep: SweepSummary
    threshold: ThresholdSummary
    threshold_fast: ThresholdSummary
    threshold_k2: ThresholdSummary
    k2_base_rate: K2BaseRate
    theorem1: Theorem1
    paper: Paper
    wall: WallSummary
    wall_base_rate: WallSummary
    free_motion: FreeMotion
    compute_wall_s: float
    claims: tuple[Claim, ...] | None = field(default=None, metadata=OPTIONAL)
    total_wall_s: float | None = field(default=None, metadata=OPTIONAL)

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = _encode(self)
        return out

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> Summary:
        out: Summary = _decode(cls, data)
        return out


# ----------------------------------------------------------------------------- codec
def _encode(v: Any) -> Any:
    if dataclasses.is_dataclass(v) and not isinstance(v, type):
        out = {}
        for f in dataclasses.fields(v):
            value = getattr(v, f.name)
            if value is None and f.metadata.get("optional"):
                continue
            out[_KEYS.get(f.name, f.name)] = _encode(value)
        return out
    if isinstance(v, (tuple, list)):
        return [_encode(x) for x in v]
    if isinstance(v, dict):
        return {k: _encode(x) for k, x in v.items()}
    return v


def _decode(tp: Any, v: Any) -> Any:
    origin = typing.get_origin(tp)
    if origin in (Union, types.UnionType):
        (inner,) = [a for a in typing.get_args(tp) if a is not type(None)]
        return None if v is None else _decode(inner, v)
    if origin is tuple:
        args = typing.get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_decode(args[0], x) for x in v)
        return tuple(_decode(a, x) for a, x in zip(args, v, strict=True))
    if origin is dict:
        return {k: _decode(typing.get_args(tp)[1], x) for k, x in v.items()}
    if isinstance(tp, type) and dataclasses.is_dataclass(tp):
        hints = typing.get_type_hints(tp)
        kw = {}
        for f in dataclasses.fields(tp):
            key = _KEYS.get(f.name, f.name)
            if key in v:
                kw[f.name] = _decode(hints[f.name], v[key])
        return tp(**kw)
    if tp is float and isinstance(v, int) and not isinstance(v, bool):
        return float(v)
    return v
