"""Sampled-data stability of the laws under zero-order hold (not in the paper): the verdict at a control rate.

The paper's laws are continuous-time. A controller that measures the state every dt seconds and holds the
torque in between runs a discrete-time loop. :mod:`vpp.zoh_loop` linearises it (the one-period map Phi and
its stability boundary in closed form), :mod:`vpp.task_inertia` gives the inertias Mp the paper's task visits,
:mod:`vpp.zoh_margins` bisects the margins. This module puts them together: :func:`zoh_stability` (the spectral
radius of Phi, worst over the task's poses, and the margins), :func:`control_rate` (the rate a law needs).

In continuous time the VPP loop has the poles -a (the funnel loop, a = ks + k pi^2/(4 rho_inf)) and -Kv/lambda
for each eigenvalue lambda of Mp (the velocity loop). With equal gains on the three axes Phi decouples exactly
in Mp's eigen-directions into three 2-state loops; the full 6-state Phi is computed anyway (one eigenvalue
problem, no assumption on the gains' shape). The loop is stable iff the spectral radius of Phi is below 1.

With ``delay_periods`` d > 0 (the torque computed from the sample at t_k acts over [t_{k+d}, t_{k+d+1})) or a
velocity filter (``velocity_filter_hz``), each decoupled loop is :mod:`vpp.zoh_delay`'s Phi_d, and the spectral
radius is the largest over the eigenvalues of Mp at the task's poses.

Assumptions of the model (what it leaves out): by default no computation delay (the torque computed from the
sample at t_k acts from t_k on); Mp (and the pose) frozen over one period; Cp ~ 0 (slow motion); the nominal state
(x ~ 0, so the field is linear, h ~ h'(0) x; rho = rho_inf, alpha = 0: the funnel loop's rate is then at its
largest). The critical figures are bisected on this same model: estimated figures, checked against
simulation by the tests and the lessons.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from vpp.controllers import COMPLIANT, STIFF, ImpedanceGains, VPPGains
from vpp.errors import InvalidParameter, check_positive
from vpp.laws import CONTROL_RATES, law
from vpp.performance import Performance
from vpp.robot import Robot
from vpp.task_inertia import task_lambdas, task_poses
from vpp.transformation import C_H
from vpp.zoh_loop import funnel_rate, impedance_blocks, spectral_radius, vpp_blocks, vpp_critical_rate_hz, zoh_map
from vpp.zoh_margins import margins, radii

__all__ = [
    "SAMPLING_LIMIT",
    "SAMPLING_WARN",
    "Stability",
    "control_rate",
    "impedance_sampling_ratio",
    "vpp_sampling_ratio",
    "zoh_stability",
]

SAMPLING_LIMIT = 2.0
"""Kept for the old ratio helpers: rate * dt at which a one-step first-order loop loses stability."""

SAMPLING_WARN = 1.8
"""Kept for the old ratio helpers."""


@dataclass(frozen=True)
class Stability:
    """The linearised zero-order-hold loop of one law at one control rate.

    spectral_radius: max |eigenvalue| of the one-period map Phi (worst pose); stable iff < 1
    funnel_rate:     a = ks + k h'(0)/rho_inf [1/s] (VPP, PPC; 0 for impedance)
    velocity_rate:   the largest Kv/lambda (VPP) or Kd/lambda (impedance) [1/s] over the poses
    lambda_min:      smallest eigenvalue of Mp over the poses [kg]
    critical_mode_abs:    |z| of the mode that goes unstable first (as k grows; for impedance, as the rate falls)
    critical_mode_lambda: the eigenvalue of Mp [kg] of that mode's direction
    critical_k:           smallest k [m/s] unstable at this rate, other gains kept (VPP, PPC; None for impedance)
    critical_rate_hz:     lowest control rate [Hz] above which the loop is stable with these gains
    delay_periods:        the computation delay of the model [control periods] (0: none)
    velocity_filter_hz:   the cut-off of the model's velocity filter [Hz] (0: none)
    """

    law: str
    control_rate: float
    spectral_radius: float
    stable: bool
    funnel_rate: float
    velocity_rate: float
    lambda_min: float
    critical_mode_abs: float | None = None
    critical_mode_lambda: float | None = None
    critical_k: float | None = None
    critical_rate_hz: float | None = None
    delay_periods: int = 0
    velocity_filter_hz: float = 0.0

    def as_json(self) -> dict[str, object]:
        return {
            "law": self.law,
            "control_rate": self.control_rate,
            "spectral_radius": self.spectral_radius,
            "stable": self.stable,
            "funnel_rate": self.funnel_rate,
            "velocity_rate": self.velocity_rate,
            "lambda_min": self.lambda_min,
            "critical_mode_abs": self.critical_mode_abs,
            "critical_mode_lambda": self.critical_mode_lambda,
            "critical_k": self.critical_k,
            "critical_rate_hz": self.critical_rate_hz,
            "delay_periods": self.delay_periods,
            "velocity_filter_hz": self.velocity_filter_hz,
        }


_stabilities: dict[tuple[object, ...], Stability] = {}
_cache_lock = threading.Lock()
KEPT = 512
"""Stability figures remembered (per process); past it the cache starts again."""


def zoh_stability(
    name: str,
    robot: Robot,
    gains: VPPGains | ImpedanceGains | None = None,
    performance: Performance | None = None,
    control_rate: float = 1000.0,
    q: NDArray[np.float64] | None = None,
    delay_periods: int = 0,
    velocity_filter_hz: float = 0.0,
) -> Stability:
    """Spectral radius of the linearised zero-order-hold loop of law ``name`` at ``control_rate`` [Hz].

    gains: VPPGains for 'vpp'/'ppc' (default the paper's); ImpedanceGains for 'impedance'
    (default STIFF) and 'compliant' (default COMPLIANT); ignored for 'switched' (STIFF then COMPLIANT).
    q: one pose; by default the worst of the poses the paper's task visits.
    delay_periods, velocity_filter_hz: a computation delay [control periods] and a first-order filter on the
    measured velocity [Hz] (:mod:`vpp.zoh_delay`; 0, 0: the loop with neither).
    """
    entry = law(name)  # InvalidParameter for an unknown name
    rate = check_positive("control_rate", control_rate)
    perf = performance if performance is not None else Performance()
    fx = _effects_of_model(delay_periods, velocity_filter_hz)
    if q is not None:
        qa = np.asarray(q, dtype=float)
        lams = np.asarray(np.linalg.eigvalsh(robot.Mp(qa)), dtype=np.float64)
        return _with_margins(_stability(entry.name, robot, gains, perf, rate, [qa], fx, lams), gains, perf, lams, fx)
    # over the task's poses: remembered, keyed by what determines the figure (law, robot, the gains and funnel it uses, rate)
    if entry.takes_vpp_gains:
        key: tuple[object, ...] = (entry.name, robot.spec.name, gains if gains is not None else VPPGains(), perf, rate, fx)
    else:
        key = (entry.name, robot.spec.name, None if entry.switches else (gains if gains is not None else entry.impedance), None, rate, fx)
    with _cache_lock:
        st = _stabilities.get(key)
    if st is None:
        lams = task_lambdas(robot)
        st = _with_margins(_stability(entry.name, robot, gains, perf, rate, task_poses(robot), fx, lams), gains, perf, lams, fx)
        with _cache_lock:
            if len(_stabilities) >= KEPT:
                _stabilities.clear()
            _stabilities[key] = st
    return st


def _effects_of_model(delay_periods: int, velocity_filter_hz: float) -> tuple[int, float]:
    from vpp.effects import Effects  # validated as the simulation's effects are

    e = Effects(delay_periods=delay_periods, velocity_filter_hz=velocity_filter_hz)
    return e.delay_periods, e.velocity_filter_hz


def _with_margins(
    st: Stability, gains: VPPGains | ImpedanceGains | None, perf: Performance, lams: NDArray[np.float64], fx: tuple[int, float] = (0, 0.0)
) -> Stability:
    mode_abs, mode_lam, crit_k, crit_rate = margins(st.law, gains, perf, st.control_rate, lams, *fx)
    return replace(
        st,
        critical_mode_abs=mode_abs,
        critical_mode_lambda=mode_lam,
        critical_k=crit_k,
        critical_rate_hz=crit_rate,
        delay_periods=fx[0],
        velocity_filter_hz=fx[1],
    )


def _stability(
    name: str,
    robot: Robot,
    gains: VPPGains | ImpedanceGains | None,
    perf: Performance,
    rate: float,
    poses: list[NDArray[np.float64]],
    fx: tuple[int, float] = (0, 0.0),
    lams: NDArray[np.float64] | None = None,
) -> Stability:
    entry = law(name)
    dt = 1.0 / rate
    radius, vel, lam_min = 0.0, 0.0, math.inf
    a = 0.0
    for qi in poses:
        mp = robot.Mp(qi)
        lam = float(np.linalg.eigvalsh(mp)[0])
        lam_min = min(lam_min, lam)
        if entry.takes_vpp_gains:
            g = gains if gains is not None else VPPGains()
            if not isinstance(g, VPPGains):
                raise InvalidParameter(f"law {name!r} takes VPPGains, got {type(g).__name__}")
            a = funnel_rate(g, perf)
            blocks = [vpp_blocks(g, perf, mp)]
            vel = max(vel, g.kv / lam)
        else:
            if entry.switches:
                imps = [STIFF, COMPLIANT]
            else:
                gi = gains if gains is not None else entry.impedance
                if not isinstance(gi, ImpedanceGains):
                    raise InvalidParameter(f"law {name!r} takes ImpedanceGains, got {type(gi).__name__}")
                imps = [gi]
            blocks = [impedance_blocks(gi, mp) for gi in imps]
            vel = max(vel, max(gi.kd for gi in imps) / lam)
        if fx == (0, 0.0):
            for b_e, b_v in blocks:
                radius = max(radius, spectral_radius(zoh_map(b_e, b_v, dt)))
    if fx != (0, 0.0) and lams is not None:  # with a delay or a filter: the decoupled loops Phi_d (vpp.zoh_delay)
        radius = float(np.max(radii(name, gains, perf, lams, rate, *fx)))
    return Stability(entry.name, rate, radius, radius < 1.0, a, vel, lam_min)


# ------------------------------------------------------------------ the old one-mode ratios (still used by app/ and the CLI)
def vpp_sampling_ratio(gains: VPPGains, performance: Performance, control_dt: float) -> float:
    """k h'(0) dt / rho_inf: the funnel loop's rate times the control period (one mode only; see zoh_stability)."""
    return gains.k * C_H * check_positive("control_dt", control_dt) / performance.rho_inf


def impedance_sampling_ratio(robot: Robot, kd: float, control_dt: float, q: np.ndarray | None = None) -> float:
    """Kd dt / lambda_min(Mp(q)) (q: the start pose by default; one mode only; see zoh_stability)."""
    q = robot.ik(robot.spec.start) if q is None else q
    lam = float(np.linalg.eigvalsh(robot.Mp(q)).min())
    return check_positive("kd", kd) * check_positive("control_dt", control_dt) / lam


def control_rate(name: str, robot: Robot, gains: VPPGains | ImpedanceGains | None = None, performance: Performance | None = None) -> float:
    """The control rate a law needs: the first of vpp.laws.CONTROL_RATES at which its linearised
    zero-order-hold loop (:func:`zoh_stability`) is stable; the fastest if none is.

    For the laws built from VPP's gains (whose rate follows every edit of them) it is read from the boundary in
    closed form (vpp.zoh_loop.vpp_critical_rate_hz: the linearised loop is stable iff rate > (a + Kv/lambda_min)/2,
    the theorem that makes it the eigenvalue check's verdict over the task's poses), microseconds instead of ~10 ms
    per new value; the other laws' rates are the eigenvalue check's, remembered (:func:`zoh_stability`)."""
    entry = law(name)
    key = entry.name
    if entry.takes_vpp_gains:
        g = gains if isinstance(gains, VPPGains) else VPPGains()
        critical = vpp_critical_rate_hz(g, performance or Performance(), float(task_lambdas(robot).min()))
        return next((rate for rate in CONTROL_RATES if rate > critical), CONTROL_RATES[-1])
    for rate in CONTROL_RATES:
        if zoh_stability(key, robot, gains, performance, rate).stable:
            return rate
    return CONTROL_RATES[-1]
