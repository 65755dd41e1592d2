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

With ks in the loop (not used by Theorem 1): (16) reads
    rho x' = -(k h(x) + ks rho x) + d(t),
so under a constant d = Delta with rho = rho_inf, x settles where
    k h(x) + ks rho_inf x = Delta                                    (balance)
(:func:`balance`), and since rho(t) >= rho_inf the set {|x| <= x2}, x2 the
larger root in (0, 1), is invariant for every |d| <= Delta up to
    Delta* = max_{0 <= x <= 1} (k h(x) + ks rho_inf x)  >  pi k / 4
(:func:`max_disturbance_with_ks`, :func:`invariant_set_with_ks`): (17) is
sufficient, Delta* is the limit of the loop with ks.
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


def _with_ks(k: float, ks: float, rho: float) -> tuple[Callable[[float], float], float, float]:
    """g(x) = k h(x) + ks rho x on [0, 1], its maximiser and its maximum."""
    k, ks, rho = check_positive("k", k), check_nonnegative("ks", ks), check_positive("rho", rho)

    def g(x: float) -> float:
        return k * float(h(x)) + ks * rho * x

    peak = minimize_scalar(lambda x: -g(x), bounds=(0.0, 1.0), method="bounded", options={"xatol": 1e-13})
    return g, float(peak.x), -float(peak.fun)


def max_disturbance_with_ks(k: float, ks: float, rho_inf: float) -> float:
    """Delta* = max over 0 <= x <= 1 of k h(x) + ks rho_inf x [m/s]: the largest constant disturbance that (16) holds inside D.

    Above pi k / 4 (17) by about ks rho_inf / 2: (17) is Theorem 1's sufficient condition, which ignores the ks term.
    """
    return _with_ks(k, ks, rho_inf)[2]


def invariant_set_with_ks(delta: float, k: float, ks: float, rho_inf: float) -> InvariantSet:
    """The roots varsigma1 < varsigma2 in (0, 1) of k h(x) + ks rho_inf x = Delta: {|x| <= varsigma2} is invariant for |d| <= Delta.

    (16) with rho(t) >= rho_inf: at |x| = varsigma2, rho d|x|/dt <= -(k h + ks rho_inf |x|) + Delta = 0.
    Raises NoInvariantSet above :func:`max_disturbance_with_ks`.
    """
    delta = check_nonnegative("delta", delta)
    g, x_peak, g_peak = _with_ks(k, ks, rho_inf)
    if delta > g_peak:
        raise NoInvariantSet(f"no invariant set: Delta={delta} exceeds max(k h(x) + ks rho_inf x) = {g_peak:.6g}")
    if delta == 0.0:
        return InvariantSet(delta=delta, k=float(k), varsigma1=0.0, varsigma2=1.0)
    if delta == g_peak:
        return InvariantSet(delta=delta, k=float(k), varsigma1=x_peak, varsigma2=x_peak)
    s1 = brentq(lambda x: g(x) - delta, 0.0, x_peak, xtol=1e-14, rtol=1e-14)
    top = g(1.0 - 1e-15)
    s2 = brentq(lambda x: g(x) - delta, x_peak, 1.0 - 1e-15, xtol=1e-14, rtol=1e-14) if delta > top else 1.0
    return InvariantSet(delta=delta, k=float(k), varsigma1=float(s1), varsigma2=float(s2))


def balance(delta: float, k: float, ks: float, rho: float) -> float:
    """Where x settles under a constant d = Delta >= 0 with rho frozen: the smallest root of k h(x) + ks rho x = Delta.

    Below Delta* (:func:`max_disturbance_with_ks`) it lies in [0, 1/2] and is stable; above it the only balance is
    outside the funnel, x = Delta / (ks rho) (h = 0 there: contact reaction), which is returned then.
    """
    delta = check_nonnegative("delta", delta)
    g, x_peak, g_peak = _with_ks(k, ks, rho)
    if delta <= g_peak:
        return float(brentq(lambda x: g(x) - delta, 0.0, x_peak, xtol=1e-14, rtol=1e-14)) if delta > 0.0 else 0.0
    ks = check_positive("ks", ks)
    return delta / (ks * rho)
