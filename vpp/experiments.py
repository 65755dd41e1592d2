"""The paper's Section IV experiments (docs/model.md §3) and the numbers they are judged by.

* pulse: the tanh pulse of amplitude FE along one axis; apparent stiffness
  K_stiff = FE / max_t |e_axis(t)| over t >= pulse start (Fig. 4-6).
* threshold: the largest FE keeping the nominal mode (|x_i| < 1 throughout), by bisection; it depends on
  how long the push lasts (``pulse_duration``: the paper's 0.1 s pulse, or a push held up to seconds).
* wall: the spring obstacle of docs/model.md §3 against VPP / impedance / switched impedance (Fig. 7).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from vpp.controllers import SWITCH_DELAY_S, VPPGains
from vpp.disturbances import AXES, PAPER_PULSE_S, Pulse, SpringObstacle, Vec3
from vpp.effects import Effects
from vpp.errors import InvalidParameter, check_finite, check_positive
from vpp.laws import law, make_controller
from vpp.performance import Performance
from vpp.pulse_metrics import PulseMetrics, pulse_metrics
from vpp.records import Sample
from vpp.robot import Robot, load
from vpp.simulation import RunResult, SimConfig, Simulation, run, run_traced
from vpp.trajectory import paper_trajectory

PAPER_DURATION = 3.0
"""Length of every Section IV run [s] (the trajectory's T)."""

PULSE_START = 0.95
"""When the paper's pulse rises [s]."""

AFTER_PULSE = 0.5
"""A run with a pulse lasts at least this long after the pulse has ended [s] (runs are PAPER_DURATION or longer)."""

DURATIONS_S = (0.05, 0.1, 0.2, 0.5, 1.0, 2.0)
"""Push durations of the experiment 'threshold against push duration' [s] (:func:`threshold_by_duration`)."""


def _robot(robot: Robot | str) -> Robot:
    return load(robot) if isinstance(robot, str) else robot


def paper_pulse(amplitude: float, axis: str = "x", duration: float = PAPER_PULSE_S) -> Pulse:
    """docs/model.md §3 pulse: FE/2 [tanh(100(t - 0.95)) - tanh(100(t - 0.95 - duration))] along the axis.

    duration [s]: how long the push lasts (the paper's 0.1 s by default; 1-2 s is a sustained push).
    """
    if axis not in AXES:
        raise InvalidParameter(f"axis must be one of x, y, z, got {axis!r}")
    width = check_positive("duration", duration)
    if width > 60.0:
        raise InvalidParameter(f"duration must be <= 60 s, got {duration}")
    return Pulse(amplitude=check_finite("amplitude", amplitude), direction=AXES[axis], start=PULSE_START, width=width)


def run_length(pulse: Pulse, duration: float = PAPER_DURATION) -> float:
    """How long a pulse run lasts [s]: ``duration``, or longer so that it ends AFTER_PULSE s after the push has ended."""
    return max(duration, pulse.off + AFTER_PULSE)


def pulse_experiment(
    amplitude: float,
    axis: str = "x",
    robot: Robot | str = "paper",
    gains: VPPGains | None = None,
    performance: Performance | None = None,
    config: SimConfig | None = None,
    controller: str = "vpp",
    duration: float = PAPER_DURATION,
    pulse_duration: float = PAPER_PULSE_S,
    trace_plant: bool = False,
    effects: Effects | None = None,
) -> tuple[PulseMetrics, RunResult]:
    """The pulse run of Fig. 4/5 (10 N nominal, 40 N contact reaction); amplitude 0: the same run with no push.

    duration: the run's length [s] (with a push, lengthened to end AFTER_PULSE s after it, :func:`run_length`);
    pulse_duration: how long the push lasts [s] (the paper's 0.1 s);
    trace_plant: also record the plant after every plant step (``config.substeps`` per control period), for
    the metrics' max_abs_x_between_samples; effects: a real arm's (:class:`vpp.effects.Effects`; default ideal).
    """
    pulse = paper_pulse(amplitude, axis, pulse_duration)
    pushed = pulse.amplitude != 0.0
    length = run_length(pulse, duration) if pushed else check_positive("duration", duration)
    args = (length, _robot(robot), make_controller(controller, gains), None, performance, [pulse] if pushed else [], config)
    if trace_plant:
        res, trace = run_traced(*args, effects=effects)
        return pulse_metrics(res, pulse if pushed else None, axis, trace), res
    res = run(*args, effects=effects)
    return pulse_metrics(res, pulse if pushed else None, axis), res


CHUNK = 25
"""Control steps between two looks at the mode in :func:`is_nominal`."""


def is_nominal(
    amplitude: float,
    axis: str = "x",
    robot: Robot | str = "paper",
    gains: VPPGains | None = None,
    performance: Performance | None = None,
    config: SimConfig | None = None,
    pulse_duration: float = PAPER_PULSE_S,
    duration: float = PAPER_DURATION,
    effects: Effects | None = None,
) -> bool:
    """True iff a pulse of this amplitude keeps every |x_i| < 1 for the whole run (the run of :func:`pulse_experiment`).

    The run stops at the first control instant with some |x_i| >= 1 (the verdict is then known): same verdict, less time.
    """
    pulse = paper_pulse(amplitude, axis, pulse_duration)
    sim = Simulation(_robot(robot), make_controller("vpp", gains), performance, None, [pulse], config, record=True, effects=effects)
    n = int(round(run_length(pulse, duration) / sim.config.control_dt))
    done = 0
    while done < n:
        k = min(CHUNK, n - done)
        sim.step(k)
        done += k
        if any(Sample.of(r).mode != (False, False, False) for r in sim.drain()):
            return False
    return not any(Sample.of(sim.probe()).mode)


@dataclass(frozen=True)
class Threshold:
    """Largest nominal pulse amplitude: ``threshold_n`` = bracket[0], bracket width <= tol."""

    threshold_n: float
    bracket_n: tuple[float, float]
    runs: int


def threshold(
    axis: str = "x",
    robot: Robot | str = "paper",
    gains: VPPGains | None = None,
    performance: Performance | None = None,
    config: SimConfig | None = None,
    lo: float = 0.0,
    hi: float = 60.0,
    tol: float = 0.05,
    progress: Callable[[float, float], None] | None = None,
    pulse_duration: float = PAPER_PULSE_S,
) -> Threshold:
    """Bisection on the amplitude for the nominal / contact-reaction boundary, to ``tol`` N.

    pulse_duration [s]: how long the push lasts (the paper's 0.1 s pulse by default): the threshold depends on it.
    Assumes nominal(F) is monotone (true for this loop: a larger pulse pushes
    the error further). ``hi`` is doubled (up to 1e4 N) until it leaves nominal mode.
    """
    tol = check_positive("tol", tol)
    rob = _robot(robot)
    paper_pulse(1.0, axis, pulse_duration)  # validates axis and duration before any run
    kw = dict(axis=axis, robot=rob, gains=gains, performance=performance, config=config, pulse_duration=pulse_duration)
    runs = 0
    if not is_nominal(lo, **kw):  # type: ignore[arg-type]
        raise InvalidParameter(f"even a pulse of {lo} N leaves the nominal mode with these gains")
    runs += 1
    while is_nominal(hi, **kw):  # type: ignore[arg-type]
        runs += 1
        lo, hi = hi, 2.0 * hi
        if hi > 1e4:
            raise InvalidParameter("no pulse up to 10 kN leaves the nominal mode with these gains")
    runs += 1
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        runs += 1
        if is_nominal(mid, **kw):  # type: ignore[arg-type]
            lo = mid
        else:
            hi = mid
        if progress is not None:
            progress(lo, hi)
    return Threshold(threshold_n=lo, bracket_n=(lo, hi), runs=runs)


def threshold_by_duration(
    durations: tuple[float, ...] = DURATIONS_S,
    axis: str = "x",
    robot: Robot | str = "paper",
    gains: VPPGains | None = None,
    performance: Performance | None = None,
    config: SimConfig | None = None,
    tol: float = 0.05,
    lo: float = 0.0,
    hi: float = 60.0,
) -> list[tuple[float, Threshold]]:
    """The experiment 'threshold against push duration': (duration [s], :func:`threshold`) for each push duration.

    A short pulse ends before s has reached -Fc / Kv (the velocity loop lags), so it needs more force to leave the
    funnel; a push held long enough meets the steady-state balance, close to Kv pi k / 4.
    """
    rob = _robot(robot)
    return [(float(d), threshold(axis, rob, gains, performance, config, lo=lo, hi=hi, tol=tol, pulse_duration=d)) for d in durations]


@dataclass(frozen=True)
class WallMetrics:
    """Numbers of one obstacle run (the ``vpp wall --json`` keys)."""

    controller: str
    delay: float | None
    peak_force_n: float
    max_abs_error_m: float
    final_error_m: float
    steps: int
    wall_s: float

    def as_json(self) -> dict[str, object]:
        return {"peak_force_n": self.peak_force_n, "max_abs_error_m": self.max_abs_error_m, "final_error_m": self.final_error_m}


OBSTACLE_STIFFNESS = 1000.0
"""K_env of the paper's spring obstacle [N/m]."""
OBSTACLE_DURATION = 0.5
"""How long the paper's obstacle stays [s]."""


def paper_obstacle(robot: Robot, t_contact: float = 1.0, normal: Vec3 | None = None) -> SpringObstacle:
    """The spring obstacle of docs/model.md §3: appears at t_contact where the end effector is, K = 1000 N/m, for 0.5 s.

    It blocks ``normal``, by default the direction of the robot's task (the paper's obstacle: t_contact = 1 s).
    """
    n = normal if normal is not None else paper_trajectory(robot).direction
    return SpringObstacle(normal=n, t_contact=t_contact, duration=OBSTACLE_DURATION, stiffness=OBSTACLE_STIFFNESS)


@dataclass(frozen=True)
class WallCase:
    """One law of the obstacle comparison (Fig. 7): a registry name, its switching delay [s], a key and a label."""

    controller: str
    delay: float
    key: str
    label: str


WALL_CASES = (
    WallCase("vpp", 0.2, "vpp", "VPP"),
    WallCase("impedance", 0.2, "impedance", "stiff impedance"),
    WallCase("switched", 0.001, "switched_1ms", "switched (0.001 s)"),
    WallCase("switched", SWITCH_DELAY_S, "switched_200ms", "switched (0.2 s)"),
)
"""The four laws of the paper's Fig. 7, in the paper's order."""


def wall_experiment(
    controller: str = "vpp",
    delay: float = SWITCH_DELAY_S,
    robot: Robot | str = "paper",
    gains: VPPGains | None = None,
    performance: Performance | None = None,
    config: SimConfig | None = None,
    duration: float = PAPER_DURATION,
) -> tuple[WallMetrics, RunResult]:
    """The spring-obstacle run of Fig. 7. Errors are Euclidean norms |e(t)| [m]."""
    rob = _robot(robot)
    res = run(duration, rob, make_controller(controller, gains, delay=delay), None, performance, [paper_obstacle(rob)], config)
    force = np.linalg.norm(res.fc, axis=1)
    err = np.linalg.norm(res.e, axis=1)
    return (
        WallMetrics(
            controller=controller,
            delay=delay if law(controller).switches else None,
            peak_force_n=float(force.max()),
            max_abs_error_m=float(err.max()),
            final_error_m=float(err[-1]),
            steps=res.steps,
            wall_s=res.wall_s,
        ),
        res,
    )
