"""What a real arm's implementation effects (:mod:`vpp.effects`) do to the paper's law: predictions and measurements.

Not in the paper. Each figure comes twice, as a prediction of a model and as a measurement on simulated runs:

* **delay**: the critical control rate with d periods of computation delay, from the linearised loop
  (:mod:`vpp.zoh_delay`, estimated) and by bisection on runs (:func:`critical_rate_by_runs`, measured): a run
  without a push, kicked by a tiny joint speed, is unstable iff the difference it makes grows while the end
  pose is held (:func:`grows`);
* **payload**: a point mass m at the end effector that the controller does not know acts on the loop as the
  force m (p'' + g z) (exactly: the plant's H q'' + C q' + G grows by J^T m (p'' + g z)). In the nominal mode the
  steady balance Kv s = F, s = ks e + k h(x) (alpha = 0, e' = 0) holds only while
  F <= F* = Kv max_x (ks rho_inf x + k h(x)) (the held-push threshold); so the nominal mode absorbs a payload up to
  m* = F* / (g + max p_d''_z) (:func:`absorbed_payload_predicted`), measured by bisection (:func:`absorbed_payload_measured`);
* **noise**: the linearised loop driven by white measurement noise has a stationary covariance (a discrete Lyapunov
  equation, :func:`noise_x_std`: std of x per unit of noise, largest over the task's poses); the noise level at
  which a run without a push first leaves the funnel is bisected on runs for one seed (:func:`noise_exit_level`);
* **torque limits**: what the paper's pushes ask of the motors (:func:`pulse_torque_peaks`), and the largest limit
  at which a 40 N push no longer complies as without one (:func:`compliance_torque_limit`: a run "complies as
  without it" iff it leaves the funnel, comes back to nominal, and its apparent stiffness is within
  COMPLIANCE_REL of the unlimited run's).

The bisections run many simulations (seconds each): callers that test them mark them slow.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from vpp.controllers import VPPGains
from vpp.effects import Effects, filter_beta
from vpp.errors import VppError
from vpp.experiments import PAPER_DURATION, is_nominal, pulse_experiment
from vpp.laws import make_controller
from vpp.performance import Performance
from vpp.robot import Robot, load
from vpp.sampling import zoh_stability
from vpp.simulation import SimConfig, Simulation
from vpp.task_inertia import task_poses
from vpp.trajectory import paper_trajectory
from vpp.transformation import C_H
from vpp.zoh_loop import funnel_rate

GRAVITY = 9.81
"""g [m/s^2] of the paper's arm."""

KICK = 1e-6
"""Joint-speed kick [rad/s] that excites every mode in :func:`grows` (small enough to keep the loop linear)."""

NONLINEAR = 1e-2
"""|dx| above which :func:`grows` calls the excited change out of the linear range (10^4 x the kick's size in x)."""

HOLD_S = 3.0
"""How long :func:`grows` holds the task's end pose after the task [s]."""

COMPLIANCE_REL = 0.05
"""A limited 40 N push "complies as without a limit" while its apparent stiffness is within this fraction of the unlimited one."""


# ------------------------------------------------------------------ delay
def critical_rates(
    robot: Robot, delays: tuple[int, ...] = (0, 1, 2), laws: tuple[str, ...] = ("vpp", "impedance")
) -> dict[str, list[float]]:
    """law -> [critical control rate [Hz] for each delay] of the linearised loop (estimated; vpp.zoh_delay)."""
    out: dict[str, list[float]] = {}
    for name in laws:
        rates = []
        for d in delays:
            r = zoh_stability(name, robot, control_rate=1000.0, delay_periods=d).critical_rate_hz
            rates.append(math.nan if r is None else float(r))
        out[name] = rates
    return out


def grows(rate_hz: float, delay_periods: int, controller: str = "vpp", robot: Robot | str = "paper", hold: float = HOLD_S) -> float:
    """Growth rate [1/s] of what a tiny velocity kick (KICK on every joint, 0.5 s into the hold of the task's end pose,
    where lambda_min(Mp) is the task's smallest) changes in a run without a push: > 0 iff the sampled loop is
    unstable (measured). The windows: [1.0, 1.5) s into the hold and its last 0.5 s; +inf if the change, or the
    unkicked run itself during the hold, has grown out of the linear range (max |dx| or |x| > NONLINEAR), or the run
    fails."""
    rob = load(robot) if isinstance(robot, str) else robot
    cfg = SimConfig(control_dt=1.0 / rate_hz)
    fx = Effects(delay_periods=delay_periods)
    n_kick = int(round((PAPER_DURATION + 0.5) * rate_hz))
    n_rest = int(round((hold - 0.5) * rate_hz))
    xs = []
    try:
        for kick in (0.0, KICK):
            sim = Simulation(rob.clone(), make_controller(controller), config=cfg, effects=fx, record=True)
            sim.step(n_kick)
            sim.drain()
            sim.v = sim.v + kick
            sim.step(n_rest)
            xs.append(sim.history_arrays())
    except VppError:
        return math.inf
    dx = np.abs(xs[1].x - xs[0].x).max(axis=1)
    t = xs[0].t
    if float(dx.max()) > NONLINEAR or float(np.abs(xs[0].x).max()) > NONLINEAR:
        return math.inf  # the change, or the run itself (grown from round-off: a limit cycle), is out of the linear range
    t0 = PAPER_DURATION + 1.0
    a = float(dx[(t >= t0) & (t < t0 + 0.5)].max())
    b = float(dx[t >= t[-1] - 0.5].max())
    if a == 0.0 or b == 0.0:
        return -math.inf if b <= a else math.inf
    return math.log(b / a) / (t[-1] - 0.5 - t0)


def critical_rate_by_runs(
    delay_periods: int, controller: str = "vpp", lo: float = 200.0, hi: float = 8000.0, rel_tol: float = 0.005
) -> float:
    """The lowest control rate [Hz] at which :func:`grows` is <= 0, bisected on a log scale (measured)."""
    rob = load("paper")
    if grows(hi, delay_periods, controller, rob) > 0.0:
        return math.nan
    if grows(lo, delay_periods, controller, rob) <= 0.0:
        return lo
    while hi / lo > 1.0 + rel_tol:
        mid = math.sqrt(lo * hi)
        if grows(mid, delay_periods, controller, rob) > 0.0:
            lo = mid
        else:
            hi = mid
    return hi


# ------------------------------------------------------------------ payload
def held_force_threshold(gains: VPPGains | None = None, performance: Performance | None = None) -> float:
    """F* = Kv max_{0<x<1} (ks rho_inf x + k h(x)) [N]: the largest held force the nominal mode balances (h = (pi/4) sin(pi x))."""
    g = gains or VPPGains()
    p = performance or Performance()
    # d/dx: ks rho_inf + k (pi^2/4) cos(pi x) = 0
    c = -g.ks * p.rho_inf / (g.k * C_H)
    x = math.acos(max(-1.0, min(1.0, c))) / math.pi
    return g.kv * (g.ks * p.rho_inf * x + g.k * (math.pi / 4.0) * math.sin(math.pi * x))


def peak_vertical_acceleration(robot: Robot | None = None) -> float:
    """max_t p_d''_z(t) [m/s^2] of the paper's trajectory (upward: the payload's weight and inertia add)."""
    traj = paper_trajectory(robot or load("paper"))
    ts = np.linspace(0.0, traj.T, 3001)
    return float(max(traj(float(t))[2][2] for t in ts))


def absorbed_payload_predicted(gains: VPPGains | None = None, performance: Performance | None = None, robot: Robot | None = None) -> float:
    """m* = F* / (g + max p_d''_z) [kg]: the payload the nominal mode absorbs by the threshold analysis (estimated)."""
    return held_force_threshold(gains, performance) / (GRAVITY + max(0.0, peak_vertical_acceleration(robot)))


def payload_nominal(payload_kg: float, robot: Robot | str = "paper", gains: VPPGains | None = None) -> bool:
    """True iff the paper's task, no push, with this unmodelled payload keeps every |x_i| < 1 (measured)."""
    try:
        return is_nominal(0.0, robot=robot, gains=gains, effects=Effects(payload_kg=payload_kg))
    except VppError:
        return False


def absorbed_payload_measured(lo: float = 0.0, hi: float = 3.0, tol: float = 0.005) -> tuple[float, float]:
    """(largest nominal payload, smallest that leaves) [kg], bracket width <= tol (bisection on runs; measured)."""
    rob = load("paper")
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        if payload_nominal(mid, rob):
            lo = mid
        else:
            hi = mid
    return lo, hi


# ------------------------------------------------------------------ noise
def _noise_system(
    mp: NDArray[np.float64], jac: NDArray[np.float64], gains: VPPGains, perf: Performance, dt: float, delay: int, beta: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(Phi, Gamma) of the linearised 3-axis VPP loop X_{k+1} = Phi X_k + Gamma n_k, n = (noise on q, noise on q')."""
    a = funnel_rate(gains, perf)
    mkv = np.linalg.solve(mp, gains.kv * np.eye(3))
    b_e, b_v = -a * mkv, -(a * np.eye(3) + mkv)
    filt = beta < 1.0
    nb = 2 + int(filt) + delay
    m = 3 * nb
    eye = np.eye(3)

    def blk(i: int) -> NDArray[np.float64]:
        r = np.zeros((3, m))
        r[:, 3 * i : 3 * i + 3] = eye
        return r

    e, ev = blk(0), blk(1)
    zero_n = np.zeros((3, 6))
    ne = np.hstack([jac, np.zeros((3, 3))])  # noise on the measured e = J n_q
    nv = np.hstack([np.zeros((3, 3)), jac])  # noise on the measured e' = J n_v
    # nu (used velocity) and w (computed acceleration) as (state map, noise map)
    if filt:
        f = blk(2)
        nu_x, nu_n = (1.0 - beta) * f + beta * ev, beta * nv
    else:
        nu_x, nu_n = ev, nv
    w_x = b_e @ e + b_v @ nu_x
    w_n = b_e @ ne + b_v @ nu_n
    q0 = 2 + int(filt)
    acc_x, acc_n = (blk(q0), zero_n) if delay else (w_x, w_n)
    phi = np.zeros((m, m))
    gam = np.zeros((m, 6))
    phi[0:3] = e + dt * ev + 0.5 * dt * dt * acc_x
    gam[0:3] = 0.5 * dt * dt * acc_n
    phi[3:6] = ev + dt * acc_x
    gam[3:6] = dt * acc_n
    if filt:
        phi[6:9], gam[6:9] = nu_x, nu_n
    for j in range(delay - 1):
        phi[3 * (q0 + j) : 3 * (q0 + j) + 3] = blk(q0 + j + 1)
    if delay:
        phi[3 * (q0 + delay - 1) : 3 * (q0 + delay)] = w_x
        gam[3 * (q0 + delay - 1) : 3 * (q0 + delay)] = w_n
    return phi, gam


def noise_x_std(
    noise_q: float,
    noise_v: float,
    rate_hz: float = 1000.0,
    delay_periods: int = 0,
    filter_hz: float = 0.0,
    robot: Robot | None = None,
    gains: VPPGains | None = None,
    performance: Performance | None = None,
) -> tuple[float, float, float]:
    """Stationary std of x_i (i = x, y, z) of the linearised VPP loop under white measurement noise (stds noise_q [rad],
    noise_v [rad/s] per joint), largest over the task's poses (estimated; inf if the loop is unstable)."""
    rob = robot or load("paper")
    g, p = gains or VPPGains(), performance or Performance()
    dt = 1.0 / rate_hz
    beta = filter_beta(filter_hz, dt)
    cov = np.diag([noise_q**2] * 3 + [noise_v**2] * 3)
    worst = np.zeros(3)
    for q in task_poses(rob):
        phi, gam = _noise_system(rob.Mp(q), rob.jacobian(q), g, p, dt, delay_periods, beta)
        if np.max(np.abs(np.linalg.eigvals(phi))) >= 1.0:
            return (math.inf, math.inf, math.inf)
        cov_x = scipy.linalg.solve_discrete_lyapunov(phi, gam @ cov @ gam.T, method="bilinear")
        worst = np.maximum(worst, np.sqrt(np.clip(np.diag(cov_x)[:3], 0.0, None)) / p.rho_inf)
    return (float(worst[0]), float(worst[1]), float(worst[2]))


def noise_nominal(noise_q: float, noise_v: float, seed: int = 0, robot: Robot | str = "paper") -> bool:
    """True iff a run of the paper's task without a push, with this measurement noise (seed), stays in the funnel."""
    try:
        return is_nominal(0.0, robot=robot, effects=Effects(noise_q=noise_q, noise_v=noise_v, seed=seed))
    except VppError:
        return False


def noise_exit_level(which: str = "v", seed: int = 0, lo: float | None = None, hi: float | None = None, rel_tol: float = 0.02) -> float:
    """The smallest noise std (``which``: 'q' [rad] or 'v' [rad/s]) at which the run leaves the funnel, for this seed
    (bisected on a log scale; measured). Scaling a seeded noise scales the same draws, so the verdict is monotone
    while the loop is linear."""
    if which not in ("q", "v"):
        raise ValueError(f"which must be 'q' or 'v', got {which!r}")
    lo = lo if lo is not None else (1e-7 if which == "q" else 1e-4)
    hi = hi if hi is not None else (1e-2 if which == "q" else 10.0)
    rob = load("paper")

    def nominal(s: float) -> bool:
        return noise_nominal(s if which == "q" else 0.0, s if which == "v" else 0.0, seed, rob)

    if not nominal(lo) or nominal(hi):
        return math.nan
    while hi / lo > 1.0 + rel_tol:
        mid = math.sqrt(lo * hi)
        if nominal(mid):
            lo = mid
        else:
            hi = mid
    return hi


# ------------------------------------------------------------------ torque limits
@dataclass(frozen=True)
class PushTorques:
    """max_t |u_i| [N m] per joint of one paper pulse run (no limit), and of holding the arm still (gravity)."""

    amplitude_n: float
    peak_nm: tuple[float, float, float]


def pulse_torque_peaks(amplitudes: tuple[float, ...] = (0.0, 10.0, 40.0)) -> list[PushTorques]:
    """What the paper's pushes ask of each motor: max |u_i| over the run (measured, 1 kHz, no limit)."""
    out = []
    for f in amplitudes:
        _, res = pulse_experiment(f)
        pk = np.abs(res.u).max(axis=0)
        out.append(PushTorques(f, (float(pk[0]), float(pk[1]), float(pk[2]))))
    return out


@dataclass(frozen=True)
class Compliance:
    """A 40 N push under a torque limit: apparent stiffness [N/m], whether it left and came back, time saturated [s]."""

    torque_limit: float
    stiffness_n_per_m: float
    left: bool
    back: bool
    saturated_s: float


def push_under_limit(torque_limit: float, amplitude: float = 40.0) -> Compliance | None:
    """The paper's pulse under a torque limit (0: none); None if the run fails (the arm cannot be held)."""
    try:
        m, res = pulse_experiment(amplitude, effects=Effects(torque_limit=torque_limit))
    except VppError:
        return None
    return Compliance(torque_limit, m.apparent_stiffness_n_per_m, not m.nominal, m.back_to_nominal_s is not None, res.saturated_s)


def complies_as_without(c: Compliance | None, free: Compliance) -> bool:
    """Left the funnel and came back like the unlimited run, with an apparent stiffness within COMPLIANCE_REL of it."""
    if c is None:
        return False
    same = abs(c.stiffness_n_per_m - free.stiffness_n_per_m) <= COMPLIANCE_REL * free.stiffness_n_per_m
    return c.left == free.left and c.back == free.back and same


def compliance_torque_limit(
    amplitude: float = 40.0, lo: float = 1.0, hi: float | None = None, tol: float = 0.1
) -> tuple[float, float, Compliance]:
    """(largest limit that does not comply as without, smallest that does) [N m] for the push, and the unlimited run;
    bisection on runs (measured). ``hi`` defaults to the unlimited run's peak torque (above it nothing saturates)."""
    free = push_under_limit(0.0, amplitude)
    assert free is not None
    if hi is None:
        _, res = pulse_experiment(amplitude)
        hi = float(np.abs(res.u).max())
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        if complies_as_without(push_under_limit(mid, amplitude), free):
            hi = mid
        else:
            lo = mid
    return lo, hi, free


__all__ = [
    "COMPLIANCE_REL",
    "Compliance",
    "PAPER_DURATION",
    "PushTorques",
    "absorbed_payload_measured",
    "absorbed_payload_predicted",
    "compliance_torque_limit",
    "critical_rate_by_runs",
    "critical_rates",
    "grows",
    "held_force_threshold",
    "noise_exit_level",
    "noise_x_std",
    "pulse_torque_peaks",
    "push_under_limit",
]
