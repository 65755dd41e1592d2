"""The linearised zero-order-hold loop of a law and its stability boundary in closed form (not in the paper).

Linearised about the nominal state (x = 0, rho = rho_inf, alpha = 0, Cp ~ 0, Mp frozen over one period),
a held model-based torque holds the Cartesian acceleration, so with z = (e, e')

    e''(t) = B_e e_k + B_v e'_k  for t_k <= t < t_k + dt,
    z_{k+1} = Phi z_k,  Phi = [[I + dt^2/2 B_e, dt I + dt^2/2 B_v], [dt B_e, I + dt B_v]].

* VPP (31)-(32): p_r' = p_d' - A e with A = a I, a = ks + k h'(0)/rho_inf (h'(0) = pi^2/4), s = e' + A e,
  e'' = -Mp^-1 Kv s - A e', so B_e = -a Mp^-1 Kv, B_v = -(a I + Mp^-1 Kv). Classical PPC linearises the same.
* impedance: B_e = -Mp^-1 Kp, B_v = -Mp^-1 Kd.

With equal gains on the three axes Phi decouples in Mp's eigen-directions into 2-state loops, one per
eigenvalue lambda, with scalars b_e, b_v (VPP: b_e = -a b, b_v = -(a + b), b = Kv/lambda). For such a loop

    tr Phi = 2 + dt b_v + dt^2 b_e / 2,   det Phi = 1 + dt b_v - dt^2 b_e / 2,

and the Jury conditions of a real 2x2 map (both eigenvalues inside the unit circle) read

    1 + tr + det = 4 + 2 dt b_v > 0,   1 - tr + det = -dt^2 b_e > 0,   |det| < 1.

VPP: 1 + tr + det = 4 - 2 dt (a + Kv/lambda); 1 - tr + det = dt^2 a Kv/lambda > 0 always; and once
dt (a + b) < 2, det < 1 (as dt a b < 2 a b/(a + b) <= 2 (a + b)) and det > -1 (2 - dt (a + b) + dt^2 a b/2 > 0).
So the loop is stable iff dt (a + Kv/lambda_min) < 2 (the smallest lambda binds):

    critical rate = (a + Kv/lambda_min) / 2,   critical k = (2 rate - Kv/lambda_min - ks) rho_inf / h'(0).

Impedance: 1 + tr + det = 4 - 2 dt Kd/lambda, 1 - tr + det = dt^2 Kp/lambda > 0, det < 1 iff dt < 2 Kd/Kp,
and det > -1 follows from the first. So it is stable iff rate > max(Kd/(2 lambda_min), Kp/(2 Kd)).
These are theorems about the linearised model; :mod:`vpp.zoh_margins` bisects the same boundary numerically
(the independent check), and the simulation is the check of the model.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from vpp.controllers import ImpedanceGains, VPPGains
from vpp.errors import check_positive
from vpp.performance import Performance
from vpp.transformation import C_H


def zoh_map(b_e: NDArray[np.float64], b_v: NDArray[np.float64], dt: float) -> NDArray[np.float64]:
    """Phi of z = (e, e') over one period with e'' = B_e e_k + B_v e'_k held (n x n blocks)."""
    n = b_e.shape[0]
    eye = np.eye(n)
    top = np.hstack([eye + 0.5 * dt * dt * b_e, dt * eye + 0.5 * dt * dt * b_v])
    bottom = np.hstack([dt * b_e, eye + dt * b_v])
    return np.vstack([top, bottom])


def spectral_radius(phi: NDArray[np.float64]) -> float:
    return float(np.max(np.abs(np.linalg.eigvals(phi))))


def funnel_rate(gains: VPPGains, performance: Performance) -> float:
    """a = ks + k h'(0)/rho_inf [1/s]: the funnel loop's rate at the nominal state (largest at steady state)."""
    return gains.ks + gains.k * C_H / performance.rho_inf


def vpp_blocks(gains: VPPGains, performance: Performance, mp: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(B_e, B_v) of VPP (31)-(32) at the inertia Mp."""
    a = funnel_rate(gains, performance)
    m_kv = np.asarray(np.linalg.solve(mp, gains.kv * np.eye(3)), dtype=float)
    return -a * m_kv, -(a * np.eye(3) + m_kv)


def impedance_blocks(g: ImpedanceGains, mp: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(B_e, B_v) of an impedance law at the inertia Mp."""
    inv = np.asarray(np.linalg.inv(mp), dtype=float)
    return -g.kp * inv, -g.kd * inv


def mode_radii(b_e: NDArray[np.float64], b_v: NDArray[np.float64], dt: float) -> NDArray[np.float64]:
    """max |z| of each 2-state loop e'' = b_e e_k + b_v e'_k (arrays of scalars b_e, b_v): Phi's blocks, one per lambda."""
    a11 = 1.0 + 0.5 * dt * dt * b_e
    a12 = dt + 0.5 * dt * dt * b_v
    a21 = dt * b_e
    a22 = 1.0 + dt * b_v
    half_tr = 0.5 * (a11 + a22)
    det = a11 * a22 - a12 * a21
    root = np.sqrt((half_tr * half_tr - det).astype(complex))
    return np.asarray(np.maximum(np.abs(half_tr + root), np.abs(half_tr - root)), dtype=float)


# ------------------------------------------------------------------ the boundary in closed form
def vpp_boundary_product(gains: VPPGains, performance: Performance, lambda_min: float, control_rate: float) -> float:
    """dt (a + Kv/lambda_min): the VPP loop (and PPC's) is stable iff it is < 2."""
    lam = check_positive("lambda_min", lambda_min)
    return (funnel_rate(gains, performance) + gains.kv / lam) / check_positive("control_rate", control_rate)


def vpp_critical_rate_hz(gains: VPPGains, performance: Performance, lambda_min: float) -> float:
    """The lowest control rate [Hz] at which the linearised VPP loop is stable: (a + Kv/lambda_min) / 2 (stable above it)."""
    return 0.5 * (funnel_rate(gains, performance) + gains.kv / check_positive("lambda_min", lambda_min))


def vpp_critical_k(ks: float, kv: float, performance: Performance, lambda_min: float, control_rate: float) -> float | None:
    """The smallest k [m/s] at which the linearised VPP loop is unstable at ``control_rate`` [Hz] (ks, Kv kept):
    (2 rate - Kv/lambda_min - ks) rho_inf / h'(0); None if even k -> 0 is unstable there."""
    lam = check_positive("lambda_min", lambda_min)
    k = (2.0 * check_positive("control_rate", control_rate) - kv / lam - ks) * performance.rho_inf / C_H
    return k if k > 0.0 else None


def impedance_critical_rate_hz(gains: ImpedanceGains, lambda_min: float) -> float:
    """The lowest control rate [Hz] at which the linearised impedance loop is stable: max(Kd/(2 lambda_min), Kp/(2 Kd))."""
    return max(gains.kd / (2.0 * check_positive("lambda_min", lambda_min)), gains.kp / (2.0 * gains.kd))
