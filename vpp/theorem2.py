"""Theorem 2 read on a robot: from a contact force to the scalar theory of Section II.

The closed loop (33), Mp s' + (Cp + Kv) s + Fc = 0, is input-to-state stable
from Fc to s (34)-(42). With L = s^T Mp s / 2 and the skew property, (36)
L' = -s^T Kv s - s^T Fc <= -kv ||s||^2 + ||s|| ||Fc|| (37). Each axis of the
error then obeys the scalar system (43), e_i' = -(alpha + ks) e_i - k h(x_i) + s_i,
i.e. (15) with the disturbance d = s_i, so Theorem 1 applies with Delta = max|s_i|
once |s_i| <= pi k / 4 holds and x_i lies in D0 = {|x_i| <= varsigma2} at that instant.

Hypotheses of both proven levels (stated beside them wherever they are quoted):

* H1, the transient is over: (42) is max(sqrt(lam_M/lam_m) ||s(0)|| e^{-kv t/(2 lam_M)}, ultimate bound);
  from rest with the task's initial error the first term starts above pi k / 4 and falls below it
  after :func:`transient_time` (the paper's argument) or :func:`sublevel_entry_time` (the invariance argument);
* H2, x_i in D0 when the bound starts to hold: |x_i(t*)| <= varsigma2 (1/2 for Delta = pi k / 4),
  a property of the run's start, read from the run (:func:`a_posteriori`).

Force levels, and what kind of statement each is:

* proven, the paper's (41) (:func:`proven_force_level`): the split (38) of (37) into two halves gives
  L' <= -kv ||s||^2 / 2 outside B = {||s|| <= 2 ||Fc|| / kv}, hence ||s|| <= sqrt(lam_M / lam_m) 2 ||Fc|| / kv;
  that is <= pi k / 4 for ||Fc|| <= kv pi k / (8 sqrt(lam_M / lam_m));
* proven, invariance of a sublevel set of L (:func:`invariance_force_level`): with r = ||Fc||max / kv,
  L' < 0 wherever ||s|| > r, so Omega = {L <= lam_M r^2 / 2} is positively invariant and in it
  ||s|| <= sqrt(lam_M / lam_m) r: no factor 2, the level kv pi k / (4 sqrt(lam_M / lam_m));
* estimated (:func:`force_level_estimate`): the paper's steady-state reading ||s|| ~ ||Fc|| / kv puts the
  level at Kv pi k / 4. An approximation, not a bound; it is the right figure for a sustained push
  (s settles at -Fc / Kv), and a short pulse is helped by the lag of s;
* measured: the largest pulse that keeps the run nominal (vpp.experiments.threshold; it depends on the
  push's duration).

:func:`theorem1_applies` / :func:`a_posteriori` is the a-posteriori check along a measured run.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from vpp.controllers import VPPGains
from vpp.errors import InvalidParameter, check_positive
from vpp.invariant_set import invariant_set, max_disturbance
from vpp.performance import Performance
from vpp.robot import Robot
from vpp.trajectory import Quintic
from vpp.transformation import C_H, h

EIGEN_SAMPLES = 61
"""Poses along the desired path at which Mp's eigenvalues are evaluated by :func:`mp_eigen_range`."""


def force_level_estimate(gains: VPPGains) -> float:
    """Kv pi k / 4 [N]: Theorem 1's bound (17) with the paper's reading Delta ~ ||Fc|| / Kv (estimated)."""
    return gains.kv * max_disturbance(gains.k)


def _lams(lam_min: float, lam_max: float) -> tuple[float, float]:
    lam_min, lam_max = check_positive("lam_min", lam_min), check_positive("lam_max", lam_max)
    if lam_max < lam_min:
        raise InvalidParameter(f"lam_max must be >= lam_min, got {lam_max} < {lam_min}")
    return lam_min, lam_max


def proven_force_level(gains: VPPGains, lam_min: float, lam_max: float) -> float:
    """kv pi k / (8 sqrt(lam_max / lam_min)) [N]: the paper's level, from (41) (with the factor 2 of the split (38)) and (17).

    Proven under H1 (after the transient, :func:`transient_time`) and H2 (x_i in D0 then): the ultimate error stays nominal.
    lam_min, lam_max [kg]: the extreme eigenvalues of Mp over the poses visited (:func:`mp_eigen_range`).
    """
    lam_min, lam_max = _lams(lam_min, lam_max)
    return gains.kv * max_disturbance(gains.k) / (2.0 * math.sqrt(lam_max / lam_min))


def invariance_force_level(gains: VPPGains, lam_min: float, lam_max: float) -> float:
    """kv pi k / (4 sqrt(lam_max / lam_min)) [N]: the level from the invariance of a sublevel set of L (no split (38)).

    For ||Fc|| <= F, L' <= -kv ||s|| (||s|| - F / kv) < 0 wherever ||s|| > F / kv, and L >= lam_M ||s||^2 / 2 ... so
    Omega = {L <= lam_M (F / kv)^2 / 2} is positively invariant and in it ||s|| <= sqrt(lam_M / lam_m) F / kv.
    That is <= pi k / 4 for F up to this level: twice :func:`proven_force_level`, proven under the same H1 and H2
    (the transient is :func:`sublevel_entry_time`).
    """
    lam_min, lam_max = _lams(lam_min, lam_max)
    return gains.kv * max_disturbance(gains.k) / math.sqrt(lam_max / lam_min)


def initial_s(
    robot: Robot, gains: VPPGains, performance: Performance | None = None, trajectory: Quintic | None = None
) -> NDArray[np.float64]:
    """s(0) [m/s] (3,) from rest: s = e' + (alpha + ks) e + k h(e / rho) with e' (0) = -p_d'(0) = 0 (the task starts at rest)."""
    perf = performance if performance is not None else Performance()
    e0 = initial_error(robot, trajectory)
    pd_dot0 = np.array(trajectory(0.0)[1] if trajectory is not None else (0.0, 0.0, 0.0), dtype=float)
    alpha0 = float(perf.alpha(0.0))
    return np.asarray(-pd_dot0 + (alpha0 + gains.ks) * e0 + gains.k * h(e0 / perf.rho0), dtype=float)


def transient_time(gains: VPPGains, lam_min: float, lam_max: float, s0: ArrayLike) -> float:
    """t* [s] at which the transient term of (40)/(42), sqrt(lam_M / lam_m) ||s(0)|| e^{-kv t / (2 lam_M)}, falls to pi k / 4.

    0 if it starts below. Before t* the paper's argument bounds nothing useful for Theorem 1 (hypothesis H1).
    """
    lam_min, lam_max = _lams(lam_min, lam_max)
    start = math.sqrt(lam_max / lam_min) * float(np.linalg.norm(np.asarray(s0, dtype=float)))
    limit = max_disturbance(gains.k)
    return 0.0 if start <= limit else 2.0 * lam_max / gains.kv * math.log(start / limit)


def sublevel_entry_time(gains: VPPGains, lam_min: float, lam_max: float, s0: ArrayLike) -> float:
    """[s] after which L <= lam_m (pi k / 4)^2 / 2 (so ||s|| <= pi k / 4) in free motion (Fc = 0 before the push).

    Without force L' = -s^T Kv s <= -(2 kv / lam_M) L, so L(t) <= lam_M ||s(0)||^2 / 2 e^{-2 kv t / lam_M}:
    the invariance argument's transient, half of :func:`transient_time`. 0 if it starts inside.
    """
    lam_min, lam_max = _lams(lam_min, lam_max)
    start = math.sqrt(lam_max / lam_min) * float(np.linalg.norm(np.asarray(s0, dtype=float)))
    limit = max_disturbance(gains.k)
    return 0.0 if start <= limit else lam_max / gains.kv * math.log(start / limit)


def mp_eigen_range(robot: Robot, trajectory: Quintic | None = None, samples: int = EIGEN_SAMPLES) -> tuple[float, float]:
    """(lam_min, lam_max) [kg] of Mp (26) over the start pose and ``samples`` poses along the desired path.

    Each pose is the inverse kinematics of p_d(t), warm-started from the previous one (the task's branch).
    The default trajectory is the robot's task from its start to its target in 3 s.
    """
    if not isinstance(samples, int) or samples < 2:
        raise InvalidParameter(f"samples must be an integer >= 2, got {samples!r}")
    traj = trajectory if trajectory is not None else Quintic(robot.spec.desired_start, robot.spec.target, 3.0)
    q = robot.ik(robot.spec.start)
    lams = [np.linalg.eigvalsh(robot.Mp(q))]
    for t in np.linspace(0.0, traj.T, samples):
        q = robot.ik(traj(float(t))[0], seeds=[q.tolist(), *robot.spec.ik_seeds])
        lams.append(np.linalg.eigvalsh(robot.Mp(q)))
    every = np.concatenate(lams)
    return float(every.min()), float(every.max())


def nominal_stiffness(gains: VPPGains, performance: Performance) -> float:
    """Kv (ks + k h'(0) / rho_inf) [N/m]: the static stiffness near x = 0 at steady state (estimated).

    A steady force gives s ~ -Fc / Kv; against e' = s - (ks + k h'(0) / rho) e (the field linearised at x = 0)
    that is a displacement Fc / (Kv (ks + k h'(0) / rho)).
    """
    return gains.kv * (gains.ks + gains.k * C_H / performance.rho_inf)


def contact_stiffness(gains: VPPGains) -> float:
    """Kv ks [N/m]: the static stiffness in contact reaction, where h = 0 (estimated the same way)."""
    return gains.kv * gains.ks


def initial_error(robot: Robot, trajectory: Quintic | None = None) -> NDArray[np.float64]:
    """e(0) = p_e(0) - p_d(0) [m] (3,): the start pose against the trajectory's start (1 mm per axis on the paper's task)."""
    p0 = np.array(robot.spec.start, dtype=float)
    pd0 = np.array(trajectory(0.0)[0] if trajectory is not None else robot.spec.desired_start, dtype=float)
    return p0 - pd0


def velocity_disturbance(fc: ArrayLike, gains: VPPGains) -> float:
    """max_i |Fc_i| / Kv [m/s]: the disturbance Delta of (15) that a steady force Fc makes (the paper's reading)."""
    f = np.asarray(fc, dtype=float)
    if f.shape != (3,) or not np.all(np.isfinite(f)):
        raise InvalidParameter(f"fc must be 3 finite forces, got {fc!r}")
    return float(np.max(np.abs(f))) / gains.kv


@dataclass(frozen=True)
class APosteriori:
    """The a-posteriori check of Theorem 1 on (43) along a run, from sample ``start`` on.

    delta:     max_{t >= t_start, i} |s_i(t)| [m/s], the disturbance bound of (15) the run shows
    limit:     pi k / 4 [m/s] (17)
    varsigma2: D0's radius for that delta (22)-(24) (nan if delta > limit)
    x_start:   max_i |x_i(t_start)|, which must lie in D0 (hypothesis H2); nan if x was not given
    holds:     delta <= limit and x_start <= varsigma2 (only the first when x was not given)
    """

    delta: float
    limit: float
    varsigma2: float
    x_start: float
    start: int
    holds: bool


def _array3(name: str, a: object) -> NDArray[np.float64]:
    arr = np.asarray(a, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != 3 or arr.shape[0] < 1 or not np.all(np.isfinite(arr)):
        raise InvalidParameter(f"{name} must be a finite (N, 3) array")
    return arr


def a_posteriori(
    s: Sequence[Sequence[float]] | NDArray[np.float64],
    gains: VPPGains,
    x: Sequence[Sequence[float]] | NDArray[np.float64] | None = None,
    start: int = 0,
) -> APosteriori:
    """Theorem 1 on (43) along a run: from sample ``start`` on, |s_i| <= Delta <= pi k / 4 and x_i(start) in D0(Delta).

    s, x: the sliding variable and the modulated error along the run (N, 3). Without x only the bound on s is checked
    (the old check; H2 is then not verified).
    """
    arr = _array3("s", s)
    if not isinstance(start, int) or not 0 <= start < arr.shape[0]:
        raise InvalidParameter(f"start must be a sample index in [0, {arr.shape[0]}), got {start!r}")
    delta = float(np.max(np.abs(arr[start:])))
    limit = max_disturbance(gains.k)
    s2 = invariant_set(delta, gains.k).varsigma2 if delta <= limit else math.nan
    x_start = math.nan
    holds = delta <= limit
    if x is not None:
        xa = _array3("x", x)
        if xa.shape[0] != arr.shape[0]:
            raise InvalidParameter(f"x and s must have the same length, got {xa.shape[0]} and {arr.shape[0]}")
        x_start = float(np.max(np.abs(xa[start])))
        holds = holds and x_start <= s2
    return APosteriori(delta, limit, s2, x_start, start, bool(holds))


def theorem1_applies(
    s: Sequence[Sequence[float]] | NDArray[np.float64],
    gains: VPPGains,
    x: Sequence[Sequence[float]] | NDArray[np.float64] | None = None,
    start: int = 0,
) -> bool:
    """A-posteriori check of a run: from sample ``start`` on max_i |s_i| <= pi k / 4, and (given x) x_i(start) in D0.

    s, x: the sliding variable and the modulated error along the run (N, 3). If it holds the run stays nominal
    from ``start`` on (Theorem 1 on (43) on every axis). Pass x: without it H2 is not checked (:func:`a_posteriori`).
    """
    return a_posteriori(s, gains, x, start).holds
