"""Simulation of the arm under a controller (SPEC §4).

The controller runs at a fixed control rate (default 1 kHz) with zero-order
hold; the plant H q'' + C q' + G = u - J^T Fc is integrated with Pinocchio's
ABA in ``substeps`` steps of the chosen integrator per control period. With
``continuous=True`` the controller is re-evaluated at every integration
stage instead (the reference for figures and for the energy identity (36)).

Two ways in:

* :class:`Simulation`, a stepping object an interactive app drives
  (``step``, ``set_gains``, ``add_disturbance``, ``latest``);
* :func:`run`, which returns the time series of a whole run for scripts.
"""

from __future__ import annotations

import copy
import math
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from vpp.controllers import VPP, ClassicalPPC, Impedance, SwitchedImpedance, VPPGains, make_controller
from vpp.disturbances import Disturbance
from vpp.errors import InvalidParameter, SimulationDiverged, check_positive
from vpp.performance import Performance
from vpp.robot import Kinematics, Robot, load
from vpp.trajectory import Quintic

AnyController = VPP | ClassicalPPC | Impedance | SwitchedImpedance

INTEGRATORS = ("euler", "midpoint", "rk3", "rk4")

MAX_JOINT_SPEED = 1.0e3
"""|q'| above this [rad/s] counts as divergence."""


@dataclass(frozen=True)
class SimConfig:
    """Numerics of a run.

    control_dt: control period [s] (zero-order hold)
    substeps:   plant integration steps per control period
    integrator: 'euler' (semi-implicit), 'midpoint' (RK2), 'rk3' (Kutta) or 'rk4'
    continuous: re-evaluate the controller at every integration stage
    """

    control_dt: float = 1e-3
    substeps: int = 1
    integrator: str = "rk3"
    continuous: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "control_dt", check_positive("control_dt", self.control_dt))
        if self.control_dt > 0.05:
            raise InvalidParameter(f"control_dt must be <= 0.05 s, got {self.control_dt}")
        if not isinstance(self.substeps, int) or self.substeps < 1:
            raise InvalidParameter(f"substeps must be an integer >= 1, got {self.substeps!r}")
        if self.integrator not in INTEGRATORS:
            raise InvalidParameter(f"integrator must be one of {', '.join(INTEGRATORS)}, got {self.integrator!r}")

    def finer(self, factor: int = 10) -> SimConfig:
        """The same control, with a plant step ``factor`` times finer."""
        return SimConfig(self.control_dt, self.substeps * factor, self.integrator, self.continuous)


class Sample(NamedTuple):
    """The state of a simulation at one control instant (all per axis where it applies)."""

    t: float
    q: list[float]
    v: list[float]
    p: list[float]
    pd: list[float]
    e: list[float]
    rho: float
    x: list[float]
    s: list[float] | None
    fc: list[float]
    u: list[float]
    mode: tuple[bool, bool, bool]  # True = contact reaction (|x_i| >= 1)

    @property
    def nominal(self) -> bool:
        return not any(self.mode)


def paper_trajectory(robot: Robot, loop: bool = False, T: float = 3.0) -> Quintic:
    """SPEC §3: quintic from p_d0 = p_e(0) - 1 mm to p_df in T = 3 s."""
    spec = robot.spec
    return Quintic(spec.desired_start, spec.target, T, loop=loop)


class Simulation:
    """A steppable simulation of one robot, one controller and any disturbances."""

    def __init__(
        self,
        robot: Robot | str = "paper",
        controller: AnyController | None = None,
        performance: Performance | None = None,
        trajectory: Quintic | None = None,
        disturbances: Iterable[Disturbance] = (),
        config: SimConfig | None = None,
        q0: Sequence[float] | None = None,
        record: bool = False,
    ) -> None:
        self.robot = load(robot) if isinstance(robot, str) else robot
        self.controller: AnyController = controller if controller is not None else VPP()
        self.performance = performance if performance is not None else Performance()
        self.trajectory = trajectory if trajectory is not None else paper_trajectory(self.robot)
        self.config = config if config is not None else SimConfig()
        self._q0 = np.asarray(q0, dtype=float) if q0 is not None else self.robot.ik(self.robot.spec.start)
        if self._q0.shape != (3,) or not np.all(np.isfinite(self._q0)):
            raise InvalidParameter(f"q0 must be 3 finite joint angles, got {q0!r}")
        self._initial_disturbances = list(disturbances)
        self._templates = [copy.copy(d) for d in self._initial_disturbances]  # pristine (e.g. an obstacle not yet latched)
        self._fresh = True
        self.record = record
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self, q0: Sequence[float] | None = None) -> None:
        """Back to t = 0, at rest at q0 (default: the start pose), with the initial disturbances."""
        if q0 is not None:
            self._q0 = np.asarray(q0, dtype=float)
        self.q = self._q0.copy()
        self.v = np.zeros(3)
        self.k = 0
        # the first run uses the caller's objects (so they can be inspected); every reset starts from pristine copies
        self.disturbances: list[Disturbance] = list(self._initial_disturbances) if self._fresh else [copy.copy(d) for d in self._templates]
        self._fresh = False
        self.contact_onset: float | None = None
        self.history: list[tuple[Any, ...]] = []
        self._last: tuple[Any, ...] | None = None
        self._kin: Kinematics | None = None

    @property
    def t(self) -> float:
        """Current time k * control_dt [s]."""
        return self.k * self.config.control_dt

    def set_gains(self, gains: Any) -> None:
        """Replace the controller's gains mid-run (type checked by the controller's dataclass)."""
        expected = type(self.controller.gains)
        if not isinstance(gains, expected):
            raise InvalidParameter(f"{self.controller.name} needs {expected.__name__}, got {type(gains).__name__}")
        self.controller.gains = gains  # type: ignore[assignment]

    def set_controller(self, controller: AnyController) -> None:
        self.controller = controller

    def set_performance(self, performance: Performance) -> None:
        self.performance = performance

    def add_disturbance(self, d: Disturbance) -> None:
        """Add a disturbance from now on (e.g. ``Pulse.now(sim.t, ...)``)."""
        self.disturbances.append(d)

    def remove_disturbance(self, d: Disturbance) -> None:
        if d in self.disturbances:
            self.disturbances.remove(d)

    # ------------------------------------------------------------------ forces
    def _force(self, t: float, p: list[float], v: list[float]) -> list[float]:
        """Total Fc at time t for the end-effector position p and velocity v."""
        fx = fy = fz = 0.0
        for d in self.disturbances:
            f = d.force(t, p, v)
            fx += f[0]
            fy += f[1]
            fz += f[2]
        return [fx, fy, fz]

    def _make_stage(self) -> Any:
        """Build accel(t, q, v, u, kin) -> q'' = ABA(q, v, u - J^T Fc) (plain floats in and out).

        ``kin`` is given for the stage at the control instant (its terms are
        reused); otherwise the end-effector position and Jacobian are computed
        only if a disturbance needs them or pushes. With ``continuous`` the
        controller is re-evaluated at every stage.
        """
        robot = self.robot
        m, d = robot.model, robot.data
        aba = pin.aba
        arr = np.array
        disturbances = self.disturbances
        continuous = self.config.continuous
        pos_jac = robot.position_and_jacobian

        def accel(
            t: float, q: list[float], v: list[float], u: list[float], kin: Kinematics | None, fc: list[float] | None = None
        ) -> list[float]:
            qa = arr(q)
            va = arr(v)
            if continuous and kin is None:
                kin = robot.kinematics(qa, va)
                u = self._control(t, kin)[0]
            if not disturbances:
                return aba(m, d, qa, va, arr(u)).tolist()  # type: ignore[no-any-return]
            p = J = pdot = None
            if kin is not None:
                p, J, pdot = kin.p, kin.J, kin.p_dot
            if fc is not None:
                fx, fy, fz = fc
            else:
                fx = fy = fz = 0.0
                for dist in disturbances:
                    if dist.needs_state and p is None:
                        p, J = pos_jac(qa)
                        pdot = [J[i][0] * v[0] + J[i][1] * v[1] + J[i][2] * v[2] for i in range(3)]
                    f = dist.force(t, p, pdot)  # type: ignore[arg-type]
                    fx += f[0]
                    fy += f[1]
                    fz += f[2]
            if fx == 0.0 and fy == 0.0 and fz == 0.0:
                return aba(m, d, qa, va, arr(u)).tolist()  # type: ignore[no-any-return]
            if J is None:
                J = pos_jac(qa)[1]
            J0, J1, J2 = J
            tau = arr(
                [
                    u[0] - (J0[0] * fx + J1[0] * fy + J2[0] * fz),
                    u[1] - (J0[1] * fx + J1[1] * fy + J2[1] * fz),
                    u[2] - (J0[2] * fx + J1[2] * fy + J2[2] * fz),
                ]
            )
            return aba(m, d, qa, va, tau).tolist()  # type: ignore[no-any-return]

        return accel

    # ------------------------------------------------------------------ control
    def _control(self, t: float, kin: Kinematics) -> tuple[list[float], list[float] | None, list[float], float]:
        pd, vd, ad = self.trajectory(t)
        rho, _, alpha, alpha_dot = self.performance.terms(t)
        u, s = self.controller.torque(t, kin, (pd, vd, ad), (rho, alpha, alpha_dot), self.contact_onset)
        return u, s, pd, rho

    # ------------------------------------------------------------------ stepping
    def step(self, n: int = 1) -> None:
        """Advance n control periods. On an error the state stays at the last good step."""
        cfg = self.config
        dt = cfg.control_dt
        nsub = cfg.substeps
        h = dt / nsub
        hh = 0.5 * h
        h6 = h / 6.0
        robot = self.robot
        integrator = cfg.integrator
        accel = self._make_stage()  # holds self.disturbances (pruned in place below)
        for _ in range(n):
            t = self.k * dt
            kin = robot.kinematics(self.q, self.v)
            p = kin.p
            if self.disturbances:
                for d in self.disturbances:
                    d.on_control_step(t, p)
                    if self.contact_onset is None and d.engaged(t):
                        self.contact_onset = t
            u, fc, rec = self._measure(t, kin)
            if self.record:
                self.history.append(rec)
            # plant: nsub steps of the integrator, u held (zero-order hold)
            q0, q1, q2 = self.q.tolist()
            v0, v1, v2 = self.v.tolist()
            k0: Kinematics | None = kin
            f0: list[float] | None = fc
            for j in range(nsub):
                ts = t + j * h
                if integrator == "rk4":
                    a = accel(ts, [q0, q1, q2], [v0, v1, v2], u, k0, f0)
                    qb = [q0 + hh * v0, q1 + hh * v1, q2 + hh * v2]
                    vb = [v0 + hh * a[0], v1 + hh * a[1], v2 + hh * a[2]]
                    b = accel(ts + hh, qb, vb, u, None)
                    qc = [q0 + hh * vb[0], q1 + hh * vb[1], q2 + hh * vb[2]]
                    vc = [v0 + hh * b[0], v1 + hh * b[1], v2 + hh * b[2]]
                    c = accel(ts + hh, qc, vc, u, None)
                    qd = [q0 + h * vc[0], q1 + h * vc[1], q2 + h * vc[2]]
                    vd = [v0 + h * c[0], v1 + h * c[1], v2 + h * c[2]]
                    d_ = accel(ts + h, qd, vd, u, None)
                    q0 += h6 * (v0 + 2.0 * (vb[0] + vc[0]) + vd[0])
                    q1 += h6 * (v1 + 2.0 * (vb[1] + vc[1]) + vd[1])
                    q2 += h6 * (v2 + 2.0 * (vb[2] + vc[2]) + vd[2])
                    v0 += h6 * (a[0] + 2.0 * (b[0] + c[0]) + d_[0])
                    v1 += h6 * (a[1] + 2.0 * (b[1] + c[1]) + d_[1])
                    v2 += h6 * (a[2] + 2.0 * (b[2] + c[2]) + d_[2])
                elif integrator == "rk3":
                    a = accel(ts, [q0, q1, q2], [v0, v1, v2], u, k0, f0)
                    qb = [q0 + hh * v0, q1 + hh * v1, q2 + hh * v2]
                    vb = [v0 + hh * a[0], v1 + hh * a[1], v2 + hh * a[2]]
                    b = accel(ts + hh, qb, vb, u, None)
                    qc = [q0 + h * (2.0 * vb[0] - v0), q1 + h * (2.0 * vb[1] - v1), q2 + h * (2.0 * vb[2] - v2)]
                    vc = [v0 + h * (2.0 * b[0] - a[0]), v1 + h * (2.0 * b[1] - a[1]), v2 + h * (2.0 * b[2] - a[2])]
                    c = accel(ts + h, qc, vc, u, None)
                    q0 += h6 * (v0 + 4.0 * vb[0] + vc[0])
                    q1 += h6 * (v1 + 4.0 * vb[1] + vc[1])
                    q2 += h6 * (v2 + 4.0 * vb[2] + vc[2])
                    v0 += h6 * (a[0] + 4.0 * b[0] + c[0])
                    v1 += h6 * (a[1] + 4.0 * b[1] + c[1])
                    v2 += h6 * (a[2] + 4.0 * b[2] + c[2])
                elif integrator == "midpoint":
                    a = accel(ts, [q0, q1, q2], [v0, v1, v2], u, k0, f0)
                    vb = [v0 + hh * a[0], v1 + hh * a[1], v2 + hh * a[2]]
                    b = accel(ts + hh, [q0 + hh * v0, q1 + hh * v1, q2 + hh * v2], vb, u, None)
                    q0 += h * vb[0]
                    q1 += h * vb[1]
                    q2 += h * vb[2]
                    v0 += h * b[0]
                    v1 += h * b[1]
                    v2 += h * b[2]
                else:  # semi-implicit Euler
                    a = accel(ts, [q0, q1, q2], [v0, v1, v2], u, k0, f0)
                    v0 += h * a[0]
                    v1 += h * a[1]
                    v2 += h * a[2]
                    q0 += h * v0
                    q1 += h * v1
                    q2 += h * v2
                k0 = f0 = None
            if not (math.isfinite(q0 + q1 + q2) and abs(v0) < MAX_JOINT_SPEED and abs(v1) < MAX_JOINT_SPEED and abs(v2) < MAX_JOINT_SPEED):
                raise SimulationDiverged(f"simulation diverged at t={t:.4f} s (q={[q0, q1, q2]}, q'={[v0, v1, v2]})")
            self.q = np.array([q0, q1, q2])
            self.v = np.array([v0, v1, v2])
            self.k += 1
            if self.disturbances and (self.k & 63) == 0:
                tn = self.k * dt
                self.disturbances[:] = [d for d in self.disturbances if not d.finished(tn)]

    @property
    def latest(self) -> Sample:
        """The sample of the last control step (computes one at the current state if none yet)."""
        if self._last is None:
            self._probe()
        assert self._last is not None
        return self._sample(self._last)

    def _probe(self) -> None:
        """A sample at the current state, without stepping."""
        self._measure(self.t, self.robot.kinematics(self.q, self.v))

    def _measure(self, t: float, kin: Kinematics) -> tuple[list[float], list[float], tuple[Any, ...]]:
        """Control and contact force at a control instant, kept as the latest sample. Returns (u, Fc, sample record)."""
        u, s, pd, rho = self._control(t, kin)
        fc = self._force(t, kin.p, kin.p_dot) if self.disturbances else [0.0, 0.0, 0.0]
        rec = (t, self.q, self.v, kin.p, pd, rho, s, fc, u)
        self._last = rec
        self._kin = kin
        return u, fc, rec

    @staticmethod
    def _sample(rec: tuple[Any, ...]) -> Sample:
        t, q, v, p, pd, rho, s, fc, u = rec
        e = [p[i] - pd[i] for i in range(3)]
        x = [ei / rho for ei in e]
        mode = (abs(x[0]) >= 1.0, abs(x[1]) >= 1.0, abs(x[2]) >= 1.0)
        return Sample(t, q.tolist(), v.tolist(), list(p), list(pd), e, rho, x, s, list(fc), list(u), mode)

    def history_arrays(self) -> RunResult:
        """The recorded history (``record=True``) as arrays."""
        return RunResult.from_records(self.history, wall_s=float("nan"))


@dataclass(frozen=True)
class RunResult:
    """Time series of one run, sampled at the control instants (N samples).

    t (N,); q, qd, p, pd, e, x, s, fc, u (N, 3); rho (N,); mode (N, 3) bool,
    True = contact reaction (|x_i| >= 1). s is NaN for laws without one.
    """

    t: NDArray[np.float64]
    q: NDArray[np.float64]
    qd: NDArray[np.float64]
    p: NDArray[np.float64]
    pd: NDArray[np.float64]
    e: NDArray[np.float64]
    rho: NDArray[np.float64]
    x: NDArray[np.float64]
    s: NDArray[np.float64]
    fc: NDArray[np.float64]
    u: NDArray[np.float64]
    mode: NDArray[np.bool_]
    wall_s: float

    @classmethod
    def from_records(cls, recs: list[tuple[Any, ...]], wall_s: float) -> RunResult:
        n = len(recs)
        t = np.fromiter((r[0] for r in recs), float, n)
        q = np.array([r[1] for r in recs], dtype=float).reshape(n, 3)
        qd = np.array([r[2] for r in recs], dtype=float).reshape(n, 3)
        p = np.array([r[3] for r in recs], dtype=float).reshape(n, 3)
        pd = np.array([r[4] for r in recs], dtype=float).reshape(n, 3)
        rho = np.fromiter((r[5] for r in recs), float, n)
        s = np.array([r[6] if r[6] is not None else (math.nan,) * 3 for r in recs], dtype=float).reshape(n, 3)
        fc = np.array([r[7] for r in recs], dtype=float).reshape(n, 3)
        u = np.array([r[8] for r in recs], dtype=float).reshape(n, 3)
        e = p - pd
        x = e / rho[:, None]
        return cls(t, q, qd, p, pd, e, rho, x, s, fc, u, np.abs(x) >= 1.0, wall_s)

    @property
    def steps(self) -> int:
        return int(self.t.size - 1)


def run(
    duration: float = 3.0,
    robot: Robot | str = "paper",
    controller: AnyController | str | None = None,
    gains: VPPGains | None = None,
    performance: Performance | None = None,
    disturbances: Iterable[Disturbance] = (),
    config: SimConfig | None = None,
    trajectory: Quintic | None = None,
) -> RunResult:
    """Simulate ``duration`` seconds and return the time series (N = duration/dt + 1 samples)."""
    duration = check_positive("duration", duration)
    if isinstance(controller, str) or controller is None:
        controller = make_controller(controller or "vpp", gains)
    sim = Simulation(robot, controller, performance, trajectory, disturbances, config, record=True)
    n = int(round(duration / sim.config.control_dt))
    t0 = time.perf_counter()
    sim.step(n)
    wall = time.perf_counter() - t0
    sim._last = None
    sim._probe()
    assert sim._last is not None
    sim.history.append(sim._last)
    return RunResult.from_records(sim.history, wall_s=wall)
