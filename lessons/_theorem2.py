"""Theorem 2's force levels for the lessons: ``vpp.theorem2`` once it is on this branch, this copy until then.

The functions and their documentation are the library's (written on main); this
module only bridges the merge. Delete the fallback when ``vpp.theorem2`` is here.
"""

from __future__ import annotations

try:
    from vpp.theorem2 import (
        contact_stiffness,
        force_level_estimate,
        initial_error,
        mp_eigen_range,
        nominal_stiffness,
        proven_force_level,
        theorem1_applies,
    )
except ImportError:  # pragma: no cover - until the merge
    import math

    import numpy as np
    from numpy.typing import NDArray

    from vpp.controllers import VPPGains
    from vpp.invariant_set import max_disturbance
    from vpp.performance import Performance
    from vpp.robot import Robot
    from vpp.trajectory import Quintic
    from vpp.transformation import C_H

    def force_level_estimate(gains: VPPGains) -> float:
        """Kv pi k / 4 [N] (estimated)."""
        return gains.kv * max_disturbance(gains.k)

    def proven_force_level(gains: VPPGains, lam_min: float, lam_max: float) -> float:
        """kv pi k / (8 sqrt(lam_max / lam_min)) [N] (proven, from (41) and (17))."""
        return gains.kv * max_disturbance(gains.k) / (2.0 * math.sqrt(lam_max / lam_min))

    def mp_eigen_range(robot: Robot, trajectory: Quintic | None = None, samples: int = 61) -> tuple[float, float]:
        """(lam_min, lam_max) [kg] of Mp over the start pose and the poses along the desired path."""
        traj = trajectory if trajectory is not None else Quintic(robot.spec.desired_start, robot.spec.target, 3.0)
        q = robot.ik(robot.spec.start)
        lams = [np.linalg.eigvalsh(robot.Mp(q))]
        for t in np.linspace(0.0, traj.T, samples):
            q = robot.ik(traj(float(t))[0], seeds=[q.tolist()])
            lams.append(np.linalg.eigvalsh(robot.Mp(q)))
        every = np.concatenate(lams)
        return float(every.min()), float(every.max())

    def nominal_stiffness(gains: VPPGains, performance: Performance) -> float:
        """Kv (ks + k h'(0) / rho_inf) [N/m] (estimated)."""
        return gains.kv * (gains.ks + gains.k * C_H / performance.rho_inf)

    def contact_stiffness(gains: VPPGains) -> float:
        """Kv ks [N/m] (estimated)."""
        return gains.kv * gains.ks

    def initial_error(robot: Robot, trajectory: Quintic | None = None) -> NDArray[np.float64]:
        """e(0) = p_e(0) - p_d(0) [m]."""
        p0 = np.array(robot.spec.start, dtype=float)
        pd0 = np.array(trajectory(0.0)[0] if trajectory is not None else robot.spec.desired_start, dtype=float)
        return p0 - pd0

    def theorem1_applies(s: NDArray[np.float64], gains: VPPGains) -> bool:
        """max_t,i |s_i(t)| <= pi k / 4: Theorem 1 applies to (43) on every axis (a-posteriori check)."""
        return bool(np.max(np.abs(np.asarray(s, dtype=float))) <= max_disturbance(gains.k))


__all__ = [
    "contact_stiffness",
    "force_level_estimate",
    "initial_error",
    "mp_eigen_range",
    "nominal_stiffness",
    "proven_force_level",
    "theorem1_applies",
]
