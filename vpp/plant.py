"""The plant under zero-order hold: q'' = ABA(q, v, u - J^T Fc) with u held over a control period (docs/model.md §4).

:func:`held_plant` gives the acceleration function the integrators (:mod:`vpp.integrators`) step, and the
:class:`Held` values the simulation sets at each control instant.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from vpp.disturbances import Disturbances
from vpp.robot import Kinematics, Robot

Accel = Callable[[float, list[float], list[float], int], list[float]]
"""accel(t, q, v, stage) -> q''."""


@dataclass(slots=True)
class Held:
    """What the plant holds over one control period (zero-order hold), set at each control instant.

    u: the held torques; kin, fc: the instant's kinematics and contact force; q, v: its state as arrays;
    fresh: stage 0 of the period may reuse kin, fc, q, v; active: some disturbance is present this period;
    u_array: u as an array, made by the plant when first needed (set it to None with every new u).
    """

    u: Any = None
    u_array: Any = None
    kin: Any = None
    fc: Any = None
    fresh: bool = False
    q: Any = None
    v: Any = None
    active: bool = False


def held_plant(robot: Robot, dist: Disturbances, control: Callable[[float, Kinematics], list[float]] | None = None) -> tuple[Accel, Held]:
    """(accel, held): accel(t, q, v, stage) -> q'' = ABA(q, v, u - J^T Fc) with u = held.u over the control period.

    ``held`` (:class:`Held`) is set at each control instant: while ``fresh``, stage 0 reuses the instant's
    kinematics, force and state arrays. Otherwise the end-effector state is computed only if a disturbance
    needs it, and J only if a force acts. With ``control`` (continuous control: torques from the kinematics at
    t) the controller is re-evaluated at every stage instead of holding u.
    """
    held = Held()
    aba = robot.forward_dynamics_function()
    pos_jac = robot.position_and_jacobian
    jac = robot.jacobian_rows
    arr = np.array

    def accel(t: float, q: list[float], v: list[float], stage: int) -> list[float]:
        J = None
        tau = held.u
        if held.fresh:
            held.fresh = False
            f, J = held.fc, held.kin.J
            qa, va = held.q, held.v  # the same values, already arrays
        else:
            qa, va = arr(q), arr(v)
            p = pdot = None
            if control is not None:
                k = robot.kinematics(qa, va)
                tau = control(t, k)
                p, J, pdot = k.p, k.J, k.p_dot
            elif held.active and dist.needs_state:
                p, J = pos_jac(qa)
                pdot = [J[i][0] * v[0] + J[i][1] * v[1] + J[i][2] * v[2] for i in range(3)]
            f = dist.force(t, p, pdot) if held.active else held.fc
        fx, fy, fz = f
        if fx == 0.0 and fy == 0.0 and fz == 0.0:
            if tau is held.u:  # the held torques, made an array once per control period
                ua = held.u_array
                if ua is None:
                    ua = held.u_array = arr(tau)
                return aba(qa, va, ua).tolist()  # type: ignore[no-any-return]
            return aba(qa, va, arr(tau)).tolist()  # type: ignore[no-any-return]
        if J is None:
            J = jac(qa)
        J0, J1, J2 = J
        tau_c = [
            tau[0] - (J0[0] * fx + J1[0] * fy + J2[0] * fz),
            tau[1] - (J0[1] * fx + J1[1] * fy + J2[1] * fz),
            tau[2] - (J0[2] * fx + J1[2] * fy + J2[2] * fz),
        ]
        return aba(qa, va, arr(tau_c)).tolist()  # type: ignore[no-any-return]

    return accel, held
