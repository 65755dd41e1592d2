"""Robot models (Pinocchio) and the operational-space terms (25)-(30) of Section III.

Position-only, non-redundant case (W = I3): with J the 3x3 translational
Jacobian of the end effector in the world frame,

    Mp = (J H^-1 J^T)^-1                                       (26)
    Cp = J^-T (C - H J^-1 J') J^-1   (a matrix; C from Christoffel symbols)   (27)
    Gp = J^-T G                                                (28)
    up = J^-T u                                                (30)
    Mp p'' + Cp p' + Gp + Fc = up                              (25)

This is the only module that touches Pinocchio's model and data.
"""

from __future__ import annotations

import copy
import functools
import math
import threading
from collections.abc import Callable, Sequence
from typing import NamedTuple

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import least_squares

from vpp.errors import InvalidParameter, SingularConfiguration, UnreachableTarget, check_vector3
from vpp.robots import ROBOTS, RobotSpec, robot_names

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

DEFAULT_MAX_CONDITION = 1.0e3
"""Largest allowed Frobenius condition number ||J||_F ||J^-1||_F of the 3x3 Jacobian."""

Vec3 = tuple[float, float, float]

_tuple_new = tuple.__new__
"""NamedTuple(*fields) is tuple.__new__(NamedTuple, fields) through a Python-level __new__: the hot paths call it directly."""


class Kinematics(NamedTuple):
    """Everything one control step needs, as plain Python floats (rows of 3).

    p, p_dot:  end-effector position and velocity, world frame [m], [m/s]
    J, J_dot:  translational Jacobian and its time derivative, world frame (rows)
    J_inv:     inverse of J (rows)
    H, C, G:   joint-space inertia, Coriolis matrix (Christoffel), gravity torque
    cond:      Frobenius condition number of J
    """

    p: list[float]
    p_dot: list[float]
    J: list[list[float]]
    J_dot: list[list[float]]
    J_inv: list[list[float]]
    H: list[list[float]]
    C: list[list[float]]
    G: list[float]
    cond: float


def inv3(a: Sequence[Sequence[float]]) -> tuple[list[list[float]], float]:
    """Inverse of a 3x3 matrix of floats by the adjugate, and its determinant (det 0 -> inf entries)."""
    a00, a01, a02 = a[0]
    a10, a11, a12 = a[1]
    a20, a21, a22 = a[2]
    c00 = a11 * a22 - a12 * a21
    c01 = a12 * a20 - a10 * a22
    c02 = a10 * a21 - a11 * a20
    det = a00 * c00 + a01 * c01 + a02 * c02
    if det == 0.0:
        inf = math.inf
        return [[inf] * 3, [inf] * 3, [inf] * 3], 0.0
    r = 1.0 / det
    return (
        [
            [c00 * r, (a02 * a21 - a01 * a22) * r, (a01 * a12 - a02 * a11) * r],
            [c01 * r, (a00 * a22 - a02 * a20) * r, (a02 * a10 - a00 * a12) * r],
            [c02 * r, (a01 * a20 - a00 * a21) * r, (a00 * a11 - a01 * a10) * r],
        ],
        det,
    )


def _condition_2(J: NDArray[np.float64]) -> float:
    """2-norm condition number sigma_max / sigma_min (inf at a singularity)."""
    s = np.linalg.svd(J, compute_uv=False)
    return float(s[0] / s[-1]) if s[-1] > 0 else math.inf


class Robot:
    """A Pinocchio model + data of a 3-DOF positional arm, with its end-effector frame."""

    def __init__(self, spec: RobotSpec, max_condition: float = DEFAULT_MAX_CONDITION) -> None:
        self.spec = spec
        self.name = spec.name
        self.model, self.collision_model, self.visual_model = spec.build()
        if self.model.nv != 3 or self.model.nq != 3:
            raise InvalidParameter(f"robot {spec.name!r} must have 3 revolute joints, has nq={self.model.nq}")
        self.data = self.model.createData()
        if not self.model.existFrame(spec.ee_frame):
            raise InvalidParameter(f"robot {spec.name!r} has no frame {spec.ee_frame!r}")
        self.frame_id = self.model.getFrameId(spec.ee_frame)
        self.max_condition = float(max_condition)
        self._zero3 = np.zeros(3)

    # ---------------------------------------------------------------- fast path
    def kinematics(self, q: NDArray[np.float64], v: NDArray[np.float64]) -> Kinematics:
        """All terms of one control step at (q, v) in plain floats (5 Pinocchio algorithms).

        Raises SingularConfiguration if cond(J) exceeds ``max_condition``.
        """
        m, d, f = self.model, self.data, self.frame_id
        pin.computeJointJacobiansTimeVariation(m, d, q, v)
        J = pin.getFrameJacobian(m, d, f, _LWA)[:3].tolist()  # the rows of the translation
        Jd = pin.getFrameJacobianTimeVariation(m, d, f, _LWA)[:3].tolist()
        p = pin.updateFramePlacement(m, d, f).translation.tolist()
        H = pin.crba(m, d, q).tolist()
        C = pin.computeCoriolisMatrix(m, d, q, v).tolist()
        G = pin.computeGeneralizedGravity(m, d, q).tolist()
        Ji, det = inv3(J)
        (j00, j01, j02), (j10, j11, j12), (j20, j21, j22) = J
        (k00, k01, k02), (k10, k11, k12), (k20, k21, k22) = Ji
        fro = (j00 * j00 + j01 * j01 + j02 * j02) + (j10 * j10 + j11 * j11 + j12 * j12)
        fro += j20 * j20 + j21 * j21 + j22 * j22
        fri = (k00 * k00 + k01 * k01 + k02 * k02) + (k10 * k10 + k11 * k11 + k12 * k12)
        fri += k20 * k20 + k21 * k21 + k22 * k22
        cond = math.sqrt(fro * fri) if det != 0.0 else math.inf
        if not cond <= self.max_condition:
            raise SingularConfiguration(
                f"end-effector Jacobian is near-singular at q={np.round(q, 4).tolist()}: "
                f"condition number {cond:.3g} > {self.max_condition:.3g}"
            )
        v0, v1, v2 = v.tolist()
        pd = [j00 * v0 + j01 * v1 + j02 * v2, j10 * v0 + j11 * v1 + j12 * v2, j20 * v0 + j21 * v1 + j22 * v2]
        return _tuple_new(Kinematics, (p, pd, J, Jd, Ji, H, C, G, cond))  # Kinematics(...) without its Python-level __new__

    def position_and_jacobian(self, q: NDArray[np.float64]) -> tuple[list[float], list[list[float]]]:
        """End-effector position and translational Jacobian (rows) at q, plain floats."""
        J = self.jacobian_rows(q)  # computeFrameJacobian places the frame too
        return self.data.oMf[self.frame_id].translation.tolist(), J

    def jacobian_rows(self, q: NDArray[np.float64]) -> list[list[float]]:
        """Translational Jacobian (rows) at q, plain floats."""
        return pin.computeFrameJacobian(self.model, self.data, q, self.frame_id, _LWA)[:3].tolist()  # type: ignore[no-any-return]

    def forward_dynamics(self, q: NDArray[np.float64], v: NDArray[np.float64], tau: NDArray[np.float64]) -> NDArray[np.float64]:
        """q'' = ABA(q, v, tau) of H q'' + C q' + G = tau."""
        return pin.aba(self.model, self.data, q, v, tau)

    def forward_dynamics_function(self) -> Callable[[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]], NDArray[np.float64]]:
        """aba(q, v, tau) -> q'' of H q'' + C q' + G = tau: Pinocchio's ABA bound to this robot's model and data as they
        are now (ask again after replacing them), float arrays in: the plant's hot path, without the lookups of
        :meth:`forward_dynamics` (three calls per step of the default integrator)."""
        return functools.partial(pin.aba, self.model, self.data)

    def clone(self) -> Robot:
        """The same robot with Pinocchio data of its own (the models are shared read-only): one per simulation or thread."""
        other = copy.copy(self)
        other.data = self.model.createData()
        other._zero3 = np.zeros(3)
        return other

    # ---------------------------------------------------------------- numpy API
    def fk(self, q: ArrayLike) -> NDArray[np.float64]:
        """End-effector position p_e(q) in the world frame [m]."""
        q = np.asarray(q, dtype=float)
        pin.forwardKinematics(self.model, self.data, q)
        return pin.updateFramePlacement(self.model, self.data, self.frame_id).translation.copy()

    def jacobian(self, q: ArrayLike) -> NDArray[np.float64]:
        """3x3 translational Jacobian J(q), p' = J q' (world frame)."""
        q = np.asarray(q, dtype=float)
        return pin.computeFrameJacobian(self.model, self.data, q, self.frame_id, _LWA)[:3].copy()

    def jacobian_dot(self, q: ArrayLike, v: ArrayLike) -> NDArray[np.float64]:
        """dJ/dt along q' = v (world frame), so p'' = J q'' + J' q'."""
        q, v = np.asarray(q, dtype=float), np.asarray(v, dtype=float)
        pin.computeJointJacobiansTimeVariation(self.model, self.data, q, v)
        return pin.getFrameJacobianTimeVariation(self.model, self.data, self.frame_id, _LWA)[:3].copy()

    def mass_matrix(self, q: ArrayLike) -> NDArray[np.float64]:
        """Joint-space inertia H(q) (symmetric positive definite)."""
        M = pin.crba(self.model, self.data, np.asarray(q, dtype=float)).copy()
        return np.triu(M) + np.triu(M, 1).T

    def coriolis_matrix(self, q: ArrayLike, v: ArrayLike) -> NDArray[np.float64]:
        """C(q, q') from Christoffel symbols (H' - 2C skew-symmetric)."""
        return pin.computeCoriolisMatrix(self.model, self.data, np.asarray(q, dtype=float), np.asarray(v, dtype=float)).copy()

    def gravity(self, q: ArrayLike) -> NDArray[np.float64]:
        """Gravity torque G(q)."""
        return pin.computeGeneralizedGravity(self.model, self.data, np.asarray(q, dtype=float)).copy()

    def condition(self, q: ArrayLike) -> float:
        """2-norm condition number of J(q) (inf at a singularity)."""
        return _condition_2(self.jacobian(q))

    def Mp(self, q: ArrayLike) -> NDArray[np.float64]:
        """Operational-space inertia Mp = (J H^-1 J^T)^-1 (26)."""
        J = self._checked_jacobian(q)
        out: NDArray[np.float64] = np.linalg.inv(J @ np.linalg.solve(self.mass_matrix(q), J.T))
        return out

    def Cp(self, q: ArrayLike, v: ArrayLike) -> NDArray[np.float64]:
        """Operational-space Coriolis matrix Cp = J^-T (C - H J^-1 J') J^-1 (27)."""
        J = self._checked_jacobian(q)
        Ji = np.linalg.inv(J)
        H, C, Jd = self.mass_matrix(q), self.coriolis_matrix(q, v), self.jacobian_dot(q, v)
        return Ji.T @ (C - H @ Ji @ Jd) @ Ji

    def Gp(self, q: ArrayLike) -> NDArray[np.float64]:
        """Operational-space gravity Gp = J^-T G (28)."""
        J = self._checked_jacobian(q)
        return np.asarray(np.linalg.solve(J.T, self.gravity(q)), dtype=np.float64)

    def _checked_jacobian(self, q: ArrayLike) -> NDArray[np.float64]:
        J = self.jacobian(q)
        c = _condition_2(J)
        if not c < self.max_condition:
            raise SingularConfiguration(f"J is near-singular at q={np.round(np.asarray(q, float), 4).tolist()}: cond {c:.3g}")
        return J

    # ---------------------------------------------------------------- inverse kinematics
    def ik(self, target: ArrayLike, seeds: Sequence[Sequence[float]] | None = None, tol: float = 1e-10) -> NDArray[np.float64]:
        """Joint angles placing the end effector at ``target``, on the spec's branch.

        Raises UnreachableTarget if no seed converges to the target and
        SingularConfiguration if the solution is near-singular.
        """
        p_target = np.array(check_vector3("target", target))
        tries = [np.asarray(s, dtype=float) for s in (seeds if seeds is not None else self.spec.ik_seeds)]
        best_err = math.inf
        off_branch = None
        for q0 in tries:
            sol = least_squares(
                lambda q: self.fk(q) - p_target, q0, jac=lambda q: self.jacobian(q), xtol=1e-15, ftol=1e-15, gtol=1e-15, method="lm"
            )
            q = np.asarray(sol.x, dtype=float)
            err = float(np.linalg.norm(self.fk(q) - p_target))
            best_err = min(best_err, err)
            if err > tol:
                continue
            if not self.spec.branch(q):
                off_branch = q
                continue
            q = np.arctan2(np.sin(q), np.cos(q))
            if not self.condition(q) < self.max_condition:
                raise SingularConfiguration(
                    f"target {p_target.tolist()} is reached only near a singular pose (cond {self.condition(q):.3g})"
                )
            return q
        if off_branch is not None:
            raise UnreachableTarget(
                f"target {p_target.tolist()} is reachable only off the branch '{self.spec.branch_name}' of robot {self.name!r}"
            )
        raise UnreachableTarget(f"target {p_target.tolist()} is out of reach of robot {self.name!r} (closest approach {best_err:.3g} m)")


def load(name: str = "paper", max_condition: float = DEFAULT_MAX_CONDITION) -> Robot:
    """Build the named robot: 'paper' (docs/model.md §3) or 'ur5' (wrist locked)."""
    spec = ROBOTS.get(name)
    if spec is None:
        raise InvalidParameter(f"unknown robot {name!r}; choose one of {', '.join(robot_names())}")
    return Robot(spec, max_condition=max_condition)


_loaded: dict[str, Robot] = {}
_loaded_lock = threading.Lock()


def fresh_robot(name: str) -> Robot:
    """A Robot of its own (its own Pinocchio data) sharing the read-only models of one cached :func:`load` per name."""
    with _loaded_lock:
        proto = _loaded.get(name)
        if proto is None:
            proto = _loaded[name] = load(name)
    return proto.clone()
