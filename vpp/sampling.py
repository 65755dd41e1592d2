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

Assumptions of the model (what it leaves out): no computation delay (the torque computed
from the sample at t_k acts from t_k on); Mp (and the pose) frozen over one period; Cp ~ 0
(slow motion); the nominal state (x ~ 0, so the field is linear, h ~ h'(0) x; rho = rho_inf,
alpha = 0: the funnel loop's rate is then at its largest).

The spectral radius alone says little about the margin: on the paper's arm it is the slow mode
of the heavy direction (|z| = exp(-ks dt) or so), the same for a wide range of k. What a designer
needs is the mode that goes unstable and how far it is from the unit circle:

* critical mode: the 2-state loop (one eigenvalue lambda of Mp at one pose) that leaves the unit
  circle first as k grows; its |z| at the chosen gains (``critical_mode_abs``) and its lambda;
* ``critical_k``: the smallest k at which the loop is unstable at the chosen rate (other gains kept);
* ``critical_rate_hz``: the lowest control rate above which the loop is stable for the chosen gains.

Both are bisected on this same linearised model (after a scan on a log grid, so that the
first crossing is found; relative tolerance 1e-5): estimated figures, checked against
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
    critical_mode_abs:    |z| of the mode that goes unstable first (as k grows; for impedance, as the rate falls)
    critical_mode_lambda: the eigenvalue of Mp [kg] of that mode's direction
    critical_k:           smallest k [m/s] unstable at this rate, other gains kept (VPP, PPC; None for impedance)
    critical_rate_hz:     lowest control rate [Hz] above which the loop is stable with these gains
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


_lambdas: dict[str, tuple[float, ...]] = {}

SCAN = 48
"""Points of the log grid scanned before a bisection (the first crossing is the one found)."""

REL_TOL = 1e-5
"""Relative tolerance of the bisections for critical_k and critical_rate_hz."""

K_RANGE = (1e-3, 1e3)
"""k [m/s] scanned for critical_k."""

RATE_RANGE = (1.0, 1e7)
"""Control rates [Hz] scanned for critical_rate_hz."""


def task_lambdas(robot: Robot) -> NDArray[np.float64]:
    """The eigenvalues of Mp at the task's poses (:func:`task_poses`), all of them (3 per pose), remembered per robot name."""
    name = robot.spec.name
    with _cache_lock:
        lams = _lambdas.get(name)
    if lams is None:
        lams = tuple(float(v) for q in task_poses(robot) for v in np.linalg.eigvalsh(robot.Mp(q)))
        with _cache_lock:
            _lambdas[name] = lams
    return np.array(lams)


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


def _loops(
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


def _radii(
    name: str, gains: VPPGains | ImpedanceGains | None, perf: Performance, lams: NDArray[np.float64], rate: float
) -> NDArray[np.float64]:
    """|z| of every decoupled loop (the largest over the impedances a law runs), one per lambda."""
    return np.max([mode_radii(b_e, b_v, 1.0 / rate) for b_e, b_v in _loops(name, gains, perf, lams)], axis=0)


def _first_crossing(unstable: object, lo: float, hi: float, rising: bool) -> float | None:
    """The first point of [lo, hi] where ``unstable`` changes (scanning up if ``rising``, else down), bisected on a log scale."""
    f = unstable  # Callable[[float], bool]
    grid = np.geomspace(lo, hi, SCAN)
    if not rising:
        grid = grid[::-1]
    prev = float(grid[0])
    if f(prev):  # type: ignore[operator]
        return None if rising else prev
    for g in grid[1:]:
        cur = float(g)
        if f(cur):  # type: ignore[operator]
            a, b = prev, cur  # f(a) stable, f(b) unstable
            while abs(b - a) > REL_TOL * max(abs(a), abs(b)):
                mid = math.sqrt(a * b)
                if f(mid):  # type: ignore[operator]
                    b = mid
                else:
                    a = mid
            return b if rising else a
        prev = cur
    return None


def margins(
    name: str, gains: VPPGains | ImpedanceGains | None, perf: Performance, rate: float, lams: NDArray[np.float64]
) -> tuple[float, float, float | None, float | None]:
    """(critical_mode_abs, critical_mode_lambda, critical_k, critical_rate_hz) of law ``name`` over the eigenvalues ``lams``.

    critical_k: the smallest k with some |z| >= 1 at ``rate`` (None for impedance laws, or if none below K_RANGE[1]);
    critical_rate_hz: the lowest rate above which every |z| < 1 (scanning down from RATE_RANGE[1]; None if even that is unstable).
    The critical mode is the loop that reaches |z| = 1 first: as k grows (VPP/PPC), as the rate falls (impedance).
    """
    entry = law(name)
    vgains = (gains if isinstance(gains, VPPGains) else VPPGains()) if entry.takes_vpp_gains else None
    crit_k: float | None = None
    if vgains is not None:
        g0 = vgains

        def unstable_k(k: float) -> bool:
            return bool(np.max(_radii(name, VPPGains(k=k, ks=g0.ks, kv=g0.kv), perf, lams, rate)) >= 1.0)

        crit_k = _first_crossing(unstable_k, K_RANGE[0], K_RANGE[1], rising=True)

    def unstable_rate(r: float) -> bool:
        return bool(np.max(_radii(name, gains, perf, lams, r)) >= 1.0)

    crit_rate = _first_crossing(unstable_rate, RATE_RANGE[0], RATE_RANGE[1], rising=False)
    if vgains is not None and crit_k is not None:
        at_edge = _radii(name, VPPGains(k=crit_k, ks=vgains.ks, kv=vgains.kv), perf, lams, rate)
    elif crit_rate is not None:
        at_edge = _radii(name, gains, perf, lams, crit_rate * (1.0 - REL_TOL))
    else:
        at_edge = _radii(name, gains, perf, lams, rate)
    j = int(np.argmax(at_edge))
    now = _radii(name, gains, perf, lams, rate)
    return float(now[j]), float(lams[j]), crit_k, crit_rate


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
        qa = np.asarray(q, dtype=float)
        return _with_margins(
            _stability(entry.name, robot, gains, perf, rate, [qa]),
            gains,
            perf,
            np.asarray(np.linalg.eigvalsh(robot.Mp(qa)), dtype=np.float64),
        )
    # over the task's poses: remembered, keyed by what determines the figure (law, robot, the gains and funnel it uses, rate)
    if entry.takes_vpp_gains:
        key: tuple[object, ...] = (entry.name, robot.spec.name, gains if gains is not None else VPPGains(), perf, rate)
    else:
        key = (entry.name, robot.spec.name, None if entry.switches else (gains if gains is not None else entry.impedance), None, rate)
    with _cache_lock:
        st = _stabilities.get(key)
    if st is None:
        st = _with_margins(_stability(entry.name, robot, gains, perf, rate, task_poses(robot)), gains, perf, task_lambdas(robot))
        with _cache_lock:
            if len(_stabilities) >= KEPT:
                _stabilities.clear()
            _stabilities[key] = st
    return st


def _with_margins(st: Stability, gains: VPPGains | ImpedanceGains | None, perf: Performance, lams: NDArray[np.float64]) -> Stability:
    mode_abs, mode_lam, crit_k, crit_rate = margins(st.law, gains, perf, st.control_rate, lams)
    return replace(st, critical_mode_abs=mode_abs, critical_mode_lambda=mode_lam, critical_k=crit_k, critical_rate_hz=crit_rate)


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
    margin = ""
    if st.critical_mode_abs is not None and st.critical_mode_lambda is not None:
        margin += f"\n  critical mode: |z| = {st.critical_mode_abs:.4f} (the direction with lambda = {st.critical_mode_lambda:.3f} kg)"
    if st.critical_k is not None:
        margin += f"; unstable from k = {st.critical_k:.4g} m/s at {st.control_rate:g} Hz"
    if st.critical_rate_hz is not None:
        margin += f"; stable above {st.critical_rate_hz:.4g} Hz with these gains"
    text = (
        f"{st.law} at {st.control_rate:g} Hz (zero-order hold, linearised about the nominal state; no computation delay,"
        f" Mp frozen over a period): spectral radius {st.spectral_radius:.4f} -> {verdict}\n  {loops},"
        f" lambda_min(Mp) = {st.lambda_min:.3f} kg" + margin + "\n  (critical figures bisected on the same linearised model)"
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
