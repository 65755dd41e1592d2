"""The scalar system (1) under the control (14) (Section II).

Plant (1):           e' = u + d(t),  |d(t)| <= Delta
Control (14):        u = -[alpha(t) + ks] e - k h(x),  x = e / rho(t)
Closed loop (15):    e' = -[alpha + ks] e - k h(x) + d(t)
in x (16):           x' = (-k h(x) + d(t)) / rho(t) - ks x
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import solve_ivp

from vpp.errors import InvalidParameter, check_finite, check_positive
from vpp.performance import Performance
from vpp.transformation import field


def control_14(t: float, e: float, perf: Performance, k: float, ks: float) -> float:
    """u = -[alpha(t) + ks] e - k h(e / rho(t))  (14)."""
    rho, _, alpha, _ = perf.terms(t)
    return -(alpha + ks) * e - k * field(e / rho)[0]


@dataclass(frozen=True)
class ScalarRun:
    """Time series of one scalar run: t, e, x = e/rho, rho, u, d."""

    t: NDArray[np.float64]
    e: NDArray[np.float64]
    x: NDArray[np.float64]
    rho: NDArray[np.float64]
    u: NDArray[np.float64]
    d: NDArray[np.float64]


def simulate_scalar(
    d: Callable[[float], float],
    e0: float,
    t_end: float,
    perf: Performance,
    k: float = 0.4,
    ks: float = 5.0,
    max_step: float = 1e-3,
    n_out: int = 2001,
    rtol: float = 1e-9,
    atol: float = 1e-12,
) -> ScalarRun:
    """Integrate the closed loop (15) with scipy's RK45 for any disturbance d(t).

    max_step must resolve the disturbance (and the funnel decay 1/l).
    """
    e0 = check_finite("e0", e0)
    t_end = check_positive("t_end", t_end)
    k = check_positive("k", k)
    ks = check_positive("ks", ks)
    if n_out < 2:
        raise InvalidParameter(f"n_out must be >= 2, got {n_out}")

    def rhs(t: float, y: NDArray[np.float64]) -> list[float]:
        return [control_14(t, float(y[0]), perf, k, ks) + d(t)]

    t_eval = np.linspace(0.0, t_end, n_out)
    sol = solve_ivp(rhs, (0.0, t_end), [e0], t_eval=t_eval, max_step=max_step, rtol=rtol, atol=atol)
    if not sol.success:  # pragma: no cover - RK45 on this smooth loop does not fail
        raise RuntimeError(f"scalar integration failed: {sol.message}")
    e = sol.y[0]
    rho = perf.rho(sol.t)
    u = np.array([control_14(float(t), float(ei), perf, k, ks) for t, ei in zip(sol.t, e, strict=True)])
    dd = np.array([d(float(t)) for t in sol.t])
    return ScalarRun(t=sol.t, e=e, x=e / rho, rho=rho, u=u, d=dd)
