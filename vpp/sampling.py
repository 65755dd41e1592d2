"""Sampled-data stability of the laws under zero-order hold (not in the paper).

The paper's laws are continuous-time. A controller that measures the state
every dt seconds and holds the torque in between runs a discrete-time loop.
Linearised about the nominal state (x = 0, steady state: rho = rho_inf,
alpha = 0, small velocities so Cp ~ 0, Mp frozen over one period) a held
model-based torque holds the Cartesian acceleration, so with z = (e, e') in R^6

    e''(t) = B z_k  for t_k <= t < t_k + dt,
    z_{k+1} = Phi z_k,  Phi = [[I + dt^2/2 B_e, dt I + dt^2/2 B_v], [dt B_e, I + dt B_v]].

* VPP (31)-(32): p_r' = p_d' - A e (A = (ks + k h'(0)/rho_inf) I, h'(0) = pi^2/4),
  s = e' + A e, e'' = p_r'' - p_d'' - Mp^-1 Kv s = -(A + Mp^-1 Kv) e' - Mp^-1 Kv A e,
  so B_e = -Mp^-1 Kv A, B_v = -(A + Mp^-1 Kv). Classical PPC has the same
  linearisation (eps'(0) = h'(0)).
* impedance: B_e = -Mp^-1 Kp, B_v = -Mp^-1 Kd. The switched law runs both
  impedances, so its radius is the larger of the two.

In continuous time the VPP loop has the poles -a (the funnel loop, a = ks + k pi^2/(4 rho_inf))
and -Kv/lambda for each eigenvalue lambda of Mp (the velocity loop). With equal gains on
the three axes A is a multiple of I, so Phi decouples exactly in Mp's eigen-directions
into three 2-state loops; the full 6-state Phi is computed anyway (one eigenvalue
problem, no assumption on the gains' shape). The loop is stable iff the spectral
radius of Phi is below 1. Without ``q`` the radius is the largest over the poses of
the paper's task (the Mp that the task visits).
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from vpp.controllers import COMPLIANT, STIFF, ImpedanceGains, VPPGains
from vpp.errors import InvalidParameter, check_positive
from vpp.laws import CONTROL_RATES, law
from vpp.performance import Performance
from vpp.robot import Robot
from vpp.transformation import C_H

SAMPLING_LIMIT = 2.0
"""Kept for the old ratio helpers: rate * dt at which a one-step first-order loop loses stability."""

SAMPLING_WARN = 1.8
"""Kept for the old ratio helpers."""

TASK_POSES = 31
"""Poses of the paper's task (pd(t) at evenly spaced t in [0, T]) over which the worst radius is taken."""


@dataclass(frozen=True)
class Stability:
    """The linearised zero-order-hold loop of one law at one control rate.

    spectral_radius: max |eigenvalue| of the one-period map Phi (worst pose); stable iff < 1
    funnel_rate:     a = ks + k h'(0)/rho_inf [1/s] (VPP, PPC; 0 for impedance)
    velocity_rate:   the largest Kv/lambda (VPP) or Kd/lambda (impedance) [1/s] over the poses
    lambda_min:      smallest eigenvalue of Mp over the poses [kg]
    """

    law: str
    control_rate: float
    spectral_radius: float
    stable: bool
    funnel_rate: float
    velocity_rate: float
    lambda_min: float

    def as_json(self) -> dict[str, object]:
        return {
            "law": self.law,
            "control_rate": self.control_rate,
            "spectral_radius": self.spectral_radius,
            "stable": self.stable,
            "funnel_rate": self.funnel_rate,
            "velocity_rate": self.velocity_rate,
            "lambda_min": self.lambda_min,
        }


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
    a = funnel_rate(gains, performance)
    m_kv = np.asarray(np.linalg.solve(mp, gains.kv * np.eye(3)), dtype=float)
    return -a * m_kv, -(a * np.eye(3) + m_kv)


def impedance_blocks(g: ImpedanceGains, mp: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    inv = np.asarray(np.linalg.inv(mp), dtype=float)
    return -g.kp * inv, -g.kd * inv


_poses: dict[str, tuple[tuple[float, ...], ...]] = {}
_stabilities: dict[tuple[object, ...], Stability] = {}
_cache_lock = threading.Lock()
KEPT = 512
"""Stability figures remembered (per process); past it the cache starts again."""


def _task_poses(robot: Robot) -> tuple[tuple[float, ...], ...]:
    from vpp.simulation import paper_trajectory

    traj = paper_trajectory(robot)
    qs = [robot.ik(robot.spec.start)]
    for t in np.linspace(0.0, traj.T, TASK_POSES):
        qs.append(robot.ik(traj(float(t))[0], seeds=[qs[-1].tolist()]))
    return tuple(tuple(float(v) for v in q) for q in qs)


def task_poses(robot: Robot) -> list[NDArray[np.float64]]:
    """The start pose and the poses along the paper's desired path (remembered per robot name: a clone of
    a robot, with Pinocchio data of its own, visits the same poses)."""
    name = robot.spec.name
    with _cache_lock:
        poses = _poses.get(name)
    if poses is None:
        poses = _task_poses(robot)
        with _cache_lock:
            _poses[name] = poses
    return [np.array(q) for q in poses]


def zoh_stability(
    name: str,
    robot: Robot,
    gains: VPPGains | ImpedanceGains | None = None,
    performance: Performance | None = None,
    control_rate: float = 1000.0,
    q: NDArray[np.float64] | None = None,
) -> Stability:
    """Spectral radius of the linearised zero-order-hold loop of law ``name`` at ``control_rate`` [Hz].

    gains: VPPGains for 'vpp'/'ppc' (default the paper's); ImpedanceGains for 'impedance'
    (default STIFF) and 'compliant' (default COMPLIANT); ignored for 'switched' (STIFF then COMPLIANT).
    q: one pose; by default the worst of the poses the paper's task visits.
    """
    entry = law(name)  # InvalidParameter for an unknown name
    rate = check_positive("control_rate", control_rate)
    perf = performance if performance is not None else Performance()
    if q is not None:
        return _stability(entry.name, robot, gains, perf, rate, [np.asarray(q, dtype=float)])
    # over the task's poses: remembered, keyed by what determines the figure (law, robot, the gains and funnel it uses, rate)
    if entry.takes_vpp_gains:
        key: tuple[object, ...] = (entry.name, robot.spec.name, gains if gains is not None else VPPGains(), perf, rate)
    else:
        key = (entry.name, robot.spec.name, None if entry.switches else (gains if gains is not None else entry.impedance), None, rate)
    with _cache_lock:
        st = _stabilities.get(key)
    if st is None:
        st = _stability(entry.name, robot, gains, perf, rate, task_poses(robot))
        with _cache_lock:
            if len(_stabilities) >= KEPT:
                _stabilities.clear()
            _stabilities[key] = st
    return st


def _stability(
    name: str,
    robot: Robot,
    gains: VPPGains | ImpedanceGains | None,
    perf: Performance,
    rate: float,
    poses: list[NDArray[np.float64]],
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
        for b_e, b_v in blocks:
            radius = max(radius, spectral_radius(zoh_map(b_e, b_v, dt)))
    return Stability(entry.name, rate, radius, radius < 1.0, a, vel, lam_min)


def stability_report(st: Stability) -> tuple[dict[str, object], str]:
    """(the JSON dict, the text) that ``vpp stability`` prints."""
    verdict = "stable" if st.stable else "UNSTABLE"
    loops = (
        f"funnel loop a = {st.funnel_rate:.0f} 1/s, velocity loop Kv/lambda up to {st.velocity_rate:.0f} 1/s"
        if st.law in ("vpp", "ppc")
        else f"damping loop Kd/lambda up to {st.velocity_rate:.0f} 1/s"
    )
    text = (
        f"{st.law} at {st.control_rate:g} Hz (zero-order hold, linearised about the nominal state): "
        f"spectral radius {st.spectral_radius:.4f} -> {verdict}\n  {loops}, lambda_min(Mp) = {st.lambda_min:.3f} kg"
    )
    return st.as_json(), text


def stability_command(
    controller: str = "vpp",
    control_rate: float = 1000.0,
    robot: Robot | None = None,
    k: float | None = None,
    ks: float | None = None,
    kv: float | None = None,
    kp: float | None = None,
    kd: float | None = None,
    performance: Performance | None = None,
) -> tuple[dict[str, object], str]:
    """``vpp stability [--controller NAME] [--control-rate HZ] [--k --ks --kv | --kp --kd] --json``: (JSON dict, text).

    Gains not given keep the law's defaults (the paper's VPP gains; STIFF for 'impedance', COMPLIANT for 'compliant').
    """
    from vpp.robot import load

    rob = robot if robot is not None else load("paper")
    gains: VPPGains | ImpedanceGains | None = None
    if controller in ("vpp", "ppc"):
        d = VPPGains()
        gains = VPPGains(k=d.k if k is None else k, ks=d.ks if ks is None else ks, kv=d.kv if kv is None else kv)
    elif controller in ("impedance", "compliant") and (kp is not None or kd is not None):
        d2 = STIFF if controller == "impedance" else COMPLIANT
        gains = ImpedanceGains(kp=d2.kp if kp is None else kp, kd=d2.kd if kd is None else kd)
    return stability_report(zoh_stability(controller, rob, gains, performance, control_rate))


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
    zero-order-hold loop (:func:`zoh_stability`) is stable; the fastest if none is."""
    key = law(name).name
    for rate in CONTROL_RATES:
        if zoh_stability(key, robot, gains, performance, rate).stable:
            return rate
    return CONTROL_RATES[-1]
