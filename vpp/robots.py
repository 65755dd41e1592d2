"""The named robots: how to build each Pinocchio model and its default task.

* 'paper': the paper's 3-DOF spatial arm (docs/model.md §3), from the URDF shipped in vpp/models/;
* 'ur5': Universal Robots' UR5 from example-robot-data with its wrist joints locked, a 3-DOF positional arm.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import resources
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class RobotSpec:
    """How to build a named robot and its default task (docs/model.md §3 for 'paper')."""

    name: str
    build: Callable[[], tuple[Any, Any, Any]]  # -> (model, collision_model, visual_model)
    ee_frame: str
    start: Vec3  # p_e(0): start at rest here [m]
    target: Vec3  # p_df [m]
    ik_seeds: tuple[tuple[float, ...], ...]  # tried in order; the first chooses the branch
    branch: Callable[[NDArray[np.float64]], bool] = field(default=lambda q: True)
    branch_name: str = "any"
    description: str = ""

    @property
    def desired_start(self) -> Vec3:
        """p_d0 = p_e(0) - 1 mm on each axis, so e(0) = 1 mm (docs/model.md §3)."""
        return (self.start[0] - 0.001, self.start[1] - 0.001, self.start[2] - 0.001)


def _paper_urdf() -> str:
    return str(resources.files("vpp").joinpath("models/paper_arm.urdf"))


def _build_paper() -> tuple[Any, Any, Any]:
    path = _paper_urdf()
    model, collision, visual = pin.buildModelsFromUrdf(path)
    model.gravity.linear = np.array([0.0, 0.0, -9.81])
    return model, collision, visual


UR5_LOCKED_WRIST = {"wrist_1_joint": -math.pi / 2, "wrist_2_joint": -math.pi / 2, "wrist_3_joint": 0.0}
"""Wrist angles of the UR5 while its wrist joints are locked (rad)."""


def _build_ur5() -> tuple[Any, Any, Any]:
    import example_robot_data as erd

    r = erd.load("ur5")
    full = r.model
    q_ref = pin.neutral(full)
    locked = []
    for name, angle in UR5_LOCKED_WRIST.items():
        jid = full.getJointId(name)
        locked.append(jid)
        q_ref[full.joints[jid].idx_q] = angle
    model, (collision, visual) = pin.buildReducedModel(full, [r.collision_model, r.visual_model], locked, q_ref)
    model.gravity.linear = np.array([0.0, 0.0, -9.81])
    return model, collision, visual


ROBOTS: dict[str, RobotSpec] = {
    "paper": RobotSpec(
        name="paper",
        build=_build_paper,
        ee_frame="ee",
        start=(0.55, 0.55, 0.55),
        target=(0.249, 0.249, 0.249),
        # joint 2, 3 angles lift the links (axis -y): elbow up <=> q3 < 0; q1 in the first quadrant.
        ik_seeds=((math.pi / 4, 1.2, -0.8), (math.pi / 4, 0.4, -0.4), (1.0, 1.5, -1.5)),
        branch=lambda q: bool(q[2] < 0.0 and 0.0 <= (q[0] % (2 * math.pi)) <= math.pi / 2),
        branch_name="elbow up, q1 in the first quadrant",
        description="the paper's 3-DOF spatial arm (l2 = l3 = 0.5 m, 1 kg links)",
    ),
    "ur5": RobotSpec(
        name="ur5",
        build=_build_ur5,
        ee_frame="tool0",
        start=(0.40, 0.25, 0.45),
        target=(0.25, 0.10, 0.30),
        ik_seeds=((0.3, -1.4, 1.2), (0.5, -1.0, 1.0), (0.0, -1.6, 1.6)),
        branch=lambda q: True,
        branch_name="the seed's branch",
        description="Universal Robots UR5 (example-robot-data), wrist joints locked: a 3-DOF positional arm",
    ),
}


def robot_names() -> list[str]:
    """Names accepted by :func:`load`."""
    return sorted(ROBOTS)
