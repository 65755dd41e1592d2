"""Simulation of the arm under a controller (docs/model.md §4).

The controller runs at a fixed control rate (default 1 kHz) with zero-order
hold; the plant H q'' + C q' + G = u - J^T Fc is integrated with Pinocchio's
ABA in ``substeps`` steps of the chosen integrator (:mod:`vpp.integrators`)
per control period. With ``continuous=True`` the controller is re-evaluated at
every integration stage instead (the reference for figures and for the energy
identity (36)).

Two ways in:

* :class:`Simulation`, a stepping object an interactive app drives
  (``step``, ``set_gains``, ``add_disturbance``, ``latest``, ``drain``);
* :func:`run`, which returns the time series of a whole run for scripts.

The plant's acceleration under the held control is :mod:`vpp.plant`'s. With ``trace_plant=True`` the
state after every plant step is kept too (:mod:`vpp.plant_trace`: what happens between control instants).

``effects`` (:class:`vpp.effects.Effects`, default the ideal implementation) adds what a real arm has: a
computation delay, noisy (and filtered) measurement, a payload the controller does not know, torque limits.
The records keep the true state and the torque actually applied; with the default every step is the one
without effects (the same code path).
"""

from __future__ import annotations

import copy
import math
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from vpp.controllers import Controller, VPPGains
from vpp.disturbances import Disturbance, Disturbances
from vpp.effects import IDEAL, Effects, Measurement, with_payload
from vpp.errors import InvalidParameter, SimulationDiverged, check_positive
from vpp.integrators import STEPS, TABLEAUS
from vpp.laws import make_controller
from vpp.performance import Performance
from vpp.plant import held_plant
from vpp.plant_trace import PlantTrace
from vpp.records import NO_FORCES, Record, RunResult, Sample
from vpp.robot import Kinematics, Robot, load
from vpp.trajectory import Quintic, paper_trajectory

__all__ = ["IDEAL", "INTEGRATORS", "Effects", "PlantTrace", "Record", "RunResult", "Sample", "SimConfig", "Simulation", "run", "run_traced"]

INTEGRATORS = tuple(TABLEAUS)

MAX_JOINT_SPEED = 1.0e3
"""|q'| above this [rad/s] counts as divergence."""

_tuple_new = tuple.__new__
"""Record(*fields) is tuple.__new__(Record, fields) through a Python-level __new__: the step loop calls it directly."""

PRUNE_EVERY = 64
"""Finished disturbances are dropped every this many control steps."""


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

    @property
    def plant_dt(self) -> float:
        """The integration step control_dt / substeps [s]."""
        return self.control_dt / self.substeps

    def finer(self, factor: int = 10) -> SimConfig:
        """The same control, with a plant step ``factor`` times finer."""
        return SimConfig(self.control_dt, self.substeps * factor, self.integrator, self.continuous)


class Simulation:
    """A steppable simulation of one robot, one controller and any disturbances.

    ``steps`` counts control periods since the last reset (t = steps * control_dt). With ``record=True``
    every control instant is kept as a :class:`Record`; :meth:`drain` hands them over. With ``trace_plant=True``
    the state after every plant step is kept as well (from t = 0, since the last reset; :meth:`plant_trace`).
    """

    def __init__(
        self,
        robot: Robot | str = "paper",
        controller: Controller | None = None,
        performance: Performance | None = None,
        trajectory: Quintic | None = None,
        disturbances: Iterable[Disturbance] = (),
        config: SimConfig | None = None,
        q0: Sequence[float] | None = None,
        record: bool = False,
        trace_plant: bool = False,
        effects: Effects | None = None,
    ) -> None:
        self.robot = load(robot) if isinstance(robot, str) else robot
        self._effects = IDEAL
        self._plant = self.robot
        self.controller: Controller = controller if controller is not None else make_controller("vpp")
        self.performance = performance if performance is not None else Performance()
        self.trajectory = trajectory if trajectory is not None else paper_trajectory(self.robot)
        self._config = config if config is not None else SimConfig()
        self._q0 = np.asarray(q0, dtype=float) if q0 is not None else self.robot.ik(self.robot.spec.start)
        if self._q0.shape != (3,) or not np.all(np.isfinite(self._q0)):
            raise InvalidParameter(f"q0 must be 3 finite joint angles, got {q0!r}")
        self._initial_disturbances = list(disturbances)
        self._templates = [copy.copy(d) for d in self._initial_disturbances]  # pristine (e.g. an obstacle not yet latched)
        self._fresh = True
        self.record = record
        self.trace_plant = trace_plant
        self._measurement = Measurement(IDEAL, self._config.control_dt)
        self.set_effects(effects if effects is not None else IDEAL)
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self, q0: Sequence[float] | None = None) -> None:
        """Back to t = 0, at rest at q0 (default: the start pose), with the initial disturbances."""
        if q0 is not None:
            self._q0 = np.asarray(q0, dtype=float)
        self.q = self._q0.copy()
        self.v = np.zeros(3)
        self.steps = 0
        # the first run uses the caller's objects (so they can be inspected); every reset starts from pristine copies
        self.disturbances = Disturbances(self._initial_disturbances if self._fresh else [copy.copy(d) for d in self._templates])
        self._fresh = False
        self.contact_onset: float | None = None
        self._history: list[Record] = []
        self._last: Record | None = None
        self._states: list[tuple[float, list[float], list[float]]] = [(0.0, self.q.tolist(), self.v.tolist())]
        self._measurement.reset()

    @property
    def config(self) -> SimConfig:
        return self._config

    @property
    def t(self) -> float:
        """Current time steps * control_dt [s]."""
        return self.steps * self._config.control_dt

    @property
    def control_rate(self) -> float:
        """1 / control_dt [Hz]."""
        return 1.0 / self._config.control_dt

    def set_control_rate(self, rate_hz: float) -> None:
        """Change the control rate from now on, keeping the simulated time (to within one new period)."""
        rate = check_positive("control rate", rate_hz)
        if rate == self.control_rate:
            return
        t = self.t
        self._config = replace(self._config, control_dt=1.0 / rate)
        self._measurement.set_control_dt(self._config.control_dt)
        self.steps = int(round(t * rate))

    @property
    def effects(self) -> Effects:
        """The implementation effects in force (:class:`vpp.effects.Effects`)."""
        return self._effects

    def set_effects(self, effects: Effects) -> None:
        """Run under these implementation effects from now on (the delay line, filter and noise start afresh;
        the time saturated counts on)."""
        if not isinstance(effects, Effects):
            raise InvalidParameter(f"effects must be vpp.effects.Effects, got {type(effects).__name__}")
        if self._config.continuous and not effects.ideal:
            raise InvalidParameter("implementation effects need sampled control (continuous=False)")
        if effects.payload_kg != self._effects.payload_kg:
            self._plant = with_payload(self.robot, effects.payload_kg) if effects.payload_kg else self.robot
        saturated = self._measurement.saturated_s
        self._effects = effects
        self._measurement = Measurement(effects, self._config.control_dt)
        self._measurement.saturated_s = saturated

    @property
    def saturated_s(self) -> float:
        """Time since the last reset during which some applied torque was at the limit [s] (0 without a limit)."""
        return self._measurement.saturated_s

    def set_gains(self, gains: Any) -> None:
        """Replace the controller's gains mid-run (type checked by the controller's dataclass)."""
        expected = type(self.controller.gains)
        if not isinstance(gains, expected):
            raise InvalidParameter(f"{self.controller.name} needs {expected.__name__}, got {type(gains).__name__}")
        self.controller.gains = gains

    def set_controller(self, controller: Controller) -> None:
        self.controller = controller

    def set_performance(self, performance: Performance) -> None:
        self.performance = performance

    def add_disturbance(self, d: Disturbance) -> None:
        """Add a disturbance from now on (e.g. ``Pulse.now(sim.t, ...)``)."""
        self.disturbances.add(d)

    def remove_disturbance(self, d: Disturbance) -> None:
        self.disturbances.remove(d)

    def drain(self) -> list[Record]:
        """The records kept since the last drain (``record=True``), oldest first; the simulation forgets them."""
        out, self._history = self._history, []
        return out

    # ------------------------------------------------------------------ control
    def _control(self, t: float, kin: Kinematics) -> tuple[list[float], list[float] | None, list[float], float]:
        ref = self.trajectory(t)  # (p_d, p_d', p_d'')
        rho, _, alpha, alpha_dot = self.performance.terms(t)
        u, s = self.controller.torque(t, kin, ref, (rho, alpha, alpha_dot), self.contact_onset)
        return u, s, ref[0], rho

    def _measure(self, t: float, kin: Kinematics, disturbed: bool, seen: Kinematics | None = None) -> Record:
        """Control and contact force (and its split by kind) at a control instant, kept as the latest record
        (``disturbed``: some disturbance is present; ``seen``: the kinematics the controller measures, if
        effects are on, whose torque goes through the delay line and the limit)."""
        if seen is None:
            u, s, pd, rho = self._control(t, kin)
        else:
            u, s, pd, rho = self._control(t, seen)
            u = self._measurement.apply(u)
        if disturbed:
            fc, by_kind = self.disturbances.split(t, kin.p, kin.p_dot)
            rec = _tuple_new(Record, (t, self.q, self.v, kin.p, pd, rho, s, fc, u, by_kind))
        else:
            rec = _tuple_new(Record, (t, self.q, self.v, kin.p, pd, rho, s, [0.0, 0.0, 0.0], u, NO_FORCES))
        self._last = rec
        return rec

    # ------------------------------------------------------------------ stepping
    def step(self, n: int = 1) -> None:
        """Advance n control periods. On an error the state stays at the last good step."""
        cfg = self._config
        dt = cfg.control_dt
        nsub = cfg.substeps
        plant_dt = cfg.plant_dt
        integrate = STEPS[cfg.integrator]
        robot = self.robot
        dist = self.disturbances
        control = (lambda t, k: self._control(t, k)[0]) if cfg.continuous else None
        ideal = self._effects.ideal
        noisy = self._effects.noisy
        measure = self._measurement.measure
        accel, held = held_plant(self._plant, dist, control)
        record = self.record
        states = self._states if self.trace_plant else None
        history = self._history
        finite = math.isfinite
        array = np.array
        qa, va = self.q, self.v
        q, v = qa.tolist(), va.tolist()
        for _ in range(n):
            t = self.steps * dt
            kin = robot.kinematics(qa, va)
            active = bool(dist)
            if active:
                dist.on_control_step(t, kin.p)
                if self.contact_onset is None and dist.engaged(t):
                    self.contact_onset = t
            if ideal:
                rec = self._measure(t, kin, active)
            elif noisy:
                qm, vm = measure(qa, va)
                rec = self._measure(t, kin, active, robot.kinematics(qm, vm))
            else:
                rec = self._measure(t, kin, active, kin)
            if record:
                history.append(rec)
            held.u, held.u_array, held.kin, held.fc, held.fresh = rec.u, None, kin, rec.fc, True
            held.q, held.v, held.active = qa, va, active
            if states is None:
                for j in range(nsub):  # u held: zero-order hold
                    q, v = integrate(accel, t + j * plant_dt, plant_dt, q, v)
            else:
                for j in range(nsub):
                    q, v = integrate(accel, t + j * plant_dt, plant_dt, q, v)
                    states.append((t + (j + 1) * plant_dt, q, v))
            if not (finite(q[0] + q[1] + q[2]) and max(abs(v[0]), abs(v[1]), abs(v[2])) < MAX_JOINT_SPEED):
                raise SimulationDiverged(f"simulation diverged at t={t:.4f} s (q={q}, q'={v})")
            self.q = qa = array(q)
            self.v = va = array(v)
            self.steps += 1
            if active and self.steps % PRUNE_EVERY == 0:
                dist.prune(self.steps * dt)

    @property
    def latest(self) -> Sample:
        """The sample of the last control step (computed at the current state if none yet)."""
        return Sample.of(self.latest_record)

    @property
    def latest_record(self) -> Record:
        """The record of the last control step (computed at the current state if none yet)."""
        if self._last is None:
            return self.probe()
        return self._last

    def probe(self) -> Record:
        """The record at the current state, without stepping (it becomes the latest).

        Under effects its torque is the one computed from the true state, saturated at the limit (probing steps
        neither the noise nor the delay line)."""
        rec = self._measure(self.t, self.robot.kinematics(self.q, self.v), bool(self.disturbances))
        lim = self._effects.torque_limit
        if lim > 0.0:
            rec = rec._replace(u=[min(lim, max(-lim, c)) for c in rec.u])
            self._last = rec
        return rec

    def plant_trace(self) -> PlantTrace:
        """The state after every plant step since the last reset, from t = 0 (``trace_plant=True``; else only t = 0)."""
        return PlantTrace.of(self.robot, self.trajectory, self.performance, self._states)

    def history_arrays(self) -> RunResult:
        """The records not yet drained (``record=True``) as arrays."""
        return RunResult.from_records(self._history, wall_s=float("nan"))


def _simulated(
    duration: float,
    robot: Robot | str,
    controller: Controller | str | None,
    gains: VPPGains | None,
    performance: Performance | None,
    disturbances: Iterable[Disturbance],
    config: SimConfig | None,
    trajectory: Quintic | None,
    trace_plant: bool,
    effects: Effects | None = None,
) -> tuple[RunResult, Simulation]:
    duration = check_positive("duration", duration)
    if isinstance(controller, str) or controller is None:
        controller = make_controller(controller or "vpp", gains)
    sim = Simulation(
        robot, controller, performance, trajectory, disturbances, config, record=True, trace_plant=trace_plant, effects=effects
    )
    n = int(round(duration / sim.config.control_dt))
    t0 = time.perf_counter()
    sim.step(n)
    wall = time.perf_counter() - t0
    res = RunResult.from_records([*sim.drain(), sim.probe()], wall_s=wall)
    if not sim.effects.ideal:
        res = replace(res, effects=sim.effects.as_json(), saturated_s=sim.saturated_s)
    return res, sim


def run(
    duration: float = 3.0,
    robot: Robot | str = "paper",
    controller: Controller | str | None = None,
    gains: VPPGains | None = None,
    performance: Performance | None = None,
    disturbances: Iterable[Disturbance] = (),
    config: SimConfig | None = None,
    trajectory: Quintic | None = None,
    effects: Effects | None = None,
) -> RunResult:
    """Simulate ``duration`` seconds and return the time series (N = duration/dt + 1 samples).

    effects: the implementation effects (:class:`vpp.effects.Effects`; default the ideal implementation)."""
    return _simulated(duration, robot, controller, gains, performance, disturbances, config, trajectory, False, effects)[0]


def run_traced(
    duration: float = 3.0,
    robot: Robot | str = "paper",
    controller: Controller | str | None = None,
    gains: VPPGains | None = None,
    performance: Performance | None = None,
    disturbances: Iterable[Disturbance] = (),
    config: SimConfig | None = None,
    trajectory: Quintic | None = None,
    effects: Effects | None = None,
) -> tuple[RunResult, PlantTrace]:
    """:func:`run`, and the plant's state after every plant step (``config.substeps`` per control period, from t = 0)."""
    res, sim = _simulated(duration, robot, controller, gains, performance, disturbances, config, trajectory, True, effects)
    return res, sim.plant_trace()
