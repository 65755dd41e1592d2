"""The operational-space inertia Mp along the paper's task: the poses it visits and the eigenvalues of Mp there.

The sampled-data boundary of the laws (:mod:`vpp.zoh_loop`) depends on the arm through lambda_min(Mp) only,
and Mp changes with the pose: :func:`lambda_min_along_task` gives it at the poses of the task.
"""

from __future__ import annotations

import threading

import numpy as np
from numpy.typing import NDArray

from vpp.robot import Robot
from vpp.trajectory import paper_trajectory

TASK_POSES = 31
"""Poses of the paper's task (pd(t) at evenly spaced t in [0, T]) over which the worst radius is taken."""

_poses: dict[str, tuple[tuple[float, ...], ...]] = {}
_lambdas: dict[str, tuple[float, ...]] = {}
_lock = threading.Lock()


def task_times(robot: Robot) -> NDArray[np.float64]:
    """The instants [s] of the task's poses after the start pose: TASK_POSES evenly spaced in [0, T]."""
    return np.linspace(0.0, paper_trajectory(robot).T, TASK_POSES)


def _task_poses(robot: Robot) -> tuple[tuple[float, ...], ...]:
    traj = paper_trajectory(robot)
    qs = [robot.ik(robot.spec.start)]
    for t in task_times(robot):
        qs.append(robot.ik(traj(float(t))[0], seeds=[qs[-1].tolist()]))
    return tuple(tuple(float(v) for v in q) for q in qs)


def task_poses(robot: Robot) -> list[NDArray[np.float64]]:
    """The start pose, then the poses at pd(t) for t in :func:`task_times` (remembered per robot name: a clone of
    a robot, with Pinocchio data of its own, visits the same poses)."""
    name = robot.spec.name
    with _lock:
        poses = _poses.get(name)
    if poses is None:
        poses = _task_poses(robot)
        with _lock:
            _poses[name] = poses
    return [np.array(q) for q in poses]


def task_lambdas(robot: Robot) -> NDArray[np.float64]:
    """The eigenvalues of Mp at the task's poses (:func:`task_poses`), all of them (3 per pose), remembered per robot name."""
    name = robot.spec.name
    with _lock:
        lams = _lambdas.get(name)
    if lams is None:
        lams = tuple(float(v) for q in task_poses(robot) for v in np.linalg.eigvalsh(robot.Mp(q)))
        with _lock:
            _lambdas[name] = lams
    return np.array(lams)


def lambda_min_along_task(robot: Robot) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(t [s], lambda_min(Mp) [kg]) at the poses of pd(t) for t in :func:`task_times`: where the sampled-data
    boundary sits along the task (the start pose itself, 1 mm from pd(0), is left out)."""
    lams = task_lambdas(robot).reshape(-1, 3)[1:]  # eigvalsh: ascending, so column 0 is lambda_min
    return task_times(robot), np.asarray(lams[:, 0], dtype=float)
