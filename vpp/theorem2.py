"""Theorem 2 read on a robot: from a contact force to the scalar theory of Section II.

The closed loop (33), Mp s' + (Cp + Kv) s + Fc = 0, is input-to-state stable
from Fc to s (34)-(42); once the s(0) term of (42) has decayed, (41) bounds

    ||s|| <= sqrt(lam_M / lam_m) * 2 ||Fc|| / kv                              (41)

with lam_m, lam_M the extreme eigenvalues of Mp over the poses the motion
visits and ||Fc|| the largest force. Each axis of the error then obeys the
scalar system (43), e_i' = -(alpha + ks) e_i - k h(x_i) + s_i, i.e. (15) with the
disturbance d = s_i, so Theorem 1 applies with Delta = max|s_i|.

Three force levels follow, and they are different kinds of statement:

* proven (:func:`proven_force_level`): (41) gives |s_i| <= ||s|| <= pi k / 4 for
  ||Fc|| <= kv pi k / (8 sqrt(lam_M / lam_m)); then (17) holds and the error stays
  nominal (for the ultimate bound, i.e. after the s(0) transient);
* estimated (:func:`force_level_estimate`): the paper's steady-state reading
  ||s|| ~ ||Fc|| / kv puts the level at Kv pi k / 4; an estimate, not a bound;
* measured: the largest pulse that keeps the run nominal (vpp.experiments.threshold).

:func:`theorem1_applies` is the a-posteriori check along a measured run.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from vpp.controllers import VPPGains
from vpp.errors import InvalidParameter, check_positive
from vpp.invariant_set import max_disturbance
from vpp.performance import Performance
from vpp.robot import Robot
from vpp.trajectory import Quintic
from vpp.transformation import C_H

EIGEN_SAMPLES = 61
"""Poses along the desired path at which Mp's eigenvalues are evaluated by :func:`mp_eigen_range`."""


def force_level_estimate(gains: VPPGains) -> float:
    """Kv pi k / 4 [N]: Theorem 1's bound (17) with the paper's reading Delta ~ ||Fc|| / Kv (estimated)."""
    return gains.kv * max_disturbance(gains.k)


def proven_force_level(gains: VPPGains, lam_min: float, lam_max: float) -> float:
    """kv pi k / (8 sqrt(lam_max / lam_min)) [N]: a force bound under which (41) and (17) keep the ultimate error nominal.

    lam_min, lam_max [kg]: the extreme eigenvalues of Mp over the poses visited (:func:`mp_eigen_range`).
    """
    lam_min, lam_max = check_positive("lam_min", lam_min), check_positive("lam_max", lam_max)
    if lam_max < lam_min:
        raise InvalidParameter(f"lam_max must be >= lam_min, got {lam_max} < {lam_min}")
    return gains.kv * max_disturbance(gains.k) / (2.0 * math.sqrt(lam_max / lam_min))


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


def theorem1_applies(s: Sequence[Sequence[float]] | NDArray[np.float64], gains: VPPGains) -> bool:
    """A-posteriori check of a run: max_t,i |s_i(t)| <= pi k / 4, so Theorem 1 applies to (43) on every axis.

    s: the sliding variable along the run (N, 3). If this holds and the run starts in D0, the run stays nominal.
    """
    arr = np.asarray(s, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != 3 or not np.all(np.isfinite(arr)):
        raise InvalidParameter("s must be a finite (N, 3) array")
    return bool(np.max(np.abs(arr)) <= max_disturbance(gains.k))
