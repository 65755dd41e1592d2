"""Sampled-data limits of the laws under zero-order-hold control (not in the paper).

The paper's laws are continuous-time; run at a control period dt with
zero-order hold, each has a fastest closed-loop mode that a period must resolve:

* VPP (31): near x = 0 the field acts on e with rate k h'(0) / rho = k pi^2 / (4 rho),
  largest at steady state rho = rho_inf. Measured on the paper's arm at 1 kHz:
  k = 0.7 (rate * dt = 1.73) tracks, k = 0.8 (1.97) oscillates out of the funnel.
* impedance: the damping mode Kd / lambda of the smallest eigenvalue lambda of Mp.
  Kd dt / lambda_min >= 2 is unstable (one-step explicit update); the paper's
  stiff impedance has 2.06 at 1 kHz on its arm.
"""

from __future__ import annotations

import numpy as np

from vpp.controllers import VPPGains
from vpp.errors import check_positive
from vpp.laws import CONTROL_RATES, law
from vpp.performance import Performance
from vpp.robot import Robot
from vpp.transformation import C_H

SAMPLING_LIMIT = 2.0
"""rate * dt at which a one-step sampled loop loses stability."""

IMPEDANCE_MARGIN = 1.5
"""Largest Kd dt / lambda_min(Mp) :func:`control_rate` accepts for an impedance law (the limit is 2)."""

SAMPLING_WARN = 1.8
"""rate * dt above which a warning is due (the VPP loop fails at 1.97 on the paper's arm)."""


def vpp_sampling_ratio(gains: VPPGains, performance: Performance, control_dt: float) -> float:
    """k h'(0) dt / rho_inf: the VPP loop's fastest mode times the control period."""
    return gains.k * C_H * check_positive("control_dt", control_dt) / performance.rho_inf


def impedance_sampling_ratio(robot: Robot, kd: float, control_dt: float, q: np.ndarray | None = None) -> float:
    """Kd dt / lambda_min(Mp(q)) (q: the start pose by default)."""
    q = robot.ik(robot.spec.start) if q is None else q
    lam = float(np.linalg.eigvalsh(robot.Mp(q)).min())
    return check_positive("kd", kd) * check_positive("control_dt", control_dt) / lam


def control_rate(name: str, robot: Robot, gains: VPPGains | None = None, performance: Performance | None = None) -> float:
    """The control rate a law needs: the first of vpp.laws.CONTROL_RATES at which its zero-order-hold loop is stable.

    The impedance laws are limited by their damping mode Kd / lambda_min(Mp) (accepted below IMPEDANCE_MARGIN),
    the VPP family by its field mode (accepted below SAMPLING_WARN). The fastest rate if none is.
    """
    entry = law(name)
    imp = entry.impedance
    for rate in CONTROL_RATES:
        dt = 1.0 / rate
        if imp is not None:
            ok = impedance_sampling_ratio(robot, imp.kd, dt) < IMPEDANCE_MARGIN
        else:
            ok = vpp_sampling_ratio(gains or VPPGains(), performance or Performance(), dt) < SAMPLING_WARN
        if ok:
            return rate
    return CONTROL_RATES[-1]
