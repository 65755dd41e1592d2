"""How far a law's linearised zero-order-hold loop is from instability, found by bisection (not in the paper).

The spectral radius alone says little about the margin: on the paper's arm it is the slow mode of the heavy
direction (|z| = exp(-ks dt) or so), the same for a wide range of k. What a designer needs is the mode that
goes unstable and how far it is from the unit circle:

* critical mode: the 2-state loop (one eigenvalue lambda of Mp at one pose) that leaves the unit circle first
  as k grows; its |z| at the chosen gains and its lambda;
* critical k: the smallest k at which the loop is unstable at the chosen rate (other gains kept);
* critical rate: the lowest control rate above which the loop is stable for the chosen gains.

Both are bisected on the decoupled 2-state loops (:func:`vpp.zoh_loop.mode_radii`), after a scan on a log grid
so that the first crossing is found (relative tolerance REL_TOL). :mod:`vpp.zoh_loop` gives the same boundary in
closed form; the bisection, which uses nothing but the radii, is its independent check.

With a computation delay of d control periods and a first-order velocity filter (cut-off f_c), the loops are
:mod:`vpp.zoh_delay`'s Phi_d (``delay_periods``, ``filter_hz``; 0, 0: the loops above, the same figures).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from vpp.controllers import COMPLIANT, STIFF, ImpedanceGains, VPPGains
from vpp.effects import filter_beta
from vpp.laws import law
from vpp.performance import Performance
from vpp.zoh_delay import delayed_radii
from vpp.zoh_loop import funnel_rate, mode_radii

SCAN = 48
"""Points of the log grid scanned before a bisection (the first crossing is the one found)."""

REL_TOL = 1e-5
"""Relative tolerance of the bisections for the critical k and the critical rate."""

K_RANGE = (1e-3, 1e3)
"""k [m/s] scanned for the critical k."""

RATE_RANGE = (1.0, 1e7)
"""Control rates [Hz] scanned for the critical rate."""


def loops(
    name: str, gains: VPPGains | ImpedanceGains | None, perf: Performance, lams: NDArray[np.float64]
) -> list[tuple[NDArray[np.float64], NDArray[np.float64]]]:
    """(b_e, b_v) per lambda for each impedance the law runs (one for VPP/PPC): the decoupled loops of Phi."""
    entry = law(name)
    if entry.takes_vpp_gains:
        g = gains if isinstance(gains, VPPGains) else VPPGains()
        a = funnel_rate(g, perf)
        b = g.kv / lams
        return [(-a * b, -(a + b))]
    own = gains if isinstance(gains, ImpedanceGains) else entry.impedance
    imps = [STIFF, COMPLIANT] if entry.switches or own is None else [own]
    return [(-gi.kp / lams, -gi.kd / lams) for gi in imps]


def radii(
    name: str,
    gains: VPPGains | ImpedanceGains | None,
    perf: Performance,
    lams: NDArray[np.float64],
    rate: float,
    delay_periods: int = 0,
    filter_hz: float = 0.0,
) -> NDArray[np.float64]:
    """|z| of every decoupled loop (the largest over the impedances a law runs), one per lambda
    (``delay_periods``, ``filter_hz``: a computation delay [control periods] and a velocity filter's cut-off [Hz])."""
    dt = 1.0 / rate
    if delay_periods == 0 and filter_hz <= 0.0:
        return np.max([mode_radii(b_e, b_v, dt) for b_e, b_v in loops(name, gains, perf, lams)], axis=0)
    beta = filter_beta(filter_hz, dt)
    return np.max([delayed_radii(b_e, b_v, dt, delay_periods, beta) for b_e, b_v in loops(name, gains, perf, lams)], axis=0)


def first_crossing(unstable: Callable[[float], bool], lo: float, hi: float, rising: bool) -> float | None:
    """The first point of [lo, hi] where ``unstable`` changes (scanning up if ``rising``, else down), bisected on a log scale."""
    grid = np.geomspace(lo, hi, SCAN)
    if not rising:
        grid = grid[::-1]
    prev = float(grid[0])
    if unstable(prev):
        return None if rising else prev
    for g in grid[1:]:
        cur = float(g)
        if unstable(cur):
            a, b = prev, cur  # a stable, b unstable
            while abs(b - a) > REL_TOL * max(abs(a), abs(b)):
                mid = math.sqrt(a * b)
                if unstable(mid):
                    b = mid
                else:
                    a = mid
            return b if rising else a
        prev = cur
    return None


def margins(
    name: str,
    gains: VPPGains | ImpedanceGains | None,
    perf: Performance,
    rate: float,
    lams: NDArray[np.float64],
    delay_periods: int = 0,
    filter_hz: float = 0.0,
) -> tuple[float, float, float | None, float | None]:
    """(critical_mode_abs, critical_mode_lambda, critical_k, critical_rate_hz) of law ``name`` over the eigenvalues ``lams``.

    critical_k: the smallest k with some |z| >= 1 at ``rate`` (None for impedance laws, or if none below K_RANGE[1]);
    critical_rate_hz: the lowest rate above which every |z| < 1 (scanning down from RATE_RANGE[1]; None if even that is unstable).
    The critical mode is the loop that reaches |z| = 1 first: as k grows (VPP/PPC), as the rate falls (impedance).
    ``delay_periods``, ``filter_hz``: the loops with a computation delay and a velocity filter (:func:`radii`).
    """
    fx = (delay_periods, filter_hz)
    entry = law(name)
    vgains = (gains if isinstance(gains, VPPGains) else VPPGains()) if entry.takes_vpp_gains else None
    crit_k: float | None = None
    if vgains is not None:
        g0 = vgains

        def unstable_k(k: float) -> bool:
            return bool(np.max(radii(name, VPPGains(k=k, ks=g0.ks, kv=g0.kv), perf, lams, rate, *fx)) >= 1.0)

        crit_k = first_crossing(unstable_k, K_RANGE[0], K_RANGE[1], rising=True)

    def unstable_rate(r: float) -> bool:
        return bool(np.max(radii(name, gains, perf, lams, r, *fx)) >= 1.0)

    crit_rate = first_crossing(unstable_rate, RATE_RANGE[0], RATE_RANGE[1], rising=False)
    if vgains is not None and crit_k is not None:
        at_edge = radii(name, VPPGains(k=crit_k, ks=vgains.ks, kv=vgains.kv), perf, lams, rate, *fx)
    elif crit_rate is not None:
        at_edge = radii(name, gains, perf, lams, crit_rate * (1.0 - REL_TOL), *fx)
    else:
        at_edge = radii(name, gains, perf, lams, rate, *fx)
    j = int(np.argmax(at_edge))
    now = radii(name, gains, perf, lams, rate, *fx)
    return float(now[j]), float(lams[j]), crit_k, crit_rate
