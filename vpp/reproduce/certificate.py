"""The a-posteriori check of Theorem 2: does Theorem 1 apply to a run that has been simulated?

Each row of the error system (43), e_i' = -(alpha + ks) e_i - k h(x_i) + s_i, is the
scalar loop (15) with the disturbance d = s_i. So along a run, with
Delta_i = max_t |s_i(t)|, Theorem 1 applies to axis i if Delta_i <= pi k / 4 (17)
and the run starts inside D0, |x_i(0)| <= varsigma2(Delta_i) (Remark 1). If that
holds on every axis, D0 is invariant and every |x_i| stays <= varsigma2 < 1:
the run is *certified* nominal. The check uses measured s(t); it is a
sufficient condition, so a certified run that left the funnel would be a bug.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vpp.controllers import VPPGains
from vpp.errors import NoInvariantSet
from vpp.invariant_set import invariant_set
from vpp.simulation import RunResult
from vpp.theorem2 import theorem1_applies


@dataclass(frozen=True)
class Certificate:
    """Delta_i = max_t |s_i| [m/s] and |x_i(0)| per axis; ``certified``: Theorem 1 applies on every axis."""

    max_abs_s: tuple[float, float, float]
    abs_x0: tuple[float, float, float]
    certified: bool


def certificate(res: RunResult, gains: VPPGains) -> Certificate:
    """The a-posteriori check of one run of the VPP law with these gains (:func:`vpp.theorem2.theorem1_applies`, and the start in D0)."""
    deltas = np.max(np.abs(res.s), axis=0)
    x0 = np.abs(res.x[0])
    ok = theorem1_applies(res.s, gains, res.x)
    for delta, start in zip(deltas, x0, strict=True):
        try:
            ok = ok and bool(start <= invariant_set(float(delta), gains.k).varsigma2)
        except NoInvariantSet:
            ok = False
    return Certificate(_vec3(deltas), _vec3(x0), ok)


def _vec3(v: np.ndarray) -> tuple[float, float, float]:
    return float(v[0]), float(v[1]), float(v[2])
