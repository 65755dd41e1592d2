"""Theorem 1 and Remarks 1-2: the invariant set D0 of the scalar loop (16).

Theorem 1: if the disturbance bound satisfies Delta <= h_M k        (17)
there is an invariant set D0 = {|x| <= varsigma2} subset of D      (22)
where varsigma1 < varsigma2 are the two roots of h(|x|) = Delta / k.
For the sine transformation (7):
    D0 = {|x| <= 1 - ell},  ell = (1/pi) arcsin(4 Delta / (pi k))   (23)-(24)
which exists iff Delta <= pi k / 4.

Remark 1: a nominal start needs rho0 >= |e(0)| / varsigma2.
Remark 2: in contact reaction (|x| >= 1, d = 0) x decays as x' = -ks x, so
it is back at |x| = 1 after ln|x(te)| / ks seconds.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from scipy.optimize import brentq, minimize_scalar

from vpp.errors import InvalidParameter, NoInvariantSet, check_nonnegative, check_positive
from vpp.transformation import H_M, h


@dataclass(frozen=True)
class InvariantSet:
    """D0 = {|x| <= varsigma2}; varsigma1 < varsigma2 solve h(|x|) = Delta/k; ell = 1 - varsigma2."""

    delta: float
    k: float
    varsigma1: float
    varsigma2: float

    @property
    def ell(self) -> float:
        """ell of (23)-(24): the margin between D0 and the funnel boundary |x| = 1."""
        return 1.0 - self.varsigma2


def condition_17(delta: float, k: float) -> bool:
    """True iff Delta <= h_M k (17), i.e. Theorem 1 applies."""
    return check_nonnegative("delta", delta) <= H_M * check_positive("k", k)


def max_disturbance(k: float) -> float:
    """The largest admissible disturbance bound for gain k: Delta_max = h_M k = pi k / 4 (17)."""
    return H_M * check_positive("k", k)


def ell(delta: float, k: float) -> float:
    """ell = (1/pi) arcsin(4 Delta / (pi k)) (24). Raises NoInvariantSet if Delta > pi k / 4."""
    delta = check_nonnegative("delta", delta)
    k = check_positive("k", k)
    ratio = delta / (H_M * k)
    if ratio > 1.0:
        raise NoInvariantSet(f"no invariant set: Delta={delta} exceeds h_M k = pi k/4 = {H_M * k:.6g} (condition (17))")
    return math.asin(ratio) / math.pi


def invariant_set(delta: float, k: float) -> InvariantSet:
    """Closed form (23)-(24) for the sine transformation: varsigma1 = ell, varsigma2 = 1 - ell."""
    el = ell(delta, k)
    return InvariantSet(delta=float(delta), k=float(k), varsigma1=el, varsigma2=1.0 - el)


def invariant_set_numeric(delta: float, k: float, field: Callable[[float], float] | None = None) -> InvariantSet:
    """varsigma1, varsigma2 as numerical roots of h(|x|) = Delta/k on (0, 1), for any odd field.

    The field must vanish at 0 and 1 and have one maximum in between (as (13)).
    Used to check the closed form (24) and for other transformations.
    """
    delta = check_nonnegative("delta", delta)
    k = check_positive("k", k)
    f: Callable[[float], float] = field if field is not None else (lambda x: float(h(x)))
    peak = minimize_scalar(lambda x: -f(x), bounds=(0.0, 1.0), method="bounded", options={"xatol": 1e-12})
    x_peak, h_peak = float(peak.x), -float(peak.fun)
    level = delta / k
    if level > h_peak:
        raise NoInvariantSet(f"no invariant set: Delta/k={level:.6g} exceeds max h = {h_peak:.6g}")
    if level == 0.0:
        return InvariantSet(delta=delta, k=k, varsigma1=0.0, varsigma2=1.0)
    if level == h_peak:
        return InvariantSet(delta=delta, k=k, varsigma1=x_peak, varsigma2=x_peak)
    g = lambda x: f(x) - level  # noqa: E731
    s1 = brentq(g, 0.0, x_peak, xtol=1e-14, rtol=1e-14)
    s2 = brentq(g, x_peak, 1.0 - 1e-15, xtol=1e-14, rtol=1e-14)
    return InvariantSet(delta=delta, k=k, varsigma1=float(s1), varsigma2=float(s2))


def min_rho0(e0: float, delta: float, k: float) -> float:
    """Remark 1: the smallest rho0 that starts inside D0, rho0 = |e(0)| / varsigma2."""
    return abs(float(e0)) / invariant_set(delta, k).varsigma2


def return_time(x_te: float, ks: float) -> float:
    """Remark 2: time for x' = -ks x to go from x(te) (|x(te)| >= 1) back to |x| = 1: ln|x(te)| / ks."""
    ks = check_positive("ks", ks)
    ax = abs(float(x_te))
    if not math.isfinite(ax) or ax < 1.0:
        raise InvalidParameter(f"x(te) must be outside the funnel (|x(te)| >= 1), got {x_te}")
    return math.log(ax) / ks
