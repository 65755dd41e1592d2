"""Stand-in for ``vpp.theorem2`` (being written on main): the three force levels of Theorem 2.

TODO(merge): delete this file and import these names from ``vpp.theorem2`` once it is on main
(same names and signatures; the force level must have one definition).
"""

from __future__ import annotations

import math

import numpy as np

from vpp.controllers import VPPGains
from vpp.robot import Robot
from vpp.simulation import paper_trajectory
from vpp.trajectory import Quintic
from vpp.transformation import H_M


def force_level_estimate(gains: VPPGains) -> float:
    """Kv pi k / 4 [N]: the paper's steady-state reading |s| ~ |Fc| / kv put into (17). Estimated, not a bound."""
    return gains.kv * H_M * gains.k


def proven_force_level(gains: VPPGains, lam_min: float, lam_max: float) -> float:
    """kv pi k / (8 sqrt(lam_max / lam_min)) [N]: (41) gives |s| <= sqrt(lam_max/lam_min) 2 |Fc| / kv, which
    keeps every |s_i| <= pi k / 4 (Theorem 1's condition (17) on each row of (43)) for |Fc| up to this level."""
    return gains.kv * math.pi * gains.k / (8.0 * math.sqrt(lam_max / lam_min))


def mp_eigen_range(robot: Robot, trajectory: Quintic | None = None, samples: int = 301) -> tuple[float, float]:
    """(lam_min, lam_max) of Mp over the poses of the desired trajectory (inverse kinematics along p_d(t))."""
    traj = paper_trajectory(robot) if trajectory is None else trajectory
    q = robot.ik(robot.spec.start)
    lo, hi = math.inf, 0.0
    for t in np.linspace(0.0, traj.T, samples):
        q = robot.ik(traj(float(t))[0], seeds=[q.tolist()])
        w = np.linalg.eigvalsh(robot.Mp(q))
        lo, hi = min(lo, float(w[0])), max(hi, float(w[-1]))
    return lo, hi
